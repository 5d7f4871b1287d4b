"""`sfe verify brs-grid`: grid BRS of the double integrator against the closed form (science §3.4).

The thesis protocol: on a grid over [-3, 3]^2 every state is recovered by a law; it counts as
wrong when ``(t_sim <= T) != (t_B <= T)`` for the sets T = 1, 1.5, 2, 2.5 s.

Laws:
* ``thesis``: the switching-curve law sampled at dt with margin n dt (science §3.1/3.4); a state has
  returned when it is within ``|x1| < dt, |x2| < dt`` of the origin (one step of the unit
  double integrator).
* ``optimal``: the exact solver's arcs integrated event-based with the exact flow (switch times
  not rounded to dt), so dt and margin do not enter; the integrated end state must be at the
  origin (residual < 1e-6). No angle wraps: x1 is a position here.
* ``optimal-sampled``: the exact law sampled at dt (early switching), same target box as thesis.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ocp.feedback import ExactLaw, ThesisLaw
from reach.grid_brs import exact_map, grid_axes, law_map, map_work
from sysid.models import DoubleIntegrator
from verification import io
from verification.cli_common import (
    add_executor_args,
    check_work,
    executor_from_args,
    positive_float,
)
from verification.experiment_config import ExperimentResult, RunOptions

NAME = "brs-grid"
HELP = "grid BRS (thesis law, exact law) vs the double-integrator closed form"
#: its tasks run on the executor of ``--workers``/``--scheduler``
USES_EXECUTOR = True
SPACINGS = (0.1, 0.05)
STEPS = (0.01, 0.001)
MARGINS = (1, 2, 3, 4)
SETS = (1.0, 1.5, 2.0, 2.5)


@dataclass(frozen=True)
class Config(RunOptions):
    """Settings of `sfe verify brs-grid`: the grid covers ``[-domain, domain]^2``."""

    domain: float = 3.0


def add_arguments(p) -> None:
    p.add_argument("--domain", type=positive_float, default=Config.domain,
                   help="grid over [-D, D]^2 (3)")
    add_executor_args(p)


#: the exact law re-plans at every step, so its finest combination (spacing 0.05 with dt
#: 0.001 s: 5.3e9 solver steps, above the default work limit) is left out of the full run;
#: its per-node error is a matter of dt, not of the spacing
SAMPLED_EXACT_SKIP = ((0.05, 0.001),)
#: the sampled exact law's per-node error bound [dt] (the sampling of the switch and of the
#: box entry)
SAMPLED_EXACT_ERROR_DT = 3.0


def plan(opts: Config) -> dict:
    if opts.quick:
        return {"spacing": (0.1,), "dt": (0.01,), "margin": MARGINS}
    return {"spacing": SPACINGS, "dt": STEPS, "margin": MARGINS}


def cases(cfg: dict) -> list[tuple]:
    """``(law, spacing, dt, margin)`` of every row of the plan."""
    out = []
    for sp in cfg["spacing"]:
        for dt in cfg["dt"]:
            out.append(("optimal", sp, dt, None))
            if (sp, dt) not in SAMPLED_EXACT_SKIP:
                out.append(("optimal-sampled", sp, dt, None))
        out += [("thesis", sp, dt, n) for dt in cfg["dt"] for n in cfg["margin"]]
    return out


def _time_errors(tmap, reference: np.ndarray, dt: float, X1, X2) -> dict:
    """Per-node return time against the closed form over the nodes with a reference time
    within the largest set: median, p95 and max of |error| [s, and dt], the unrecovered nodes,
    the share of nodes off by more than 10 dt and where the largest error lies."""
    sel = reference <= max(SETS)
    ok = sel & np.isfinite(tmap.time)
    with np.errstate(invalid="ignore"):                    # inf - inf beyond the sets
        diff = np.abs(tmap.time - reference)
    err = diff[ok]
    k = int(np.argmax(np.where(ok, diff, -1.0)))
    return {"err_median_s": float(np.median(err)), "err_p95_s": float(np.percentile(err, 95)),
            "err_max_s": float(err.max()), "err_max_dt": float(err.max() / dt),
            "pct_err_above_10dt": 100.0 * float(np.mean(err > 10 * dt)),
            "err_max_at": [float(X1.ravel()[k]), float(X2.ravel()[k])],
            "n_unrecovered": int(np.sum(sel & ~np.isfinite(tmap.time)))}


def _row(law, spacing, dt, margin, tmap, tb_masks, errors: dict):
    from verification.references import misclassified

    by_t, wrong, total = {}, 0, 0
    for T, ref in tb_masks.items():
        w, n, _ = misclassified(tmap.brs(T), ref)
        by_t[f"{T:g}"] = w
        wrong, total = wrong + w, total + n
    return {"law": law, "spacing": spacing, "dt_s": dt, "margin_dt": margin, "n_wrong": wrong,
            "n_total": total, "pct_wrong": 100.0 * wrong / total, "n_wrong_by_T": by_t,
            **errors}


def _check_size(opts, cfg, di, t_max) -> None:
    """Refuse a run beyond the work limits before any grid is built."""
    D, mem, steps = opts.domain, 0.0, 0.0
    for law, sp, dt, margin in cases(cfg):
        n = 2 * D / sp + 1                       # nodes per axis (a float: no overflow)
        if law == "optimal":
            m, st = map_work(n, n, wraps=0)
        else:
            ctl = (ExactLaw(di, dt, wraps=0) if law == "optimal-sampled" else
                   ThesisLaw(di, dt, margin, periodic=False))
            m, st = map_work(n, n, exact=False, law=ctl, plant=di, dt=dt, t_max=t_max)
        mem, steps = max(mem, m), steps + st
    check_work(opts, f"grid BRS over [-{D:g}, {D:g}]^2", memory_bytes=mem, steps=steps)


@functools.lru_cache(maxsize=4)
def _grid(D: float, spacing: float):
    """Axes, meshgrid and closed-form BRS(T) masks of one spacing (cached per process)."""
    from verification.references import brs_mask  # shapely: only when the experiment runs

    x1, x2 = grid_axes((-D, -D), (D, D), spacing)
    X1, X2 = np.meshgrid(x1, x2, indexing="ij")      # axis 0 = x1, as the maps
    return x1, x2, X1, X2, {T: brs_mask(X1, X2, T) for T in SETS}


@functools.lru_cache(maxsize=8)
def _box_reference(D: float, spacing: float, dt: float) -> np.ndarray:
    """The closed-form optimal path's entry time into the box ``|x1|, |x2| < dt`` per node."""
    from verification.references import box_entry_time

    _, _, X1, X2, _ = _grid(D, spacing)
    return box_entry_time(X1, X2, dt)


