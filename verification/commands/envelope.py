"""`sfe envelope`: the safe flight envelope of a model, and the envelope database.

* ``sfe envelope sfe``: ``SFE(T_F, T_B) = FRS(T_F) ∩ BRS(T_B)`` of one model
  (:mod:`reach.envelope`).
* ``sfe envelope build | query | info | study``: the envelope database over CG position, lag
  scale and windows (:mod:`reach.database`).
"""

from __future__ import annotations

from ocp.target import DEFAULT_WRAPS
from sysid.models import ACTUATOR_SETS
from verification.cli_common import (
    add_axis_arg,
    add_executor_args,
    add_output_args,
    check_work,
    emit,
    executor_from_args,
    finite_float,
    int_at_least,
    model_from_args,
    positive_float,
    progress,
)
from verification.commands.brs_map import DI
from verification.commands.frs import add_scheme_arg


def register(sub) -> None:
    p = sub.add_parser("envelope", help="the safe flight envelope (FRS within reach of hover) "
                       "and the envelope database",
                       description="sfe: SFE(T_F, T_B) = FRS(T_F) intersected with the states "
                       "the exact law returns to hover within T_B. build/query/info/study: the "
                       "envelope database over CG position, lag scale and windows.")
    s = p.add_subparsers(dest="action", metavar="ACTION")
    s.required = True
    _register_sfe(s)
    _register_database(s)


def _register_sfe(s) -> None:
    """``sfe envelope sfe``: the SFE of one model."""
    ps = s.add_parser("sfe", help="SFE(T_F, T_B) of one model",
                      description="FRS(T_F) from hover (Monte Carlo switch sampler, convex "
                      "hull) intersected with BRS(T_B) = {t* <= T_B}, the exact law's return "
                      "times on a grid over the FRS (slice a = 0 for a lagged model). Reports "
                      "the area, extremes, the share of the SFE in the FRS, and the share of "
                      "the FRS end states that return within T_B from their own state.")
    ps.add_argument("--model", required=True,
                    help=f"a configuration, a model .toml, or {DI} (u in [-1, 1])")
    ps.add_argument("--actuator", choices=ACTUATOR_SETS, default=None,
                    help="rotor lag set (default: the model file's own, else default)")
    add_axis_arg(ps)
    ps.add_argument("--T-forward", type=positive_float, default=0.1,
                    help="forward window T_F [s] (0.1; 1 for the double integrator)")
    ps.add_argument("--T-back", type=positive_float, default=0.3,
                    help="backward window T_B [s] (0.3; 1 for the double integrator)")
    ps.add_argument("--n-traj", type=int_at_least(3), default=1000, help="FRS trajectories")
    ps.add_argument("--dt", type=positive_float, default=0.001, help="FRS step [s] (0.001)")
    ps.add_argument("--seed", type=int_at_least(0), default=0, help="FRS seed (0)")
    ps.add_argument("--nodes", type=int_at_least(11), default=201,
                    help="return-time map nodes per axis (201)")
    ps.add_argument("--wraps", type=int_at_least(0), default=None,
                    help=f"exact law: angle targets 2 pi k, |k| <= wraps ({DEFAULT_WRAPS}; 0 "
                    "for the double integrator)")
    add_scheme_arg(ps)
    add_output_args(ps)
    ps.set_defaults(func=run_sfe)


