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


def plan(opts: Config) -> dict:
    if opts.quick:
        return {"spacing": (0.1,), "dt": (0.01,), "margin": MARGINS}
    return {"spacing": SPACINGS, "dt": STEPS, "margin": MARGINS}


def _row(law, spacing, dt, margin, tmap, tb_masks):
    from verification.references import misclassified

    by_t, wrong, total = {}, 0, 0
    for T, ref in tb_masks.items():
        w, n, _ = misclassified(tmap.brs(T), ref)
        by_t[f"{T:g}"] = w
        wrong, total = wrong + w, total + n
    return {"law": law, "spacing": spacing, "dt_s": dt, "margin_dt": margin, "n_wrong": wrong,
            "n_total": total, "pct_wrong": 100.0 * wrong / total, "n_wrong_by_T": by_t}


def _check_size(opts, cfg, di, t_max) -> None:
    """Refuse a run beyond the work limits before any grid is built."""
    D, mem, steps = opts.domain, 0.0, 0.0
    for sp in cfg["spacing"]:
        n = 2 * D / sp + 1                       # nodes per axis (a float: no overflow)
        m, st = map_work(n, n, wraps=0)
        mem, steps = max(mem, m), steps + st * len(cfg["dt"])
        for dt in cfg["dt"]:
            for law in [ExactLaw(di, dt, wraps=0)] + [ThesisLaw(di, dt, k, periodic=False)
                                                      for k in cfg["margin"]]:
                m, st = map_work(n, n, exact=False, law=law, plant=di, dt=dt, t_max=t_max)
                mem, steps = max(mem, m), steps + st
    check_work(opts, f"grid BRS over [-{D:g}, {D:g}]^2", memory_bytes=mem, steps=steps)


@functools.lru_cache(maxsize=4)
def _grid(D: float, spacing: float):
    """Axes, meshgrid and closed-form BRS(T) masks of one spacing (cached per process)."""
    from verification.references import brs_mask  # shapely: only when the experiment runs

    x1, x2 = grid_axes((-D, -D), (D, D), spacing)
    X1, X2 = np.meshgrid(x1, x2, indexing="ij")      # axis 0 = x1, as the maps
    return x1, x2, X1, X2, {T: brs_mask(X1, X2, T) for T in SETS}


@functools.lru_cache(maxsize=4)
def _exact(D: float, spacing: float):
    x1, x2 = _grid(D, spacing)[:2]
    return exact_map(DoubleIntegrator(-1.0, 1.0), x1, x2, wraps=0)  # x1 a position: no wraps


def _case(law: str, spacing: float, dt: float, margin: int | None, *, domain: float,
          t_max: float) -> tuple[dict, object]:
    """One row (and the thesis law's map, for the figure): a law's grid BRS against the
    closed form on the grid of ``spacing`` over ``[-domain, domain]^2``."""
    di = DoubleIntegrator(-1.0, 1.0)
    x1, x2, _, _, refs = _grid(domain, spacing)
    if law == "optimal":
        return _row(law, spacing, dt, None, _exact(domain, spacing), refs), None
    ctl = ExactLaw(di, dt, wraps=0) if law == "optimal-sampled" else \
        ThesisLaw(di, dt, margin, periodic=False)
    tmap = law_map(di, ctl, x1, x2, dt=dt, t_max=t_max, box=(dt, dt), wraps=0)
    return _row(law, spacing, dt, margin, tmap, refs), tmap if law == "thesis" else None


def run(opts: Config) -> ExperimentResult:
    """Run the experiment; every row is one task on the executor of ``--workers``/
    ``--scheduler``."""
    cfg = plan(opts)
    di = DoubleIntegrator(-1.0, 1.0)
    D = opts.domain
    t_all = time.perf_counter()
    t_max = max(SETS) + 0.5        # states slower than this are outside every set
    _check_size(opts, cfg, di, t_max)
    cases = []
    for sp in cfg["spacing"]:
        for dt in cfg["dt"]:
            cases += [("optimal", sp, dt, None), ("optimal-sampled", sp, dt, None)]
        cases += [("thesis", sp, dt, n) for dt in cfg["dt"] for n in cfg["margin"]]
    with executor_from_args(opts) as ex:
        out = ex.map(_case, [dict(zip(("law", "spacing", "dt", "margin"), c)) for c in cases],
                     shared={"domain": D, "t_max": t_max}, desc="verify brs-grid")
    rows = [row for row, _ in out]
    maps = {(sp, dt, n): (*_grid(D, sp)[2:], tmap)
            for (law, sp, dt, n), (_, tmap) in zip(cases, out) if law == "thesis"}
    result = {"rows": rows, "wall_s": time.perf_counter() - t_all,
              "settings": {"domain": [-D, D], "sets_T_s": list(SETS),
                           "spacing": list(cfg["spacing"]), "dt_s": list(cfg["dt"]),
                           "margins_dt": list(cfg["margin"]), "target_box": "|x1|,|x2| < dt",
                           "t_max_s": t_max, "bounds": [-1.0, 1.0]}}
    if opts.out is not None:                 # an empty --out is refused by io.staged
        with io.staged(opts.out) as d:
            write_report(d, result, maps, opts)
    return ExperimentResult.of(result)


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


def write_report(out: Path, result: dict, maps, opts) -> None:
    rows = result["rows"]
    flat = [{k: v for k, v in r.items() if k != "n_wrong_by_T"}
            | {f"n_wrong_T{T}": w for T, w in r["n_wrong_by_T"].items()} for r in rows]
    io.write_csv(out / "brs_grid.csv", flat)
    io.write_json(out / "brs_grid.json", result)
    io.write_figure(out / "brs_grid.png", figure(maps))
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
    io.write_text(out / "brs_grid.md", "\n".join(lines) + "\n")
