"""`sfe levelset`: level-set (HJ) reachable sets of the double integrator vs the closed form.

The reference is exact for the disk target of radius ``r`` (not the origin's set). For the
double integrator ``x' = A x + B u`` the set reachable from ``x`` at exactly time ``s`` is
``e^{As} x + R_s`` with ``R_s`` the (convex) set reachable from the origin, so the states that
reach the disk ``D_r`` at time ``s`` are ``e^{-As} (D_r (+) (-R_s))`` -- a Minkowski sum with a
disk, i.e. a buffer of the closed-form polygon ``-FRS_0(s)`` (``ocp.double_integrator``),
mapped by the shear ``e^{-As} = [[1, -s], [0, 1]]``. The tube ``BRS(T)`` is the union over
``s in [0, T]`` (sampled; the sets at earlier ``s`` add a sliver only). The FRS from the disk
is its mirror image ``x2 -> -x2`` (time reversal; the disk is symmetric).
"""

from __future__ import annotations

import numpy as np

from reach.levelset.derivatives import FD_SCHEMES
from reach.levelset.hamiltonian import DISSIPATIONS
from reach.levelset.integration import ORDERS
from reach.levelset.mintime import MinTimeSettings
from reach.levelset.settings import DTYPES, SolverSettings
from reach.levelset.solver import MODES
from verification.cli_common import (
    InputError,
    add_output_args,
    check_work,
    emit,
    finite_float,
    int_at_least,
    positive_float,
    progress,
)

SYSTEMS = ("double-integrator", "quad-nolag")
#: the library's defaults are the command's (one set of defaults)
SOLVER, MIN_TIME = SolverSettings(), MinTimeSettings()


def register(sub) -> None:
    p = sub.add_parser(
        "levelset", help="level-set (Hamilton-Jacobi) BRS/FRS vs the closed form",
        description="Level-set reachable set of the double integrator (or the no-lag "
        "quadcopter) from a disk target, compared with the exact set of that disk.")
    p.add_argument("--system", choices=SYSTEMS, default="double-integrator",
                   help="double-integrator (u in [-1, 1]) or quad-nolag (needs --model)")
    p.add_argument("--model", default=None, help="pitch model for --system quad-nolag")
    p.add_argument("--set", choices=MODES, required=True, dest="set_")
    p.add_argument("--grid", type=int_at_least(5), required=True, help="nodes per axis (>= 5)")
    p.add_argument("--T", type=positive_float, required=True, help="horizon [s]")
    p.add_argument("--method", choices=("time-dependent", "min-time"),
                   default="time-dependent")
    p.add_argument("--scheme", choices=FD_SCHEMES, default=SOLVER.scheme,
                   help=f"spatial scheme of the time-dependent solver (default {SOLVER.scheme})")
    p.add_argument("--time-order", type=int, choices=ORDERS, default=SOLVER.time_order,
                   help=f"TVD Runge-Kutta order (default {SOLVER.time_order})")
    p.add_argument("--cfl", type=positive_float, default=SOLVER.cfl,
                   help=f"CFL number in (0, 1] (default {SOLVER.cfl:g})")
    p.add_argument("--dissipation", choices=DISSIPATIONS, default=SOLVER.dissipation,
                   help=f"Lax-Friedrichs coefficient (default {SOLVER.dissipation}; global is "
                   "the toolbox's)")
    p.add_argument("--precision", choices=DTYPES, default=SOLVER.dtype)
    p.add_argument("--active-box", action="store_true",
                   help="integrate only a box around the set (faster, slightly different)")
    p.add_argument("--cells-per-step", type=positive_float, default=MIN_TIME.cells_per_step,
                   help="min-time solver: foot displacement per step in cells (default "
                   f"{MIN_TIME.cells_per_step:g})")
    p.add_argument("--target-radius", type=positive_float, default=0.01,
                   help="radius of the target / initial disk (default 0.01)")
    p.add_argument("--domain", type=finite_float, nargs=2, default=(-3.0, 3.0),
                   metavar=("LO", "HI"), help="square domain [LO, HI]^2 (default -3 3)")
    add_output_args(p)
    p.set_defaults(func=run)


def _bounds(args) -> tuple[float, float, str]:
    if args.system == "double-integrator":
        if args.model is not None:
            raise InputError("--model is only used with --system quad-nolag")
        return -1.0, 1.0, "double integrator, u in [-1, 1]"
    if args.model is None:
        raise InputError("--system quad-nolag needs --model (aft, half-aft, neutral, "
                        "half-forward, forward or a model .toml)")
    from sysid.models import load_model

    m = load_model(args.model, "none")
    return m.u_lo, m.u_hi, f"{m.name} without actuator dynamics, u in [{m.u_lo:.4g}, " \
        f"{m.u_hi:.4g}] rad/s^2"


def _axis_names(args) -> tuple[str, str]:
    """Names of the grid axes (axis 0 first) as written into the NPZ."""
    return ("x1", "x2") if args.system == "double-integrator" else ("theta_rad", "q_rad_s")