@functools.lru_cache(maxsize=4)
def _exact(D: float, spacing: float):
    x1, x2 = _grid(D, spacing)[:2]
    return exact_map(DoubleIntegrator(-1.0, 1.0), x1, x2, wraps=0)  # x1 a position: no wraps


def _case(law: str, spacing: float, dt: float, margin: int | None, *, domain: float,
          t_max: float) -> tuple[dict, object]:
    """One row (and the thesis law's map, for the figure): a law's grid BRS against the
    closed form on the grid of ``spacing`` over ``[-domain, domain]^2``."""
    from ocp.double_integrator import time_to_origin

    di = DoubleIntegrator(-1.0, 1.0)
    x1, x2, X1, X2, refs = _grid(domain, spacing)
    if law == "optimal":                     # to the origin itself: the closed form's time
        ex = _exact(domain, spacing)
        errors = _time_errors(ex, time_to_origin(X1, X2)[0], dt, X1, X2)
        return _row(law, spacing, dt, None, ex, refs, errors), None
    ctl = ExactLaw(di, dt, wraps=0) if law == "optimal-sampled" else \
        ThesisLaw(di, dt, margin, periodic=False)
    tmap = law_map(di, ctl, x1, x2, dt=dt, t_max=t_max, box=(dt, dt), wraps=0)
    errors = _time_errors(tmap, _box_reference(domain, spacing, dt), dt, X1, X2)
    return _row(law, spacing, dt, margin, tmap, refs, errors), tmap


