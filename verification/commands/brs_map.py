"""`sfe brs-map`: grid BRS, a return-time map over (theta, q) and BRS(T) as sublevel sets."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ocp.feedback import make_law
from reach.geometry import DEG2
from reach.grid_brs import exact_map, law_map
from reach.recovery import SAFE_Q, SAFE_THETA
from sysid.models import ACTUATOR_SETS, DoubleIntegrator, load_model
from verification import io
from verification.cli_common import (
    add_output_args,
    emit,
    finite_float,
    int_at_least,
    nonneg_float,
    positive_float,
    progress,
)


def register(sub) -> None:
    p = sub.add_parser("brs-map", help="grid BRS: return-time map and BRS(T) areas",
                       description="Return times over a (theta, q) grid at a fixed "
                       "acceleration a of the lumped model: optimal = the exact solver's time "
                       "to hover (event-based exact flow); thesis = the thesis law in closed "
                       "loop until the safe box (|x| < dt for the double integrator). "
                       "BRS(T) = {t <= T}.")
    p.add_argument("--model", required=True,
                   help="a configuration, a model .toml, or double-integrator (u in [-1, 1])")
    p.add_argument("--actuator", choices=ACTUATOR_SETS, default=None,
                   help="rotor lag set (default: the model file's own, else default)")
    p.add_argument("--law", choices=("optimal", "thesis"), default="optimal",
                   help="optimal: exact solver, event-based (default); thesis: closed loop")
    p.add_argument("--theta", type=finite_float, nargs=2, default=(-60.0, 60.0),
                   metavar=("LO", "HI"), help="angle range [deg] (x1 for the DI)")
    p.add_argument("--q", type=finite_float, nargs=2, default=(-1200.0, 1200.0),
                   metavar=("LO", "HI"), help="rate range [deg/s] (x2 for the DI)")
    p.add_argument("--n", type=int_at_least(5), default=81, help="grid nodes per axis (81)")
    p.add_argument("--a", type=finite_float, default=0.0, help="slice acceleration [rad/s^2]")
    p.add_argument("--T", type=positive_float, nargs="+", default=[0.1, 0.2, 0.3],
                   help="horizons of the BRS(T) sets [s] (0.1 0.2 0.3)")
    p.add_argument("--dt", type=positive_float, default=0.001, help="thesis law step [s]")
    p.add_argument("--margin", type=nonneg_float, default=2.0, help="thesis law margin [dt]")
    p.add_argument("--t-max", type=positive_float, default=2.0, help="closed-loop limit [s]")
    add_output_args(p)
    p.set_defaults(func=run)


def run(args) -> None:
    from verification.plots import return_time_map_figure

    di = args.model == "double-integrator"
    if di:
        model = plant = DoubleIntegrator(-1.0, 1.0)
        scale, name = 1.0, "double-integrator"
    else:
        pm = load_model(args.model, args.actuator)
        model = plant = pm.lumped()
        scale, name = np.radians(1.0), pm.name
    (lo1, hi1), (lo2, hi2) = args.theta, args.q
    if not (lo1 < hi1 and lo2 < hi2):
        raise ValueError("--theta and --q ranges need LO < HI")
    x1 = np.linspace(lo1, hi1, args.n) * scale
    x2 = np.linspace(lo2, hi2, args.n) * scale
    if args.law == "optimal":
        tmap = exact_map(model, x1, x2, a=args.a, wraps=0 if di else 1)
    else:
        box = (args.dt, args.dt) if di else (SAFE_THETA, SAFE_Q)
        tmap = law_map(plant, make_law("thesis", model, args.dt, args.margin), x1, x2,
                       dt=args.dt, t_max=args.t_max, box=box, wrap=not di, a=args.a,
                       progress=lambda it: progress(it, args, desc="brs-map"))
    areas = [{"T_s": T, "area": tmap.brs_area(T),
              "area_deg2_s": None if di else tmap.brs_area(T) * DEG2} for T in args.T]
    result = {"model": name, "law": args.law, "method": tmap.method, "a_rad_s2": args.a,
              "grid": [args.n, args.n], "brs": areas,
              "n_unrecovered": int(np.sum(~np.isfinite(tmap.time))),
              "area_unit": "x1*x2" if di else "rad^2/s"}
    if args.out:
        out = Path(args.out)
        stem = f"brs_map_{name}_{args.law}"
        io.write_npz(out / f"{stem}.npz", x1=tmap.x1, x2=tmap.x2, time=tmap.time,
                     params=io.dumps(result))
        io.write_json(out / f"{stem}.json", result)
        io.write_figure(out / f"{stem}.png", return_time_map_figure(
            [(f"{name}: {tmap.method}", tmap)], args.T, deg=not di))
    emit(args, result, f"{name} {args.law}: " + ", ".join(
        f"BRS({r['T_s']:g}) area {r['area']:.4g}" for r in areas)
        + f"; {result['n_unrecovered']} grid states not recovered")
