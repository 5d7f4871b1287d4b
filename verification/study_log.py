"""The parts of `sfe study --log` that the thesis study does not have: identification of each
log's drone and validation of its envelope against the log's own manoeuvres.

Between the two, the study's envelope parts (FRS, windows, return times, grid BRS maps) run on
the identified models with their identified lags (actuator set ``own``) and without lags
(``none``). The manoeuvres the validation compares with are held out of the identification
(:func:`verification.validation.fit_held_out`), so the model is never judged on the data it was
fitted to. Their report text is :mod:`verification.study_log_report`.
"""

from __future__ import annotations

import numpy as np

from verification.study_config import PartResult, StudyConfig
from verification.study_log_report import render_identification, render_validation
from verification.study_log_setup import (
    detect_config,
    model_names_of_logs,
    validation_config,
    validation_rows,
)
from verification.study_protection import part_protection
from verification.study_roll import part_roll

__all__ = ["LOG_PARTS", "MONITOR_T_BACK", "detect_config", "model_names_of_logs",
           "part_identification", "part_monitor", "part_validation", "validation_config",
           "validation_rows"]


#: the monitor's backward window [s]
MONITOR_T_BACK = 0.3


def part_identification(cfg: StudyConfig) -> PartResult:
    """Identify each log's model, its manoeuvres held out (science §7, §8)."""
    from sysid.logs import read_log
    from verification.holdout import fit_held_out

    rows, models, fits = [], [], []
    for path, name in zip(cfg.logs, model_names_of_logs(cfg.logs)):
        log = read_log(path)
        model, fit = fit_held_out(log, detect_config(cfg), name=name, axis=cfg.axis)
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
        fits.append((name, fit))
    return PartResult({"identification": rows, "identified_models": models},
                      {"identification": rows}, render_identification(rows, fits, cfg.axis))


def part_validation(cfg: StudyConfig) -> PartResult:
    """Each identified model's FRS against its log's manoeuvres (science §8)."""
    from sysid.logs import read_log
    from sysid.models import load_model
    from verification.validation import validate_log

    vcfg = validation_config(cfg)
    rows, summaries, tables, runs, brs = [], {}, {}, [], {}
    for path, spec in zip(cfg.logs, cfg.models):
        model = load_model(spec, "own")
        log = read_log(path)
        detection, val = validate_log(log, model, detect_config(cfg), vcfg)
        name = model.name
        summaries[name] = val.summary
        runs.append((str(path), name, detection, val))
        r, t = validation_rows(path, name, detection, val, vcfg)
        rows += r
        tables |= t
        brs[name] = _brs_check(log, model, detection)
    return PartResult({"validation": rows, "validation_details": summaries,
                       "brs_validation": {k: v.summary for k, v in brs.items()}},
                      {"validation": rows, **tables},
                      render_validation(vcfg, rows, tables, runs, brs))


def _brs_check(log, model, detection):
    """The BRS check of the log's recoveries (:mod:`verification.brs_validation`), in the
    model's axis view."""
    from sysid.axis_view import axis_view, view_model
    from verification.brs_validation import check_recoveries
    from verification.recoveries import follow_recoveries
    from verification.validation import rotor_state_log

    vm = view_model(model)
    rotor = rotor_state_log(axis_view(log, model.axis), vm)
    return check_recoveries(vm, follow_recoveries(rotor, detection))


def part_monitor(cfg: StudyConfig) -> PartResult:
    """Each log against its identified model's SFE, sample by sample
    (:mod:`verification.monitor`; windows: the study's ``T`` and the study BRS's 0.3 s)."""
    from sysid.logs import read_log
    from sysid.models import load_model
    from verification.monitor import MonitorConfig, monitor_log
    from verification.study_log_report import render_monitor

    mcfg = MonitorConfig(T_forward=cfg.T, T_back=MONITOR_T_BACK, n_traj=cfg.n_traj)
    runs = []
    for path, spec in zip(cfg.logs, cfg.models):
        model = load_model(spec, "own")
        runs.append((str(path), model.name, monitor_log(read_log(path), model, mcfg)))
    rows = [{"log": p, "model": n, **{k: v for k, v in m.summary.items()
                                      if not isinstance(v, (dict, list))}}
            for p, n, m in runs]
    return PartResult({"monitor": [{"log": p, "model": n, **m.summary} for p, n, m in runs]},
                      {"monitor": rows}, render_monitor(runs))

#: name -> (title, function, the config fields it depends on), as ``study_parts.PARTS``
LOG_PARTS = {
    "identification": ("Identification from the flight log(s)", part_identification,
                       ("logs", "axis", "n_traj", "dt", "seed")),
    "validation": ("Validation against the flight's manoeuvres", part_validation,
                   ("logs", "models", "n_traj", "dt", "seed")),
    "monitor": ("The flight against its envelope", part_monitor,
                ("logs", "models", "T", "n_traj")),
    "protection": ("Protection in closed loop: the flight replayed", part_protection,
                   ("logs", "models", "T", "n_traj", "protect_T_back", "protect_degrade")),
    "roll": ("The roll axis", part_roll, ("logs", "T", "n_traj", "dt", "seed")),
}
