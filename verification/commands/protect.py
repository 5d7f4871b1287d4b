"""`sfe protect`: the pilot's logged stick replayed in closed loop, with and without the safety
filter (:mod:`verification.replay`)."""

from __future__ import annotations

from verification.cli_common import add_model_args, add_output_args, emit, positive_float


def register(sub) -> None:
    p = sub.add_parser("protect", help="replay a flight with and without the safety filter",
                       description="The log's stick through its rate curve and rate PID, the "
                       "mixer and the model's rotor lags, once unprotected and once through the "
                       "safety filter; the largest t*, the time outside the SFE, the filter's "
                       "interventions and the setpoint change (docs/protection.md).")
    p.add_argument("log", metavar="LOG", help="Betaflight blackbox log with its rate settings")
    add_model_args(p)
    p.add_argument("--T-back", type=positive_float, default=0.3, help="T_B [s] (0.3)")
    p.add_argument("--T-forward", type=positive_float, default=0.1,
                   help="T_F [s] of the SFE's FRS (0.1)")
    p.add_argument("--guard", type=float, default=0.1,
                   help="share of T_back the filter keeps in reserve for its model's mismatch "
                   "with the plant: it keeps the lumped model within (1 - guard) T_back (0.1)")
    p.add_argument("--degrade", metavar="MOTOR:FRACTION@T_S", default=None,
                   help="cut one motor's maximum command to FRACTION from T_S seconds into "
                   "the replay, e.g. 2:0.6@30")
    p.add_argument("--nominal-too", action="store_true",
                   help="with --degrade: replay the nominal drone as well (same run)")
    p.add_argument("--start", type=float, default=None, help="replay from this log time [s]")
    p.add_argument("--end", type=float, default=None, help="replay up to this log time [s]")
    add_output_args(p)
    p.set_defaults(func=run)


def run(args) -> None:
    from sysid.errors import InputError
    from sysid.files import check_output_target
    from sysid.logs import read_log
    from verification.cli_common import model_from_args, progress
    from verification.replay import ReplayConfig, parse_degrade, replay_log
    from verification.replay_report import replay_text

    if args.nominal_too and args.degrade is None:
        raise InputError("--nominal-too needs --degrade: without a fault the replay is the "
                         "nominal drone already")
    if args.out is not None:
        check_output_target(args.out)
    cfg = ReplayConfig(T_back=args.T_back, T_forward=args.T_forward, guard=args.guard,
                       start_s=args.start,
                       end_s=args.end,
                       degrade=None if args.degrade is None else parse_degrade(args.degrade))
    rep = replay_log(read_log(args.log), model_from_args(args), cfg,
                     progress=lambda it: progress(it, args, desc="replay", unit="step"),
                     nominal_too=args.nominal_too)
    out = dict(rep.summary)
    if args.out is not None:
        _write(args.out, rep)
        out["out"] = str(args.out)
    emit(args, out, replay_text(out))


def _write(out_dir, rep) -> None:
    from verification import io
    from verification.replay_report import replay_figure, replay_rows

    arrays = {f"{sc}_{r}_{k}": v for sc, runs in rep.runs.items() for r, a in runs.items()
              for k, v in a.items()}
    with io.staged(out_dir) as d:
        io.write_npz(d / "replay.npz", t=rep.t, params=io.dumps(rep.summary), **arrays)
        io.write_json(d / "replay.json", rep.summary)
        io.write_csv(d / "replay.csv", replay_rows(rep.summary))
        for sc in rep.runs:
            io.write_figure(d / f"replay_{sc}.png", replay_figure(rep, sc))
