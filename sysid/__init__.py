"""Models of the workbench: model types, the thesis configurations, and identification."""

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

__all__ = [
    "__version__",
    "ACTUATOR_SETS",
    "CONFIG_NAMES",
    "DoubleIntegrator",
    "ImplausibleInputWarning",
    "InputError",
    "LogError",
    "LumpedModel",
    "ModelError",
    "PitchModel",
    "UntrimmedHoverWarning",
    "WorkSizeError",
    "WorkbenchError",
    "as_lumped",
    "builtin_models",
    "load_model",
    "state_from_deg",
    "warn_if_not_si",
]
