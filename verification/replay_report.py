"""Text, table and figure of a closed-loop replay (:mod:`verification.replay`)."""

from __future__ import annotations

import numpy as np

__all__ = ["replay_figure", "replay_rows", "replay_text"]


def _scenario_text(name: str, v: dict) -> str:
    un, pr, tr = v["unprotected"], v["protected"], v["transparency"]
    d = v["degrade"]
    who = ("the nominal drone" if d is None else
           f"motor {d['motor']} cut to {100 * d['fraction']:g} % of its maximum from "
           f"{d['t_s']:g} s (authority {d['u_lo']:.0f} to {d['u_hi']:.0f} rad/s^2)")

    def verdict(r, within):
        worst = ("no state had a recovery" if r["max_return_time_s"] is None else
                 f"largest t* {r['max_return_time_s']:.3f} s")
        none = (f", {r['nan_t_star']} states without a recovery" if r["nan_t_star"] else "")
        return (f"{worst} ({'within' if within else 'beyond'} T_back{none}), "
                f"{r['time_outside_brs_s']:.2f} s beyond BRS(T_back) and "
                f"{r['time_outside_s']:.1f} s outside the SFE")

    first = ("it never intervened. Over the whole replay" if pr["first_intervention_s"] is None
             else f"it first intervened at {pr['first_intervention_s']:.2f} s. Until then")
    un_text = verdict(un, v["unprotected_within_T_back"])
    pr_text = verdict(pr, v["protected_within_T_back"])
    return (f"{name.capitalize()} ({who}): unprotected, {un_text}; protected, {pr_text}. "
            "The filter intervened "
            f"on {100 * pr['intervention_fraction']:.2f} % of the steps (RMS setpoint change "
            f"{pr['rms_setpoint_change_deg_s']:.1f} deg/s); {first} the two runs' "
            f"rates differ by at most {tr['max_rate_difference_deg_s']:.3g} deg/s and their "
            f"rate-tracking errors by {tr['max_tracking_error_difference_deg_s']:.3g} deg/s.")


def replay_text(s: dict) -> str:
    """Paragraphs from a replay summary: the settings, then each scenario."""
    rc = s["rate_curve"]
    head = (f"{s['duration_s']:.1f} s of the pilot's {s['axis']} stick (from {s['start_s']:.1f} s"
            f" of the log) replayed at dt = {1e3 * s['dt_s']:.3f} ms on model {s['model']!r} "
            f"with T_back = {s['T_back_s']:g} s; the filter keeps its lumped model within "
            f"{s['filter_T_back_s']:.3g} s (a guard of {100 * s['guard']:g} % for the model's "
            f"mismatch with the plant) and hands back {s['hand_back_s']:.3g} s below that. "
            "Rate curve: rc_rate {rc['rc_rate']:g}, expo "
            f"{rc['expo']:g}, super rate {rc['super_rate']:g} ({rc['full_stick_deg_s']:.0f} "
            f"deg/s at full stick); rate PID: {s['pid']['source']}; collective: "
            f"{s['collective']}.")
    return "\n\n".join([head] + [_scenario_text(n, v)
                                 for n, v in s["scenarios"].items()])


def replay_rows(s: dict) -> list[dict]:
    """One table row per scenario and run."""
    return [{"scenario": n, "run": r, **{k: v[r][k] for k in (
        "max_return_time_s", "time_outside_s", "time_outside_brs_s", "intervention_fraction",
        "rms_setpoint_change_deg_s")}} for n, v in s["scenarios"].items()
        for r in ("unprotected", "protected")]


def replay_figure(rep, scenario: str | None = None):
    """t* of both runs against T_back, and the pilot's and the applied setpoint with the
    interventions marked, for one scenario (the first by default)."""
    import matplotlib.pyplot as plt

    s = rep.summary
    name = scenario or s["scenario"]
    runs, t = rep.runs[name], rep.t
    fig, (a, b) = plt.subplots(2, 1, figsize=(12, 6), sharex=True)
    for r, c in (("unprotected", "C1"), ("protected", "C0")):
        a.plot(t, runs[r]["t_star"], "-", lw=0.7, color=c, label=f"t*, {r}")
    a.axhline(s["T_back_s"], color="C3", lw=1, label=f"T_back = {s['T_back_s']:g} s")
    deg = s["scenarios"][name]["degrade"]
    if deg is not None:
        for ax in (a, b):
            ax.axvline(deg["t_s"], color="k", lw=0.8, ls="--")
    a.set_ylabel("t* [s]")
    a.legend(fontsize=8, loc="upper right")
    a.set_title(f"{name}: minimum return time of the replayed drone"
                + ("" if deg is None else f" (dashed: motor {deg['motor']} cut)"), fontsize=9)
    pr = runs["protected"]
    b.plot(t[:-1], np.degrees(pr["sp_pilot"]), "-", lw=0.6, color="0.5", label="pilot")
    b.plot(t[:-1], np.degrees(pr["sp"]), "-", lw=0.6, color="C0", label="applied (protected)")
    hit = np.flatnonzero(pr["intervened"])
    b.plot(t[hit], np.zeros(hit.size), "|", color="C3", ms=6, label="intervention")
    b.set_ylabel("rate setpoint [deg/s]")
    b.set_xlabel("replay time [s]")
    b.legend(fontsize=8, loc="upper right")
    for ax in (a, b):
        ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig
