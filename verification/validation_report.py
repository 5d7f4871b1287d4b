"""Rendering of a validation (:mod:`verification.validation`, which re-exports these): the error
table as text, the measured traces against the predicted extremes, and the FRS windows with the
flown states. ``results`` are the validation's ``ManoeuvreResult`` list."""

from __future__ import annotations

import numpy as np

__all__ = ["format_table", "trace_figure", "frs_windows_figure"]


def format_table(rows: list[dict]) -> str:
    """The error table as text (Tables XVI-XIX layout): mean +- sd and %."""
    head = (f"{'dir':<5}{'T [s]':>6}{'n':>4}{'sat':>4}  {'angle [deg]':>17}{'angle [%]':>17}"
            f"{'rate [deg/s]':>19}{'rate [%]':>17}")
    lines = [head]
    def pm(r, key, fmt):
        return f"{r[key + '_mean']:{fmt}} +- {r[key + '_sd']:{fmt}}"

    for r in rows:
        lines.append(f"{r['direction']:<5}{r['T_s']:>6.2f}{r['n']:>4}{r['n_saturated']:>4}  "
                     f"{pm(r, 'err_theta_deg', '7.2f'):>17}"
                     f"{pm(r, 'err_theta_pct', '7.1f'):>17}"
                     f"{pm(r, 'err_q_deg_s', '8.1f'):>19}{pm(r, 'err_q_pct', '7.1f'):>17}")
    return "\n".join(lines)


def trace_figure(results: list, prediction: str):
    """Manoeuvre traces (theta and q against time) with the predicted extremes over time, one
    column per direction (thesis Figs. 40-41)."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(10, 6.5), sharex=True, squeeze=False)
    for col, (name, d) in enumerate((("up", 1), ("down", -1))):
        for r in (r for r in results if r.prediction == prediction and r.manoeuvre.direction == d):
            ext = np.max if d > 0 else np.min
            ok = r.t <= r.manoeuvre.t_steady + 1e-9
            for row, (meas, pred, unit) in enumerate(((r.theta_meas, r.theta, "deg"),
                                                      (r.q_meas, r.q, "deg/s"))):
                ax = axes[row][col]
                line, = ax.plot(r.t[ok], np.degrees(meas[ok]), lw=1.2)
                ax.plot(r.t[ok], np.degrees(ext(pred[ok], axis=1)), ls="--", lw=1.0,
                        color=line.get_color())
                ax.set_ylabel(f"{'theta' if row == 0 else 'q'} [{unit}]")
        axes[0][col].set_title(f"pitch {name}: measured (solid), predicted extreme (dashed)")
        axes[1][col].set_xlabel("time since the stick began its move [s]")
    fig.suptitle(f"manoeuvres against the predicted envelope ({prediction})")
    fig.tight_layout()
    return fig


def frs_windows_figure(results: list, prediction: str,
                       windows: tuple[float, ...] = (0.04, 0.1, 0.2)):
    """Predicted FRS at several windows with the measured states at those times, for the first
    manoeuvre of each direction (thesis Fig. 42)."""
    import matplotlib.pyplot as plt
    import shapely

    picks = [next((r for r in results if r.prediction == prediction
                   and r.manoeuvre.direction == d), None) for d in (1, -1)]
    picks = [r for r in picks if r is not None]
    fig, axes = plt.subplots(1, len(picks), figsize=(5.5 * len(picks), 4.5), squeeze=False)
    for ax, r in zip(axes[0], picks, strict=True):
        for T in windows:
            k = int(round(T / (r.t[1] - r.t[0])))
            if k >= r.t.size:
                continue
            hull = shapely.MultiPoint(np.degrees(np.column_stack([r.theta[k], r.q[k]])))
            x, y = np.asarray(hull.convex_hull.exterior.coords).T \
                if hull.convex_hull.geom_type == "Polygon" else (np.array([]), np.array([]))
            line, = ax.plot(x, y, lw=1.0, label=f"FRS({T:g} s)")
            if np.isfinite(r.q_meas[k]):
                ax.plot(np.degrees(r.theta_meas[k]), np.degrees(r.q_meas[k]), "o",
                        color=line.get_color())
        ax.set_title(f"manoeuvre {r.manoeuvre.index} ({r.manoeuvre.name}), {prediction}")
        ax.set_xlabel("theta [deg]")
        ax.set_ylabel("q [deg/s]")
        ax.legend(fontsize=8)
    fig.tight_layout()
    return fig
