"""`sfe brs`: return times of FRS end states under a recovery law (science §3)."""

from __future__ import annotations

import math
import time

from ocp.feedback import LAWS
from ocp.target import DEFAULT_WRAPS, SAFE_Q, SAFE_THETA
from reach.frs import DEFAULT_N_TRAJ
from reach.recovery import DEFAULT_T_MAX
from verification.cli_common import (
    add_model_args,
    add_output_args,
    check_work,
    emit,
    int_at_least,
    model_from_args,
    nonneg_float,
    positive_float,
    progress,
)
from verification.commands.frs import add_sampler_args, add_uncertain_args

PLANTS = ("per-motor", "lumped")
BOX = f"|theta| < {math.degrees(SAFE_THETA):g} deg, |q| < {math.degrees(SAFE_Q):g} deg/s"
TARGET = f"safe box {BOX} (theta wrapped: any 2 pi k)"


def register(sub) -> None:
    p = sub.add_parser("brs", help="return times of FRS end states (the thesis' BRS)",
                       description=f"Return times of T-window FRS end states until the safe "
                       f"box {BOX} under the thesis law or the exact time-optimal law "
                       "(science §3). The law uses the lumped model.")
    add_model_args(p)
    p.add_argument("--T-forward", "--T", dest="T", type=positive_float, default=0.1,
                   help="window T_F [s] of the FRS whose states return (0.1)")
    p.add_argument("--n-traj", type=int_at_least(3), default=DEFAULT_N_TRAJ,
                   help=f"FRS trajectories ({DEFAULT_N_TRAJ})")
    p.add_argument("--law", choices=LAWS, default="optimal", help="recovery law (optimal)")
    p.add_argument("--plant", choices=PLANTS, default="per-motor",
                   help="simulated plant: per-motor pitch model (default) or the lumped model "
                   "(the double integrator for a model without lag)")
    p.add_argument("--margin", type=nonneg_float, default=2.0,
                   help="thesis law: surface margin in steps (2)")
    p.add_argument("--wraps", type=int_at_least(0), default=DEFAULT_WRAPS,
                   help=f"optimal law: angle wraps 2 pi k, |k| <= wraps ({DEFAULT_WRAPS})")
    p.add_argument("--t-max", type=positive_float, default=DEFAULT_T_MAX,
                   help=f"closed-loop time limit [s] ({DEFAULT_T_MAX:g})")
    add_sampler_args(p)
    g = add_uncertain_args(p, 61)
    g.add_argument("--T-back", type=positive_float, default=0.2,
                   help="with --uncertain: back horizon T_B [s] of P(return time <= T_B) and "
                   "of the SFE (0.2)")
    add_output_args(p)
    p.set_defaults(func=run)


def _setup(model, law_name: str, args):
    """The law on the lumped model and the plant ``--plant`` asks for."""
    from ocp.feedback import make_law

    lumped = model.lumped()
    law = make_law(law_name, lumped, args.dt, args.margin, args.wraps)
    return law, (model if args.plant == "per-motor" else lumped)


def recover_all(model, s, law_name: str, args):
    """Return times of the sample's end states; ``(Recovery, wall time [s])``."""
    from reach.recovery import return_times

    law, plant = _setup(model, law_name, args)
    t0 = time.perf_counter()
    rec = return_times(plant, law, s.theta, s.q, a0=s.a, w0=s.w, dt=args.dt, t_max=args.t_max,
                       scheme=args.scheme,
                       progress=lambda it: progress(it, args, desc=f"brs {law_name}"))
    return rec, time.perf_counter() - t0


def _check_size(model, args) -> None:
    from reach.frs import sample_work
    from reach.recovery import recovery_work

    mem, steps = sample_work(args.n_traj, args.T, args.dt)
    laws = LAWS if args.out is not None else (args.law,)   # --out also runs the other law
    for name in laws:
        law, plant = _setup(model, name, args)
        m, st = recovery_work(args.n_traj, args.dt, args.t_max, law, plant)
        mem, steps = max(mem, m), steps + st
    check_work(args, f"{args.n_traj} trajectories over {args.T:g} s and "
               f"{' and '.join(laws)} recoveries over {args.t_max:g} s at dt = {args.dt:g} s"
               + (f" with {args.wraps} wraps" if "optimal" in laws else ""),
               memory_bytes=mem, steps=steps)


def _summary(rec) -> dict:
    return {"return_time_s": rec.stats(), "n_unrecovered": rec.n_unrecovered,
            "targets_deg": rec.targets_deg()}


def run(args) -> None:
    from reach.frs import sample
    from verification import io

    model = model_from_args(args)
    if args.uncertain is not None:
        from verification.commands.uncertain_runs import run_brs_command

        return run_brs_command(args, model)
    _check_size(model, args)
    s = sample(model, args.T, args.n_traj, sampler=args.sampler, dt=args.dt, scheme=args.scheme,
               seed=args.seed, p_c=args.pc, n_switch=args.n_switch, switches=args.switches)
    rec, wall = recover_all(model, s, args.law, args)
    result = {**_summary(rec), "n_states": int(s.theta.size), "wall_s": wall, "law": args.law,
              "plant": rec.plant, "law_model": "lumped" if model.tau_s else "double integrator",
              "wraps": args.wraps if args.law == "optimal" else None, "target": TARGET,
              "t_max_s": args.t_max, "frs": s.params}
    if args.out is not None:                 # an empty --out is refused by io.staged
        from verification.plots import return_time_figure

        other = "thesis" if args.law == "optimal" else "optimal"
        rec2, _ = recover_all(model, s, other, args)
        recs = {args.law: rec, other: rec2}
        with io.staged(args.out) as d:
            stem = io.safe_name(f"brs_{model.name}_{model.actuator}")
            io.write_npz(d / f"{stem}.npz", theta=s.theta, q=s.q, a=s.a,
                         time_thesis=recs["thesis"].time, time_optimal=recs["optimal"].time,
                         target_k_thesis=recs["thesis"].target_k,
                         target_k_optimal=recs["optimal"].target_k, params=io.dumps(result))
            io.write_json(d / f"{stem}.json", result | {
                "other_law": {"law": other, **_summary(rec2)}})
            io.write_figure(d / f"{stem}.png", return_time_figure(
                [(f"{name} law (max {recs[name].stats()['max'] or float('nan'):.3f} s)",
                  s.theta, s.q, recs[name].time) for name in LAWS],
                f"Return times of the T = {args.T:g} s FRS: {model.name} ({model.actuator}), "
                f"plant: {args.plant}"))
    st = result["return_time_s"]
    fmt = {k: ("-" if v is None else f"{v:.3f}") for k, v in st.items()}
    targets = ", ".join(f"{n} to {deg} deg" for deg, n in result["targets_deg"].items())
    emit(args, result, f"{model.name} ({model.actuator}), {args.law} law on {rec.plant}: "
         f"return time min {fmt['min']} / median {fmt['median']} / p95 {fmt['p95']} / "
         f"max {fmt['max']} s; {rec.n_unrecovered} of {s.theta.size} not recovered "
         f"within {args.t_max:g} s ({wall:.2f} s); returned {targets or 'none'}")
