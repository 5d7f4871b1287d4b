"""`sfe sysid synth`: write a synthetic log of a pitch model (open-loop excitation, or
full-stick manoeuvres through a rate-mode PID loop), as CSV or Betaflight blackbox."""

from __future__ import annotations

from pathlib import Path

from verification.cli_common import (
    InputError,
    add_output_args,
    check_work,
    emit,
    int_at_least,
    nonneg_float,
    positive_float,
    unit_fraction,
)

__all__ = ["register_synth", "run_synth"]


def register_synth(sub) -> None:
    """Add the ``synth`` subcommand to the ``sfe sysid`` subparsers ``sub``."""
    ps = sub.add_parser("synth", help="write a synthetic log of a pitch model",
                      description="Simulate open-loop excitation (doublets, multisine, throttle "
                      "pulses) with sensor noise and rotor lags; write a CSV or blackbox log.")
    ps.add_argument("--model", required=True, help="model name or model .toml path")
    ps.add_argument("--actuator", choices=("default", "updated", "none"), default=None,
                    help="rotor lag set (default: the model file's tau_s, else default)")
    ps.add_argument("--duration", type=positive_float, default=None,
                    help="flight duration [s] (default 30; not with --manoeuvres)")
    ps.add_argument("--manoeuvres", type=int_at_least(1), default=None, metavar="N",
                    help="fly N full-stick manoeuvres (pitch up and down in turn) through a "
                    "rate-mode PID loop with a 2000 deg/s setpoint instead of the open-loop "
                    "excitation; the log holds the pitch stick and the attitude")
    ps.add_argument("--free-flight", type=nonneg_float, default=None, metavar="S",
                    help="with --manoeuvres: S seconds of partial-stick free flight before "
                    "the first manoeuvre (identification data outside the manoeuvres; 0)")
    ps.add_argument("--seed", type=int_at_least(0), default=0, help="random seed (default 0)")
    ps.add_argument("--out", required=True, help="output file (.csv or .bfl)")
    ps.add_argument("--format", choices=("csv", "blackbox"), default=None,
                    help="log format (default: from the extension of --out)")
    ps.add_argument("--ground", choices=("stand", "idle"), default="stand",
                    help="before the flight: on a stand at hover trim (default), or on the "
                    "ground at idle with a take-off ramp")
    ps.add_argument("--landing", type=nonneg_float, default=0.0,
                    help="landing transient after the flight [s] (default 0 = none)")
    ps.add_argument("--no-speeds", action="store_true",
                    help="blackbox only: log motor commands without eRPM telemetry")
    ps.add_argument("--corrupt", type=unit_fraction, default=0.0,
                    help="blackbox only: fraction of corrupt frames (default 0)")
    ps.add_argument("--gyro-noise", type=nonneg_float, default=None,
                    help="gyro noise std [deg/s] (default 0.3)")
    ps.add_argument("--rotor-noise", type=nonneg_float, default=None,
                    help="rotor speed noise std [eRPM] (default 10)")
    ps.add_argument("--disturbance", type=nonneg_float, default=None,
                    help="disturbance moment std [N m]: white, per 1 ms step (default 0.005; "
                    "0.002 with --manoeuvres), or the stationary std with --disturbance-hz")
    ps.add_argument("--disturbance-hz", type=nonneg_float, default=None, metavar="F",
                    help="with --manoeuvres: a coloured (Ornstein-Uhlenbeck) disturbance of "
                    "bandwidth F [Hz] that the rate loop rejects, as propwash (default: white)")
    add_output_args(ps, out=False)
    ps.set_defaults(func=run_synth)


def run_synth(args) -> None:
    from dataclasses import replace

    from reach.synthetic_log import SynthConfig, synth_truth, write_synth
    from sysid.files import check_output_target
    from sysid.models import load_model

    fmt = args.format or ("blackbox" if Path(args.out).suffix.lower() in (".bfl", ".bbl")
                          else "csv")
    if fmt == "csv" and (args.no_speeds or args.corrupt):
        raise InputError("--no-speeds and --corrupt apply to blackbox logs only (--format "
                         "blackbox or an --out ending in .bfl)")
    check_output_target(args.out)
    model = load_model(args.model, args.actuator)
    if args.manoeuvres is not None:
        from reach.synthetic_log import ManoeuvreConfig

        if args.duration is not None or args.ground != "stand" or args.landing:
            raise InputError("--duration, --ground idle and --landing do not apply to "
                             "--manoeuvres (the flight starts on a stand and ends in flight)")
        cfg = ManoeuvreConfig(n=args.manoeuvres, free_s=args.free_flight or 0.0,
                              disturbance_hz=args.disturbance_hz or 0.0)
    else:
        if args.free_flight is not None or args.disturbance_hz is not None:
            raise InputError("--free-flight and --disturbance-hz apply to --manoeuvres")
        cfg = SynthConfig(duration_s=args.duration or 30.0, ground=args.ground,
                          landing_s=args.landing)
    for opt, fld in (("gyro_noise", "gyro_noise_deg_s"), ("rotor_noise", "rotor_noise_eRPM"),
                     ("disturbance", "disturbance_Nm")):
        if getattr(args, opt) is not None:
            cfg = replace(cfg, **{fld: getattr(args, opt)})
    n = cfg.n_samples
    # simulation histories, measurements and the text of the file: about 60 numbers a sample
    check_work(args, f"a synthetic log of {n:.3g} samples", memory_bytes=n * 60 * 8, steps=n)
    path = write_synth(args.out, model, args.seed, cfg, fmt=fmt, speeds=not args.no_speeds,
                       corrupt_frac=args.corrupt)
    out = {"out": str(path), "format": fmt, "n_samples": int(n),
           "duration_s": (n - 1) * cfg.dt, "rate_hz": 1.0 / cfg.dt, "seed": args.seed,
           "truth": synth_truth(model), "model": model.name, "actuator": model.actuator,
           "ground": args.ground, "landing_s": args.landing, "speeds": not args.no_speeds,
           "corrupt_frac": args.corrupt, "manoeuvres": args.manoeuvres}
    emit(args, out, f"wrote {path}: {out['n_samples']} samples, {out['duration_s']:.1f} s "
         f"({model.name}, actuator {model.actuator}, seed {args.seed})")
