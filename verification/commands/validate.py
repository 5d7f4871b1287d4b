"""`sfe validate`: the predicted envelope against the full-stick manoeuvres of a flight log
(science §8, thesis Chapter IX).

The science lives in :mod:`sysid.manoeuvres` (detection) and :mod:`verification.validation`
(prediction and metrics); this module parses options, checks the size of the work once the
manoeuvres are known (before any set is simulated) and writes the outputs atomically.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

from verification.cli_common import (
    InputError,
    add_output_args,
    check_work,
    emit,
    int_at_least,
    positive_float,
    progress,
)
from verification.commands.frs import add_scheme_arg

#: the parts of the fit's summary that `sfe validate --fit` reports
FIT_KEYS = ("coefficients", "std", "structure", "r2", "nrmse", "metrics_on", "tau_s",
            "tau_note", "inertia_convention", "units", "samples", "held_out_s", "method",
            "method_reason", "structure_reason", "estimators")


def _fraction_open(text: str) -> float:
    v = positive_float(text)
    if not v < 1:
        raise argparse.ArgumentTypeError(f"{text} must lie in (0, 1)")
    return v


def _windows(text: str) -> tuple[float, ...]:
    try:
        vals = tuple(positive_float(x) for x in text.split(","))
    except argparse.ArgumentTypeError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a comma-separated list of windows "
                                         "> 0 s") from None
    return vals


def register(sub) -> None:
    from verification.commands.sysid import _add_log_args

    p = sub.add_parser(
        "validate", help="compare the predicted envelope with a log's full-stick manoeuvres",
        description="Detect full-stick pitch manoeuvres in a flight log, predict the FRS of a "
        "model (or of the model identified from the log, --fit) from hover with the measured "
        "rotor range and from each manoeuvre's measured initial state, and report the thesis' "
        "validation errors, containment and tightness.")
    _add_log_args(p)
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--model", help="model name or model .toml path (units of the log's rotor "
                     "signals)")
    src.add_argument("--fit", action="store_true",
                     help="identify the model from the log first (the sysid fit options apply)")
    p.add_argument("--actuator", choices=("default", "updated", "none"), default=None,
                   help="with --model: rotor lag set (default: the file's tau_s, else default)")
    p.add_argument("--name", default=None, help="with --fit: model name (default: log stem)")
    p.add_argument("--holdout", choices=("auto", "all", "each"), default="auto",
                   help="with --fit: hold all manoeuvres out of one fit (all), fit one model "
                   "per manoeuvre with only it held out (each: leave one out), or all and, "
                   "when the flight without its manoeuvres identifies no model, each (auto)")
    g = p.add_argument_group("manoeuvre detection")
    g.add_argument("--full-stick", type=_fraction_open, default=0.9,
                   help="stick deflection that counts as full, fraction of its range (0.9)")
    g.add_argument("--min-hold", type=positive_float, default=0.05,
                   help="shortest full-stick hold [s] (0.05)")
    g.add_argument("--start-stick", type=_fraction_open, default=0.05,
                   help="deflection where the stick's move begins, fraction (0.05)")
    g.add_argument("--max-rise", type=positive_float, default=0.5,
                   help="longest stick travel looked back from full deflection [s] (0.5)")
    g.add_argument("--max-start-rate", type=positive_float, default=100.0,
                   help="reject manoeuvres starting faster than this [deg/s] (100)")
    g.add_argument("--max-start-angle", type=positive_float, default=30.0,
                   help="reject manoeuvres starting beyond this angle, when the attitude is "
                   "logged [deg] (30)")
    g.add_argument("--steady-frac", type=_fraction_open, default=0.1,
                   help="the rate stopped growing when the acceleration falls below this "
                   "fraction of its peak (0.1)")
    p.add_argument("--brs", action="store_true",
                   help="also validate the backward reachable set: follow each manoeuvre back "
                   "to the safe box and compare the measured time with the exact minimum time "
                   "at every sample (docs/validation.md)")
    p.add_argument("--brs-box", type=_box, default=(20.0, 20.0), metavar="DEG,DEG_S",
                   help="with --brs: the box around level that ends a recovery (20,20; 5,1 is "
                   "the study's safe box)")
    v = p.add_argument_group("prediction")
    v.add_argument("--windows", type=_windows, default=None,
                   help="windows T [s], comma separated (default the thesis' "
                   "0.04,0.08,0.1,0.14,0.18,0.2)")
    v.add_argument("--n-traj", type=int_at_least(3), default=1000,
                   help="trajectories per predicted set (1000)")
    v.add_argument("--dt", type=positive_float, default=0.001, help="simulation step [s]")
    add_scheme_arg(v)
    v.add_argument("--seed", type=int_at_least(0), default=0, help="sampler seed (0)")
    v.add_argument("--tol-deg", type=positive_float, default=0.5,
                   help="containment tolerance in angle [deg] (0.5)")
    v.add_argument("--tol-deg-s", type=positive_float, default=10.0,
                   help="containment tolerance in rate [deg/s] (10)")
    add_output_args(p)
    p.set_defaults(func=run)


def _text(summary: dict) -> str:
    if summary["n_manoeuvres"] == 0:
        return f"0 manoeuvres: {summary['reason']}"
    parts = [f"{summary['n_manoeuvres']} manoeuvres ({summary['n_up']} up, "
             f"{summary['n_down']} down; {len(summary['rejected'])} rejected)"]
    for name, s in summary["predictions"].items():
        parts.append(f"{name}: containment {100 * s['containment']:.1f} % (largest violation "
                     f"{s['max_violation_deg']:.2f} deg, {s['max_violation_deg_s']:.1f} deg/s)")
    a = summary.get("authority", {})
    if a.get("n_events"):
        from sysid.authority import authority_text

        parts.append(authority_text(a))
    text = "; ".join(parts)
    if "brs" in summary:
        from verification.brs_validation_report import brs_text

        text += "\n" + brs_text(summary["brs"])
    return text


def _authority(log, model, detection, config) -> dict:
    """The model's full-stick authority on the validated manoeuvres (sysid.authority)."""
    from sysid.authority import authority_check
    from sysid.errors import LogError
    from sysid.preprocess import prepare

    try:
        prep = prepare(log, config)
    except LogError as exc:
        return {"error": f"not checked: {exc}"}
    events = [(m.t_start, m.direction, m.t_full) for m in detection.manoeuvres]
    return authority_check(prep, model, events, detection.config.window_s)


