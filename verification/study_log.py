"""The parts of `sfe study --log` that the thesis study does not have: identification of each
log's drone and validation of its envelope against the log's own manoeuvres.

Between the two, the study's envelope parts (FRS, windows, return times, grid BRS maps) run on
the identified models with their identified lags (actuator set ``own``) and without lags
(``none``). The manoeuvres the validation compares with are held out of the identification
(:func:`verification.validation.fit_held_out`), so the model is never judged on the data it was
fitted to. Every sentence with a number is computed from the part's results.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from sysid.manoeuvres import DetectConfig
from verification.report import Report
from verification.study_config import PartResult, StudyConfig

__all__ = ["LOG_PARTS", "detect_config", "part_identification", "part_validation",
           "validation_config"]


def validation_config(cfg: StudyConfig):
    """The validation settings of a log study: the thesis' windows, the study's sampler sizes."""
    from verification.validation import THESIS_WINDOWS, ValidationConfig

    return ValidationConfig(windows_s=THESIS_WINDOWS, n_traj=cfg.n_traj, dt=cfg.dt,
                            seed=cfg.seed)


def detect_config(cfg: StudyConfig) -> DetectConfig:
    """Manoeuvre detection with the default thresholds over the validation's horizon."""
    return DetectConfig(window_s=validation_config(cfg).horizon_s)


def _model_names(logs: tuple[str, ...]) -> list[str]:
    """One model name per log: its file stem, numbered where two stems are equal."""
    stems = [Path(p).stem for p in logs]
    return [s if stems.count(s) == 1 else f"{s}-{i + 1}" for i, s in enumerate(stems)]


def part_identification(cfg: StudyConfig) -> PartResult:
    """Identify each log's model, its manoeuvres held out (science §7, §8)."""
    from sysid.logs import read_log
    from sysid.report import timeline_png
    from verification import io
    from verification.holdout import fit_held_out

    rows, models, rep = [], [], Report("")
    rep.text("Each log is read whole; the airborne, excited samples identify the pitch model "
             "per unit inertia (moments in rad/s^2, I_yy = 1: the reachable sets and return "
             "times depend only on M / I_yy), with the rotor lag identified from the gyro for "
             "a motor-command log or fitted from commands and speeds when the log has them. "
             "The windows of the full-stick manoeuvres found in the log are held out of both "
             "training and validation of the fit. Rerun one with `sfe sysid fit LOG --report "
             "DIR`.")
    for path, name in zip(cfg.logs, _model_names(cfg.logs)):
        log = read_log(path)
        model, fit = fit_held_out(log, detect_config(cfg), name=name)
        s = fit.summary
        smp = s["samples"]
        lag = s["lag"]
        rows.append({
            "log": str(path), "model": name, "duration_s": log.duration_s,
            "airborne_s": smp["airborne"] / smp["rate_hz"], "used": smp["used"],
            "train": smp["train"], "validation": smp["validation"],
            "held_out": smp["by_label"]["held out"], "manoeuvres_held_out": len(s["held_out_s"]),
            "structure": s["structure"], "estimator": s["method"], **s["coefficients"],
            **{f"std_{k}": v for k, v in s["std"].items()},
            "coefficients": ", ".join(f"{k} = {v:.4g} +- {s['std'][k]:.2g}"
                                      for k, v in s["coefficients"].items()),
            "tau_mean_s": None if s["tau_s"] is None else float(np.mean(s["tau_s"])),
            "tau_interval_s": None if lag is None else lag["interval_s"],
            "r2": s["r2"], "nrmse": s["nrmse"], "metrics_on": s["metrics_on"],
        })
        models.append({"log": str(path), "name": name, "toml": model.to_toml(),
                       "tau_note": s["tau_note"], "units": s["units"]})
        r = rows[-1]
        rep.text(f"{r['log']}: {log.duration_s:.1f} s, {r['airborne_s']:.1f} s airborne; the fit"
                 f" ({s['method']}) used {s['n_samples']} samples at {smp['rate_hz']:g} Hz, "
                 f"validated on {s['n_validation']} ({s['validation_kind']}), {r['held_out']} "
                 "samples of "
                 f"{r['manoeuvres_held_out']} manoeuvre window(s) held out. Rotor lag: "
                 f"{s['tau_note']}. R^2 {r['r2']:.3f}, NRMSE {r['nrmse']:.3f} on "
                 f"{r['metrics_on']} data. Estimator: {s['method_reason']}. Structure: "
                 f"{s['structure_reason']}.")
        rep.figure(f"timeline_{io.safe_name(name)}.png", timeline_png(fit),
                   f"Flight timeline of {r['log']}: samples used, held out and excluded")
    rep.table(rows, [("log", "log"), ("used", "samples used"), ("held_out", "held out"),
                     ("estimator", "estimator"), ("structure", "structure"),
                     ("coefficients", "coefficients (per unit inertia)"),
                     ("tau_mean_s", "mean tau [s]"), ("tau_interval_s", "tau interval [s]"),
                     ("r2", "R^2"), ("nrmse", "NRMSE")], ".4g")
    return PartResult({"identification": rows, "identified_models": models},
                      {"identification": rows}, rep)


