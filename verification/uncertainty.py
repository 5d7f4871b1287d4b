"""Probabilistic envelopes for reports: runs of :mod:`reach.probabilistic` summarized for
``sfe frs --uncertain``, ``sfe brs --uncertain`` and the study, with their figures.

Angles and rates are reported in degrees at this edge (``_deg``, ``_deg_s`` keys); areas in
rad^2/s; Hausdorff distances in the (rad, rad/s) plane, as :func:`reach.geometry.hausdorff`.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from reach.probabilistic import (
    LEVELS,
    ProbabilityMap,
    brs_probability,
    frs_grid,
    frs_hulls,
    frs_probability,
    region_summary,
    return_time_draws,
    sample_uncertain,
    sfe_probability,
    time_quantiles,
)
from reach.uncertain import draw_parameters
from sysid.models import PitchModel

__all__ = ["UncertainRun", "brs_summary", "contour_rows", "frs_summary", "regions_of",
           "probability_figure", "run_uncertain"]

@dataclass
class UncertainRun:
    """One model's probabilistic run: the sample, the hulls and maps on one grid.

    Attributes
    ----------
    model : PitchModel
    u : reach.probabilistic.UncertainFrs
    hulls : reach.probabilistic.Hulls
        Every draw's hull.
    frs : ProbabilityMap
        ``P_FRS`` on the grid.
    member : array (n_draws, n1, n2) of bool
        Which draw's hull holds which node.
    regions : dict
        Level -> (region, columns with a superset) of :meth:`Hulls.level_region`.
    nominal : shapely Polygon
        The nominal model's hull (same inputs).
    wall_s : float
        Time of the sample, hulls and map [s].
    times, brs, sfe, quantiles
        Return-time draws (n_draws, n1, n2) [s], ``P_BRS``, ``P_SFE`` and the time quantiles
        (len(LEVELS), n1, n2) [s], once :meth:`add_return_times` ran (else None).
    """

    model: PitchModel
    u: object
    hulls: object
    frs: ProbabilityMap
    member: np.ndarray
    regions: dict
    nominal: object
    wall_s: float
    times: np.ndarray | None = None
    brs: ProbabilityMap | None = None
    sfe: ProbabilityMap | None = None
    quantiles: np.ndarray | None = None
    extra: dict = field(default_factory=dict)

    def add_return_times(self, T_back: float, wraps: int | None = None,
                         progress: Callable = lambda it: it) -> None:
        """Exact-law return times of every draw on the grid (slice a = 0), ``P_BRS`` and
        ``P_SFE`` for the back horizon ``T_back`` [s]."""
        from ocp.target import DEFAULT_WRAPS

        x1, x2 = self.frs.x1, self.frs.x2
        wraps = DEFAULT_WRAPS if wraps is None else wraps
        t0 = time.perf_counter()
        self.times = return_time_draws(self.u.draws, x1, x2, 0.0, wraps, progress)
        self.quantiles = time_quantiles(self.times)
        self.brs = brs_probability(self.times, x1, x2, T_back)
        self.sfe = sfe_probability(self.member, self.times, x1, x2, T_back,
                                   self.u.params["T_s"])
        self.extra.update(T_back_s=float(T_back), wraps=int(wraps))
        self.extra["return_wall_s"] = time.perf_counter() - t0


def run_uncertain(model: PitchModel, n_draws: int, T: float, n_traj: int, *, nodes: int = 101,
                  tau_rel_sd: float = 0.0, seed: int = 0, progress: Callable = lambda it: it,
                  **sampler) -> UncertainRun:
    """Draw ``n_draws`` parameter sets, sample every draw's FRS at ``T`` [s] with ``n_traj``
    trajectories and map ``P_FRS`` on a grid of ``nodes`` x ``nodes`` over the end states.

    ``seed`` seeds both the draws and the inputs (separate streams); ``sampler`` holds the
    sampler settings of :func:`reach.probabilistic.sample_uncertain` (``sampler``, ``dt``,
    ``scheme``, ``p_c``, ``n_switch``, ``switches``).
    """
    from reach.geometry import boundary

    draws = draw_parameters(model, n_draws, seed=seed, tau_rel_sd=tau_rel_sd)
    t0 = time.perf_counter()
    u = sample_uncertain(draws, T, n_traj, seed=seed, progress=progress, **sampler)
    x1, x2 = frs_grid(u, nodes)
    hulls = frs_hulls(u)
    member = hulls.contains_grid(x1, x2)
    frs = frs_probability(u, x1, x2, member)
    regions = {p: hulls.level_region(p) for p in LEVELS}
    wall = time.perf_counter() - t0
    return UncertainRun(model, u, hulls, frs, member, regions,
                        boundary(u.nominal.points, "hull"), wall)


def _grid(m: ProbabilityMap) -> dict:
    return {"theta_deg": np.degrees([m.x1[0], m.x1[-1]]).tolist(),
            "q_deg_s": np.degrees([m.x2[0], m.x2[-1]]).tolist(),
            "nodes": [len(m.x1), len(m.x2)]}


def frs_summary(run: UncertainRun) -> dict:
    """JSON summary of the probabilistic FRS: draws, grid, nominal set, the regions of the
    :data:`~reach.probabilistic.LEVELS` and the spread of the draws' hull areas."""
    from reach.geometry import metrics

    u = run.u
    areas = run.hulls.areas()
    return {"model": run.model.name, "actuator": run.model.actuator, "T_s": u.params["T_s"],
            "n_traj": int(u.theta.shape[1]), "draws": u.draws.summary(), "grid": _grid(run.frs),
            "nominal": metrics(run.nominal, u.nominal.points).to_dict(),
            "levels": [_level(run, p) for p in LEVELS],
            "draw_area_rad2_s": {"mean": float(areas.mean()), "std": float(areas.std()),
                                 "min": float(areas.min()), "max": float(areas.max())},
            "wall_s": run.wall_s, "params": u.params}


