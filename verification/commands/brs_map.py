"""`sfe brs-map`: grid BRS, a return-time map over (theta, q) and BRS(T) as sublevel sets.

Defaults fit the system: the quadcopter models over theta in [-60, 60] deg, q in
[-1200, 1200] deg/s with BRS(0.1, 0.2, 0.3 s) and DEFAULT_WRAPS angle wraps; the unit double
integrator over [-3, 3]^2 with the thesis' sets BRS(1, 1.5, 2, 2.5 s) and no wraps (its x1 is a
position, not an angle: x1 + 2 pi is another state).
"""

from __future__ import annotations

import math

from ocp.feedback import LAWS
from ocp.target import DEFAULT_WRAPS
from reach.recovery import DEFAULT_T_MAX
from reach.simulate import DEFAULT_DT
from sysid.models import ACTUATOR_SETS
from sysid.units import PLAUSIBLE_STATE
from verification.cli_common import (
    add_axis_arg,
    add_output_args,
    check_work,
    emit,
    finite_float,
    int_at_least,
    model_from_args,
    nonneg_float,
    positive_float,
    progress,
)

DI = "double-integrator"
#: default ranges and horizons per system: (x1 range, x2 range, BRS horizons [s])
DEFAULTS = {
    "quadcopter": ((-60.0, 60.0), (-1200.0, 1200.0), (0.1, 0.2, 0.3)),   # deg, deg/s
    DI: ((-3.0, 3.0), (-3.0, 3.0), (1.0, 1.5, 2.0, 2.5)),                  # x1, x2
}


def register(sub) -> None:
    p = sub.add_parser("brs-map", help="grid BRS: return-time map and BRS(T) areas",
                       description="Return times over a (theta, q) grid at a fixed "
                       "acceleration a of the lumped model: optimal = the exact solver's time "
                       "to hover (event-based exact flow); thesis = the thesis law in closed "
                       "loop until the safe box (|x| < dt for the double integrator). "
                       "BRS(T) = {t <= T}; a set that reaches the grid's edge is flagged and "
                       "its area is a lower bound.")
    p.add_argument("--model", required=True,
                   help=f"a configuration, a model .toml, or {DI} (u in [-1, 1])")
    p.add_argument("--actuator", choices=ACTUATOR_SETS, default=None,
                   help="rotor lag set (default: the model file's own, else default)")
    add_axis_arg(p)
    p.add_argument("--law", choices=LAWS, default="optimal",
                   help="optimal: exact solver, event-based (default); thesis: closed loop")
    p.add_argument("--theta", type=finite_float, nargs=2, default=None, metavar=("LO", "HI"),
                   help="angle range [deg] (-60 60); x1 for the double integrator (-3 3)")
    p.add_argument("--q", type=finite_float, nargs=2, default=None, metavar=("LO", "HI"),
                   help="rate range [deg/s] (-1200 1200); x2 for the double integrator (-3 3)")
    p.add_argument("--n", type=int_at_least(5), default=81, help="grid nodes per axis (81)")
    p.add_argument("--a", type=finite_float, default=0.0,
                   help="slice acceleration [rad/s^2], within the model's bang accelerations "
                   "(0; the double integrator has none)")
    p.add_argument("--T-back", "--T", dest="T", type=positive_float, nargs="+", default=None,
                   help="backward windows of the BRS(T) sets [s] (0.1 0.2 0.3; 1 1.5 2 2.5 for the "
                   "double integrator)")
    p.add_argument("--wraps", type=int_at_least(0), default=None,
                   help=f"optimal law: angle targets 2 pi k, |k| <= wraps ({DEFAULT_WRAPS}; 0 "
                   "for the double integrator, whose x1 is not an angle)")
    p.add_argument("--dt", type=positive_float, default=DEFAULT_DT,
                   help=f"thesis law step [s] ({DEFAULT_DT:g})")
    p.add_argument("--margin", type=nonneg_float, default=2.0, help="thesis law margin [dt]")
    p.add_argument("--t-max", type=positive_float, default=DEFAULT_T_MAX,
                   help=f"closed-loop limit [s] ({DEFAULT_T_MAX:g})")
    add_output_args(p)
    p.set_defaults(func=run)


def _ranges(args, di: bool, model):
    """Grid axes [SI] and horizons, checked against plausible state ranges."""
    import numpy as np

    from sysid.errors import InputError
    from sysid.models import LumpedModel

    d_th, d_q, d_T = DEFAULTS[DI if di else "quadcopter"]
    (lo1, hi1), (lo2, hi2) = args.theta or d_th, args.q or d_q
    if not (lo1 < hi1 and lo2 < hi2):
        raise InputError("--theta and --q ranges need LO < HI")
    scale = 1.0 if di else math.radians(1.0)
    for opt, (lo, hi), key in (("--theta", (lo1, hi1), "theta"), ("--q", (lo2, hi2), "q")):
        lim = PLAUSIBLE_STATE[key]
        if max(abs(lo), abs(hi)) * scale > lim:
            unit = "" if di else (" deg" if key == "theta" else " deg/s")
            raise InputError(f"{opt} [{lo:g}, {hi:g}]{unit} is outside the plausible range "
                             f"+-{lim / scale:.5g}{unit}")
    if not isinstance(model, LumpedModel):
        if args.a != 0:
            raise InputError(f"--a {args.a:g}: the model has no acceleration state (no lag); "
                             "leave --a at 0")
    elif not model.u_lo <= args.a <= model.u_hi:
        raise InputError(f"--a {args.a:g} rad/s^2 is outside the model's bang accelerations "
                         f"[{model.u_lo:.4g}, {model.u_hi:.4g}] rad/s^2 (the lag keeps a there)")
    x1 = np.linspace(lo1, hi1, args.n) * scale
    x2 = np.linspace(lo2, hi2, args.n) * scale
    return x1, x2, list(args.T or d_T)