def run(args) -> None:
    from reach.frs import BYTES_PER_SIGN
    from reach.simulate import simulation_work, step_count
    from sysid.axis_view import axis_view, view_model
    from sysid.files import check_output_target
    from sysid.manoeuvres import detect_manoeuvres
    from verification.commands.sysid import _prep_config, _read
    from verification.validation import rotor_state_log, validate

    if args.fit and args.actuator is not None:
        raise InputError("--actuator applies to --model; with --fit the lag comes from the log")
    if args.out is not None:
        check_output_target(args.out)
    cfg, det_cfg = _configs(args)
    k = step_count(cfg.horizon_s, cfg.dt)
    # one set with its histories per manoeuvre and prediction, and its signs
    mem, steps = simulation_work(args.n_traj, k, history=True)
    mem += args.n_traj * k * BYTES_PER_SIGN
    check_work(args, f"one predicted set of {args.n_traj} trajectories x {k:.3g} steps",
               memory_bytes=mem, steps=steps)
    log = _read(args, view=False)
    model, models, fit_summary = _model_of(args, log, det_cfg)
    # the axis's view: its rate, stick and differential in the pitch slots
    view, vmodel = axis_view(log, model.axis), view_model(model)
    vmodels = None if models is None else [view_model(m) for m in models]
    rotor_log = rotor_state_log(view, vmodel)
    detection = detect_manoeuvres(rotor_log, det_cfg)
    if args.brs and not detection.manoeuvres:
        from sysid.errors import LogError

        raise LogError(f"{log.source}: no manoeuvres to follow back to level for --brs: "
                       f"{detection.reason}")
    n_sets = 2 * len(detection.manoeuvres)
    check_work(args, f"{n_sets} predicted sets of {args.n_traj} trajectories x {k:.3g} steps",
               memory_bytes=mem, steps=n_sets * steps)
    val = validate(vmodel, detection, cfg, progress=lambda it: progress(it, args,
                                                                        desc="manoeuvres"),
                   models=vmodels)
    out = dict(val.summary)
    out["log"] = {"source": log.source, "input": log.input, "duration_s": log.duration_s}
    out["axis"] = model.axis
    out["authority"] = _authority(view, vmodel, detection, _prep_config(args))
    if fit_summary is not None:
        out["fit"] = fit_summary
    brs = _brs(vmodel, rotor_log, detection, args.brs_box) if args.brs else None
    if brs is not None:
        out["brs"] = brs.summary
    if args.out is not None:
        out["out"] = str(args.out)
        _write(args.out, out, val, cfg, model, fit_summary, brs)
    emit(args, out, _text(out))


