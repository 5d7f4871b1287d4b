"""The roll part of `sfe study --log` (SPEC §11): the roll axis of each log's drone, and its
pitch and roll axes together, sharing the rotors.

For each log with a roll rate:

* the roll axis identified with its full-stick rolls held out (as the pitch axis), its
  authority check, its FRS from hover, its exact BRS map, and its validation against the
  rolls from hover and from each roll's measured initial state;
* the pitch axis identified again with the linear structure (the authority curve and the
  coupled minimum time are derived for it), the authority curve, the coupled FRS
  (:mod:`verification.coupled_envelope`) and the coupled minimum time on two grids: both
  axes at rest off level, and both at level with rates (:mod:`reach.coupled_brs`).

Every simulation uses the exact scheme (the study's thesis parts use the thesis' Euler
scheme). The report text is :mod:`verification.study_roll_report`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocp.target import DEFAULT_WRAPS
from reach.frs import sample
from reach.plant import DEFAULT_SCHEME
from sysid.export import with_roll_table
from sysid.models import PitchModel
from verification.study_brs_report import MAP_HORIZONS
from verification.study_config import PartResult, StudyConfig
from verification.study_log_setup import detect_config, model_names_of_logs, validation_config

__all__ = ["ANGLE_GRID_DEG", "RATE_GRID_DEG_S", "RollRun", "part_roll"]

#: the coupled minimum-time grids: angles at rest [deg], rates at level [deg/s], nodes per axis
ANGLE_GRID_DEG, RATE_GRID_DEG_S, COUPLED_NODES = 60.0, 800.0, 41
#: the roll BRS map: phi [deg], p [deg/s], nodes per axis (the pitch maps' domain)
MAP_PHI_DEG, MAP_P_DEG_S, MAP_NODES = 60.0, 1200.0, 61


@dataclass(frozen=True)
class RollRun:
    """What the roll part computed for one log (None where the log has no roll axis)."""

    log: str
    name: str
    reason: str | None = None
    roll: PitchModel | None = None
    pitch: PitchModel | None = None
    fit: object = None
    frs: object = None
    pitch_frs: object = None
    brs_map: object = None
    detection: object = None
    validation: object = None
    envelope: object = None
    times: dict | None = None


def _roll_fits(log, cfg: StudyConfig, name: str):
    """The held-out roll fit and the held-out linear pitch fit of one log."""
    from verification.holdout import fit_held_out

    detect = detect_config(cfg)
    roll, fit = fit_held_out(log, detect, name=f"{name} (roll)", axis="roll")
    pitch, _ = fit_held_out(log, detect, name=f"{name} (linear)", structure="linear")
    return roll, fit, pitch


def _coupled_times(pitch: PitchModel, roll: PitchModel) -> dict:
    """The coupled minimum time on the two grids (module docstring)."""
    from reach.coupled_brs import coupled_min_time

    ang = np.radians(np.linspace(-ANGLE_GRID_DEG, ANGLE_GRID_DEG, COUPLED_NODES))
    rate = np.radians(np.linspace(-RATE_GRID_DEG_S, RATE_GRID_DEG_S, COUPLED_NODES))
    th, ph = np.meshgrid(ang, ang)
    q, p = np.meshgrid(rate, rate)
    return {"angles": (ang, coupled_min_time(pitch, roll, th.ravel(), 0.0, ph.ravel(), 0.0)),
            "rates": (rate, coupled_min_time(pitch, roll, 0.0, q.ravel(), 0.0, p.ravel()))}


def _one(path: str, name: str, cfg: StudyConfig) -> RollRun:
    from reach.grid_brs import exact_map
    from sysid.logs import read_log
    from verification.coupled_envelope import coupled_envelope
    from verification.validation import validate_log

    log = read_log(path)
    if log.p is None:
        return RollRun(path, name, f"{path} has no roll rate (gyroADC[0] or a p column)")
    roll, fit, pitch = _roll_fits(log, cfg, name)
    frs = sample(roll, cfg.T, cfg.n_traj, dt=cfg.dt, scheme=DEFAULT_SCHEME, seed=cfg.seed)
    pitch_frs = sample(pitch, cfg.T, cfg.n_traj, dt=cfg.dt, scheme=DEFAULT_SCHEME, seed=cfg.seed)
    phi = np.radians(np.linspace(-MAP_PHI_DEG, MAP_PHI_DEG, MAP_NODES))
    p = np.radians(np.linspace(-MAP_P_DEG_S, MAP_P_DEG_S, MAP_NODES))
    brs_map = exact_map(roll.lumped(), phi, p, wraps=DEFAULT_WRAPS)
    detection, val = validate_log(log, roll, detect_config(cfg), validation_config(cfg))
    env = coupled_envelope(pitch, roll, cfg.T, cfg.n_traj, dt=cfg.dt, scheme=DEFAULT_SCHEME,
                           seed=cfg.seed)
    return RollRun(path, name, None, roll, pitch, fit, frs, pitch_frs, brs_map, detection,
                   val, env, _coupled_times(pitch, roll))


def _rows(r: RollRun) -> dict:
    """The JSON-ready numbers of one log's roll part."""
    from reach.geometry import boundary, metrics

    if r.reason is not None:
        return {"log": r.log, "skipped": r.reason}
    s = r.fit.summary
    auth = s["estimators"][s["method"]].get("authority") or {}
    frs, pfrs = (metrics(boundary(x.points), x.points).to_dict()
                 for x in (r.frs, r.pitch_frs))
    times = {}
    for key, (_, t) in r.times.items():
        with np.errstate(divide="ignore", invalid="ignore"):      # 0 / 0 at the level node
            ratio, width = t.upper / t.uncoupled, (t.upper - t.lower) / t.upper
        ok = np.isfinite(ratio) & np.isfinite(width)
        times[key] = {"nodes": int(t.upper.size), "exact_fraction": float(t.exact(1e-6).mean()),
                      "upper_over_uncoupled_median": float(np.median(ratio[ok])),
                      "upper_over_uncoupled_max": float(np.max(ratio[ok])),
                      "interval_width_max": float(np.max(width[ok])),
                      "upper_max_s": float(np.max(t.upper[np.isfinite(t.upper)]))}
    preds = r.validation.summary["predictions"] if r.detection.manoeuvres else {}
    return {
        "log": r.log, "model": r.roll.name, "estimator": s["method"],
        "coefficients": s["coefficients"], "std": s["std"], "r2": s["r2"],
        "tau_s": s["tau_s"], "tau_note": s["tau_note"],
        "authority_ratio_median": auth.get("ratio_median"), "authority_events":
        auth.get("n_events", 0), "u_hi_rad_s2": r.roll.u_hi, "u_lo_rad_s2": r.roll.u_lo,
        "pitch_linear_u_hi_rad_s2": r.pitch.u_hi, "pitch_linear_u_lo_rad_s2": r.pitch.u_lo,
        "frs": frs, "pitch_linear_frs": pfrs,
        "brs_area_rad2_s": {f"{T:g}": r.brs_map.brs_area(T) for T in MAP_HORIZONS},
        "manoeuvres": len(r.detection.manoeuvres), "rejected": len(r.detection.rejected),
        "containment": {k: v["containment"] for k, v in preds.items()},
        "max_violation_deg": {k: v["max_violation_deg"] for k, v in preds.items()},
        "coupled": r.envelope.summary, "coupled_min_time": times,
    }


def part_roll(cfg: StudyConfig) -> PartResult:
    """The roll axis and the coupled axes of each log (module docstring)."""
    from verification.study_roll_report import render_roll

    runs = [_one(path, name, cfg) for path, name in zip(cfg.logs, model_names_of_logs(cfg.logs))]
    rows = [_rows(r) for r in runs]
    models = [{"log": r.log, "name": f"{r.name}-pitch-roll",
               "toml": with_roll_table(r.pitch.to_toml(), r.roll)}
              for r in runs if r.reason is None]
    flat = [{k: v for k, v in row.items() if not isinstance(v, dict)} for row in rows]
    return PartResult({"roll": rows, "coupled_models": models}, {"roll": flat},
                      render_roll(cfg, runs, rows))
