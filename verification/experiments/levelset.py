"""`sfe verify levelset`: level-set baselines against the double integrator's closed form.

For each grid size N the time-dependent HJ solver (WENO5, TVD-RK3, local Lax-Friedrichs as
`sfe levelset`'s default, tube) runs once to the largest horizon, saving the intermediate
horizons, and the stationary minimum-time solver runs once for all horizons. Both start from
the disk of radius r = 0.01 on [-3, 3]^2 and are compared with the exact set of that disk
(``sfe levelset``'s reference).
Beside them, on the same horizons: the exact grid BRS (exact solver on the N x N nodes, cell
counting) and Monte Carlo (switch sampler with exact integration, 1000 trajectories; the BRS of
the double integrator is its FRS mirrored in x2), both against the origin's closed-form set.
"""

from __future__ import annotations

import time
from pathlib import Path

from shapely import affinity
from shapely.geometry import box

from reach.frs import estimate, sample
from reach.geometry import area_error_pct, underestimate_pct
from reach.grid_brs import exact_map
from reach.levelset import Ball, DoubleIntegratorDynamics, Grid, sublevel_polygon
from reach.levelset.mintime import min_time
from reach.levelset.solver import SolverSettings, solve
from sysid.models import DoubleIntegrator
from verification import io
from verification.cli_common import progress
from verification.commands.levelset import compare
from verification.references import brs_polygon, disk_reachable_set

NAME = "levelset"
HELP = "level-set solvers (time-dependent, min-time) vs MC and the exact grid BRS"
#: N = 801 takes several minutes for the time-dependent solver here: ask for it with --grids
GRIDS = (101, 201, 401)
WINDOWS = (1.0, 1.5, 2.0, 2.5)
RADIUS = 0.01
DOMAIN = 3.0


def add_arguments(p) -> None:
    p.add_argument("--grids", type=int, nargs="+", default=None,
                   help="grid sizes N (101 201 401; --quick: 101 201)")


def plan(args) -> dict:
    if args.quick:
        return {"grids": tuple(args.grids or (101, 201)), "T": (1.0, 2.5)}
    return {"grids": tuple(args.grids or GRIDS), "T": WINDOWS}


def run(args) -> dict:
    cfg = plan(args)
    for n in cfg["grids"]:
        if n < 5:
            raise ValueError(f"--grids {n} is invalid: need N >= 5")
    di = DoubleIntegrator(-1.0, 1.0)
    dyn = DoubleIntegratorDynamics(di)
    window = box(-DOMAIN, -DOMAIN, DOMAIN, DOMAIN)
    refs = {T: disk_reachable_set("brs", T, RADIUS).intersection(window) for T in cfg["T"]}
    origin = {T: brs_polygon(T).intersection(window) for T in cfg["T"]}
    t_max = max(cfg["T"])
    rows, shapes = [], {}
    t_all = time.perf_counter()
    for n in progress(cfg["grids"], args, desc="verify levelset"):
        grid = Grid.from_bounds(-DOMAIN, DOMAIN, n, ndim=2)
        target = Ball((0.0, 0.0), RADIUS)
        td = solve(grid, dyn, target, t_max, mode="brs", tube=True,
                   settings=SolverSettings(scheme="weno5", time_order=3, dissipation="local"),
                   save_times=cfg["T"])
        mt = min_time(grid, dyn, target, t_max, mode="brs")
        x1, x2 = grid.axes
        ex = exact_map(di, x1, x2)
        for T in cfg["T"]:
            for method, values, wall, steps in (
                    ("time-dependent", td.snapshots[T], td.wall_s, td.n_steps),
                    ("min-time", mt.value(T), mt.wall_s, mt.n_iter)):
                est = sublevel_polygon(grid, values)
                rows.append({"method": method, "N": n, "T_s": T, **compare(est, refs[T]),
                             "wall_s": wall, "n_steps": steps, "reference": "disk r=0.01"})
                shapes[(method, n, T)] = est
            area = ex.brs_area(T)
            mask_area_err = abs(area - origin[T].area) / origin[T].area * 100
            rows.append({"method": "exact grid BRS", "N": n, "T_s": T, "area": area,
                         "area_true": origin[T].area, "area_error_pct": mask_area_err,
                         "underestimate_pct": None, "wall_s": None, "n_steps": None,
                         "reference": "origin (closed form), |area difference|"})
    for T in cfg["T"]:
        t0 = time.perf_counter()
        s = sample(di, T, 1000, scheme="exact", dt=0.001, seed=args.seed)
        region = affinity.scale(estimate(s)[0], 1.0, -1.0, origin=(0.0, 0.0)).intersection(window)
        rows.append({"method": "MC switch sampler", "N": 1000, "T_s": T, "area": region.area,
                     "area_true": origin[T].area,
                     "area_error_pct": area_error_pct(region, origin[T]),
                     "underestimate_pct": underestimate_pct(region, origin[T]),
                     "wall_s": time.perf_counter() - t0, "n_steps": None,
                     "reference": "origin (closed form); N = trajectories"})
    result = {"rows": rows, "wall_s": time.perf_counter() - t_all,
              "settings": {"grids": list(cfg["grids"]), "T_s": list(cfg["T"]),
                           "target_radius": RADIUS, "domain": [-DOMAIN, DOMAIN],
                           "time_dependent": "WENO5, TVD-RK3, local Lax-Friedrichs, CFL 0.75"}}
    if args.out:
        write_report(Path(args.out), result, shapes, refs, cfg, args)
    return result


