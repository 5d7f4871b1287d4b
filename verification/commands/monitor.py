"""`sfe monitor`: a flight against its safe flight envelope, sample by sample
(:mod:`verification.monitor`)."""

from __future__ import annotations

from verification.cli_common import (
    add_model_args,
    add_output_args,
    emit,
    int_at_least,
    positive_float,
)


def register(sub) -> None:
    p = sub.add_parser("monitor", help="a flight against its safe flight envelope",
                       description="At every sample of a flight log: the exact minimum return "
                       "time t*, whether the state lies in SFE(T_F, T_B), the margin T_B - t*; "
                       "the time outside, the excursions and a timeline figure "
                       "(docs/protection.md).")
    p.add_argument("log", metavar="LOG", help="flight log (.csv or Betaflight blackbox)")
    add_model_args(p)
    p.add_argument("--T-back", type=positive_float, default=0.3, help="T_B [s] (0.3)")
    p.add_argument("--T-forward", type=positive_float, default=0.1, help="T_F [s] (0.1)")
    p.add_argument("--n-traj", type=int_at_least(3), default=1000,
                   help="trajectories of the FRS(T_F) (1000)")
    add_output_args(p)
    p.set_defaults(func=run)


def run(args) -> None:
    from sysid.files import check_output_target
    from sysid.logs import read_log
    from verification.cli_common import model_from_args
    from verification.monitor import MonitorConfig, monitor_log
    from verification.monitor_report import monitor_text

    if args.out is not None:
        check_output_target(args.out)
    cfg = MonitorConfig(T_forward=args.T_forward, T_back=args.T_back, n_traj=args.n_traj)
    mon = monitor_log(read_log(args.log), model_from_args(args), cfg)
    out = dict(mon.summary)
    if args.out is not None:
        _write(args.out, mon)
        out["out"] = str(args.out)
    emit(args, out, monitor_text(out))


def _write(out_dir, mon) -> None:
    from verification import io
    from verification.monitor_report import timeline_figure

    with io.staged(out_dir) as d:
        io.write_npz(d / "monitor.npz", t=mon.t, theta=mon.theta, q=mon.q, a=mon.a,
                     t_star=mon.t_star, in_sfe=mon.in_sfe, params=io.dumps(mon.summary))
        io.write_json(d / "monitor.json", mon.summary)
        io.write_csv(d / "excursions.csv", mon.summary["excursions"])
        io.write_figure(d / "timeline.png", timeline_figure(mon))
