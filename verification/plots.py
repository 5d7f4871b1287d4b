"""Figures shared by the commands (matplotlib; degrees at the edge).

Importing this module does not touch matplotlib's backend: pyplot is imported inside the figure
functions, and only the CLI selects the non-interactive Agg backend (:func:`use_agg`), so a
user's interactive session keeps its own backend.
"""

from __future__ import annotations

import os
import sys
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from shapely.geometry.base import BaseGeometry

__all__ = ["use_agg", "region_outline", "plot_outline", "frs_figure", "tuning_figure",
           "return_time_figure",
           "switching_curves_figure", "surface_slices_figure", "sweep_figure",
           "return_time_map_figure", "envelope_figure", "interpolation_figure"]


def use_agg() -> None:
    """Select matplotlib's non-interactive Agg backend (called by the ``sfe`` CLI only).

    Cheap when matplotlib is not imported yet: it sets ``MPLBACKEND`` so the first import picks
    Agg (and child processes inherit it); otherwise it switches the loaded matplotlib.
    """
    if "matplotlib" in sys.modules:
        sys.modules["matplotlib"].use("Agg")
    else:
        os.environ["MPLBACKEND"] = "Agg"


def __getattr__(name: str):
    # ``from verification.plots import plt`` (used by experiment modules) imports pyplot lazily
    if name == "plt":
        import matplotlib.pyplot as plt

        return plt
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def region_outline(region: BaseGeometry) -> list[np.ndarray]:
    """Exterior rings of a (Multi)Polygon as arrays (k, 2)."""
    geoms = getattr(region, "geoms", [region])
    return [np.asarray(g.exterior.coords) for g in geoms if hasattr(g, "exterior")]


def plot_outline(ax, region: BaseGeometry, fmt: str = "-", label: str | None = None,
                 **kw) -> None:
    """Plot the exterior rings of ``region`` on ``ax``, the legend ``label`` on the first only
    (empty rings are skipped)."""
    for ring in region_outline(region):
        if len(ring):
            ax.plot(ring[:, 0], ring[:, 1], fmt, label=label, **kw)
            label = None


