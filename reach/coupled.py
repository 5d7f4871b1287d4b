"""Pitch and roll share the four rotors: the authority one axis leaves the other (SPEC §11).

With every rotor signal in ``[lo, hi]`` and the collective and yaw free, the differentials
``Uq = w2 + w4 - w1 - w3`` and ``Up = w3 + w4 - w1 - w2`` (:mod:`sysid.axes`) range over the
image of the rotor box, a zonotope whose four generators are ``(-1, -1)``, ``(1, -1)``,
``(-1, 1)`` and ``(1, 1)`` times ``hi - lo``. Opposite generators add up, so the image is the
square ``|Uq| + |Up| <= 2 (hi - lo)``: a roll differential ``Up`` leaves the pitch axis
``|Uq| <= 2 (hi - lo) - |Up|``, and through the linear moment models (science §1.2, §1.3b) the
pitch accelerations

    a_hi(Up) = (M0 + M1 (D - |Up|)) / I_yy,   a_lo(Up) = (M0 - M2 (D - |Up|)) / I_yy,

``D = 2 (hi - lo)``, at the roll acceleration ``(L0 + L1 max(Up, 0) + L2 min(Up, 0)) / I_xx``.
Holding the collective would shrink the set further; it is left free here.
"""

from __future__ import annotations

import numpy as np

from sysid.errors import ModelError
from sysid.models import PitchModel

__all__ = ["authority_left", "check_linear", "check_pair", "differential_limit",
           "roll_differential"]


def check_pair(pitch: PitchModel, roll: PitchModel) -> None:
    """ModelError unless ``pitch`` and ``roll`` are a pitch and a roll model of one rotor box
    (per-motor models with the same rotor limits)."""
    for m in (pitch, roll):
        if not isinstance(m, PitchModel):
            raise TypeError(f"need per-motor models, got {type(m).__name__}")
    if pitch.axis != "pitch" or roll.axis != "roll":
        raise ModelError(f"need a pitch and a roll model, got {pitch.axis} and {roll.axis}")
    if (pitch.rotor_min_eRPM, pitch.rotor_max_eRPM) != (roll.rotor_min_eRPM,
                                                        roll.rotor_max_eRPM):
        raise ModelError("the pitch and roll models must share the rotor limits")


def check_linear(*models: PitchModel) -> None:
    """ModelError unless every model has the linear moment structure."""
    for m in models:
        if m.structure != "linear":
            raise ModelError(f"model {m.name!r} has the {m.structure} structure: the authority "
                             "curve is derived for the linear one")


def differential_limit(model: PitchModel) -> float:
    """``D = 2 (hi - lo)`` [rotor units]: the largest ``|Uq| + |Up|`` the rotor box allows."""
    return 2.0 * (model.rotor_max_eRPM - model.rotor_min_eRPM)


def roll_differential(roll: PitchModel, a_roll: np.ndarray) -> np.ndarray:
    """The roll differential ``Up`` [rotor units] that gives the roll acceleration ``a_roll``
    [rad/s^2] (the inverse of the linear roll moment; NaN beyond the roll authority)."""
    a = np.asarray(a_roll, float)
    d = differential_limit(roll)
    m = a * roll.inertia - roll.M0
    up = np.where(m >= 0, m / roll.M1, m / roll.M2)
    return np.where(np.abs(up) <= d * (1 + 1e-12), up, np.nan)


def authority_left(pitch: PitchModel, roll: PitchModel, a_roll: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """The pitch-down and pitch-up accelerations [rad/s^2] left at each roll acceleration
    ``a_roll`` [rad/s^2] (module docstring); NaN beyond the roll authority.

    Examples
    --------
    At zero roll moment the pitch axis keeps its whole range:

    >>> from sysid.models import PitchModel
    >>> kw = dict(hover_eRPM=[1150.0] * 4, rotor_min_eRPM=200.0, rotor_max_eRPM=2100.0)
    >>> p = PitchModel("p", I_yy=1e-3, M0=0.0, M1=1e-4, M2=1e-4, **kw)
    >>> r = PitchModel("r", I_yy=1e-3, M0=0.0, M1=1e-4, M2=1e-4, axis="roll", **kw)
    >>> lo, hi = authority_left(p, r, [0.0, r.u_hi])
    >>> bool(np.isclose(hi[0], p.u_hi) and np.isclose(lo[0], p.u_lo)), float(hi[1])
    (True, 0.0)
    """
    check_pair(pitch, roll)
    check_linear(pitch, roll)
    left = differential_limit(pitch) - np.abs(roll_differential(roll, a_roll))
    return ((pitch.M0 - pitch.M2 * left) / pitch.inertia,
            (pitch.M0 + pitch.M1 * left) / pitch.inertia)
