"""`sfe frs-tune`: the thesis' MC-parameter tuning routine (science §2)."""

from __future__ import annotations

from reach.frs import DEFAULT_N_TRAJ
from reach.frs_tuning import NSWITCH_GRID, PC_GRID, tune, tune_work
from reach.geometry import DEG2
from reach.simulate import DEFAULT_DT
from verification import io
from verification.cli_common import (
    add_executor_args,
    add_model_args,
    add_output_args,
    check_work,
    emit,
    executor_from_args,
    int_at_least,
    models_from_args,
    positive_float,
    store_from_args,
)
from verification.commands.frs import add_scheme_arg, percent, probability


def register(sub) -> None:
    p = sub.add_parser("frs-tune", help="tune the thesis sampler's p_c and N_switch",
                       description="Thesis MC-parameter tuning: for each (p_c, N_switch) and "
                       "realization estimate the FRS; choose the largest mean area among the "
                       "settings whose extremes converged to the constant-input corners.")
    add_model_args(p)
    p.add_argument("--T-forward", "--T", dest="T", type=positive_float, default=0.1,
                   help="forward window T_F [s] (0.1)")
    p.add_argument("--dt", type=positive_float, default=DEFAULT_DT,
                   help=f"step [s] ({DEFAULT_DT:g})")
    p.add_argument("--n-traj", type=int_at_least(3), default=DEFAULT_N_TRAJ,
                   help=f"trajectories ({DEFAULT_N_TRAJ})")
    p.add_argument("--realizations", type=int_at_least(2), default=10, help="per setting (10)")
    p.add_argument("--pc", type=probability, nargs="+", default=list(PC_GRID),
                   help="p_c grid (thesis grid)")
    p.add_argument("--n-switch", type=percent, nargs="+", default=list(NSWITCH_GRID),
                   help="N_switch grid [%%] (thesis grid)")
    p.add_argument("--tol", type=positive_float, default=0.01,
                   help="relative tolerance of converged extremes (0.01)")
    add_scheme_arg(p)
    p.add_argument("--seed", type=int_at_least(0), default=0, help="random seed (0)")
    add_output_args(p)
    add_executor_args(p, checkpoint=True)
    p.set_defaults(func=run)


def run(args) -> None:
    (m,) = models_from_args(args)
    n_settings = len(args.pc) * len(args.n_switch)
    mem, steps = tune_work(args.n_traj, args.realizations, n_settings, args.T, args.dt)
    check_work(args, f"{n_settings} settings x {args.realizations} realizations x "
               f"{args.n_traj} trajectories", memory_bytes=mem, steps=steps)
    store = store_from_args(args)
    with executor_from_args(args) as ex:
        res = tune(m, args.T, dt=args.dt, scheme=args.scheme, n_traj=args.n_traj,
                   realizations=args.realizations,
                   pc_grid=args.pc, nswitch_grid=args.n_switch, seed=args.seed, tol=args.tol,
                   executor=ex, store=store)
    if args.out is not None:                 # an empty --out is refused by io.staged
        from verification.plots import tuning_figure

        with io.staged(args.out) as d:
            stem = io.safe_name(f"frs_tune_{m.name}_{m.actuator}")
            io.write_csv(d / f"{stem}.csv", res["rows"])
            io.write_json(d / f"{stem}.json", res)
            io.write_figure(d / f"{stem}.png", tuning_figure(
                res["rows"], f"Thesis sampler tuning: {m.name} ({m.actuator}), T = "
                f"{args.T:g} s, {args.realizations} realizations x {args.n_traj} trajectories"))
    b = res["best"]
    emit(args, res, f"{m.name} ({m.actuator}): best p_c = {b['p_c']:g}, N_switch = "
         f"{b['n_switch_pct']:g} %, area {b['area_mean']:.3f} +- {b['area_std']:.3f} rad^2/s "
         f"({b['area_mean'] * DEG2:.0f} deg^2/s); "
         f"{sum(r['converged'] for r in res['rows'])}/{len(res['rows'])} settings converged")
