"""The shipped actuator time-constant sets (``default``, ``updated``, ``none``) and TOML reading."""

from __future__ import annotations

import sys
from importlib import resources

from sysid.errors import ModelError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

__all__ = ["ACTUATOR_SETS", "LAG_CHOICES", "load_tau_set", "read_toml"]

ACTUATOR_SETS: tuple[str, ...] = ("default", "updated", "none")
#: rotor-lag choices of identification: identify it from the gyro, or one of the tau sets
LAG_CHOICES: tuple[str, ...] = ("identify", *ACTUATOR_SETS)


def read_toml(text: str, origin: str) -> dict:
    """Parsed TOML ``text``; ModelError naming ``origin`` when it is not valid TOML."""
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{origin}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ModelError(f"{origin}: not a model file (nested too deeply)") from None


def load_tau_set(actuator: str) -> tuple[float, float, float, float] | None:
    """Time constants [s] of motors 1-4 for ``"default"`` or ``"updated"``; None for ``"none"``."""
    if actuator == "none":
        return None
    if actuator not in ACTUATOR_SETS:
        raise ModelError(f"actuator = {actuator!r} is invalid: choose one of "
                         f"{', '.join(ACTUATOR_SETS)}")
    text = resources.files("sysid").joinpath(f"data/actuators/{actuator}.toml").read_text()
    return tuple(float(t) for t in read_toml(text, actuator)["tau_s"])
