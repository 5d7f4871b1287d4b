"""The rotation axes of the quad-X frame and how its four rotors act on each.

Motors in Betaflight's order: 1 rear-right, 2 front-right, 3 rear-left, 4 front-left. Each axis
has a differential of the rotor signals, positive where it turns the frame the positive way:

* pitch (nose up): ``Uq = w2 + w4 - w1 - w3`` (front minus aft);
* roll (right side down, Betaflight's positive roll rate): ``Up = w3 + w4 - w1 - w2`` (left
  minus right).

``SIGNS[axis]`` is the sign of each motor in that differential, ``POSITIVE[axis]`` the motors
on its positive side (the ones at the maximum for a positive bang input).
"""

from __future__ import annotations

import numpy as np

from sysid.errors import InputError

__all__ = ["AXES", "SIGNS", "POSITIVE", "check_axis"]

AXES: tuple[str, ...] = ("pitch", "roll")
SIGNS: dict[str, np.ndarray] = {"pitch": np.array([-1.0, 1.0, -1.0, 1.0]),
                                "roll": np.array([-1.0, -1.0, 1.0, 1.0])}
POSITIVE: dict[str, np.ndarray] = {axis: s > 0 for axis, s in SIGNS.items()}


def check_axis(axis: str) -> str:
    """``axis`` if it is one of :data:`AXES`, else InputError (a ValueError) naming them.

    >>> check_axis("roll")
    'roll'
    """
    if axis not in AXES:
        raise InputError(f"axis = {axis!r} is invalid: choose one of {', '.join(AXES)}")
    return axis
