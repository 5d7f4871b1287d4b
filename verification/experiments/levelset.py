"""`sfe verify levelset`: level-set baselines against the double integrator's closed form.

(`--system lumped --model M`: the 3-D baseline of the lumped lag model,
:mod:`verification.levelset_lumped`.)

For each grid size N the time-dependent HJ solver (``sfe levelset``'s default numerics, tube)
runs once to the largest horizon, saving the intermediate horizons, and the stationary
minimum-time solver runs once for all horizons. Both start from a small disk at the origin and
are compared with the exact set of that disk (``sfe levelset``'s reference). Beside them, on the
same horizons: the exact grid BRS (exact solver on the N x N nodes, cell counting) and Monte
Carlo (switch sampler with exact integration; the BRS of the double integrator is its FRS
mirrored in x2), both against the origin's closed-form set. The report states the run's
settings and checks its conclusions against the run's numbers.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from reach.levelset import (
    Ball,
    DoubleIntegratorDynamics,
    Grid,
    SolverSettings,
    estimate_min_time_work,
    estimate_work,
    solve,
    solve_min_time,
)
from sysid.models import DoubleIntegrator
from verification import io
from verification.cli_common import (
    InputError,
    add_executor_args,
    check_work,
    executor_from_args,
)
from verification.experiment_config import ExperimentResult, RunOptions
from verification.levelset_claims import claim, falls_as_n_grows, smaller_everywhere
from verification.report import check_lines

NAME = "levelset"
HELP = "level-set solvers (time-dependent, min-time) vs MC and the exact grid BRS"
#: its tasks run on the executor of ``--workers``/``--scheduler``
USES_EXECUTOR = True
SYSTEMS = ("double-integrator", "lumped")
#: N = 801 takes minutes for the time-dependent solver: ask for it with --grids
GRIDS = (101, 201, 401)
QUICK_GRIDS = (101, 201)
WINDOWS = (1.0, 1.5, 2.0, 2.5)
QUICK_WINDOWS = (1.0, 2.5)
RADIUS = 0.01
DOMAIN = 3.0
N_MC = 1000
MC_DT = 0.001
LEVELSET = ("time-dependent", "min-time")


@dataclass(frozen=True)
class Config(RunOptions):
    """Settings of `sfe verify levelset`: the system, the pitch model of ``system =
    "lumped"`` (and its lag set) and the grid sizes (None: the defaults of the system)."""

    system: str = "double-integrator"
    model: str | None = None
    actuator: str | None = None
    grids: tuple[int, ...] | None = None


def add_arguments(p) -> None:
    from sysid.models import ACTUATOR_SETS
    from verification import levelset_lumped as lumped

    p.add_argument("--system", choices=SYSTEMS, default="double-integrator",
                   help="double-integrator (the closed form, default) or lumped (the 3-D lag "
                   "model of --model against its exact solver and Monte Carlo)")
    p.add_argument("--model", default=None,
                   help="pitch model of --system lumped: aft, half-aft, neutral, half-forward, "
                   "forward or a model .toml")
    p.add_argument("--actuator", choices=ACTUATOR_SETS, default=None,
                   help="rotor lag set of --system lumped (default: the model file's own, "
                   "else default)")
    p.add_argument("--grids", type=int, nargs="+", default=None,
                   help=f"grid sizes N (double integrator {' '.join(map(str, GRIDS))}, "
                   f"--quick {' '.join(map(str, QUICK_GRIDS))}; lumped N^3 nodes, "
                   f"{' '.join(map(str, lumped.GRIDS))}, --quick "
                   f"{' '.join(map(str, lumped.QUICK_GRIDS))})")
    add_executor_args(p)


def plan(opts: Config) -> dict:
    """Grid sizes and horizons [s] of the double-integrator run."""
    if opts.quick:
        return {"grids": tuple(sorted(set(opts.grids or QUICK_GRIDS))), "T": QUICK_WINDOWS}
    return {"grids": tuple(sorted(set(opts.grids or GRIDS))), "T": WINDOWS}


def _check_size(opts, cfg, dyn, settings) -> None:
    """Refuse grids whose level-set solves exceed the work limits, before any runs."""
    t_max = max(cfg["T"])
    memory, steps = 0.0, 0.0
    for n in cfg["grids"]:
        if n < 5:
            raise InputError(f"--grids {n} is invalid: need N >= 5")
        grid = Grid.from_bounds(-DOMAIN, DOMAIN, n, ndim=2)
        m_td, s_td = estimate_work(grid, dyn, t_max, settings, save_times=cfg["T"])
        m_mt, s_mt = estimate_min_time_work(grid, dyn, t_max)
        memory, steps = max(memory, m_td, m_mt), steps + s_td + s_mt
    check_work(opts, f"sfe verify levelset on grids {' '.join(map(str, cfg['grids']))}",
               memory_bytes=memory, steps=steps)


def _windowed(geom_fn, T: float):
    from shapely.geometry import box

    return geom_fn(T).intersection(box(-DOMAIN, -DOMAIN, DOMAIN, DOMAIN))


def _grid_case(n: int, *, windows: tuple[float, ...], seed: int, threads: int
               ) -> tuple[list[dict], dict]:
    """Rows of grid size ``n`` (both level-set solvers and the exact grid BRS at every
    window) and the level-set polygons by ``(method, n, T)``; ``threads`` of the solver
    (0: its default; the results do not depend on it)."""
    from reach.geometry import compare_sets
    from reach.grid_brs import exact_map
    from reach.levelset import sublevel_polygon
    from verification.references import brs_polygon, disk_reachable_set

    di = DoubleIntegrator(-1.0, 1.0)
    dyn, settings = DoubleIntegratorDynamics(di), SolverSettings(threads=threads)
    grid = Grid.from_bounds(-DOMAIN, DOMAIN, n, ndim=2)
    target = Ball((0.0, 0.0), RADIUS)
    target.on_grid(grid)                  # InputError if no node is inside (even N)
    t_max = max(windows)
    td = solve(grid, dyn, target, t_max, mode="brs", tube=True, settings=settings,
               save_times=windows)
    mt = solve_min_time(grid, dyn, target, t_max, mode="brs")
    x1, x2 = grid.axes
    ex = exact_map(di, x1, x2, wraps=0)   # x1 is a position: no 2 pi wraps
    rows, shapes = [], {}
    for T in windows:
        ref = _windowed(lambda t: disk_reachable_set("brs", t, RADIUS), T)
        origin = _windowed(brs_polygon, T)
        for method, values, wall, steps in (
                ("time-dependent", td.snapshots[T], td.wall_s, td.n_steps),
                ("min-time", mt.value(T), mt.wall_s, mt.n_iter)):
            est = sublevel_polygon(grid, values)
            rows.append({"method": method, "N": n, "T_s": T, **compare_sets(est, ref),
                         "wall_s": wall, "n_steps": steps, "reference": f"disk r={RADIUS:g}"})
            shapes[(method, n, T)] = est
        area = ex.brs_area(T)
        rows.append({"method": "exact grid BRS", "N": n, "T_s": T, "area": area,
                     "area_true": origin.area,
                     "area_error_pct": abs(area - origin.area) / origin.area * 100,
                     "underestimate_pct": None, "wall_s": None, "n_steps": None,
                     "reference": "origin (closed form), |area difference|"})
    return rows, shapes


def _mc_case(T: float, *, windows: tuple[float, ...], seed: int, threads: int
             ) -> tuple[list[dict], dict]:
    """The Monte Carlo row of window ``T`` (the BRS as the FRS mirrored in x2)."""
    from shapely import affinity

    from reach.frs import estimate, sample
    from reach.geometry import compare_sets
    from verification.references import brs_polygon

    t0 = time.perf_counter()
    s = sample(DoubleIntegrator(-1.0, 1.0), T, N_MC, scheme="exact", dt=MC_DT, seed=seed)
    region = _windowed(lambda t: affinity.scale(estimate(s)[0], 1.0, -1.0, origin=(0.0, 0.0)),
                       T)
    return [{"method": "MC switch sampler", "N": N_MC, "T_s": T,
             **compare_sets(region, _windowed(brs_polygon, T)),
             "wall_s": time.perf_counter() - t0, "n_steps": None,
             "reference": "origin (closed form); N = trajectories"}], {}


def _case(kind: str, value: float, *, windows: tuple[float, ...], seed: int, threads: int):
    """One task: a grid size (``kind="grid"``) or a Monte Carlo window (``"mc"``)."""
    return (_grid_case if kind == "grid" else _mc_case)(value, windows=windows, seed=seed,
                                                        threads=threads)


def run(opts: Config) -> ExperimentResult:
    """Run the experiment; each grid size and each Monte Carlo window is one task on the
    executor of ``--workers``/``--scheduler`` (the largest grid dominates the time)."""
    from verification.references import disk_reachable_set

    if opts.system == "lumped":
        from verification import levelset_lumped_run

        return levelset_lumped_run.run(opts)
    if opts.model is not None or opts.actuator:
        raise InputError("--model and --actuator are only used with --system lumped")
    cfg = plan(opts)
    di = DoubleIntegrator(-1.0, 1.0)
    _check_size(opts, cfg, DoubleIntegratorDynamics(di), SolverSettings())
    t_all = time.perf_counter()
    cases = [{"kind": "grid", "value": n} for n in sorted(cfg["grids"], reverse=True)]
    cases += [{"kind": "mc", "value": T} for T in cfg["T"]]   # largest grid first: balance
    with executor_from_args(opts) as ex:
        # serially the solver uses every core itself; on workers each task has one
        threads = 0 if ex.backend == "serial" else 1
        out = ex.map(_case, cases, shared={"windows": tuple(cfg["T"]), "seed": opts.seed,
                                           "threads": threads}, desc="verify levelset")
    by = {(c["kind"], c["value"]): o for c, o in zip(cases, out)}
    rows, shapes = [], {}
    for key in [("grid", n) for n in cfg["grids"]] + [("mc", T) for T in cfg["T"]]:
        rows += by[key][0]
        shapes.update(by[key][1])
    refs = {T: _windowed(lambda t: disk_reachable_set("brs", t, RADIUS), T) for T in cfg["T"]}
    result = {"rows": rows, "wall_s": time.perf_counter() - t_all,
              "settings": {"grids": list(cfg["grids"]), "T_s": list(cfg["T"]),
                           "target_radius": RADIUS, "domain": [-DOMAIN, DOMAIN],
                           "time_dependent": _numerics(SolverSettings()),
                           "mc_trajectories": N_MC, "mc_dt_s": MC_DT, "seed": opts.seed},
              "checks": checks(rows, cfg)}
    if opts.out:
        with io.staged(opts.out) as d:
            write_report(d, result, shapes, refs, cfg, opts)
    return ExperimentResult.of(result)


def _numerics(s: SolverSettings) -> str:
    return (f"{s.scheme.upper()}, TVD-RK{s.time_order}, {s.dissipation} Lax-Friedrichs, "
            f"CFL {s.cfl:g}, {s.dtype}")


def _row(rows, method, n, T) -> dict:
    (r,) = [r for r in rows if r["method"] == method and r["N"] == n and r["T_s"] == T]
    return r


def checks(rows: list[dict], cfg: dict) -> list[dict]:
    """The report's conclusions, each checked on the run's rows.

    Returns a list of ``{"claim", "held", "detail"}``; ``held`` is None where the run cannot
    test the claim (a single grid size).
    """
    grids, ts = sorted(cfg["grids"]), cfg["T"]
    out = [falls_as_n_grows(f"{method}: the area error falls as N grows", grids,
                            [(T, [_row(rows, method, n, T)["area_error_pct"] for n in grids])
                             for T in ts]) for method in LEVELSET]
    td = [_row(rows, "time-dependent", n, T) for n in grids for T in ts]
    under = [r for r in td if r["underestimate_pct"] > r["overestimate_pct"]]
    worst_over = max(td, key=lambda r: r["overestimate_pct"])
    out.append(claim("time-dependent: the error is mostly underestimation (the missed area "
                     "exceeds the added area)", len(under) == len(td),
                     f"{len(under)} of {len(td)} cases; largest overestimate "
                     f"{worst_over['overestimate_pct']:.3f} % (N = {worst_over['N']}, "
                     f"T = {worst_over['T_s']:g} s)"))
    out.append(smaller_everywhere(
        "min-time: smaller area error than time-dependent at every N and T",
        [(n, T, _row(rows, "min-time", n, T)["area_error_pct"],
          _row(rows, "time-dependent", n, T)["area_error_pct"]) for n in grids for T in ts]))
    return out


def figure(shapes, refs, cfg):
    from verification.plots import plot_outline, plt  # the CLI has selected Agg

    n = max(cfg["grids"])
    fig, axes = plt.subplots(1, len(cfg["T"]), figsize=(4.4 * len(cfg["T"]), 4.0),
                             squeeze=False)
    for ax, T in zip(axes[0], cfg["T"]):
        plot_outline(ax, refs[T], "k-", label="exact", lw=1.6)
        for i, method in enumerate(LEVELSET):
            plot_outline(ax, shapes[(method, n, T)], "--", label=method, color=f"C{i}", lw=1.0)
        ax.legend(fontsize=7)
        ax.set_title(f"BRS T = {T:g} s, N = {n}", fontsize=9)
        ax.set_xlabel("x1")
        ax.set_ylabel("x2")
    fig.tight_layout()
    return fig


def write_report(out: Path, result, shapes, refs, cfg, opts) -> None:
    """CSV, JSON, figure and Markdown report into ``out`` (a staging directory)."""
    rows, st = result["rows"], result["settings"]
    io.write_csv(out / "levelset.csv", rows)
    io.write_json(out / "levelset.json", result)
    io.write_figure(out / "levelset.png", figure(shapes, refs, cfg))
    lines = ["# Level-set baselines against the closed form", "",
             "Rerun: `sfe verify levelset" + (" --quick" if opts.quick else "")
             + f" --grids {' '.join(map(str, cfg['grids']))} --seed {opts.seed} --out DIR`; "
             "one case: `sfe levelset --system double-integrator --set brs --grid N --T T "
             "--method time-dependent|min-time`.", "", __doc__.split("\n\n", 1)[1].strip(), "",
             f"This run: double integrator with u in [-1, 1], target disk of radius "
             f"{st['target_radius']:g} on [{-DOMAIN:g}, {DOMAIN:g}]^2, N = "
             f"{', '.join(map(str, st['grids']))}, T = {', '.join(f'{t:g}' for t in st['T_s'])} "
             f"s; time-dependent numerics {st['time_dependent']}; Monte Carlo "
             f"{st['mc_trajectories']} trajectories (dt = {st['mc_dt_s']:g} s, seed "
             f"{st['seed']}).", "", "## Checks", ""]
    lines += check_lines(result["checks"])
    lines += ["", "![overlay](levelset.png)", "",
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
