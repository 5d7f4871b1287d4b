"""Models of the workbench: model types, the thesis configurations, and identification."""

from sysid.models import (
    ACTUATOR_SETS,
    CONFIG_NAMES,
    DoubleIntegrator,
    LumpedModel,
    ModelError,
    PitchModel,
    builtin_models,
    load_model,
)

__all__ = [
    "ACTUATOR_SETS",
    "CONFIG_NAMES",
    "DoubleIntegrator",
    "LumpedModel",
    "ModelError",
    "PitchModel",
    "builtin_models",
    "load_model",
]