def _brs(model, rotor_log, detection, box_deg: tuple[float, float]):
    """The BRS check of the manoeuvres' recoveries (verification.brs_validation)."""
    from verification.brs_validation import check_recoveries
    from verification.recoveries import RecoveryConfig, follow_recoveries

    box = (math.radians(box_deg[0]), math.radians(box_deg[1]))
    return check_recoveries(model, follow_recoveries(rotor_log, detection,
                                                     RecoveryConfig(box=box)))


def _box(text: str) -> tuple[float, float]:
    """``--brs-box DEG,DEG_S``: two numbers > 0."""
    try:
        a, b = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not DEG,DEG_S") from None
    if not (math.isfinite(a) and math.isfinite(b) and a > 0 and b > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: both half-widths must be > 0")
    return a, b


def _configs(args):
    """The validation and detection configs of the options."""
    from sysid.manoeuvres import DetectConfig
    from verification.validation import THESIS_WINDOWS, ValidationConfig

    cfg = ValidationConfig(windows_s=args.windows or THESIS_WINDOWS, n_traj=args.n_traj,
                           dt=args.dt, scheme=args.scheme, seed=args.seed, tol_deg=args.tol_deg,
                           tol_deg_s=args.tol_deg_s)
    if args.start_stick >= args.full_stick:
        raise InputError(f"--start-stick {args.start_stick:g} must be below --full-stick "
                         f"{args.full_stick:g}")
    det_cfg = DetectConfig(full_frac=args.full_stick, min_hold_s=args.min_hold,
                           start_frac=args.start_stick, max_rise_s=args.max_rise,
                           window_s=cfg.horizon_s, steady_frac=args.steady_frac,
                           max_start_rate_deg_s=args.max_start_rate,
                           max_start_angle_deg=args.max_start_angle,
                           bias_window_s=args.bias_window)
    return cfg, det_cfg


def _model_of(args, log, det_cfg):
    """The model to validate (``--model``, or fitted with ``--fit`` with the manoeuvres held
    out), the held-out models per manoeuvre (or None) and the fit's summary (or None)."""
    from sysid.models import load_model
    from verification.commands.sysid import _prep_config

    if not args.fit:
        if args.holdout != "auto":
            raise InputError("--holdout applies to --fit")
        return load_model(args.model, args.actuator, args.axis), None, None
    from verification.holdout import held_out_models

    model, models, rep, note = held_out_models(
        log, det_cfg, args.holdout, I_yy=args.inertia, lag=args.lag,
        config=_prep_config(args), name=args.name or Path(args.log).stem,
        method=args.method, structure=args.structure, axis=args.axis)
    fit_summary = {key: rep.summary[key] for key in FIT_KEYS}
    fit_summary["holdout"] = note
    if models is not None:
        fit_summary["models"] = [m.to_toml() for m in models]
    return model, models, fit_summary


def _write(out_dir, out: dict, val, cfg, model, fit_summary, brs=None) -> None:
    """The summary, the fitted model, the tables and the figures, staged into ``out_dir``."""
    from verification import io
    from verification.validation import error_table
    from verification.validation_report import format_table, frs_windows_figure, trace_figure

    with io.staged(out_dir) as d:
        io.write_json(d / "summary.json", out)
        if fit_summary is not None:
            io.write_text(d / f"{io.safe_name(model.name)}.toml", model.to_toml())
        if not val.results:
            return
        if brs is not None and brs.traces:
            from verification.brs_validation_report import brs_figure

            io.write_csv(d / "recoveries.csv", brs.summary["recoveries"])
            io.write_figure(d / "brs.png", brs_figure(brs))
        io.write_csv(d / "manoeuvres.csv", out["manoeuvres"])
        text = []
        for pred in val.tables:
            rows = error_table([r for r in val.results if r.prediction == pred], cfg.windows_s)
            io.write_csv(d / f"errors_{pred}.csv", rows)
            io.write_csv(d / f"errors_{pred}_per_manoeuvre.csv",
                         out["predictions"][pred]["errors"])
            text += [f"prediction {pred}: error = direction x (predicted extreme - "
                     "measured); negative = underestimation", format_table(rows), ""]
            io.write_figure(d / f"traces_{pred}.png", trace_figure(val.results, pred))
            io.write_figure(d / f"frs_{pred}.png", frs_windows_figure(val.results, pred))
        io.write_text(d / "tables.txt", "\n".join(text))