def frs_figure(sets: list[tuple[str, np.ndarray, BaseGeometry]], title: str = ""):
    """End states and boundaries in (theta [deg], q [deg/s]); ``sets`` = (label, points, region)."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    for i, (label, pts, region) in enumerate(sets):
        color = f"C{i}"
        ax.plot(np.degrees(pts[:, 0]), np.degrees(pts[:, 1]), ".", ms=2, color=color,
                alpha=0.4)
        for ring in region_outline(region):
            ax.plot(np.degrees(ring[:, 0]), np.degrees(ring[:, 1]), "-", color=color,
                    label=label)
            label = None
    ax.set_xlabel("theta [deg]")
    ax.set_ylabel("q [deg/s]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title)
    return fig


def tuning_figure(rows: list[dict], title: str = ""):
    """Area and extremes (mean +- std bands) against p_c (top) and N_switch (bottom)."""
    import matplotlib.pyplot as plt

    keys = [("area_mean", "area_std", "area [rad^2/s]", 1.0),
            ("theta_min_mean", "theta_min_std", "theta min [deg]", np.degrees(1.0)),
            ("theta_max_mean", "theta_max_std", "theta max [deg]", np.degrees(1.0)),
            ("q_min_mean", "q_min_std", "q min [deg/s]", np.degrees(1.0)),
            ("q_max_mean", "q_max_std", "q max [deg/s]", np.degrees(1.0))]
    pcs = sorted({r["p_c"] for r in rows})
    nss = sorted({r["n_switch_pct"] for r in rows})
    fig, axes = plt.subplots(2, 5, figsize=(18, 6.5))
    cmap = plt.get_cmap("viridis")
    for row_i, (xkey, gkey, groups) in enumerate(
            (("p_c", "n_switch_pct", nss), ("n_switch_pct", "p_c", pcs))):
        for col, (mk, sk, label, scale) in enumerate(keys):
            ax = axes[row_i, col]
            for gi, g in enumerate(groups):
                sel = sorted((r for r in rows if r[gkey] == g), key=lambda r: r[xkey])
                x = np.array([r[xkey] for r in sel])
                m = np.array([r[mk] for r in sel]) * scale
                s = np.array([r[sk] for r in sel]) * scale
                c = cmap(gi / max(1, len(groups) - 1))
                ax.plot(x, m, "-", color=c, lw=1, label=f"{gkey}={g:g}" if col == 0 else None)
                ax.fill_between(x, m - s, m + s, color=c, alpha=0.15)
            ax.set_xlabel("p_c" if xkey == "p_c" else "N_switch [%]")
            ax.set_title(label, fontsize=9)
            ax.grid(alpha=0.3)
        axes[row_i, 0].legend(fontsize=6, ncol=2)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def return_time_figure(panels: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]],
                       title: str = ""):
    """FRS end states coloured by return time; ``panels`` = (label, theta, q, time) [rad, s]."""
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(panels), figsize=(5.6 * len(panels), 4.6), squeeze=False)
    finite = np.concatenate([p[3][np.isfinite(p[3])] for p in panels] or [np.zeros(1)])
    vmax = float(finite.max()) if finite.size else 1.0
    for ax, (label, th, q, t) in zip(axes[0], panels):
        ok = np.isfinite(t)
        sc = ax.scatter(np.degrees(th[ok]), np.degrees(q[ok]), c=t[ok], s=4, cmap="viridis",
                        vmin=0, vmax=vmax)
        if (~ok).any():
            ax.scatter(np.degrees(th[~ok]), np.degrees(q[~ok]), c="red", s=6, marker="x",
                       label="not recovered")
            ax.legend(fontsize=8)
        ax.set_title(label, fontsize=10)
        ax.set_xlabel("theta [deg]")
        ax.set_ylabel("q [deg/s]")
        ax.grid(alpha=0.3)
        fig.colorbar(sc, ax=ax, label="return time [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def switching_curves_figure(models, q_max_deg: float = 2500.0):
    """No-lag switching curves ``theta = Gamma(q)`` of several pitch models (deg, deg/s)."""
    import matplotlib.pyplot as plt

    from ocp.double_integrator import switching_curve

    fig, ax = plt.subplots(figsize=(6.4, 4.8))
    q = np.radians(np.linspace(-q_max_deg, q_max_deg, 801))
    for i, m in enumerate(models):
        ax.plot(np.degrees(switching_curve(q, m.u_lo, m.u_hi)), np.degrees(q), color=f"C{i}",
                label=f"{m.name}: u in [{m.u_lo:.0f}, {m.u_hi:.0f}] rad/s^2")
    ax.set_xlabel("theta [deg]")
    ax.set_ylabel("q [deg/s]")
    ax.set_title("Time-optimal switching curves (no actuator dynamics)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return fig


def surface_slices_figure(lumped, a_values, theta_deg=(-60.0, 60.0), q_deg_s=(-1500.0, 1500.0),
                          n: int = 241):
    """Slices at fixed ``a`` of the thesis surface (line) against the exact switching surface
    (boundary between first-arc signs of the exact solver, shaded).

    Both surfaces lead to theta = 0 itself: the exact solver is run with ``wraps=0``, since
    the thesis surface has no flips through 360 deg."""
    import matplotlib.pyplot as plt

    from ocp.feedback import thesis_surface_q
    from ocp.lumped import min_time

    th = np.radians(np.linspace(*theta_deg, n))
    q = np.radians(np.linspace(*q_deg_s, n))
    TH, Q = np.meshgrid(th, q)
    fig, axes = plt.subplots(1, len(a_values), figsize=(5.2 * len(a_values), 4.4), squeeze=False)
    for ax, a in zip(axes[0], a_values):
        sol = min_time(lumped, TH.ravel(), Q.ravel(), a, wraps=0)
        first = (sol.first_u > 0).reshape(TH.shape).astype(float)
        ax.contourf(np.degrees(TH), np.degrees(Q), first, levels=[-0.5, 0.5, 1.5],
                    colors=["#f4d6d6", "#d6e4f4"])
        ax.contour(np.degrees(TH), np.degrees(Q), first, levels=[0.5], colors="k",
                   linewidths=1.5)
        ax.plot(np.degrees(th), np.degrees(thesis_surface_q(lumped, th, a)), "r--", lw=1.5)
        ax.set_ylim(*q_deg_s)
        ax.set_title(f"a = {a:.0f} rad/s^2", fontsize=10)
        ax.set_xlabel("theta [deg]")
        ax.set_ylabel("q [deg/s]")
    axes[0, 0].plot([], [], "k-", label="exact switching surface (to 0 deg)")
    axes[0, 0].plot([], [], "r--", label="thesis surface")
    axes[0, 0].legend(fontsize=8, loc="upper right")
    fig.suptitle(f"{lumped.name}: blue = exact law starts with pitch up, red = pitch down "
                 f"(tau = {lumped.tau * 1e3:.1f} ms)")
    fig.tight_layout()
    return fig


def sweep_figure(rows: list[dict]):
    """Area against window per model, one panel per actuator set."""
    import matplotlib.pyplot as plt

    acts = list(dict.fromkeys(r["actuator"] for r in rows))
    fig, axes = plt.subplots(1, len(acts), figsize=(4.5 * len(acts), 3.8), squeeze=False)
    for ax, act in zip(axes[0], acts):
        for i, name in enumerate(dict.fromkeys(r["model"] for r in rows)):
            sel = sorted((r for r in rows if r["model"] == name and r["actuator"] == act),
                         key=lambda r: r["T_s"])
            ax.plot([r["T_s"] for r in sel], [r["area_rad2_s"] for r in sel], "o-",
                    color=f"C{i}", label=name)
        ax.set_title(f"actuator: {act}")
        ax.set_xlabel("T [s]")
        ax.set_ylabel("area [rad^2/s]")
        ax.set_yscale("log")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def return_time_map_figure(maps: list[tuple[str, object]], T_levels, deg: bool = True):
    """Return-time maps (pcolormesh) with BRS(T) contours.

    ``maps`` = (label, :class:`reach.grid_brs.ReturnTimeMap`) with ``time`` (n1, n2), axis 0
    along ``x1`` (theta); ``T_levels`` [s]; ``deg`` shows rad as degrees.
    """
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(maps), figsize=(5.4 * len(maps), 4.4), squeeze=False)
    scale = np.degrees(1.0) if deg else 1.0
    finite = [m.time[np.isfinite(m.time)] for _, m in maps]
    vmax = max((float(f.max()) for f in finite if f.size), default=1.0)
    for ax, (label, m) in zip(axes[0], maps):
        X1, X2 = np.meshgrid(m.x1 * scale, m.x2 * scale, indexing="ij")   # time[i1, i2]
        pc = ax.pcolormesh(X1, X2, m.time, shading="auto", cmap="viridis", vmin=0, vmax=vmax)
        cs = ax.contour(X1, X2, np.nan_to_num(m.time, nan=np.inf), levels=sorted(T_levels),
                        colors="w", linewidths=0.8)
        ax.clabel(cs, fmt=lambda v: f"{v:g} s", fontsize=7)
        fig.colorbar(pc, ax=ax, label="return time [s]")
        ax.set_title(label, fontsize=9)
        ax.set_xlabel("theta [deg]" if deg else "x1")
        ax.set_ylabel("q [deg/s]" if deg else "x2")
    fig.tight_layout()
    return fig


def envelope_figure(panels: list[tuple[str, object]], deg: bool = True):
    """One panel per ``(title, reach.envelope.SafeEnvelope)``: FRS(T_F), the BRS(T_B) level
    line, the SFE shaded (degrees unless ``deg`` is False, e.g. for a double integrator)."""
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    from reach.envelope import brs_region

    conv = np.degrees if deg else (lambda x: np.asarray(x))
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.4), squeeze=False)
    for ax, (title, env) in zip(axes[0], panels):
        for ring in region_outline(env.frs):
            ax.plot(conv(ring[:, 0]), conv(ring[:, 1]), "-", color="C0")
        for ring in region_outline(brs_region(env.brs_map, env.T_back)):
            ax.plot(conv(ring[:, 0]), conv(ring[:, 1]), "--", color="C1")
        for ring in region_outline(env.region):
            ax.fill(conv(ring[:, 0]), conv(ring[:, 1]), color="C2", alpha=0.4, lw=0)
        m = env.brs_map
        ax.set_xlim(conv(m.x1[0]), conv(m.x1[-1]))
        ax.set_ylim(conv(m.x2[0]), conv(m.x2[-1]))
        ax.set_xlabel("theta [deg]" if deg else "x1")
        ax.set_ylabel("q [deg/s]" if deg else "x2")
        ax.set_title(title, fontsize=9)
        ax.grid(alpha=0.3)
    axes[0][0].legend(handles=[
        Patch(fill=False, edgecolor="C0", label="FRS(T_F)"),
        Patch(fill=False, edgecolor="C1", linestyle="--", label="BRS(T_B) (a = 0)"),
        Patch(color="C2", alpha=0.4, label="SFE")], fontsize=8, loc="lower right")
    fig.tight_layout()
    return fig


def interpolation_figure(rows: list[dict]):
    """Area error [%] of interpolated against direct sets, per check, against T_F [s]."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for i, check in enumerate(dict.fromkeys(r["check"] for r in rows)):
        pts = [(r["T_F_s"], r["area_error_pct"]) for r in rows if r["check"] == check]
        t, e = np.array(pts).T
        ax.semilogy(t, np.maximum(e, 1e-4), "o", ms=3, color=f"C{i}", label=check, alpha=0.7)
    for level in (1.0, 5.0):
        ax.axhline(level, color="0.5", lw=0.8, ls=":")
    ax.set_xlabel("T_F [s]")
    ax.set_ylabel("area error [%]")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    return fig
