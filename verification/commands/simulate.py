"""`sfe simulate`: one constant bang input from hover trim."""

from __future__ import annotations

import numpy as np

from reach.simulate import (
    DEFAULT_DT,
    constant_input,
    simulation_work,
    step_count,
)
from verification.cli_common import (
    add_model_args,
    add_output_args,
    check_work,
    emit,
    model_from_args,
    positive_float,
)
from verification.commands.frs import add_scheme_arg


def register(sub) -> None:
    p = sub.add_parser("simulate", help="simulate a constant pitch-up/down input from hover",
                       description="End state after a constant bang input from hover trim.")
    add_model_args(p)
    p.add_argument("--input", choices=("up", "down"), required=True,
                   help="up: front rotors max, aft min; down: the reverse")
    p.add_argument("--T", type=positive_float, required=True, help="window [s]")
    p.add_argument("--dt", type=positive_float, default=DEFAULT_DT,
                   help=f"step [s] (default {DEFAULT_DT:g})")
    add_scheme_arg(p)
    add_output_args(p, out=False)
    p.set_defaults(func=run)


def run(args) -> None:

    m = model_from_args(args)
    k = step_count(args.T, args.dt)
    mem, steps = simulation_work(1, k)
    check_work(args, f"simulating 1 trajectory over {k:.3g} time steps",
               memory_bytes=mem + k, steps=steps)          # + the int8 input per step
    r = constant_input(m, 1 if args.input == "up" else -1, args.T, args.dt, args.scheme)
    out = {"theta_deg": float(np.degrees(r.theta[0])), "q_deg_s": float(np.degrees(r.q[0])),
           "a_rad_s2": float(r.moment[0] / m.inertia), "T_s": float(r.t[0]),
           "model": m.name, "actuator": m.actuator, "scheme": args.scheme, "dt_s": args.dt}
    emit(args, out, f"{m.name} ({m.actuator}) {args.input} for {out['T_s']:g} s: "
         f"theta = {out['theta_deg']:.2f} deg, q = {out['q_deg_s']:.2f} deg/s, "
         f"a = {out['a_rad_s2']:.2f} rad/s^2")
