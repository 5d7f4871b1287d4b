"""The settings of a closed-loop replay (:mod:`verification.replay`): the windows, the
replayed span and a degraded rotor, and the lumped model such a rotor leaves."""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, replace

import numpy as np

from ocp.target import DEFAULT_WRAPS
from sysid.errors import InputError
from sysid.models import LumpedModel, PitchModel

__all__ = ["Degrade", "ReplayConfig", "degraded_lumped", "parse_degrade", "rotor_max"]


@dataclass(frozen=True)
class Degrade:
    """Motor ``motor`` (1-4, Betaflight order) keeps ``fraction`` of its maximum command from
    ``t_s`` [s] after the replay's start."""

    motor: int
    fraction: float
    t_s: float

    def __post_init__(self) -> None:
        if self.motor not in (1, 2, 3, 4):
            raise InputError(f"degrade motor = {self.motor!r} is invalid: choose 1-4")
        if not (math.isfinite(self.fraction) and 0 < self.fraction < 1):
            raise InputError(f"degrade fraction = {self.fraction!r} is invalid: must lie in "
                             "(0, 1)")
        if not (math.isfinite(self.t_s) and self.t_s >= 0):
            raise InputError(f"degrade time = {self.t_s!r} is invalid: must be >= 0 s")


def parse_degrade(text: str) -> Degrade:
    """``"MOTOR:FRACTION@T_S"``, e.g. ``"2:0.6@30"``, as a :class:`Degrade`."""
    m = re.fullmatch(r"\s*(\d+)\s*:\s*([0-9.eE+-]+)\s*@\s*([0-9.eE+-]+)\s*", text)
    if m is None:
        raise InputError(f"--degrade {text!r} is invalid: use MOTOR:FRACTION@T_S, e.g. 2:0.6@30")
    return Degrade(int(m.group(1)), _number(m.group(2), text), _number(m.group(3), text))


def _number(part: str, text: str) -> float:
    try:
        return float(part)
    except ValueError:
        raise InputError(f"--degrade {text!r} is invalid: {part!r} is not a number") from None


@dataclass(frozen=True)
class ReplayConfig:
    """Windows [s], the filter's guard and hand-back shares of ``T_back``, the replayed span
    of the log [s from its start] (``None``: all of it) and the degraded rotor.

    The filter keeps its lumped model within ``(1 - guard) T_back``: the guard covers the
    lumped model's mismatch with the plant it protects (rotor lags per motor, a moment that
    grows with the square of the rotor speed, the rate loop's realization of a bang)."""

    T_back: float = 0.3
    T_forward: float = 0.1
    guard: float = 0.1
    hand_back: float = 0.2
    wraps: int = DEFAULT_WRAPS
    n_traj: int = 1000
    start_s: float | None = None
    end_s: float | None = None
    degrade: Degrade | None = None

    def __post_init__(self) -> None:
        for name in ("T_back", "T_forward"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{name} = {v!r} is invalid: must be a finite number > 0 s")
        if not (0 <= self.guard < 1 and 0 <= self.hand_back <= 1 - self.guard):
            raise InputError(f"guard = {self.guard!r}, hand_back = {self.hand_back!r} are "
                             "invalid: need 0 <= guard < 1 and 0 <= hand_back <= 1 - guard")

    @property
    def filter_T_back(self) -> float:
        """The window [s] the filter keeps its own model in: ``(1 - guard) T_back``."""
        return (1.0 - self.guard) * self.T_back


def rotor_max(model: PitchModel, degrade: Degrade | None) -> np.ndarray:
    """Each motor's largest command (4,) [model units] under ``degrade``."""
    hi = np.full(4, float(model.rotor_max_eRPM))
    if degrade is not None:
        hi[degrade.motor - 1] *= degrade.fraction
    return hi


def degraded_lumped(model: PitchModel, degrade: Degrade | None) -> LumpedModel:
    """The lumped model (science §1.3) with the degraded motor's maximum: the bangs are the
    moments of the rotor box's corners with that motor clipped."""
    lm = model.lumped()
    if not isinstance(lm, LumpedModel):
        raise InputError(f"model {model.name!r} has no rotor lags (tau_s): the replay needs "
                         "them")
    if degrade is None:
        return lm
    hi = rotor_max(model, degrade)
    u = [float(model.moment(np.minimum(model.bang_commands(s), hi))) / model.inertia
         for s in (-1.0, 1.0)]
    return replace(lm, u_lo=u[0], u_hi=u[1])