def _register_database(s) -> None:
    """``sfe envelope build | info | query | study``: the envelope database."""
    pb = s.add_parser("build", help="build or extend the envelope database (zarr)",
                      description="FRS support functions, extremes and areas per (x_c, s, "
                      "T_F), exact return-time maps per (x_c, s) and SFE masks per (x_c, s, "
                      "T_F, T_B), with the model parameters of every cell. An existing store "
                      "with the same settings keeps its cells: only missing (x_c, s) cells run.")
    pb.add_argument("db", help="the zarr store (a directory, e.g. envelope.zarr)")
    pb.add_argument("--x-c", type=finite_float, nargs="+", default=None, metavar="CM",
                    help="CG positions [cm] (default: the five configurations', -1.2 to 1.7)")
    pb.add_argument("--s", type=positive_float, nargs="+", default=[0.4, 0.6, 0.8, 1.0, 1.2],
                    help="lag scales (0.4 0.6 0.8 1.0 1.2)")
    pb.add_argument("--T-forward", type=positive_float, nargs="+", default=None,
                    help="forward windows [s] (0.02 0.05 0.08 0.1 0.14 0.18 0.22 0.3)")
    pb.add_argument("--T-back", type=positive_float, nargs="+", default=None,
                    help="backward windows of the SFE masks [s] (0.1 0.15 0.2 0.3)")
    pb.add_argument("--n-traj", type=int_at_least(3), default=1000, help="FRS trajectories")
    pb.add_argument("--nodes", type=int_at_least(11), default=121,
                    help="return-time grid nodes per axis (121, over +-90 deg, +-2000 deg/s)")
    pb.add_argument("--K", type=int_at_least(8), default=180,
                    help="support-function directions, divisible by 4 (180)")
    pb.add_argument("--seed", type=int_at_least(0), default=0, help="base seed (0)")
    add_scheme_arg(pb)
    add_executor_args(pb)
    add_output_args(pb, out=False)
    pb.set_defaults(func=run_build)

    pi = s.add_parser("info", help="axes, ranges and settings of a database")
    pi.add_argument("db")
    add_output_args(pi, out=False)
    pi.set_defaults(func=run_info)

    pq = s.add_parser("query", help="FRS / SFE membership and margin of states",
                      description="Interpolates the database at (x_c, s, T) (no extrapolation: "
                      "outside an axis is an error) and tests states: in FRS(T), the signed "
                      "margin to its boundary in scaled units (theta / 1 rad, q / 10 rad/s), "
                      "and with --T-back the return time and SFE membership.")
    pq.add_argument("db")
    pq.add_argument("--x-c", type=finite_float, required=True, metavar="CM", help="CG [cm]")
    pq.add_argument("--s", type=positive_float, required=True, help="lag scale")
    pq.add_argument("--T-forward", "--T", dest="T", type=positive_float, required=True,
                    help="forward window T_F [s]")
    pq.add_argument("--T-back", type=positive_float, default=None, help="backward window [s]")
    pq.add_argument("--theta", type=finite_float, nargs="+", required=True, metavar="DEG",
                    help="angles [deg]")
    pq.add_argument("--q", type=finite_float, nargs="+", required=True, metavar="DEG_S",
                    help="rates [deg/s] (as many as --theta)")
    add_output_args(pq, out=False)
    pq.set_defaults(func=run_query)

    pst = s.add_parser("study", help="interpolation study of a database",
                       description="Leave-one-out over the CG nodes (against the node and "
                       "against model interpolation) and mid-points in s and T_F: area error "
                       "and Hausdorff distance of interpolated against directly computed sets.")
    pst.add_argument("db")
    add_output_args(pst)
    pst.set_defaults(func=run_study)


def _model(args):
    from sysid.models import DoubleIntegrator

    if args.model == DI:
        return DoubleIntegrator(-1.0, 1.0), True
    return model_from_args(args), False


def run_sfe(args) -> None:
    from reach.envelope import envelope_work, safe_envelope
    from sysid.errors import InputError
    from verification import io
    from verification.plots import envelope_figure

    model, di = _model(args)
    if di and args.actuator is not None:
        raise InputError(f"--actuator does not apply to the {DI}")
    wraps = args.wraps if args.wraps is not None else (0 if di else DEFAULT_WRAPS)
    mem, steps = envelope_work(args.n_traj, args.T_forward, args.dt, args.nodes, wraps)
    check_work(args, f"an SFE of {args.n_traj} trajectories and a {args.nodes}^2 map",
               memory_bytes=mem, steps=steps)
    env = safe_envelope(model, args.T_forward, args.T_back, n_traj=args.n_traj, dt=args.dt,
                        seed=args.seed, scheme=args.scheme, nodes=args.nodes, wraps=wraps)
    name = DI if di else model.name
    out = {"model": name, "actuator": "none" if di else model.actuator, **env.to_dict(),
           "n_traj": args.n_traj, "dt_s": args.dt, "seed": args.seed}
    if di:                                  # states are x1, x2: the degree keys do not apply
        out["units"] = "x1, x2 of the unit double integrator (the _deg keys are x * 180/pi)"
    if args.out is not None:
        out["out"] = str(args.out)
        with io.staged(args.out) as d:
            io.write_json(d / "sfe.json", out)
            io.write_figure(d / "sfe.png", envelope_figure(
                [(f"{name}: SFE(T_F = {args.T_forward:g} s, T_B = {args.T_back:g} s)", env)],
                deg=not di))
    sfe = out["sfe"]
    text = (f"{name}: SFE(T_F = {args.T_forward:g} s, T_B = {args.T_back:g} s) is empty"
            if sfe is None else
            f"{name}: SFE area {sfe['area_rad2_s']:.4g} rad^2/s = "
            f"{100 * out['area_fraction']:.1f} % of FRS(T_F); theta [{sfe['theta_min_deg']:.2f}, "
            f"{sfe['theta_max_deg']:.2f}] deg, q [{sfe['q_min_deg_s']:.1f}, "
            f"{sfe['q_max_deg_s']:.1f}] deg/s; {100 * out['states_returning']:.1f} % of the FRS "
            "end states return within T_B")
    emit(args, out, text)


