"""`sfe frs-sweep`: FRS over models, actuator sets and time windows, with % changes."""

from __future__ import annotations

from pathlib import Path

from reach.frs_sweep import WINDOWS, sweep
from sysid.models import ACTUATOR_SETS, CONFIG_NAMES
from verification import io
from verification.cli_common import (
    add_output_args,
    emit,
    int_at_least,
    positive_float,
    progress,
)
from verification.commands.frs import add_sampler_args


def register(sub) -> None:
    p = sub.add_parser("frs-sweep", help="FRS over models x actuator sets x windows",
                       description="FRS sweep with % change vs neutral and vs no actuator "
                       "dynamics (SPEC §2).")
    p.add_argument("--models", nargs="+", default=list(CONFIG_NAMES), help="models (all five)")
    p.add_argument("--actuators", nargs="+", choices=ACTUATOR_SETS,
                   default=list(ACTUATOR_SETS), help="tau sets (none default updated)")
    p.add_argument("--T", type=positive_float, nargs="+", default=list(WINDOWS),
                   help="windows [s] (0.05 0.1 0.15 0.2)")
    p.add_argument("--n-traj", type=int_at_least(3), default=1000, help="trajectories (1000)")
    add_sampler_args(p)
    add_output_args(p)
    p.set_defaults(func=run)


def run(args) -> None:
    from verification.plots import sweep_figure

    rows = sweep(args.models, args.actuators, args.T, n_traj=args.n_traj, sampler=args.sampler,
                 dt=args.dt, seed=args.seed, boundary_method=args.boundary, alpha=args.alpha,
                 p_c=args.pc, n_switch=args.n_switch,
                 progress=lambda it: progress(it, args, desc="frs-sweep"))
    if args.out:
        out = Path(args.out)
        flat = [{k: (v if not isinstance(v, list) else " ".join(f"{x:.4g}" for x in v))
                 for k, v in r.items()} for r in rows]
        io.write_csv(out / "frs_sweep.csv", flat)
        io.write_json(out / "frs_sweep.json", {"rows": rows})
        io.write_figure(out / "frs_sweep.png", sweep_figure(rows))
    lines = [f"{r['model']:>13} {r['actuator']:>8} T={r['T_s']:<5g} area {r['area_rad2_s']:9.3f} "
             f"rad^2/s  vs neutral {r['pct_vs_neutral_area_rad2_s'] or 0:+7.1f} %  vs no-lag "
             f"{r['pct_vs_no_actuator_area_rad2_s'] or 0:+7.1f} %" for r in rows]
    emit(args, {"rows": rows}, "\n".join(lines))