def run(args) -> None:
    import numpy as np

    from ocp.feedback import make_law
    from ocp.target import SAFE_BOX
    from reach.geometry import DEG2
    from reach.grid_brs import exact_map, law_map, map_work
    from sysid.models import DoubleIntegrator
    from verification import io
    from verification.commands.brs import BOX

    di = args.model == DI
    if di:
        model = DoubleIntegrator(-1.0, 1.0)
        name, actuator = DI, "none"
    else:
        pm = model_from_args(args)
        model = pm.lumped()
        name, actuator = pm.name, pm.actuator
    x1, x2, horizons = _ranges(args, di, model)
    wraps = args.wraps if args.wraps is not None else (0 if di else DEFAULT_WRAPS)
    what = f"a {args.n} x {args.n} return-time map"
    if args.law == "optimal":
        mem, steps = map_work(args.n, args.n, wraps=wraps)
        check_work(args, what, memory_bytes=mem, steps=steps)
        tmap = exact_map(model, x1, x2, a=args.a, wraps=wraps)
        target = "hover: theta = 2 pi k, q = 0, a = 0 (residual < 1e-6)"
    else:
        box = (args.dt, args.dt) if di else SAFE_BOX
        law = make_law("thesis", model, args.dt, args.margin)
        mem, steps = map_work(args.n, args.n, exact=False, law=law, plant=model, dt=args.dt,
                              t_max=args.t_max)
        check_work(args, what + f" over {args.t_max:g} s at dt = {args.dt:g} s",
                   memory_bytes=mem, steps=steps)
        tmap = law_map(model, law, x1, x2, dt=args.dt, t_max=args.t_max, box=box,
                       wraps=0 if di else None, a=args.a,
                       progress=lambda it: progress(it, args, desc="brs-map"))
        target = (f"|x1|, |x2| < dt = {args.dt:g}" if di else
                  f"safe box {BOX} (theta wrapped)")
    areas = []
    for T in horizons:
        a, edge = tmap.brs_area(T), tmap.reaches_edge(T)
        areas.append({"T_s": T, "area": a, "area_deg2_s": None if di else a * DEG2,
                      "reaches_edge": edge, "area_is_lower_bound": edge})
    k = tmap.target_k[np.isfinite(tmap.target_k)].astype(int)
    result = {"model": name, "actuator": actuator, "law": args.law, "method": tmap.method,
              "a_rad_s2": args.a, "grid": [args.n, args.n],
              "x1_range": [float(x1[0]), float(x1[-1])], "x2_range": [float(x2[0]), float(x2[-1])],
              "axes": ["x1", "x2"] if di else ["theta_rad", "q_rad_s"],
              "domain_area": tmap.domain_area, "brs": areas,
              "n_unrecovered": int(np.sum(~np.isfinite(tmap.time))),
              "area_unit": "x1*x2" if di else "rad^2/s", "target": target,
              "wraps": wraps if args.law == "optimal" else None,
              "targets_deg": {f"{360 * int(v)}": int(c)
                              for v, c in zip(*np.unique(k, return_counts=True))}}
    if args.out is not None:                 # an empty --out is refused by io.staged
        from verification.plots import return_time_map_figure

        with io.staged(args.out) as d:
            stem = io.safe_name(f"brs_map_{name}_{args.law}")
            io.write_npz(d / f"{stem}.npz", x1=tmap.x1, x2=tmap.x2, time=tmap.time,
                         target_k=tmap.target_k, axes=np.array(result["axes"]),
                         layout=np.array("time[i, j] and target_k[i, j] at (x1[i], x2[j])"),
                         params=io.dumps(result))
            io.write_json(d / f"{stem}.json", result)
            io.write_figure(d / f"{stem}.png", return_time_map_figure(
                [(f"{name}: {tmap.method}", tmap)], horizons, deg=not di))
    text = ", ".join(f"BRS({r['T_s']:g}) area {r['area']:.4g}"
                     + (" (lower bound: reaches the map's edge)" if r["reaches_edge"] else "")
                     for r in areas)
    targets = ", ".join(f"{n} to {deg} deg" for deg, n in result["targets_deg"].items())
    emit(args, result, f"{name} {args.law}: {text}; {result['n_unrecovered']} grid states not "
         f"recovered (domain area {tmap.domain_area:.4g} {result['area_unit']}); returned "
         f"{targets or 'none'}")