def run_build(args) -> None:
    import time

    from reach.database import DatabaseConfig, build_database
    from reach.envelope import envelope_work
    from sysid.errors import InputError

    kw = {k: tuple(v) for k, v in (("T_forward", args.T_forward), ("T_back", args.T_back))
          if v is not None}
    if args.K % 4:
        raise InputError(f"--K {args.K} must be divisible by 4 (the axis directions)")
    st = DatabaseConfig(n_traj=args.n_traj, nodes=args.nodes, K=args.K, seed=args.seed,
                    scheme=args.scheme, **kw)
    n_cells = (len(args.x_c) if args.x_c else 5) * len(args.s)
    mem, steps = envelope_work(args.n_traj, max(st.T_forward), st.dt, args.nodes)
    check_work(args, f"{n_cells} cells of {len(st.T_forward)} windows",
               memory_bytes=mem, steps=steps * n_cells * len(st.T_forward))
    t0 = time.perf_counter()
    with executor_from_args(args) as ex:
        res = build_database(args.db, tuple(args.x_c) if args.x_c else None, tuple(args.s),
                             st, ex)
    res["wall_s"] = time.perf_counter() - t0
    res["backend"] = ex.backend
    emit(args, res, f"{res['path']}: {res['cells']} cells ({res['computed']} computed, "
         f"{res['reused']} kept) in {res['wall_s']:.1f} s; support polygons at most "
         f"{100 * res['support_excess_max']:+.1f} % over the FRS hulls")


def run_info(args) -> None:
    from reach.database import Envelope

    info = Envelope(args.db, allow_damaged=True).info()
    damaged = ", ".join(f"(x_c={c['x_c_cm']:g}, s={c['s']:g})" for c in info["damaged_cells"])
    emit(args, info, f"{info['path']}: x_c {info['x_c_cm']} cm, s {info['s']}, T_F "
         f"{info['T_F_s']} s, K = {info['K']} (support polygons at most "
         f"{100 * info['support_excess_max']:+.1f} % over the hulls), grid {info['grid_nodes']}"
         + (f"; DAMAGED cells {damaged}: rerun the build" if damaged else ""))


def run_query(args) -> None:
    import numpy as np

    from reach.database import Envelope
    from sysid.errors import InputError

    if len(args.theta) != len(args.q):
        raise InputError(f"--theta has {len(args.theta)} values and --q {len(args.q)}: give "
                         "one rate per angle")
    env = Envelope(args.db)
    th, q = np.radians(args.theta), np.radians(args.q)
    at = {"x_c": args.x_c, "s": args.s, "T": args.T}
    out = {"x_c_cm": args.x_c, "s": args.s, "T_s": args.T,
           "in_frs": env.contains(th, q, **at).tolist(),
           "margin_scaled": env.margin(th, q, **at).tolist()}
    if args.T_back is not None:
        t = env.return_time(th, q, x_c=args.x_c, s=args.s)
        out["T_back_s"] = args.T_back
        out["return_time_s"] = [None if not np.isfinite(v) else float(v) for v in t]
        out["in_sfe"] = (np.asarray(out["in_frs"]) & (t <= args.T_back)).tolist()
    key = "in_sfe" if args.T_back is not None else "in_frs"
    emit(args, out, f"{sum(out[key])} of {len(th)} states in the "
         f"{'SFE' if args.T_back is not None else 'FRS'}")


def run_study(args) -> None:
    from reach.database import Envelope
    from reach.interpolation import interpolation_study, summarize_interpolation
    from verification import io
    from verification.plots import interpolation_figure

    env = Envelope(args.db)
    rows = interpolation_study(env, progress=lambda it: progress(it, args, desc="checks"))
    summary = summarize_interpolation(rows)
    out = {"db": args.db, "summary": summary, "by_window": _by_window(rows)}
    if args.out is not None:
        out["out"] = str(args.out)
        with io.staged(args.out) as d:
            io.write_json(d / "interpolation.json", out)
            io.write_csv(d / "interpolation.csv", rows)
            io.write_csv(d / "interpolation_summary.csv", summary)
            io.write_figure(d / "interpolation.png", interpolation_figure(rows))
    emit(args, out, "; ".join(f"{r['check']}: median {r['median_area_error_pct']:.2f} %, max "
                              f"{r['max_area_error_pct']:.2f} %" for r in summary))


def _by_window(rows: list[dict]) -> list[dict]:
    """Largest area error per check and window."""
    out: dict = {}
    for r in rows:
        key = (r["check"], round(r["T_F_s"], 6))
        out[key] = max(out.get(key, 0.0), r["area_error_pct"])
    return [{"check": c, "T_F_s": T, "max_area_error_pct": e} for (c, T), e in out.items()]
