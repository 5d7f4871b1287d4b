"""`sfe sysid`: system identification from flight logs (SPEC §7).

Subcommands: ``synth`` (synthetic CSV log), ``fit`` (OLS pitching-moment model, optional model
file and report), ``actuator`` (rotor time constants) and ``stepwise`` (structure search).
Every output file is written atomically after all computation has succeeded, so a bad log
leaves no partial output.
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np

from verification.cli_common import (
    InputError,
    add_output_args,
    emit,
    int_at_least,
    nonneg_float,
    positive_float,
)

DEFAULT_I_YY = 0.000916   # thesis neutral configuration [kg m^2]


def _fraction(text: str) -> float:
    import argparse

    v = nonneg_float(text)
    if not v < 1:
        raise argparse.ArgumentTypeError(f"{text} must be < 1")
    return v


def _window(text: str) -> tuple[float, float] | None:
    import argparse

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


def _add_log_args(p, inertia: bool = True) -> None:
    p.add_argument("log", metavar="LOG", help="flight log: .csv (workbench schema) or "
                   "Betaflight blackbox .bbl/.bfl")
    p.add_argument("--format", choices=("csv", "blackbox"), default=None,
                   help="log format (default: from the extension)")
    p.add_argument("--input", choices=("rpm", "motor"), default=None,
                   help="rotor speeds from eRPM telemetry (rpm) or motor commands as a proxy "
                   "(motor); default: rpm when the log has eRPM, else motor")
    p.add_argument("--log-index", type=int_at_least(1), default=1,
                   help="1-based log index within a multi-log blackbox file (default 1)")
    p.add_argument("--proxy-lag", choices=("default", "updated", "none"), default="default",
                   help="with --input motor: pass the motor commands through this rotor lag set "
                   "(SPEC 1.4) as the rotor-speed proxy (default: default; none = raw commands)")
    p.add_argument("--rate", type=positive_float, default=500.0,
                   help="resampling rate [Hz] (default 500)")
    if inertia:
        p.add_argument("--inertia", type=positive_float, default=None,
                       help=f"pitch inertia I_yy [kg m^2] (default {DEFAULT_I_YY}, the thesis' "
                       "neutral configuration)")
        p.add_argument("--ixx-minus-izz", type=float, default=0.0,
                       help="I_xx - I_zz [kg m^2] for the gyroscopic term (p r); 0 = off")
        p.add_argument("--cutoff", type=positive_float, default=100.0,
                       help="Butterworth low-pass cut-off [Hz] (4th order, zero phase; "
                       "default 100)")
        p.add_argument("--bias-window", type=_window, default=(0.0, 0.25),
                       help="stationary window START,END [s] for the gyro bias, or none "
                       "(default 0,0.25)")
        p.add_argument("--height-frac", type=positive_float, default=0.25,
                       help="excitation peaks above this fraction of the largest |M_y| "
                       "(default 0.25)")
        p.add_argument("--margin", type=nonneg_float, default=0.3,
                       help="margin before and after each excitation peak [s] (default 0.3)")
        p.add_argument("--validation-fraction", type=_fraction, default=0.3,
                       help="last fraction of the excitation samples kept for validation "
                       "(default 0.3; 0 = none)")


def register(sub) -> None:
    from verification.cli_common import Parser

    p = sub.add_parser("sysid", help="system identification from flight logs",
                       description="Identify the pitching-moment model and rotor lags from "
                       "flight logs (SPEC §7).")
    s = p.add_subparsers(dest="sysid_command", metavar="SUBCOMMAND", parser_class=Parser)
    s.required = True

    ps = s.add_parser("synth", help="write a synthetic CSV log of a pitch model",
                      description="Simulate open-loop excitation (doublets, multisine, throttle "
                      "pulses) with sensor noise and rotor lags; write a CSV log.")
    ps.add_argument("--model", required=True, help="model name or model .toml path")
    ps.add_argument("--actuator", choices=("default", "updated", "none"), default=None,
                    help="rotor lag set (default: the model file's tau_s, else default)")
    ps.add_argument("--duration", type=positive_float, default=30.0,
                    help="flight duration [s] after a 1 s stationary segment (default 30)")
    ps.add_argument("--seed", type=int_at_least(0), default=0, help="random seed (default 0)")
    ps.add_argument("--out", required=True, help="output CSV file")
    ps.add_argument("--gyro-noise", type=nonneg_float, default=None,
                    help="gyro noise std [deg/s] (default 0.3)")
    ps.add_argument("--rotor-noise", type=nonneg_float, default=None,
                    help="rotor speed noise std [eRPM] (default 10)")
    ps.add_argument("--disturbance", type=nonneg_float, default=None,
                    help="white disturbance moment std per 1 ms step [N m] (default 0.005)")
    add_output_args(ps, out=False)
    ps.set_defaults(func=run_synth)

    pf = s.add_parser("fit", help="OLS fit of M_y = M0 + M1 Uq_plus + M2 Uq_minus",
                      description="Fit the pitching-moment model; print coefficients, std and "
                      "metrics; optionally write a model file and a report.")
    _add_log_args(pf)
    pf.add_argument("--model-out", default=None, help="write the identified model TOML here")
    pf.add_argument("--name", default=None, help="model name in the file (default: log stem)")
    pf.add_argument("--report", default=None, metavar="DIR",
                    help="write report.md and PNG figures into DIR")
    pf.add_argument("--covariance", choices=("hac", "ols"), default="hac",
                    help="covariance reported as std and written to the model: hac = "
                    "Newey-West (robust to correlated residuals, default), ols = SPEC §7 formula")
    add_output_args(pf, out=False)
    pf.set_defaults(func=run_fit)

    pa = s.add_parser("actuator", help="rotor time constants tau y' + y = u per motor",
                      description="Fit a first-order lag per motor from commands and speeds.")
    _add_log_args(pa, inertia=False)
    pa.add_argument("--cutoff-rad-s", type=positive_float, default=10.0,
                    help="low-pass cut-off [rad/s] (default 10, as the thesis)")
    add_output_args(pa, out=False)
    pa.set_defaults(func=run_actuator)

    pw = s.add_parser("stepwise", help="stepwise regression over polynomial terms",
                      description="Forward/backward stepwise regression of M_y over monomials "
                      "of Uq_plus, Uq_minus, q and the collective W up to 4th order.")
    _add_log_args(pw)
    pw.add_argument("--max-order", type=int_at_least(1), default=4,
                    help="highest total degree (default 4)")
    pw.add_argument("--max-terms", type=int_at_least(1), default=15,
                    help="stop at this many terms (default 15)")
    add_output_args(pw, out=False)
    pw.set_defaults(func=run_stepwise)


# --- helpers --------------------------------------------------------------------------------
def _read(args):
    from sysid.logs import read_log
    from sysid.models import load_tau_set
    from sysid.preprocess import lag_proxy

    log = read_log(args.log, args.format, args.input, args.log_index)
    tau = load_tau_set(getattr(args, "proxy_lag", "none"))
    if log.input == "motor" and tau is not None:
        log = lag_proxy(log, tau)
    return log


def _prep_config(args):
    from sysid.preprocess import PrepConfig

    return PrepConfig(rate_hz=args.rate, bias_window_s=args.bias_window, cutoff_hz=args.cutoff,
                      I_yy=args.inertia or DEFAULT_I_YY, ixx_minus_izz=args.ixx_minus_izz,
                      height_frac=args.height_frac, margin_before_s=args.margin,
                      margin_after_s=args.margin, validation_fraction=args.validation_fraction)


def _units(log) -> str:
    return "N m/eRPM" if log.input == "rpm" else "N m per motor-command unit"


def _clean(d: dict) -> dict:
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
            for k, v in d.items()}


# --- synth ----------------------------------------------------------------------------------
def run_synth(args) -> None:
    from dataclasses import replace

    from sysid.models import load_model
    from verification.io import write_text
    from verification.synthlog import SynthConfig, synthesize, truth

    model = load_model(args.model, args.actuator)
    cfg = SynthConfig(duration_s=args.duration)
    for opt, fld in (("gyro_noise", "gyro_noise_deg_s"), ("rotor_noise", "rotor_noise_eRPM"),
                     ("disturbance", "disturbance_Nm")):
        if getattr(args, opt) is not None:
            cfg = replace(cfg, **{fld: getattr(args, opt)})
    log = synthesize(model, args.seed, cfg)
    path = write_text(Path(args.out), log.csv_text(0))
    out = {"out": str(path), "n_samples": int(log.t.shape[0]), "duration_s": float(log.t[-1]),
           "rate_hz": 1.0 / cfg.dt, "seed": args.seed, "truth": truth(model),
           "model": model.name, "actuator": model.actuator}
    emit(args, out, f"wrote {path}: {out['n_samples']} samples, {out['duration_s']:.1f} s "
         f"({model.name}, actuator {model.actuator}, seed {args.seed})")


# --- fit ------------------------------------------------------------------------------------
def fit_summary(args) -> tuple[dict, dict]:
    """Run the fit; return the JSON summary and the objects the writers need."""
    from sysid.estimate import autocorrelation, fit_actuators, fit_moment, identified_model
    from sysid.logs import LogError
    from sysid.models import ModelError
    from sysid.preprocess import prepare

    log = _read(args)
    prep = prepare(log, _prep_config(args))
    fit = fit_moment(prep)
    hac = fit.std_hac
    std = hac if args.covariance == "hac" and hac is not None else fit.std
    head = fit.headline
    out = {
        "n_samples": fit.train["n"],
        "n_validation": fit.validation.get("n", 0),
        "coefficients": fit.coefficients,
        "std": std,
        "std_method": args.covariance if hac is not None else "ols",
        "std_ols": fit.std,
        "std_hac": hac,
        "r2": head["r2"], "r2_adj": head["r2_adj"], "nrmse": head["nrmse"],
        "metrics_on": "validation" if fit.validation else "train",
        "train": _clean(fit.train),
        "validation": _clean(fit.validation),
        "segments": len(prep.segments),
        "segment_times_s": prep.segment_times(),
        "residual_acf": {"bound": fit.acf["bound"], "frac_outside": fit.acf["frac_outside"],
                         "lag1": float(fit.acf["acf"][1]) if len(fit.acf["acf"]) > 1 else None},
        "I_yy": prep.config.I_yy,
        "inertia_source": "--inertia" if args.inertia else "default (thesis neutral)",
        "input": log.input,
        "proxy_tau_s": log.meta.get("proxy_tau_s"),
        "units": {"M0": "N m", "M1": _units(log), "M2": _units(log)},
        "gyro_bias_deg_s": math.degrees(prep.bias),
        "log": {"source": log.source, "n_raw": log.n, "duration_s": log.duration_s,
                "rate_hz": log.rate_hz, **{k: v for k, v in log.meta.items()
                                           if k in ("format", "log_index", "log_count",
                                                    "firmware", "frames")}},
    }
    tau = None
    tau_note = "no commanded rotor speeds in the log: no actuator fit"
    if log.cmd is not None:
        try:
            act = fit_actuators(log, rate_hz=args.rate)
            tau = tuple(float(x) for x in act.tau_s)
            tau_note = "fitted from commands and rotor speeds"
        except LogError as exc:
            tau_note = f"actuator fit failed: {exc}"
    if tau is None and "proxy_tau_s" in log.meta:
        tau = tuple(log.meta["proxy_tau_s"])
        tau_note = (f"assumed, not identified: the {args.proxy_lag} set used for the "
                    "motor-command proxy")
    out["tau_s"] = list(tau) if tau is not None else None
    out["tau_note"] = tau_note
    extra = {"log": log, "prep": prep, "fit": fit, "model": None,
             "acf": autocorrelation(fit.ols.residuals, 100)}
    if args.model_out is not None:
        name = args.name or Path(args.log).stem
        model, info = identified_model(fit, prep, log, name, tau, args.covariance)
        extra["model"] = model
        out["hover"] = info | {"hover_eRPM": list(model.hover_eRPM)}
        out["model_out"] = str(args.model_out)
    elif args.report is not None:
        try:
            name = args.name or Path(args.log).stem
            _, info = identified_model(fit, prep, log, name, tau, args.covariance)
            out["hover"] = info
        except ModelError as exc:
            out["hover"] = {"error": str(exc)}
    return out, extra


def run_fit(args) -> None:
    from sysid.estimate import model_toml
    from verification.io import write_text

    out, extra = fit_summary(args)
    report_files = _report_files(out, extra) if args.report is not None else None
    # all computation done: write outputs
    if extra["model"] is not None:
        prov = {"log": out["log"]["source"], "input": out["input"],
                "units": f"M1, M2 in {out['units']['M1']}; hover and limits in the same units",
                "I_yy": f"{out['I_yy']} kg m^2 ({out['inertia_source']})",
                "covariance": out["std_method"],
                "metrics": f"{out['metrics_on']} R2 = {out['r2']:.4f}, R2_adj = "
                           f"{out['r2_adj']:.4f}, NRMSE = {out['nrmse']:.4f}",
                "hover": "trim solves M_y(Uq) = 0 at the median collective of the data",
                "tau_s": out["tau_note"]}
        write_text(Path(args.model_out), model_toml(extra["model"], prov))
    if report_files is not None:
        _write_dir(Path(args.report), report_files)
        out["report"] = str(args.report)
    c, sd = out["coefficients"], out["std"]
    text = (f"{out['n_samples']} training samples in {out['segments']} segment(s); "
            f"M0 = {c['M0']:.4g} +- {sd['M0']:.2g} N m, M1 = {c['M1']:.4g} +- {sd['M1']:.2g}, "
            f"M2 = {c['M2']:.4g} +- {sd['M2']:.2g} {out['units']['M1']}; {out['metrics_on']} "
            f"R2 = {out['r2']:.3f}, R2_adj = {out['r2_adj']:.3f}, NRMSE = {out['nrmse']:.3f}")
    emit(args, out, text)


def _write_dir(target: Path, files: dict[str, bytes]) -> None:
    """Write all files into a temporary sibling directory, then move them into ``target``."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp"))
    try:
        for name, data in files.items():
            (tmp / name).write_bytes(data)
        if not target.exists():
            os.replace(tmp, target)
            return
        for name in files:
            os.replace(tmp / name, target / name)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)


