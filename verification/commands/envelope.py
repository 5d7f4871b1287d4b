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
    add_output_args,
    check_work,
    emit,
    int_at_least,
    positive_float,
)

DI = "double-integrator"


def register(sub) -> None:
    p = sub.add_parser("envelope", help="the safe flight envelope (FRS within reach of hover) "
                       "and the envelope database",
                       description="sfe: SFE(T_F, T_B) = FRS(T_F) intersected with the states "
                       "the exact law returns to hover within T_B. build/query/info/study: the "
                       "envelope database over CG position, lag scale and windows.")
    s = p.add_subparsers(dest="action", metavar="ACTION")
    s.required = True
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
    add_output_args(ps)
    ps.set_defaults(func=run_sfe)


def _model(args):
    from sysid.models import DoubleIntegrator, load_model

    if args.model == DI:
        return DoubleIntegrator(-1.0, 1.0), True
    return load_model(args.model, args.actuator), False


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
                        seed=args.seed, nodes=args.nodes, wraps=wraps)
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
