"""Application layer: closed-form references, the study, reports and figures, and the `sfe` CLI.

SI units throughout (rad, rad/s, rad/s^2, s; set areas in rad^2/s). The exports are loaded on
first use, so ``import verification`` imports nothing heavy (not even numpy; the ``sfe`` entry
point installs its Ctrl-C handler after it) and never changes matplotlib's backend:

>>> import verification
>>> round(verification.brs_polygon(1.0).area, 4)    # 2 T^3 / 3 for u in [-1, 1]
0.6667
>>> cfg = verification.StudyConfig(models=("neutral",), actuators=("default",))
>>> cfg.dt
0.001
"""

from __future__ import annotations

import importlib

#: exported name -> the module that defines it (imported on first access)
_EXPORTS = {
    "__version__": "sysid",      # the workbench's one version
    # closed-form references of the double integrator (science §1.1, §6)
    "Domain": "verification.references",
    "brs_polygon": "verification.references",
    "frs_polygon": "verification.references",
    "brs_mask": "verification.references",
    "disk_reachable_set": "verification.references",
    "misclassified": "verification.references",
    # the study
    "StudyConfig": "verification.study",
    "load_study_config": "verification.study",
    "run_study": "verification.study",
    "PartResult": "verification.study",
    # reports and figures
    "Report": "verification.report",
    "use_agg": "verification.plots",
    "frs_figure": "verification.plots",
    "tuning_figure": "verification.plots",
    "return_time_figure": "verification.plots",
    "return_time_map_figure": "verification.plots",
    "sweep_figure": "verification.plots",
    "switching_curves_figure": "verification.plots",
    "surface_slices_figure": "verification.plots",
    # validation of the envelope against flight manoeuvres (science §8)
    "ValidationConfig": "verification.validation",
    "validate": "verification.validation",
    "validate_log": "verification.validation",
    # identification with the manoeuvres held out (all at once, or one at a time)
    "fit_held_out": "verification.holdout",
    "held_out_models": "verification.holdout",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    """Import the module of an exported name on first access."""
    if name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'verification' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
