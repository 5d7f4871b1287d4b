"""`sfe recover`: minimum-time recovery of one lumped state (science §1.3, 3, 4)."""

from __future__ import annotations

import time

import numpy as np

from ocp.feedback import ThesisLaw
from ocp.lumped import min_time
from ocp.settings import shooting_work
from ocp.solution import box_entry_time
from ocp.target import DEFAULT_WRAPS
from reach.recovery import recovery_work, return_times
from sysid.models import LumpedModel
from verification.cli_common import (
    InputError,
    add_model_args,
    add_output_args,
    check_work,
    emit,
    finite_float,
    int_at_least,
    model_from_args,
    nonneg_float,
    positive_float,
)
from verification.commands.frs_coupled import axes_list

#: recovery methods of `sfe recover`
METHODS = ("analytic", "thesis", "ocp")


def register(sub) -> None:
    p = sub.add_parser("recover", help="minimum-time recovery from one state to hover",
                       description="Recovery of the lumped model (theta, q, a) to hover. "
                       "analytic: exact two-switch time-optimal solution; thesis: the thesis "
                       "law in closed loop until the safe box; ocp: CasADi direct multiple "
                       "shooting. analytic and ocp search the target attitudes 2 pi k within "
                       "--wraps of the nearest one and report the fastest.")
    add_model_args(p)
    p.add_argument("--theta", type=finite_float, required=True, help="pitch angle [deg]")
    p.add_argument("--q", type=finite_float, required=True, help="pitch rate [deg/s]")
    p.add_argument("--a", type=finite_float, default=0.0,
                   help="angular acceleration [rad/s^2] (0; ignored without actuator lag)")
    p.add_argument("--method", choices=METHODS, default="analytic", help="(analytic)")
    p.add_argument("--wraps", type=int_at_least(0), default=None,
                   help=f"analytic, ocp: angle wraps searched ({DEFAULT_WRAPS}; 0 = target "
                   "theta = 0 deg); the thesis law wraps the angle to [-180, 180) deg itself")
    p.add_argument("--dt", type=positive_float, default=0.001, help="thesis law step [s]")
    p.add_argument("--margin", type=nonneg_float, default=2.0, help="thesis law margin [steps]")
    p.add_argument("--t-max", type=positive_float, default=3.0, help="thesis law limit [s]")
    p.add_argument("--intervals", type=int_at_least(5), default=80,
                   help="ocp: shooting intervals (80)")
    p.add_argument("--axes", type=axes_list, default=None, metavar="pitch,roll",
                   help="both axes to level together, sharing the rotors (a model file with "
                   "a [roll] table; docs/coupled.md): the interval that holds the exact time")
    p.add_argument("--phi", type=finite_float, default=0.0, help="with --axes: roll angle [deg]")
    p.add_argument("--p", type=finite_float, default=0.0, help="with --axes: roll rate [deg/s]")
    p.add_argument("--a-roll", type=finite_float, default=0.0,
                   help="with --axes: roll angular acceleration [rad/s^2] (0)")
    add_output_args(p, out=False)
    p.set_defaults(func=run)


def run(args) -> None:
    if args.axes is not None:
        from verification.commands.recover_coupled import run_coupled

        return run_coupled(args)
    model = model_from_args(args)
    lumped = model.lumped()
    for name, value, limit in (("--theta", args.theta, 1e6), ("--q", args.q, 1e6),
                               ("--a", args.a, 1e6)):
        if abs(value) > limit:
            raise InputError(f"{name} {value:g} is out of range: |{name[2:]}| <= {limit:g}")
    if args.method == "thesis" and args.wraps is not None:
        raise InputError("--wraps does not apply to --method thesis: the thesis law wraps the "
                         "angle to [-180, 180) deg")
    wraps = DEFAULT_WRAPS if args.wraps is None else args.wraps
    th, q, a = np.radians(args.theta), np.radians(args.q), args.a
    t0 = time.perf_counter()
    out = {"method": args.method, "model": model.name, "actuator": model.actuator,
           "law_model": "lumped" if isinstance(lumped, LumpedModel) else "double integrator"}
    if args.method == "analytic":
        sol = min_time(lumped, th, q, a, wraps=wraps)[0]
        if not sol.success:
            raise InputError(f"no finite minimum time for theta = {args.theta:g} deg, q = "
                             f"{args.q:g} deg/s, a = {args.a:g} rad/s^2 (state out of range)")
        out.update(sol.summary(), wraps=wraps, box_time_s=box_entry_time(sol))
    elif args.method == "thesis":
        law = _Recorder(ThesisLaw(lumped, args.dt, args.margin), args.dt)
        memory, steps = recovery_work(1, args.dt, args.t_max, law, lumped)
        check_work(args, f"the thesis law for {args.t_max:g} s at dt = {args.dt:g} s",
                   memory_bytes=memory, steps=steps)
        rec = return_times(lumped, law, [th], [q], a0=a, dt=args.dt, t_max=args.t_max)
        t = float(rec.time[0])
        k = rec.target_k[0] if np.isfinite(t) else np.round(th / (2 * np.pi))
        out.update(time_s=t if np.isfinite(t) else None, switch_times_s=law.switches,
                   status="recovered to the safe box" if np.isfinite(t)
                   else f"not recovered within {args.t_max:g} s",
                   target="safe box", target_theta_rad=float(2 * np.pi * k),
                   target_theta_deg=float(360.0 * k), dt_s=args.dt, margin_steps=args.margin)
    else:
        nx = 2 if not isinstance(lumped, LumpedModel) else 3
        memory, steps = shooting_work(nx, 1, args.intervals, 2 * wraps + 1)
        check_work(args, f"the shooting NLP with {args.intervals} intervals",
                   memory_bytes=memory, steps=steps)
        from ocp.shooting import solve_recovery

        sol = solve_recovery(lumped, th, q, a, wraps=wraps, N=args.intervals)
        exact = min_time(lumped, th, q, a, wraps=wraps)[0]
        out.update(sol.summary(), wraps=wraps, intervals=args.intervals,
                   box_time_s=box_entry_time(sol) if sol.success else None,
                   analytic_time_s=exact.time if exact.success else None,
                   analytic_target_theta_deg=float(np.degrees(exact.target_theta)),
                   note="warm start from the exact solution towards each candidate target")
    out["wall_s"] = time.perf_counter() - t0
    sw = ", ".join(f"{s:.4f}" for s in out["switch_times_s"][:6])
    shown = "-" if out["time_s"] is None else f"{out['time_s']:.5f}"
    emit(args, out, f"{model.name} ({model.actuator}) {args.method}: time {shown} s to "
         f"theta = {out['target_theta_deg']:g} deg, switches [{sw}], {out['status']}")


class _Recorder:
    """Wraps a law for one state and records the times [s] its command changes."""

    def __init__(self, law, dt: float) -> None:
        self.law, self.dt, self.name = law, dt, law.name
        self.k, self.prev, self.switches = 0, None, []

    def __call__(self, theta, q, a):
        u = self.law(theta, q, a)
        if self.prev is not None and u[0] != self.prev:
            self.switches.append(self.k * self.dt)
        self.prev, self.k = u[0], self.k + 1
        return u