def _level(run: UncertainRun, level: float) -> dict:
    """Summary of the FRS region of a level (exact along q, from the hulls)."""
    region, n_superset = run.regions[level]
    return region_summary(region, level, run.nominal) | {"n_superset_columns": n_superset}


def brs_summary(run: UncertainRun) -> dict:
    """JSON summary of the return times, ``P_BRS`` and ``P_SFE`` (after
    :meth:`UncertainRun.add_return_times`)."""
    inside = run.member.mean(axis=0) > 0        # nodes some draw's FRS holds
    quant = {}
    for p, q in zip(LEVELS, run.quantiles):
        v = q[inside]
        fin = v[np.isfinite(v)]
        quant[f"{round(100 * p)}"] = {
            "min": float(fin.min()) if fin.size else None,
            "median": float(np.median(fin)) if fin.size else None,
            "max": float(fin.max()) if fin.size else None,
            "n_not_returned": int(v.size - fin.size)}
    spread = run.quantiles[-1] - run.quantiles[0]
    spread = spread[inside & np.isfinite(spread)]
    nominal_sfe = _nominal_sfe(run)
    # each draw's SFE area counted by nodes (node count x cell): no contour interpolation, so
    # the spread over draws is the parameters' (the region areas carry up to a cell of it)
    cell = (run.frs.x1[1] - run.frs.x1[0]) * (run.frs.x2[1] - run.frs.x2[0])
    back = np.nan_to_num(run.times, nan=np.inf) <= run.extra["T_back_s"]
    sfe_areas = (run.member & back).sum(axis=(1, 2)) * cell
    return {"model": run.model.name, "actuator": run.model.actuator,
            "T_s": run.u.params["T_s"], "T_back_s": run.extra["T_back_s"],
            "wraps": run.extra["wraps"],
            "n_traj": int(run.u.theta.shape[1]), "draws": run.u.draws.summary(),
            "grid": _grid(run.frs), "slice_a_rad_s2": 0.0,
            "return_time_quantiles_s": quant,
            "n_frs_nodes": int(inside.sum()),
            "max_spread_5_95_s": float(spread.max()) if spread.size else None,
            "brs": [run.brs.region_summary(p) for p in LEVELS],
            "sfe": [run.sfe.region_summary(p) for p in LEVELS],
            "nominal_sfe_area_rad2_s": float(nominal_sfe.region(0.5).area),
            "sfe_node_area_rad2_s": {
                "nominal": float(nominal_sfe.p.sum() * cell),
                **{f"{round(100 * p)}": float(np.quantile(sfe_areas, p)) for p in LEVELS}},
            "cell_rad2_s": float(cell),
            "frs_wall_s": run.wall_s, "return_wall_s": run.extra["return_wall_s"],
            "params": run.u.params}