def part_validation(cfg: StudyConfig) -> PartResult:
    """Each identified model's FRS against its log's manoeuvres (science §8)."""
    from sysid.logs import read_log
    from sysid.models import load_model
    from verification import io
    from verification.validation import (
        error_table,
        validate_log,
    )

    vcfg = validation_config(cfg)
    rep = Report("")
    rep.text(f"Full-stick manoeuvres of each log against the FRS of its identified model "
             f"(identified lags), predicted from hover with the measured rotor range (the "
             f"thesis' method) and from each manoeuvre's measured initial state; "
             f"{vcfg.n_traj} trajectories per set, dt = {vcfg.dt:g} s, windows "
             f"{', '.join(f'{w:g}' for w in vcfg.windows_s)} s. Error = direction x (predicted"
             " extreme - measured), negative = underestimation; containment counts measured "
             f"states inside FRS(t) within {vcfg.tol_deg:g} deg and {vcfg.tol_deg_s:g} deg/s, "
             "up to each manoeuvre's steady-state time. Rerun one with `sfe validate LOG "
             "--model MODEL.toml --out DIR`.")
    rows, summaries, tables = [], {}, {}
    for path, spec in zip(cfg.logs, cfg.models):
        model = load_model(spec, "own")
        detection, val = validate_log(read_log(path), model, detect_config(cfg), vcfg)
        name = model.name
        summaries[name] = val.summary
        if not detection.manoeuvres:
            rep.text(f"{str(path)}: 0 manoeuvres: {detection.reason}.")
            rows.append({"log": str(path), "model": name, "manoeuvres": 0,
                         "rejected": len(detection.rejected)})
            continue
        n_up = sum(m.direction > 0 for m in detection.manoeuvres)
        for pred, s in val.summary["predictions"].items():
            rows.append({"log": str(path), "model": name, "prediction": pred,
                         "manoeuvres": len(detection.manoeuvres), "up": n_up,
                         "down": len(detection.manoeuvres) - n_up,
                         "rejected": len(detection.rejected),
                         "containment_pct": 100 * s["containment"],
                         "max_violation_deg": s["max_violation_deg"],
                         "max_violation_deg_s": s["max_violation_deg_s"]})
            err = error_table([r for r in val.results if r.prediction == pred], vcfg.windows_s)
            tables[f"validation_{io.safe_name(name)}_{pred}"] = err
        peaks = [m.summary()["q_peak_deg_s"] for m in detection.manoeuvres]
        starts = [abs(m.summary()["q0_deg_s"]) for m in detection.manoeuvres]
        best = max(val.summary["predictions"].items(), key=lambda kv: kv[1]["containment"])
        rep.text(f"{str(path)}: {len(detection.manoeuvres)} manoeuvres ({n_up} up), "
                 f"{len(detection.rejected)} full-stick stretch(es) rejected; start rates "
                 f"{min(starts):.0f}-{max(starts):.0f} deg/s, peak rates {min(peaks):.0f}-"
                 f"{max(peaks):.0f} deg/s. Containment is highest from the {best[0]} "
                 f"prediction, {100 * best[1]['containment']:.1f} %.")
        _saturation_text(rep, detection, vcfg)
        _prediction_blocks(rep, name, val, tables)
    rep.blocks.insert(1, ("table", *_cells(rows)))
    return PartResult({"validation": rows, "validation_details": summaries},
                      {"validation": rows, **tables}, rep)


def _saturation_text(rep: Report, detection, vcfg) -> None:
    """How long the manoeuvres held the extreme command, against the first window."""
    first = min(vcfg.windows_s)
    sat = [m.t_saturated for m in detection.manoeuvres]
    rep.text(f"{sum(t >= first for t in sat)} of {len(sat)} manoeuvres kept the extreme "
             f"differential command up to the first window ({first:g} s; saturated for "
             f"{1e3 * min(sat):.0f}-{1e3 * max(sat):.0f} ms)."
             + (" Beyond its saturation time the rate loop, not the motor limits, shapes a "
                "manoeuvre, so the envelope (what the motors could do) is expected to lie "
                "beyond the flight there; containment, not the size of a positive error, is "
                "the check that matters." if min(sat) < max(vcfg.windows_s) else ""))


def _prediction_blocks(rep: Report, name: str, val, tables: dict) -> None:
    """Per prediction: the saturated windows' worst rate error, the error table, the
    figures."""
    from verification import io
    from verification.validation_report import frs_windows_figure, trace_figure

    for pred in val.tables:
        err = tables[f"validation_{io.safe_name(name)}_{pred}"]
        sat = [r for r in err if r.get("n_saturated")]
        if sat:
            worst = min(sat, key=lambda r: r["err_q_pct_mean"]
                        if math.isfinite(r["err_q_pct_mean"]) else math.inf)
            rep.text(f"{name}, prediction {pred}: over the windows where a manoeuvre was "
                     f"still saturated, the most negative mean rate error is "
                     f"{worst['err_q_pct_mean']:+.1f} % ({worst['direction']}, T = "
                     f"{worst['T_s']:g} s).")
        rep.table(err, [(k, k) for k in err[0]] if err else None, ".3g")
        rep.add_figure(f"validation_traces_{io.safe_name(name)}_{pred}.png",
                       trace_figure(val.results, pred),
                       f"{name}: manoeuvres and predicted extremes ({pred})")
        rep.add_figure(f"validation_frs_{io.safe_name(name)}_{pred}.png",
                       frs_windows_figure(val.results, pred),
                       f"{name}: FRS at the windows with the measured states ({pred})")


def _cells(rows: list[dict]) -> tuple[list[str], list[list[str]]]:
    from verification.report import fmt

    keys = list(dict.fromkeys(k for r in rows for k in r))
    return keys, [[fmt(r.get(k), ".4g") for k in keys] for r in rows]


#: name -> (title, function, the config fields it depends on), as ``study_parts.PARTS``
LOG_PARTS = {
    "identification": ("Identification from the flight log(s)", part_identification,
                       ("logs", "n_traj", "dt", "seed")),
    "validation": ("Validation against the flight's manoeuvres", part_validation,
                   ("logs", "models", "n_traj", "dt", "seed")),
}