def _png(fig) -> bytes:
    import io

    import matplotlib.pyplot as plt

    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110, bbox_inches="tight")
    plt.close(fig)
    return buf.getvalue()


def _report_files(out: dict, extra: dict) -> dict[str, bytes]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sysid.estimate import moment_regressors

    prep, fit = extra["prep"], extra["fit"]
    theta = fit.ols.theta
    pred = moment_regressors(prep.uq) @ theta
    fig, axes = plt.subplots(2, 1, figsize=(10, 6), sharex=True)
    axes[0].plot(prep.t, prep.moment, lw=0.6, color="0.5", label="measured $I_{yy} \\dot q$")
    axes[0].plot(prep.t, pred, lw=0.8, color="C0", label="model")
    for lo, hi in prep.train:
        axes[0].axvspan(prep.t[lo], prep.t[hi - 1], color="C2", alpha=0.12, lw=0)
    for lo, hi in prep.validation:
        axes[0].axvspan(prep.t[lo], prep.t[hi - 1], color="C1", alpha=0.15, lw=0)
    axes[0].set_ylabel("M_y [N m]")
    axes[0].legend(loc="upper right", fontsize=8)
    axes[0].set_title("pitching moment (green: training, orange: validation segments)")
    axes[1].plot(prep.t, prep.uq, lw=0.6, color="C3")
    axes[1].set_ylabel(f"Uq [{'eRPM' if out['input'] == 'rpm' else 'motor cmd'}]")
    axes[1].set_xlabel("time [s]")
    fit_png = _png(fig)

    acf = extra["acf"]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.vlines(acf["lags"], 0, acf["acf"], color="C0")
    ax.axhline(acf["bound"], ls="--", color="C3", lw=0.8)
    ax.axhline(-acf["bound"], ls="--", color="C3", lw=0.8, label="95% bounds")
    ax.set_xlabel(f"lag [samples at {prep.config.rate_hz:g} Hz]")
    ax.set_ylabel("residual autocorrelation")
    ax.legend(fontsize=8)
    acf_png = _png(fig)

    c, sd, so = out["coefficients"], out["std"], out["std_ols"]
    lines = [
        "# System identification report", "",
        f"Log: `{out['log']['source']}` ({out['log']['format']}, {out['log']['duration_s']:.2f} s,"
        f" {out['log']['rate_hz']:.0f} Hz raw), input: **{out['input']}**"
        + (" (motor commands proxy rotor speeds: M1, M2 are per motor-command unit, not per "
           "eRPM)" if out["input"] == "motor" else ""),
        f"I_yy = {out['I_yy']} kg m^2 ({out['inertia_source']}); gyro bias removed "
        f"{out['gyro_bias_deg_s']:.3f} deg/s; {out['segments']} excitation segment(s); "
        f"{out['n_samples']} training and {out['n_validation']} validation samples.", "",
        "| parameter | estimate | std (" + out["std_method"] + ") | std (SPEC §7 OLS) | unit |",
        "|---|---|---|---|---|",
    ]
    for k in ("M0", "M1", "M2"):
        lines.append(f"| {k} | {c[k]:.6g} | {sd[k]:.3g} | {so[k]:.3g} | {out['units'][k]} |")
    tr, va = out["train"], out["validation"]

    def fmt(v):
        return "n/a" if v is None else f"{v:.4f}"
    lines += ["", "| data | N | R^2 | adj. R^2 | NRMSE |", "|---|---|---|---|---|",
              f"| training | {tr['n']} | {fmt(tr['r2'])} | {fmt(tr['r2_adj'])} | "
              f"{fmt(tr['nrmse'])} |"]
    if va:
        lines.append(f"| validation | {va['n']} | {fmt(va['r2'])} | {fmt(va['r2_adj'])} | "
                     f"{fmt(va['nrmse'])} |")
    lines += ["", f"Residual ACF: {100 * out['residual_acf']['frac_outside']:.0f}% of lags 1-50 "
              f"outside +-{out['residual_acf']['bound']:.3g} (95% white-noise bounds); a white "
              "residual would have about 5%.", "",
              f"Actuator: {out['tau_note']}" + (f", tau_s = {np.round(out['tau_s'], 4).tolist()}"
                                               if out["tau_s"] else ""), "",
              "![fit](fit.png)", "", "![residual ACF](acf.png)", ""]
    return {"report.md": "\n".join(lines).encode(), "fit.png": fit_png, "acf.png": acf_png}


