"""`sfe recover`: minimum-time recovery of one lumped state (SPEC 1.3, 3, 4)."""

from __future__ import annotations

import time

import numpy as np

from ocp.feedback import ThesisLaw
from ocp.lumped import min_time, model_flow
from reach.recovery import SAFE_Q, SAFE_THETA, in_box, return_times
from sysid.models import LumpedModel, load_model
from verification.cli_common import (
    InputError,
    add_model_args,
    add_output_args,
    emit,
    finite_float,
    int_at_least,
    nonneg_float,
    positive_float,
)

METHODS = ("analytic", "thesis", "ocp")


def register(sub) -> None:
    p = sub.add_parser("recover", help="minimum-time recovery from one state to hover",
                       description="Recovery of the lumped model (theta, q, a) to hover. "
                       "analytic: exact two-switch time-optimal solution; thesis: the thesis "
                       "law in closed loop until the safe box; ocp: CasADi direct multiple "
                       "shooting.")
    add_model_args(p)
    p.add_argument("--theta", type=finite_float, required=True, help="pitch angle [deg]")
    p.add_argument("--q", type=finite_float, required=True, help="pitch rate [deg/s]")
    p.add_argument("--a", type=finite_float, default=0.0,
                   help="angular acceleration [rad/s^2] (0; ignored without actuator lag)")
    p.add_argument("--method", choices=METHODS, default="analytic", help="(analytic)")
    p.add_argument("--dt", type=positive_float, default=0.001, help="thesis law step [s]")
    p.add_argument("--margin", type=nonneg_float, default=2.0, help="thesis law margin [steps]")
    p.add_argument("--t-max", type=positive_float, default=3.0, help="thesis law limit [s]")
    p.add_argument("--intervals", type=int_at_least(5), default=80,
                   help="ocp: shooting intervals (80)")
    add_output_args(p, out=False)
    p.set_defaults(func=run)


def box_entry_time(model, theta, q, a, arc_u, arc_t, samples: int = 4000) -> float | None:
    """First time [s] the optimal trajectory is in the safe box (dense exact-flow sampling)."""
    total = float(np.sum(arc_t))
    ts = np.linspace(0.0, total, samples)
    ends = np.concatenate([[0.0], np.cumsum(arc_t)])
    th, qq = np.empty_like(ts), np.empty_like(ts)
    x = (theta, q, a)
    for k in range(3):
        sel = (ts >= ends[k]) & (ts <= ends[k + 1])
        th[sel], qq[sel], _ = model_flow(model, *x, arc_u[k], ts[sel] - ends[k])
        x = model_flow(model, *x, arc_u[k], arc_t[k])
    inside = np.nonzero(in_box(th, qq, (SAFE_THETA, SAFE_Q)))[0]
    return float(ts[inside[0]]) if inside.size else None


def run(args) -> None:
    model = load_model(args.model, args.actuator)
    lumped = model.lumped()
    for name, value, limit in (("--theta", args.theta, 1e6), ("--q", args.q, 1e6),
                               ("--a", args.a, 1e6)):
        if abs(value) > limit:
            raise InputError(f"{name} {value:g} is out of range: |{name[2:]}| <= {limit:g}")
    th, q, a = np.radians(args.theta), np.radians(args.q), args.a
    t0 = time.perf_counter()
    out = {"method": args.method, "model": model.name, "actuator": model.actuator,
           "law_model": "lumped" if isinstance(lumped, LumpedModel) else "double integrator"}
    if args.method == "analytic":
        sol = min_time(lumped, th, q, a, wraps=1)
        if not np.isfinite(sol.time[0]):
            raise InputError(f"no finite minimum time for theta = {args.theta:g} deg, q = "
                            f"{args.q:g} deg/s, a = {args.a:g} rad/s^2 (state out of range)")
        arc_u, arc_t = sol.arc_u[0], sol.arc_t[0]
        k = int(sol.wrap[0])
        out.update(time_s=float(sol.time[0]), switch_times_s=sol.switches(0),
                   status="exact",
                   arcs=[{"u_rad_s2": float(u), "duration_s": float(d)}
                         for u, d in zip(arc_u, arc_t)],
                   target_theta_deg=360.0 * k,
                   box_time_s=box_entry_time(lumped, th - 2 * np.pi * k, q, a, arc_u, arc_t))
    elif args.method == "thesis":
        law = _Recorder(ThesisLaw(lumped, args.dt, args.margin), args.dt)
        rec = return_times(lumped, law, [th], [q], a0=a, dt=args.dt, t_max=args.t_max)
        t = float(rec.time[0])
        out.update(time_s=t if np.isfinite(t) else None, switch_times_s=law.switches,
                   status="recovered to the safe box" if np.isfinite(t)
                   else f"not recovered within {args.t_max:g} s",
                   target="safe box", dt_s=args.dt, margin_steps=args.margin)
    else:
        from ocp.shooting import solve_recovery

        sol = solve_recovery(lumped, th, q, a, N=args.intervals)
        exact = min_time(lumped, th, q, a)
        out.update(time_s=float(sol.time) if sol.success else None,
                   switch_times_s=[float(s) for s in sol.switch_times],
                   status=sol.status, success=bool(sol.success),
                   iterations=int(sol.iterations), solve_s=float(sol.solve_s),
                   intervals=args.intervals, analytic_time_s=float(exact.time[0]),
                   note="target theta = 0 (no wrapping), warm start from the exact solution")
    out["wall_s"] = time.perf_counter() - t0
    sw = ", ".join(f"{s:.4f}" for s in out["switch_times_s"][:6])
    shown = "-" if out["time_s"] is None else f"{out['time_s']:.5f}"
    emit(args, out, f"{model.name} ({model.actuator}) {args.method}: time {shown} s, "
         f"switches [{sw}], {out['status']}")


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
