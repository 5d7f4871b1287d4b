"""Text and figure of the BRS validation against real recoveries
(:mod:`verification.brs_validation`)."""

from __future__ import annotations

import math

import numpy as np

__all__ = ["brs_figure", "brs_text"]


def brs_text(s: dict) -> str:
    """One paragraph from a :class:`~verification.brs_validation.BrsCheck` summary: every
    number from it."""
    if not s["n_followed"]:
        why = "; ".join(sorted({r["reason"] for r in s["recoveries"] if r["reason"]}))
        return (f"BRS: none of the {s['n_manoeuvres']} manoeuvres could be followed back to "
                f"level ({why or 'no manoeuvres'}).")
    r = s["ratio"]
    closing = [abs(x["closing_error_deg"]) for x in s["recoveries"]
               if x.get("closing_error_deg") is not None]
    box = s.get("box_deg")
    where = f"a box of {box[0]:g} deg and {box[1]:g} deg/s around level" if box else "the box"
    text = (f"BRS: {s['n_followed']} of {s['n_manoeuvres']} recoveries followed back to "
            f"{where}; the measured time to the box is at least the exact minimum time minus "
            f"the tolerance on {100 * s['fraction_held']:.1f} % of {s['n_samples']} samples "
            f"(largest violation {1e3 * max(s['max_violation_s'], 0.0):.1f} ms); measured / "
            f"minimum time: median {r['median']:.2f}, p10 {r['p10']:.2f}, p90 {r['p90']:.2f}")
    if closing:
        text += (f"; closing error of the integrated angle up to {max(closing):.1f} deg "
                 "(with the pilot's own offset from level)")
    text += "."
    if s["fraction_held"] < 1.0:
        text += (" Where the flight recovered faster than the model's minimum time, the model "
                 "is too slow: its authority is short of the drone's (see the authority "
                 "check).")
    return text


def brs_figure(check, max_panels: int = 12):
    """Per followed recovery: the measured time to the safe box and the exact minimum time
    (with the lower bound ``t* - tol``) along the recovery."""
    import matplotlib.pyplot as plt

    items = list(check.traces.items())[:max_panels]
    n = max(1, len(items))
    cols = min(4, n)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.6 * cols, 2.8 * rows), squeeze=False)
    for ax, (index, tr) in zip(axes.ravel(), items):
        ax.plot(tr["t"], tr["t_measured"], "-", color="C0", label="measured to the box")
        ax.plot(tr["t"], tr["t_star"], "-", color="C1", label="exact minimum t*")
        ax.plot(tr["t"], np.maximum(tr["bound"], 0.0), ":", color="C1", label="t* - tol")
        bad = tr["t_measured"] < tr["bound"]
        if bad.any():
            ax.plot(tr["t"][bad], tr["t_measured"][bad], "x", color="C3", ms=3,
                    label="faster than the model")
        ax.set_title(f"manoeuvre {index}", fontsize=9)
        ax.set_xlabel("time since the start [s]")
        ax.set_ylabel("time to the box [s]")
        ax.grid(alpha=0.3)
    for ax in axes.ravel()[len(items):]:
        ax.axis("off")
    axes.ravel()[0].legend(fontsize=7)
    fig.tight_layout()
    return fig
