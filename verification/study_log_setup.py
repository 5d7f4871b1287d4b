"""Settings and rows shared by the parts of `sfe study --log` (:mod:`verification.study_log`,
:mod:`verification.study_roll`): the validation and detection settings, the models' names, and
one log's validation rows."""

from __future__ import annotations

from pathlib import Path

from sysid.manoeuvres import DetectConfig
from verification.study_config import StudyConfig

__all__ = ["detect_config", "model_names_of_logs", "validation_config", "validation_rows"]


def validation_config(cfg: StudyConfig):
    """The validation settings of a log study: the thesis' windows, the study's sampler sizes."""
    from verification.validation import THESIS_WINDOWS, ValidationConfig

    return ValidationConfig(windows_s=THESIS_WINDOWS, n_traj=cfg.n_traj, dt=cfg.dt,
                            seed=cfg.seed)


def detect_config(cfg: StudyConfig) -> DetectConfig:
    """Manoeuvre detection with the default thresholds over the validation's horizon."""
    return DetectConfig(window_s=validation_config(cfg).horizon_s)


def model_names_of_logs(logs: tuple[str, ...]) -> list[str]:
    """One model name per log: its file stem, numbered where two stems are equal."""
    stems = [Path(p).stem for p in logs]
    return [s if stems.count(s) == 1 else f"{s}-{i + 1}" for i, s in enumerate(stems)]


def validation_rows(path: str, name: str, detection, val, vcfg) -> tuple[list[dict], dict]:
    """The validation rows (one per prediction) and error tables of one log's model."""
    from verification import io
    from verification.validation import error_table

    if not detection.manoeuvres:
        return [{"log": str(path), "model": name, "manoeuvres": 0,
                 "rejected": len(detection.rejected)}], {}
    rows, tables = [], {}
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
    return rows, tables