def _nominal_sfe(run: UncertainRun) -> ProbabilityMap:
    """The nominal SFE on the grid (nominal hull and nominal exact return times)."""
    import shapely

    from reach.grid_brs import exact_map

    x1, x2 = run.frs.x1, run.frs.x2
    X1, X2 = np.meshgrid(x1, x2, indexing="ij")
    inside = shapely.contains_xy(run.nominal, X1, X2)
    t = exact_map(run.model.lumped(), x1, x2, 0.0, run.extra["wraps"]).time
    back = np.nan_to_num(t, nan=np.inf) <= run.extra["T_back_s"]
    return ProbabilityMap(x1, x2, (inside & back).astype(float), 1, "nominal SFE")


def regions_of(run: UncertainRun) -> dict:
    """Level -> the FRS region held by at least that fraction of the draws' hulls."""
    return {p: reg for p, (reg, _) in run.regions.items()}


def contour_rows(regions: dict) -> list[dict]:
    """Boundary vertices of each level's region (level -> shapely region) in degrees: rows of
    level, part, ring (0 = exterior), theta_deg, q_deg_s."""
    rows = []
    for p, region in regions.items():
        for part, poly in enumerate(getattr(region, "geoms", [region])):
            if poly.is_empty:
                continue
            for ring_i, ring in enumerate([poly.exterior, *poly.interiors]):
                rows += [{"level": p, "part": part, "ring": ring_i,
                          "theta_deg": float(np.degrees(x)), "q_deg_s": float(np.degrees(y))}
                         for x, y in ring.coords]
    return rows


def probability_figure(panels: list[tuple], title: str = ""):
    """Probability maps (pcolormesh) with the level contours and, per panel, an optional
    nominal region (dashed); ``panels`` = (label, map, nominal region or None[, level ->
    region]): given the regions, their outlines are drawn instead of the map's contours."""
    import matplotlib.pyplot as plt

    from verification.plots import region_outline

    fig, axes = plt.subplots(1, len(panels), figsize=(5.4 * len(panels), 4.4), squeeze=False)
    colors = dict(zip(LEVELS, ["C1", "C3", "k"]))
    for ax, (label, m, region, *levels) in zip(axes[0], panels):
        X1, X2 = np.meshgrid(np.degrees(m.x1), np.degrees(m.x2), indexing="ij")
        pc = ax.pcolormesh(X1, X2, m.p, shading="auto", cmap="Blues", vmin=0, vmax=1)
        for p, reg in (levels[0].items() if levels else []):
            for i, ring in enumerate(region_outline(reg)):
                ax.plot(np.degrees(ring[:, 0]), np.degrees(ring[:, 1]), "-", lw=0.9,
                        color=colors[p], label=None if i else f"{100 * p:g} %")
        if levels:
            ax.legend(fontsize=7, loc="upper left")
        elif 0 < m.p.max() and m.p.min() < 1:
            cs = ax.contour(X1, X2, m.p, levels=list(LEVELS), colors=["C1", "C3", "k"],
                            linewidths=0.9)
            ax.clabel(cs, fmt=lambda v: f"{100 * v:g} %", fontsize=7)
        for ring in region_outline(region) if region is not None else []:
            ax.plot(np.degrees(ring[:, 0]), np.degrees(ring[:, 1]), "--", color="C2", lw=0.9)
        fig.colorbar(pc, ax=ax, label="fraction of draws")
        ax.set_title(f"{label}, {m.n_draws} draws", fontsize=9)
        ax.set_xlabel("theta [deg]")
        ax.set_ylabel("q [deg/s]")
    if title:
        fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    return fig