# --- actuator ---------------------------------------------------------------------------------
def run_actuator(args) -> None:
    from sysid.estimate import fit_actuators

    log = _read(args)
    act = fit_actuators(log, rate_hz=args.rate, cutoff_rad_s=args.cutoff_rad_s)
    out = {"tau_s": act.tau_s.tolist(), "std_s": act.std_s.tolist(),
           "r2": [d["r2"] for d in act.sim], "nrmse": [d["nrmse"] for d in act.sim],
           "deriv_r2": [d["r2"] for d in act.deriv], "n_samples": act.sim[0]["n"],
           "metrics_on": "lag simulated from the commands vs measured speeds",
           "input": log.input}
    emit(args, out, "tau_s (motors 1-4) = " + ", ".join(f"{t:.4f}" for t in act.tau_s)
         + "; R2 = " + ", ".join(f"{r:.3f}" for r in out["r2"]))


# --- stepwise ---------------------------------------------------------------------------------
def run_stepwise(args) -> None:
    from sysid.estimate import stepwise_moment
    from sysid.preprocess import prepare

    log = _read(args)
    prep = prepare(log, _prep_config(args))
    if prep.train and sum(hi - lo for lo, hi in prep.train) < 20:
        raise InputError("too few training samples for stepwise regression")
    res = stepwise_moment(prep, args.max_order, args.max_terms)
    m = res.fit.metrics
    out = {"terms": res.terms, "n_terms": len(res.terms), "stop_reason": res.stop_reason,
           "coefficients": dict(zip(res.fit.names, res.fit.theta.tolist(), strict=True)),
           "r2": m["r2"], "r2_adj": m["r2_adj"], "nrmse": m["nrmse"], "n_samples": m["n"],
           "validation": _clean(res.validation),
           "history": [{"step": a, "term": t, "r2": r} for a, t, r in res.history],
           "note": "regressors are scaled by their largest magnitude in the training data"}
    emit(args, out, f"{len(res.terms)} terms ({res.stop_reason}): " + ", ".join(res.terms)
         + f"; R2 = {m['r2']:.4f}")