def figure(shapes, refs, cfg):
    from verification.plots import plt  # Agg backend

    n = max(cfg["grids"])
    fig, axes = plt.subplots(1, len(cfg["T"]), figsize=(4.4 * len(cfg["T"]), 4.0),
                             squeeze=False)
    for ax, T in zip(axes[0], cfg["T"]):
        for g in getattr(refs[T], "geoms", [refs[T]]):
            ax.plot(*g.exterior.xy, "k-", lw=1.6, label="exact")
        for i, method in enumerate(("time-dependent", "min-time")):
            geom = shapes[(method, n, T)]
            for g in getattr(geom, "geoms", [geom]):
                ax.plot(*g.exterior.xy, "--", color=f"C{i}", lw=1.0, label=method)
        handles, labels = ax.get_legend_handles_labels()
        uniq = dict(zip(labels, handles))
        ax.legend(uniq.values(), uniq.keys(), fontsize=7)
        ax.set_title(f"BRS T = {T:g} s, N = {n}", fontsize=9)
        ax.set_xlabel("x1")
        ax.set_ylabel("x2")
    fig.tight_layout()
    return fig


def write_report(out: Path, result, shapes, refs, cfg, args) -> None:
    rows = result["rows"]
    io.write_csv(out / "levelset.csv", rows)
    io.write_json(out / "levelset.json", result)
    io.write_figure(out / "levelset.png", figure(shapes, refs, cfg))
    lines = ["# Level-set baselines against the closed form", "",
             "Rerun: `sfe verify levelset" + (" --quick" if args.quick else "")
             + f" --grids {' '.join(map(str, cfg['grids']))} --out DIR`; one case: "
             "`sfe levelset --system double-integrator --set brs --grid N --T T "
             "--method time-dependent|min-time`.", "", __doc__.split("\n\n", 1)[1].strip(), "",
             "![overlay](levelset.png)", "",
             "| method | N | T [s] | area | exact | area error [%] | underestimate [%] | "
             "wall [s] | reference |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        def f(v, spec=".4g"):
            return "-" if v is None else format(v, spec)
        lines.append(f"| {r['method']} | {r['N']} | {r['T_s']:g} | {f(r['area'])} | "
                     f"{f(r['area_true'])} | {f(r['area_error_pct'], '.3f')} | "
                     f"{f(r['underestimate_pct'], '.3f')} | {f(r['wall_s'], '.2f')} | "
                     f"{r['reference']} |")
    io.write_text(out / "levelset.md", "\n".join(lines) + "\n")