def run(args) -> None:
    from shapely.geometry import box

    from reach.geometry import compare_sets
    from reach.levelset import (
        Ball,
        DoubleIntegratorDynamics,
        Grid,
        estimate_min_time_work,
        estimate_work,
        solve,
        solve_min_time,
        sublevel_polygon,
    )
    from sysid.models import DoubleIntegrator
    from verification.references import disk_reachable_set

    lo, hi = args.domain
    if not lo < hi:
        raise InputError(f"--domain {lo:g} {hi:g} is invalid: need LO < HI")
    if not (lo < -args.target_radius and hi > args.target_radius):
        raise InputError(f"--domain [{lo:g}, {hi:g}] must contain the target disk "
                         f"of radius {args.target_radius:g} around the origin")
    if args.cfl > 1:
        raise InputError(f"--cfl {args.cfl:g} is invalid: must lie in (0, 1]")
    u_lo, u_hi, label = _bounds(args)
    grid = Grid.from_bounds(lo, hi, args.grid, ndim=2)      # no arrays of grid size yet
    target = Ball((0.0, 0.0), args.target_radius)
    dyn = DoubleIntegratorDynamics(DoubleIntegrator(u_lo, u_hi))
    what = f"sfe levelset --method {args.method} on {args.grid}^2 nodes to T = {args.T:g} s"
    if args.method == "time-dependent":
        settings = SolverSettings(scheme=args.scheme, time_order=args.time_order, cfl=args.cfl,
                                  dissipation=args.dissipation, dtype=args.precision,
                                  active_box=args.active_box)
        memory, steps = estimate_work(grid, dyn, args.T, settings)
    else:
        mt_settings = MinTimeSettings(cells_per_step=args.cells_per_step)
        memory, steps = estimate_min_time_work(grid, dyn, args.T, mt_settings)
    check_work(args, what, memory_bytes=memory, steps=steps)
    target.on_grid(grid)                       # InputError (status 2) if no node is inside

    def bar(it):
        return progress(it, args, desc=f"levelset {args.method}", unit="step")

    if args.method == "time-dependent":
        res = solve(grid, dyn, target, args.T, mode=args.set_, tube=True, settings=settings,
                    progress=bar)
        values, n_steps, wall = res.values, res.n_steps, res.wall_s
        extra = {"scheme": args.scheme, "time_order": args.time_order, "cfl": args.cfl,
                 "dissipation": args.dissipation, "dt_s": res.dt, "precision": args.precision,
                 "active_box": args.active_box}
    else:
        mres = solve_min_time(grid, dyn, target, args.T, mode=args.set_, settings=mt_settings,
                              progress=bar)
        values, n_steps, wall = mres.value(args.T), mres.n_iter, mres.wall_s
        extra = {"cells_per_step": args.cells_per_step, "converged": mres.converged}
    est = sublevel_polygon(grid, values)
    ref = disk_reachable_set(args.set_, args.T, args.target_radius, u_lo, u_hi)
    clipped = ref.intersection(box(lo, lo, hi, hi))
    result = {**compare_sets(est, clipped), "wall_s": float(wall), "n_steps": int(n_steps),
              "system": args.system, "set": args.set_, "method": args.method,
              "grid": args.grid, "T_s": args.T, "target_radius": args.target_radius,
              "domain": [lo, hi], "u_lo": u_lo, "u_hi": u_hi,
              "axes": list(_axis_names(args)),
              "reference_clipped_to_domain": bool(clipped.area < ref.area * (1 - 1e-12)),
              **extra}
    if args.out:
        _write_outputs(args, grid, values, est, clipped, result, label)
    emit_text = (f"{args.set_.upper()} T = {args.T:g} s, {args.method}, N = {args.grid}: "
                 f"area {result['area']:.5g} vs exact {result['area_true']:.5g}, error "
                 f"{result['area_error_pct']:.3f} %, underestimate "
                 f"{result['underestimate_pct']:.3f} %, {n_steps} steps, {wall:.2f} s")
    emit(args, result, emit_text)


def _write_outputs(args, grid, values, est, ref, result, label) -> None:
    """NPZ (values indexed [axis 0, axis 1] as named in ``axes``), JSON and PNG, staged."""
    from verification import io
    from verification.plots import use_agg

    use_agg()
    import matplotlib.pyplot as plt

    stem = f"levelset_{args.set_}_{args.method}_N{args.grid}_T{args.T:g}"
    params = {k: v for k, v in result.items() if k not in ("domain", "axes")}
    ax0, ax1 = _axis_names(args)
    fig, ax = plt.subplots(figsize=(6.5, 5.5))
    x1, x2 = grid.axes
    ax.contour(x1, x2, values.T, levels=[0.0], colors="C0", linewidths=1.2)
    for g in getattr(ref, "geoms", [ref]):
        xs, ys = g.exterior.xy
        ax.plot(xs, ys, "k--", lw=1.0)
    ax.plot([], [], "C0", label=f"{args.method} (N = {args.grid})")
    ax.plot([], [], "k--", label="exact (disk target)")
    diff = ref.difference(est)
    for g in getattr(diff, "geoms", [diff]):
        if g.geom_type == "Polygon" and not g.is_empty:
            ax.fill(*g.exterior.xy, color="C3", alpha=0.4, lw=0)
    ax.fill([], [], color="C3", alpha=0.4, label="missed (underestimate)")
    ax.set_xlabel(ax0)
    ax.set_ylabel(ax1)
    ax.set_title(f"{args.set_.upper()} T = {args.T:g} s, {label}\narea error "
                 f"{result['area_error_pct']:.2f} %, underestimate "
                 f"{result['underestimate_pct']:.2f} %", fontsize=9)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_aspect("auto")
    with io.staged(args.out) as d:
        # values[i, j] at (axis0[i], axis1[j]): axis 0 = x1 / theta, axis 1 = x2 / q
        io.write_npz(d / f"{stem}.npz", values=values, axis0=grid.axes[0], axis1=grid.axes[1],
                     axes=np.array([ax0, ax1]), **{ax0: grid.axes[0], ax1: grid.axes[1]},
                     params=np.array(repr(params)),
                     **{k: np.asarray(v) for k, v in params.items()
                        if isinstance(v, int | float | bool | str)})
        io.write_json(d / f"{stem}.json", result)
        io.write_figure(d / f"{stem}.png", fig)
