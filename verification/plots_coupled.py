"""Figures of the coupled pitch-roll envelope (:mod:`verification.coupled_envelope`,
:mod:`reach.coupled_brs`); degrees at the edge, pyplot imported inside the functions."""

from __future__ import annotations

import numpy as np

__all__ = ["coupled_frs_figure", "coupled_time_figure"]


def _hull(ax, pts: np.ndarray, color: str, label: str | None, dots: bool = True) -> None:
    from scipy.spatial import ConvexHull, QhullError

    deg = np.degrees(pts)
    if dots:
        ax.plot(deg[:, 0], deg[:, 1], ".", ms=1.5, color=color, alpha=0.3)
    try:
        ring = deg[ConvexHull(deg).vertices]
    except QhullError:                                  # a set without area: its points
        ax.plot(deg[:, 0], deg[:, 1], "o", ms=4, color=color, label=label)
        return
    ring = np.vstack([ring, ring[:1]])
    ax.plot(ring[:, 0], ring[:, 1], "-", color=color, label=label)


def coupled_frs_figure(env, title: str = ""):
    """Four panels: the (theta, q) and (phi, p) projections of the coupled FRS, the pitch FRS
    under each held roll demand, and the pitch authority left against the roll acceleration."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(11, 8.5))
    (a, b), (c, d) = axes
    _hull(a, env.coupled.pitch_points, "C0", "coupled, projection")
    a.set(xlabel="theta [deg]", ylabel="q [deg/s]", title="pitch projection of the 4-D FRS")
    _hull(b, env.coupled.roll_points, "C1", "coupled, projection")
    b.set(xlabel="phi [deg]", ylabel="p [deg/s]", title="roll projection of the 4-D FRS")
    for i, (rho, s) in enumerate(env.under_roll.items()):
        _hull(c, s.points, f"C{i + 2}", f"roll held at {100 * rho:.0f} %", dots=False)
    _hull(c, env.coupled.pitch_points, "0.6", "any roll (projection)", dots=False)
    c.set(xlabel="theta [deg]", ylabel="q [deg/s]", title="pitch FRS under a roll demand")
    if env.authority is not None:
        ar = [r["a_roll_rad_s2"] for r in env.authority]
        d.plot(ar, [r["a_pitch_hi_rad_s2"] for r in env.authority], "-", label="pitch up")
        d.plot(ar, [r["a_pitch_lo_rad_s2"] for r in env.authority], "-", label="pitch down")
        d.set(xlabel="roll acceleration [rad/s^2]", ylabel="pitch acceleration left [rad/s^2]",
              title="pitch authority left (closed form)")
    else:
        d.text(0.5, 0.5, env.summary["authority"]["error"], ha="center", va="center",
               wrap=True, fontsize=8, transform=d.transAxes)
    for ax in axes.ravel():
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def coupled_time_figure(x_deg: np.ndarray, y_deg: np.ndarray, t, xlabel: str, ylabel: str,
                        title: str = ""):
    """The coupled minimum time's upper bound on a grid, its ratio to the uncoupled time, and
    the interval's relative width; ``t`` is a :class:`reach.coupled_brs.CoupledTime` of the
    grid's ``(len(y), len(x))`` nodes, raveled."""
    import matplotlib.pyplot as plt

    shape = (len(y_deg), len(x_deg))
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.4))
    with np.errstate(divide="ignore", invalid="ignore"):
        panels = [(t.upper, "upper bound [s]"), (t.upper / t.uncoupled, "upper / uncoupled"),
                  ((t.upper - t.lower) / t.upper, "(upper - lower) / upper")]
    for ax, (v, label) in zip(axes, panels, strict=True):
        im = ax.pcolormesh(x_deg, y_deg, np.reshape(v, shape), shading="nearest")
        fig.colorbar(im, ax=ax)
        ax.set(xlabel=xlabel, ylabel=ylabel, title=label)
    fig.suptitle(title)
    fig.tight_layout()
    return fig
