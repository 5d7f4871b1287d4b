"""`sfe frs-sweep`: FRS over models, actuator sets and time windows, with % changes."""

from __future__ import annotations

from reach.frs import DEFAULT_N_TRAJ
from reach.frs_sweep import WINDOWS, sweep, sweep_work
from sysid.models import ACTUATOR_SETS, CONFIG_NAMES
from verification import io
from verification.cli_common import (
    add_executor_args,
    add_output_args,
    check_work,
    emit,
    executor_from_args,
    int_at_least,
    positive_float,
    store_from_args,
)
from verification.commands.frs import add_sampler_args


def register(sub) -> None:
    p = sub.add_parser("frs-sweep", help="FRS over models x actuator sets x windows",
                       description="FRS sweep with % change vs neutral and vs no actuator "
                       "dynamics (science §2).")
    p.add_argument("--models", nargs="+", default=list(CONFIG_NAMES), help="models (all five)")
    p.add_argument("--actuators", nargs="+", choices=ACTUATOR_SETS,
                   default=list(ACTUATOR_SETS),
                   help=f"tau sets ({' '.join(ACTUATOR_SETS)})")
    p.add_argument("--T-forward", "--T", dest="T", type=positive_float, nargs="+",
                   default=list(WINDOWS), help="forward windows [s] (0.05 0.1 0.15 0.2)")
    p.add_argument("--n-traj", type=int_at_least(3), default=DEFAULT_N_TRAJ,
                   help=f"trajectories ({DEFAULT_N_TRAJ})")
    add_sampler_args(p)
    add_output_args(p)
    add_executor_args(p, checkpoint=True)
    p.set_defaults(func=run)


def _cell(v):
    """A CSV cell: numbers of a list joined by spaces (4 digits), sentences by "; "."""
    if isinstance(v, list):
        if all(isinstance(x, str) for x in v):
            return "; ".join(v)
        return " ".join(f"{x:.4g}" if isinstance(x, float) else str(x) for x in v)
    return v


def run(args) -> None:
    mem, steps = sweep_work(len(args.models), len(args.actuators), args.T, args.n_traj, args.dt)
    check_work(args, f"{len(args.models)} models x {len(args.actuators)} actuator sets x "
               f"{len(args.T)} windows x {args.n_traj} trajectories",
               memory_bytes=mem, steps=steps)
    store = store_from_args(args)
    with executor_from_args(args) as ex:
        rows = sweep(args.models, args.actuators, args.T, n_traj=args.n_traj,
                     sampler=args.sampler, dt=args.dt, scheme=args.scheme, seed=args.seed,
                     boundary_method=args.boundary, alpha=args.alpha, p_c=args.pc,
                     n_switch=args.n_switch, executor=ex, store=store)
    if args.out is not None:                 # an empty --out is refused by io.staged
        from verification.plots import sweep_figure

        with io.staged(args.out) as d:
            io.write_csv(d / "frs_sweep.csv", [{k: _cell(v) for k, v in r.items()} for r in rows])
            io.write_json(d / "frs_sweep.json", {"rows": rows})
            io.write_figure(d / "frs_sweep.png", sweep_figure(rows))
    lines = [f"{r['model']:>13} {r['actuator']:>8} T={r['T_s']:<5g} area {r['area_rad2_s']:9.3f} "
             f"rad^2/s  vs neutral {r['pct_vs_neutral_area_rad2_s'] or 0:+7.1f} %  vs no-lag "
             f"{r['pct_vs_no_actuator_area_rad2_s'] or 0:+7.1f} %"
             + "".join(f"\n  warning: {w}" for w in r["warnings"]) for r in rows]
    emit(args, {"rows": rows}, "\n".join(lines))