def run(opts: Config) -> ExperimentResult:
    """Run the experiment; every row is one task on the executor of ``--workers``/
    ``--scheduler``."""
    cfg = plan(opts)
    di = DoubleIntegrator(-1.0, 1.0)
    D = opts.domain
    t_all = time.perf_counter()
    t_max = max(SETS) + 0.5        # states slower than this are outside every set
    _check_size(opts, cfg, di, t_max)
    todo = cases(cfg)
    with executor_from_args(opts) as ex:
        out = ex.map(_case, [dict(zip(("law", "spacing", "dt", "margin"), c)) for c in todo],
                     shared={"domain": D, "t_max": t_max}, desc="verify brs-grid")
    rows = [row for row, _ in out]
    maps = {(sp, dt, n): (*_grid(D, sp)[2:], tmap)
            for (law, sp, dt, n), (_, tmap) in zip(todo, out) if law == "thesis"}
    errs = _error_panels(todo, out, D)
    levelset_rows = [] if opts.quick else [_levelset_row(D, sp, t_max) for sp in cfg["spacing"]]
    result = {"rows": rows, "checks": _checks(rows), "levelset_rows": levelset_rows,
              "wall_s": time.perf_counter() - t_all,
              "settings": {"domain": [-D, D], "sets_T_s": list(SETS),
                           "spacing": list(cfg["spacing"]), "dt_s": list(cfg["dt"]),
                           "margins_dt": list(cfg["margin"]), "target_box": "|x1|,|x2| < dt",
                           "t_max_s": t_max, "bounds": [-1.0, 1.0]}}
    if opts.out is not None:                 # an empty --out is refused by io.staged
        with io.staged(opts.out) as d:
            write_report(d, result, maps, errs, opts)
    return ExperimentResult.of(result)


def _levelset_row(D: float, spacing: float, t_max: float) -> dict:
    """The min-time level set (:func:`reach.levelset.solve_min_time`) on the grid of
    ``spacing``, to the disk of radius ``2 spacing`` (it needs nodes inside), against the
    closed-form time into that disk (:func:`verification.references.disk_min_time`, to 10 ms);
    not in the quick run."""
    from reach.levelset import Ball, DoubleIntegratorDynamics, Grid, solve_min_time
    from verification.references import disk_min_time

    n = int(round(2 * D / spacing)) + 1
    grid = Grid.from_bounds(-D, D, n, ndim=2)
    r = 2 * spacing
    t0 = time.perf_counter()
    res = solve_min_time(grid, DoubleIntegratorDynamics(DoubleIntegrator(-1.0, 1.0)),
                         Ball((0.0, 0.0), r), t_max, mode="brs")
    wall = time.perf_counter() - t0
    X1, X2 = np.meshgrid(*grid.axes, indexing="ij")
    ref = disk_min_time(X1, X2, r, t_max)
    sel = ref <= max(SETS)
    ok = sel & np.isfinite(res.times)
    err = np.abs(res.times[ok] - ref[ok])
    return {"law": "levelset-min-time", "spacing": spacing, "target_radius": r,
            "err_median_s": float(np.median(err)), "err_p95_s": float(np.percentile(err, 95)),
            "err_max_s": float(err.max()), "n_nodes": int(sel.sum()),
            "n_unrecovered": int(np.sum(sel & ~np.isfinite(res.times))), "wall_s": wall}


def _error_panels(todo: list[tuple], out: list, D: float) -> dict:
    """The sampled laws' maps at the finest spacing and, per law and margin, the finest dt:
    ``(law, spacing, dt, margin) -> (X1, X2, map, reference)``, for the error figure."""
    ran = [(c, tmap) for c, (_, tmap) in zip(todo, out) if tmap is not None]
    finest = min(c[1] for c, _ in ran) if ran else None
    best: dict = {}
    for (law, sp, dt, n), tmap in ran:
        if sp == finest and ((law, n) not in best or dt < best[(law, n)][0][2]):
            best[(law, n)] = ((law, sp, dt, n), tmap)
    return {key: (*_grid(D, key[1])[2:4], tmap, _box_reference(D, key[1], key[2]))
            for key, tmap in best.values()}


def _checks(rows: list[dict]) -> list[dict]:
    """The per-node claim: the exact law sampled at dt is within
    :data:`SAMPLED_EXACT_ERROR_DT` dt of the closed form at every node, all recovered."""
    sampled = [r for r in rows if r["law"] == "optimal-sampled"]
    worst = max((r["err_max_dt"] for r in sampled), default=None)
    return [{"claim": f"the exact law sampled at dt is within {SAMPLED_EXACT_ERROR_DT:g} dt of "
                      "the closed form at every node",
             "held": None if worst is None else bool(
                 worst <= SAMPLED_EXACT_ERROR_DT
                 and all(r["n_unrecovered"] == 0 for r in sampled)),
             "detail": "not run" if worst is None else f"largest {worst:.3g} dt",
             "value": worst}]


