"""`sfe brs`: return times of FRS end states under a recovery law (SPEC §3)."""

from __future__ import annotations

import time
from pathlib import Path

from ocp.feedback import LAWS, make_law
from reach.frs import sample
from reach.recovery import return_times
from verification import io
from verification.cli_common import (
    add_model_args,
    add_output_args,
    emit,
    int_at_least,
    nonneg_float,
    positive_float,
    progress,
)
from verification.commands.frs import add_sampler_args

PLANTS = ("per-motor", "lumped")


def register(sub) -> None:
    p = sub.add_parser("brs", help="return times of FRS end states (the thesis' BRS)",
                       description="Return times of T-window FRS end states until the safe box "
                       "|theta| < 5 deg, |q| < 1 deg/s under the thesis law or the exact "
                       "time-optimal law (SPEC §3). The law uses the lumped model.")
    add_model_args(p)
    p.add_argument("--T", type=positive_float, default=0.1, help="FRS window [s] (0.1)")
    p.add_argument("--n-traj", type=int_at_least(3), default=1000, help="FRS trajectories")
    p.add_argument("--law", choices=LAWS, default="optimal", help="recovery law (optimal)")
    p.add_argument("--plant", choices=PLANTS, default="per-motor",
                   help="simulated plant: per-motor pitch model (default) or the lumped model")
    p.add_argument("--margin", type=nonneg_float, default=2.0,
                   help="thesis law: surface margin in steps (2)")
    p.add_argument("--wraps", type=int_at_least(0), default=1,
                   help="optimal law: angle wraps 2 pi k, |k| <= wraps (1)")
    p.add_argument("--t-max", type=positive_float, default=2.0,
                   help="closed-loop time limit [s] (2)")
    add_sampler_args(p)
    add_output_args(p)
    p.set_defaults(func=run)


def recover_all(model, s, law_name: str, args):
    lumped = model.lumped()
    law = make_law(law_name, lumped, args.dt, args.margin, args.wraps)
    plant = model if args.plant == "per-motor" or model.tau_s is None else lumped
    t0 = time.perf_counter()
    rec = return_times(plant, law, s.theta, s.q, a0=s.a, w0=s.w, dt=args.dt, t_max=args.t_max,
                       scheme=args.scheme,
                       progress=lambda it: progress(it, args, desc=f"brs {law_name}"))
    return rec, time.perf_counter() - t0


def run(args) -> None:
    from sysid.models import load_model
    from verification.plots import return_time_figure

    model = load_model(args.model, args.actuator)
    s = sample(model, args.T, args.n_traj, sampler=args.sampler, dt=args.dt, scheme=args.scheme,
               seed=args.seed, p_c=args.pc, n_switch=args.n_switch, switches=args.switches)
    rec, wall = recover_all(model, s, args.law, args)
    result = {"return_time_s": rec.stats(), "n_states": int(s.theta.size),
              "n_unrecovered": rec.n_unrecovered, "wall_s": wall, "law": args.law,
              "plant": rec.plant, "law_model": "lumped" if model.tau_s else "double integrator",
              "t_max_s": args.t_max, "frs": s.params}
    if args.out:
        out = Path(args.out)
        other = "thesis" if args.law == "optimal" else "optimal"
        rec2, _ = recover_all(model, s, other, args)
        recs = {args.law: rec, other: rec2}
        stem = f"brs_{model.name}_{model.actuator}"
        io.write_npz(out / f"{stem}.npz", theta=s.theta, q=s.q, a=s.a,
                     time_thesis=recs["thesis"].time, time_optimal=recs["optimal"].time,
                     params=io.dumps(result))
        io.write_json(out / f"{stem}.json", result | {
            "other_law": {"law": other, "return_time_s": rec2.stats(),
                          "n_unrecovered": rec2.n_unrecovered}})
        io.write_figure(out / f"{stem}.png", return_time_figure(
            [(f"{name} law (max {recs[name].stats()['max'] or float('nan'):.3f} s)", s.theta,
              s.q, recs[name].time) for name in LAWS],
            f"Return times of the T = {args.T:g} s FRS: {model.name} ({model.actuator}), "
            f"plant: {args.plant}"))
    st = result["return_time_s"]
    fmt = {k: ("-" if v is None else f"{v:.3f}") for k, v in st.items()}
    emit(args, result, f"{model.name} ({model.actuator}), {args.law} law on {rec.plant}: "
         f"return time min {fmt['min']} / median {fmt['median']} / p95 {fmt['p95']} / "
         f"max {fmt['max']} s; {rec.n_unrecovered} of {s.theta.size} not recovered "
         f"within {args.t_max:g} s ({wall:.2f} s)")
