"""Models of the workbench: model types, the thesis configurations, and identification.

Identification (:func:`fit_log`, :func:`read_log`, ...) is loaded on first
use, so that ``import sysid`` stays fast for the commands that only need the models.
"""

from importlib import import_module
from importlib.metadata import PackageNotFoundError
from importlib.metadata import version as _dist_version

from sysid.errors import InputError, LogError, ModelError, WorkbenchError, WorkSizeError
from sysid.models import (
    ACTUATOR_SETS,
    CONFIG_NAMES,
    DoubleIntegrator,
    LumpedModel,
    PitchModel,
    UntrimmedHoverWarning,
    as_lumped,
    builtin_models,
    load_model,
)
from sysid.units import ImplausibleInputWarning, state_from_deg, warn_if_not_si

try:
    __version__: str = _dist_version("sfe-workbench")
except PackageNotFoundError:  # pragma: no cover - a source tree that was never installed
    __version__ = "0+unknown"

#: identification names and the module each lives in (imported on first access)
_LAZY = {
    "FitReport": "sysid.identify",
    "fit_log": "sysid.identify",
    "FlightLog": "sysid.flight_log",
    "read_log": "sysid.logs",
    "PrepConfig": "sysid.preprocess",
    "Prepared": "sysid.preprocess",
    "prepare": "sysid.preprocess",
    "PhaseConfig": "sysid.phases",
    "LagFit": "sysid.lag",
    "fit_lag": "sysid.lag",
    "report_files": "sysid.report",
    "DetectConfig": "sysid.manoeuvres",
    "detect_manoeuvres": "sysid.manoeuvres",
    "authority_check": "sysid.authority",
    "fit_moment_iv": "sysid.closed_loop",
    "fit_moment_oe": "sysid.closed_loop",
    "tsls": "sysid.closed_loop",
    "METHODS": "sysid.selection",
}


def __getattr__(name: str):
    if name in _LAZY:
        value = getattr(import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'sysid' has no attribute {name!r}")


__all__ = [
    "__version__",
    "ACTUATOR_SETS",
    "CONFIG_NAMES",
    "DoubleIntegrator",
    "FitReport",
    "FlightLog",
    "ImplausibleInputWarning",
    "METHODS",
    "InputError",
    "LagFit",
    "LogError",
    "LumpedModel",
    "ModelError",
    "DetectConfig",
    "PhaseConfig",
    "PitchModel",
    "PrepConfig",
    "Prepared",
    "UntrimmedHoverWarning",
    "WorkSizeError",
    "WorkbenchError",
    "as_lumped",
    "authority_check",
    "builtin_models",
    "detect_manoeuvres",
    "fit_lag",
    "fit_log",
    "fit_moment_iv",
    "fit_moment_oe",
    "load_model",
    "prepare",
    "read_log",
    "report_files",
    "state_from_deg",
    "tsls",
    "warn_if_not_si",
]
