"""The recovery target shared by every solver, law and report: hover, the safe box, angle wraps.

science §3: a recovery ends at hover (theta = q = 0, a = 0); the thesis counts a return once the
state is inside the safe box |theta| < 5 deg, |q| < 1 deg/s. The attitude theta = 2 pi k is the
same as 0, so solvers may target any ``2 pi k`` with ``|k - k0| <= wraps`` (``k0`` the multiple
nearest to the start angle) and keep the fastest.
"""

from __future__ import annotations

import math

__all__ = ["SAFE_THETA", "SAFE_Q", "SAFE_BOX", "DEFAULT_WRAPS"]

#: half-width of the safe box in pitch angle [rad] (5 deg)
SAFE_THETA: float = math.radians(5.0)
#: half-width of the safe box in pitch rate [rad/s] (1 deg/s)
SAFE_Q: float = math.radians(1.0)
#: the safe box ``(theta, q)`` half-widths [rad, rad/s]
SAFE_BOX: tuple[float, float] = (SAFE_THETA, SAFE_Q)
#: angle wraps searched by default by every solver, law and command (science §3.3: flips allowed)
DEFAULT_WRAPS: int = 1