def error_figure(panels: dict):
    """|return time - closed form| [dt] per node of each panel (law, spacing, dt, margin)."""
    from verification.plots import plt  # Agg backend

    keys = sorted(panels, key=lambda k: (k[0] != "optimal-sampled", k[3] or 0))
    cols = min(3, max(1, len(keys)))
    rows_n = int(np.ceil(len(keys) / cols))
    fig, axes = plt.subplots(rows_n, cols, figsize=(4.6 * cols, 3.9 * rows_n), squeeze=False)
    for ax, key in zip(axes.ravel(), keys):
        X1, X2, tmap, ref = panels[key]
        law, sp, dt, n = key
        with np.errstate(invalid="ignore"):                # inf - inf beyond the sets
            err = np.where(ref <= max(SETS), np.abs(tmap.time - ref) / dt, np.nan)
        im = ax.pcolormesh(X1, X2, err, shading="nearest", cmap="magma")
        fig.colorbar(im, ax=ax, label="|error| [dt]")
        label = "exact law (sampled)" if law == "optimal-sampled" else f"thesis law, {n} dt"
        ax.set_title(f"{label}, h={sp:g}, dt={dt:g}", fontsize=9)
        ax.set_xlabel("x1")
        ax.set_ylabel("x2")
    for ax in axes.ravel()[len(keys):]:
        ax.axis("off")
    fig.suptitle("Per-node return time against the closed form (nodes with t <= 2.5 s)")
    fig.tight_layout()
    return fig


def figure(maps):
    from verification.plots import plt  # Agg backend

    keys = sorted(maps)
    cols = min(4, len(keys))
    rows_n = int(np.ceil(len(keys) / cols))
    fig, axes = plt.subplots(rows_n, cols, figsize=(4.2 * cols, 3.9 * rows_n), squeeze=False)
    for ax, key in zip(axes.ravel(), keys):
        X1, X2, refs, tmap = maps[key]
        wrong = np.zeros(X1.shape, bool)
        for T, ref in refs.items():
            wrong |= tmap.brs(T) != ref
        for T in refs:
            ax.contour(X1, X2, np.where(refs[T], 1.0, 0.0), levels=[0.5], colors="0.6",
                       linewidths=0.6)
        ax.plot(X1[wrong], X2[wrong], "r.", ms=3)
        sp, dt, n = key
        ax.set_title(f"h={sp:g}, dt={dt:g}, margin {n} dt: {int(wrong.sum())} wrong", fontsize=9)
        ax.set_xlabel("x1")
        ax.set_ylabel("x2")
    for ax in axes.ravel()[len(keys):]:
        ax.axis("off")
    fig.suptitle("Thesis law: wrongly classified states (red) and the exact BRS(T) (grey)")
    fig.tight_layout()
    return fig


def write_report(out: Path, result: dict, maps, errs, opts) -> None:
    from verification.brs_grid_report import error_lines

    rows = result["rows"]
    flat = [{k: v for k, v in r.items() if k not in ("n_wrong_by_T", "err_max_at")}
            | {f"n_wrong_T{T}": w for T, w in r["n_wrong_by_T"].items()} for r in rows]
    io.write_csv(out / "brs_grid.csv", flat)
    io.write_json(out / "brs_grid.json", result)
    io.write_figure(out / "brs_grid.png", figure(maps))
    io.write_figure(out / "brs_grid_time_errors.png", error_figure(errs))
    lines = ["# Grid BRS against the double-integrator closed form", "",
             "Rerun: `sfe verify brs-grid" + (" --quick" if opts.quick else "")
             + f" --domain {opts.domain:g} --out DIR`.", "", __doc__.split("\n\n", 1)[1], "",
             "![wrong states](brs_grid.png)", "",
             "| law | spacing | dt [s] | margin [dt] | wrong | total | % wrong | by T |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        by = ", ".join(f"{T}: {w}" for T, w in r["n_wrong_by_T"].items())
        lines.append(f"| {r['law']} | {r['spacing']:g} | {r['dt_s']:g} | "
                     f"{r['margin_dt'] if r['margin_dt'] is not None else '-'} | {r['n_wrong']} "
                     f"| {r['n_total']} | {r['pct_wrong']:.3f} | {by} |")
    lines += ["", *error_lines(result), "", "![time errors](brs_grid_time_errors.png)"]
    io.write_text(out / "brs_grid.md", "\n".join(lines) + "\n")
