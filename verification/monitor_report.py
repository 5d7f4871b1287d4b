"""Text and figure of a monitored flight (:mod:`verification.monitor`)."""

from __future__ import annotations

import numpy as np

__all__ = ["monitor_text", "timeline_figure"]


def monitor_text(s: dict) -> str:
    """One paragraph from a :class:`~verification.monitor.Monitor` summary."""
    d = s["drift_deg"]
    drift = (f"; drift at the {d['n']} resets: median {d['median']:.1f} deg, largest "
             f"{d['max']:.1f} deg" if d["n"] else "")
    return (f"{s['duration_s']:.1f} s monitored on the {s['axis']} axis against SFE("
            f"{s['T_forward_s']:g} s, {s['T_back_s']:g} s); attitude: {s['attitude']}{drift}. "
            f"Outside the SFE for {s['time_outside_s']:.1f} s ({100 * s['fraction_outside']:.1f} "
            f"%): outside FRS(T_F) for {s['outside_frs_s']:.1f} s and beyond BRS(T_B) (t* > "
            f"{s['T_back_s']:g} s) for {s['outside_brs_s']:.2f} s, in {s['n_excursions']} "
            f"excursions, the longest {s['longest_excursion_s']:.2f} s; largest t* "
            f"{s['max_t_star_s']:.3f} s.")


def timeline_figure(mon):
    """t* against T_back over the flight (excursions shaded, manoeuvre starts marked), and the
    angle with its resets."""
    import matplotlib.pyplot as plt

    s = mon.summary
    fig, (a, b) = plt.subplots(2, 1, figsize=(12, 6), sharex=True)
    a.plot(mon.t, mon.t_star, "-", lw=0.7, color="C0", label="t* (exact minimum return time)")
    a.axhline(s["T_back_s"], color="C3", lw=1, label=f"T_back = {s['T_back_s']:g} s")
    for e in s["excursions"]:
        a.axvspan(e["start_s"], e["end_s"], color="C3", alpha=0.12, lw=0)
    for t0 in mon.manoeuvres:
        a.axvline(t0, color="0.5", lw=0.6, ls=":")
    a.set_ylabel("t* [s]")
    a.legend(fontsize=8, loc="upper right")
    a.set_title("shaded: outside SFE(T_F, T_B); dotted: full-stick manoeuvres", fontsize=9)
    b.plot(mon.t, np.degrees(mon.theta), "-", lw=0.6, color="C1")
    for t0 in mon.resets:
        b.axvline(t0, color="0.5", lw=0.6, ls=":")
    b.set_ylabel("angle [deg]")
    b.set_xlabel("log time [s]")
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig
