"""`sfe sysid`: system identification from flight logs (science §7).

Subcommands: ``synth`` (synthetic log), ``fit`` (flight phases, rotor lag, moment model,
optional model file and report), ``actuator`` (rotor time constants) and ``stepwise``
(structure search). The science lives in :mod:`sysid` (:func:`sysid.identify.fit_log`,
:mod:`reach.synthetic_log`); this module parses options, checks the size of the work up front and
writes the outputs atomically after all computation has succeeded.
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

from verification.cli_common import (
    add_axis_arg,
    add_output_args,
    check_work,
    emit,
    finite_float,
    int_at_least,
    nonneg_float,
    positive_float,
    unit_fraction,
)
from verification.commands.sysid_synth import register_synth

#: bytes per uniform sample that identification holds (about 20 channels, a few copies each)
BYTES_PER_SAMPLE = 20 * 8 * 6


def _percentile(text: str) -> float:
    v = nonneg_float(text)
    if not v < 100:
        raise argparse.ArgumentTypeError(f"{text} must be < 100")
    return v


def _window(text: str) -> tuple[float, float] | None:
    if text.lower() == "none":
        return None
    try:
        a, b = (float(x) for x in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not START,END in seconds (or none)"
                                         ) from None
    if not (math.isfinite(a) and math.isfinite(b) and 0 <= a < b):
        raise argparse.ArgumentTypeError(f"{text!r}: need 0 <= START < END")
    return a, b


def _add_log_args(p, processing: bool = True, estimator: bool = True) -> None:
    from sysid.models import LAG_CHOICES

    p.add_argument("log", metavar="LOG", help="flight log: .csv (workbench schema) or "
                   "Betaflight blackbox .bbl/.bfl")
    p.add_argument("--format", choices=("csv", "blackbox"), default=None,
                   help="log format (default: from the extension)")
    p.add_argument("--input", choices=("rpm", "motor"), default=None,
                   help="rotor speeds from logged telemetry (rpm: eRPM fields, or debug fields "
                   "in an RPM debug mode) or motor commands as a proxy (motor); default: rpm "
                   "when the log has rotor speeds, else motor")
    p.add_argument("--log-index", type=int_at_least(1), default=1,
                   help="1-based log index within a multi-log blackbox file (default 1)")
    p.add_argument("--rate", type=positive_float, default=500.0,
                   help="resampling rate [Hz] (default 500)")
    add_axis_arg(p, "the axis to identify (roll: the roll rate gyroADC[0], the roll stick "
                 "and Up = w3 + w4 - w1 - w2)")
    if not processing:
        return
    p.add_argument("--lag", choices=LAG_CHOICES, default="identify",
                   help="rotor lag of motor commands without speed telemetry: identify it from "
                   "the gyro (default), a thesis set (science §1.4), or none")
    p.add_argument("--inertia", type=positive_float, default=None,
                   help="pitch inertia I_yy [kg m^2]; without it the model is identified per "
                   "unit inertia (I_yy = 1, labelled inertia_convention = per-unit)")
    p.add_argument("--ixx-minus-izz", type=finite_float, default=0.0,
                   help="I_xx - I_zz [kg m^2] for the gyroscopic term (p r); 0 = off; needs "
                   "--inertia")
    p.add_argument("--cutoff", type=positive_float, default=100.0,
                   help="Butterworth low-pass cut-off [Hz] (4th order, zero phase; default 100)")
    p.add_argument("--bias-window", type=_window, default=(0.0, 0.25),
                   help="stationary window START,END [s] for the gyro bias, or none "
                   "(default 0,0.25)")
    p.add_argument("--excitation-percentile", type=_percentile, default=50.0,
                   help="use airborne samples whose rolling RMS of q' exceeds this percentile "
                   "over the whole airborne flight (default 50)")
    p.add_argument("--min-flight", type=positive_float, default=3.0,
                   help="shortest powered stretch that counts as a flight [s] (default 3)")
    if estimator:
        _add_estimator_args(p)
    p.add_argument("--validation-fraction", type=unit_fraction, default=0.3,
                   help="share of the excited samples kept for validation, in 10 s blocks "
                   "(default 0.3; 0 = none)")


def _add_estimator_args(p) -> None:
    from sysid.choices import METHODS, STRUCTURE_CHOICES

    p.add_argument("--method", choices=METHODS, default="auto",
                   help="estimator of the moment model: auto (iv when the log has a pitch "
                   "stick and the instruments are strong, else ols), ols (equation error, "
                   "biased in closed loop), iv (two-stage least squares with the stick as "
                   "instrument), oe (output error of the rate)")
    p.add_argument("--structure", choices=STRUCTURE_CHOICES, default="auto",
                   help="moment structure of the model: linear (M0 + M1 Uq+ + M2 Uq-), thrust "
                   "(M0 + kF (w2^2 + w4^2) - kA (w1^2 + w3^2)), or auto (thrust for motor "
                   "commands, linear for measured rotor speeds)")


def register(sub) -> None:
    from verification.cli_common import Parser

    p = sub.add_parser("sysid", help="system identification from flight logs",
                       description="Identify the pitching-moment model and rotor lags from "
                       "flight logs (science §7).")
    s = p.add_subparsers(dest="sysid_command", metavar="SUBCOMMAND", parser_class=Parser)
    s.required = True

    register_synth(s)

    pf = s.add_parser("fit", help="identify the pitching-moment model of a flight log",
                      description="Find the flights and excited samples, identify the rotor "
                      "lag, fit M_y = M0 + M1 Uq_plus + M2 Uq_minus (and the rotor-thrust form); "
                      "print coefficients, std and metrics; optionally write a model file and "
                      "a report.")
    _add_log_args(pf)
    pf.add_argument("--model-out", default=None, help="write the identified model TOML here")
    pf.add_argument("--name", default=None, help="model name in the file (default: log stem)")
    pf.add_argument("--report", default=None, metavar="DIR",
                    help="write report.md, summary.json and PNG figures into DIR")
    pf.add_argument("--covariance", choices=("hac", "ols"), default="hac",
                    help="covariance reported as std and written to the model: hac = "
                    "Newey-West (robust to correlated residuals, default), ols = the science §7 "
                    "formula")
    add_output_args(pf, out=False)
    pf.set_defaults(func=run_fit)

    pa = s.add_parser("actuator", help="rotor time constants tau y' + y = u per motor",
                      description="Fit a first-order lag per motor from commands and speeds: "
                      "output error with an affine gain from command to speed units (default), "
                      "or the thesis' regression of the filtered y' on u - y.")
    _add_log_args(pa, processing=False)
    pa.add_argument("--method", choices=("output-error", "derivative"), default="output-error",
                    help="output-error (default; unbiased by speed noise, any units) or "
                    "derivative (the thesis; equal units)")
    pa.add_argument("--cutoff-rad-s", type=positive_float, default=10.0,
                    help="derivative method: low-pass cut-off [rad/s] (default 10, as the "
                    "thesis)")
    add_output_args(pa, out=False)
    pa.set_defaults(func=run_actuator)

    pw = s.add_parser("stepwise", help="stepwise regression over polynomial terms",
                      description="Forward/backward stepwise regression of M_y over monomials "
                      "of Uq_plus, Uq_minus, q, the collective W and the rotor-thrust input "
                      "Uq2 up to 4th order.")
    _add_log_args(pw, estimator=False)
    pw.add_argument("--max-order", type=int_at_least(1), default=4,
                    help="highest total degree (default 4)")
    pw.add_argument("--max-terms", type=int_at_least(1), default=15,
                    help="stop at this many terms (default 15)")
    add_output_args(pw, out=False)
    pw.set_defaults(func=run_stepwise)


# --- helpers --------------------------------------------------------------------------------
def _read(args, view: bool = True):
    """Read the log and refuse a resampling that would not fit, before any of it is done;
    ``view``: the log as seen along ``--axis`` (:func:`sysid.axis_view.axis_view`)."""
    from sysid.axis_view import axis_view
    from sysid.logs import read_log
    from sysid.preprocess import resample_size

    log = read_log(args.log, args.format, args.input, args.log_index)
    view_log = axis_view(log, args.axis)
    log = view_log if view else log
    size = resample_size(log.t[0], log.t[-1], args.rate)
    check_work(args, f"resampling {log.duration_s:.4g} s at {args.rate:g} Hz ({size:.3g} "
               "samples)", memory_bytes=size * BYTES_PER_SAMPLE, steps=size)
    return log


def _prep_config(args):
    from sysid.phases import PhaseConfig
    from sysid.preprocess import PrepConfig

    phases = PhaseConfig(excitation_percentile=args.excitation_percentile,
                         min_flight_s=args.min_flight,
                         validation_fraction=args.validation_fraction)
    return PrepConfig(I_yy=args.inertia, rate_hz=args.rate, bias_window_s=args.bias_window,
                      cutoff_hz=args.cutoff, ixx_minus_izz=args.ixx_minus_izz, phases=phases)


# --- fit ------------------------------------------------------------------------------------
def run_fit(args) -> None:
    from sysid.errors import ModelError
    from sysid.export import model_toml, with_roll_table
    from sysid.files import check_output_target
    from sysid.identify import fit_log
    from verification import io

    base = None
    if args.model_out is not None:
        check_output_target(args.model_out)
        base = _pitch_file(args) if args.axis != "pitch" else None
    log = _read(args, view=False)
    model, rep = fit_log(log, args.inertia, lag=args.lag, config=_prep_config(args),
                         covariance=args.covariance,
                         name=args.name or Path(args.log).stem, method=args.method,
                         structure=args.structure, axis=args.axis)
    out = dict(rep.summary)
    if model is None:
        out["warnings"] = [f"no usable model: {rep.model_error}"]
        sys.stderr.write(f"warning: no usable model: {rep.model_error}\n")
    if args.model_out is not None and model is None:
        raise ModelError(rep.model_error or "the fit gives no valid model")
    model_text = None
    if model is not None and args.model_out is not None:
        prov = {"log": out["log"]["source"], "input": out["input"],
                "units": ", ".join(f"{k} in {out['units'][k]}" for k in out["coefficients"])
                         + "; hover and limits in the rotor units",
                "structure": out["structure_reason"],
                "estimator": out["method_reason"],
                "I_yy": (f"{out['I_yy']} kg m^2 (given)" if out["inertia_convention"] == "given"
                         else "1 by convention: per unit inertia, the coefficients are M_y / I_yy"),
                "covariance": out["std_method"],
                "samples": f"{out['samples']['used']} used of {out['samples']['airborne']} "
                           f"airborne at {out['samples']['rate_hz']:g} Hz",
                "metrics": f"{out['metrics_on']} R2 = {out['r2']:.4f}, R2_adj = "
                           f"{out['r2_adj']:.4f}, NRMSE = {out['nrmse']:.4f}",
                "hover": "trim solves M_y(Uq) = 0 at the median collective of the data",
                "tau_s": out["tau_note"]}
        if base is not None:
            _check_convention(base, out, args.model_out)
            prov["I_xx"] = prov.pop("I_yy").replace("M_y / I_yy", "L / I_xx")
        model_text = (model_toml(model, prov, out["inertia_convention"]) if base is None
                      else with_roll_table(base, model, prov))
        out["model_out"] = str(args.model_out)
    if args.report is not None:
        from sysid.report import report_files

        files = report_files(rep)
        out["report"] = str(args.report)
        with io.staged(args.report) as d:
            for name, data in files.items():
                io.write_bytes(d / name, data)
            io.write_json(d / "summary.json", out)
            if model_text is not None:   # inside the stage: a failed write keeps both unchanged
                io.write_text(Path(args.model_out), model_text)
    elif model_text is not None:
        io.write_text(Path(args.model_out), model_text)
    c, sd, u = out["coefficients"], out["std"], out["units"]
    lag = out["lag"]
    text = (f"{out['samples']['used']} of {out['samples']['airborne']} airborne samples used "
            f"for the excitation segments; the {out['method']} fit: {out['n_samples']} samples, "
            f"validation on {out['n_validation']} ({out['validation_kind']}); "
            + "; ".join(f"{k} = {v:.4g} +- {sd[k]:.2g} {u[k]}" for k, v in c.items())
            + f" ({out['structure']} structure); "
            f"{out['metrics_on']} R2 = {out['r2']:.3f}, NRMSE = {out['nrmse']:.3f}"
            + (f"; tau = {lag['tau_s']:.4f} s [{lag['interval_s'][0]:.4f}, "
               f"{lag['interval_s'][1]:.4f}]" if lag else "")
            + f"; rotor speeds: {out['log'].get('rotor_source') or out['input']}"
            + f"; estimator {out['method_reason']}" + _authority_text(out))
    emit(args, out, text)


def _pitch_file(args) -> str:
    """The text of the pitch model file that ``--model-out`` names, for a roll fit to add its
    ``[roll]`` table to (a roll axis needs the pitch model's file; ModelError without it)."""
    from sysid.errors import ModelError
    from sysid.models import load_model

    path = Path(args.model_out)
    if not path.is_file():
        raise ModelError(f"{path}: --axis {args.axis} adds a [{args.axis}] table to a pitch "
                         "model file; fit the pitch axis into it first")
    load_model(path)
    return path.read_text()


def _check_convention(base: str, out: dict, path: str) -> None:
    """Refuse a roll table whose inertia convention differs from the pitch file's."""
    import tomllib

    from sysid.errors import ModelError

    theirs = tomllib.loads(base).get("inertia_convention", "given")
    if theirs != out["inertia_convention"]:
        raise ModelError(f"{path}: the pitch model is {theirs} inertia and this roll fit is "
                         f"{out['inertia_convention']} (give --inertia to both or to neither)")


def _authority_text(out: dict) -> str:
    """The chosen estimator's full-stick authority, one clause (empty without events)."""
    a = out["estimators"].get(out["method"], {}).get("authority")
    if not a or not a["n_events"]:
        return ""
    from sysid.authority import authority_text

    held = "held out of the fit" if a["held_out"] else "not held out"
    return (f"; full-stick authority over {a['n_events']} events ({held}): "
            + authority_text(a))


# --- actuator ---------------------------------------------------------------------------------
def run_actuator(args) -> None:
    from sysid.actuator_fit import fit_actuators

    log = _read(args)
    act = fit_actuators(log, rate_hz=args.rate, cutoff_rad_s=args.cutoff_rad_s,
                        method=args.method)
    out = {"tau_s": act.tau_s.tolist(), "std_s": act.std_s.tolist(), "method": act.method,
           "gain": act.gain.tolist(),
           "r2": [d["r2"] for d in act.sim], "nrmse": [d["nrmse"] for d in act.sim],
           "n_samples": act.sim[0]["n"],
           "metrics_on": "lag simulated from the commands vs measured speeds",
           "input": log.input}
    emit(args, out, "tau_s (motors 1-4) = " + ", ".join(f"{t:.4f}" for t in act.tau_s)
         + "; R2 = " + ", ".join(f"{r:.3f}" for r in out["r2"]))


# --- stepwise ---------------------------------------------------------------------------------
def run_stepwise(args) -> None:
    from sysid.lag import fit_lag
    from sysid.preprocess import prepare, sample_accounting
    from sysid.stepwise import STEPWISE_VARIABLES, pool_size, stepwise_moment

    pool = pool_size(len(STEPWISE_VARIABLES), args.max_order)
    log = _read(args)
    n_est = math.floor(log.duration_s * args.rate) + 1.0
    check_work(args, f"a stepwise pool of {pool:.3g} terms", memory_bytes=pool * n_est * 8 * 3,
               steps=pool * n_est)
    prep = prepare(log, _prep_config(args))
    if log.input == "motor" and args.lag != "none":
        from sysid.models import load_tau_set

        prep = prep.with_lag(fit_lag(prep).tau_s if args.lag == "identify"
                             else load_tau_set(args.lag))
    res = stepwise_moment(prep, args.max_order, args.max_terms)
    m = res.fit.metrics
    out = {"terms": res.terms, "n_terms": len(res.terms), "stop_reason": res.stop_reason,
           "coefficients": dict(zip(res.fit.names, res.fit.theta.tolist(), strict=True)),
           "r2": m["r2"], "r2_adj": m["r2_adj"], "nrmse": m["nrmse"], "n_samples": m["n"],
           "validation": {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
                          for k, v in res.validation.items()},
           "samples": sample_accounting(prep), "tau_s": prep.tau_s,
           "history": [{"step": a, "term": t, "r2": r} for a, t, r in res.history],
           "note": "regressors are scaled by their largest magnitude in the training data"}
    emit(args, out, f"{len(res.terms)} terms ({res.stop_reason}): " + ", ".join(res.terms)
         + f"; R2 = {m['r2']:.4f}")
