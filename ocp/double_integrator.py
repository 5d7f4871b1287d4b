"""Closed-form minimum-time control of the double integrator with asymmetric bounds.

System ``x1' = x2, x2' = u``, ``u in [u_lo, u_hi]``, ``u_lo < 0 < u_hi`` (science §1.1, 3.1); it is
also the quadcopter pitch axis without actuator dynamics (``x1 = theta``, ``x2 = q``).

Switching curve through the origin (the states that reach the origin on one arc)::

    x1 = Gamma(x2) = -x2 |x2| / (2 |u_stop|),  u_stop = u_hi for x2 < 0, u_lo for x2 > 0

(science §3.1 writes ``2 u_stop``; with the signed ``u_lo < 0`` the magnitude is what is meant: a
state moving right must stop to the left of the origin). With ``s = x1 - Gamma(x2)``, states with
``s > 0`` apply ``u_lo`` until they meet the ``u_hi`` branch of the curve, then ``u_hi``; states
with ``s < 0`` the mirror. For ``u_lo = -1, u_hi = 1`` this is Athans & Falb's
``s = x1 + x2 |x2| / 2``; the thesis' ``x1 > x2 |x2| / 2`` is a typo (science §1.1).

The law is exactly time-optimal for this system (Pontryagin: bang-bang, at most one switch,
and the synthesis is unique). Sampled at a fixed ``dt`` it chatters on the curve and loses
O(dt) time.
"""

from __future__ import annotations

import numpy as np

from sysid.errors import InputError

__all__ = ["brs_boundary", "feedback", "frs_boundary", "switching_curve", "switching_function",
           "time_from_origin", "time_to_origin"]


def _bounds(u_lo: float, u_hi: float) -> tuple[float, float]:
    if not (u_lo < 0 < u_hi):
        raise InputError(f"bounds [{u_lo}, {u_hi}] are invalid: need u_lo < 0 < u_hi")
    return float(u_lo), float(u_hi)


def switching_curve(x2: np.ndarray, u_lo: float = -1.0, u_hi: float = 1.0) -> np.ndarray:
    """``x1`` on the switching curve for rates ``x2`` (any shape)."""
    u_lo, u_hi = _bounds(u_lo, u_hi)
    x2 = np.asarray(x2, dtype=float)
    stop = np.where(x2 < 0, u_hi, -u_lo)
    return -x2 * np.abs(x2) / (2.0 * stop)


def switching_function(x1: np.ndarray, x2: np.ndarray, u_lo: float = -1.0,
                       u_hi: float = 1.0) -> np.ndarray:
    """``s = x1 - Gamma(x2)``: > 0 right of the curve (apply ``u_lo`` first), < 0 left."""
    return np.asarray(x1, dtype=float) - switching_curve(x2, u_lo, u_hi)


def time_to_origin(x1: np.ndarray, x2: np.ndarray, u_lo: float = -1.0,
                   u_hi: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum time ``t_B`` from ``(x1, x2)`` to the origin, with its two arcs.

    Parameters
    ----------
    x1, x2 : arrays of one shape
        States (position, rate).
    u_lo, u_hi : float
        Input bounds.

    Returns
    -------
    t : array
        Minimum time [s].
    t1 : array
        Duration of the first arc (before the switch) [s].
    u1 : array
        Input of the first arc (``u_lo`` or ``u_hi``); the second arc uses the other bound.

    Examples
    --------
    >>> t, t1, u1 = time_to_origin(0.0, 1.0)
    >>> round(float(t), 6) == round(1 + 2 ** 0.5, 6)
    True
    """
    u_lo, u_hi = _bounds(u_lo, u_hi)
    x1, x2 = np.broadcast_arrays(np.asarray(x1, float), np.asarray(x2, float))
    s = switching_function(x1, x2, u_lo, u_hi)
    k = u_hi * -u_lo / (u_hi - u_lo)                  # harmonic-type mean of the bounds
    # s >= 0: u_lo, then u_hi along the x2 < 0 branch; x1 - x2^2 / (2 u_lo) is invariant
    c_pos = np.maximum(x1 - x2**2 / (2 * u_lo), 0.0)
    xm_pos = -np.sqrt(2 * k * c_pos)
    t1_pos = (xm_pos - x2) / u_lo
    t_pos = t1_pos + xm_pos / -u_hi
    # s < 0: u_hi, then u_lo along the x2 > 0 branch
    c_neg = np.maximum(-(x1 - x2**2 / (2 * u_hi)), 0.0)
    xm_neg = np.sqrt(2 * k * c_neg)
    t1_neg = (xm_neg - x2) / u_hi
    t_neg = t1_neg + xm_neg / -u_lo
    pos = s >= 0
    return (np.where(pos, t_pos, t_neg), np.maximum(np.where(pos, t1_pos, t1_neg), 0.0),
            np.where(pos, u_lo, u_hi))


def time_from_origin(x1: np.ndarray, x2: np.ndarray, u_lo: float = -1.0,
                     u_hi: float = 1.0) -> np.ndarray:
    """Minimum time ``t_F`` from the origin to ``(x1, x2)``: ``t_B(x1, -x2)`` (time reversal)."""
    return time_to_origin(x1, -np.asarray(x2, dtype=float), u_lo, u_hi)[0]


def feedback(x1: np.ndarray, x2: np.ndarray, u_lo: float = -1.0, u_hi: float = 1.0
             ) -> np.ndarray:
    """Time-optimal feedback ``u(x)``: ``u_lo`` right of the curve, ``u_hi`` left, 0 at rest."""
    u_lo, u_hi = _bounds(u_lo, u_hi)
    x1, x2 = np.broadcast_arrays(np.asarray(x1, float), np.asarray(x2, float))
    s = switching_function(x1, x2, u_lo, u_hi)
    on_curve = np.where(x2 < 0, u_hi, np.where(x2 > 0, u_lo, 0.0))
    return np.where(s > 0, u_lo, np.where(s < 0, u_hi, on_curve))


def brs_boundary(T: float, u_lo: float = -1.0, u_hi: float = 1.0, n: int = 200) -> np.ndarray:
    """Closed boundary ``{t_B = T}`` of the backward reachable set of the origin.

    Each boundary state runs a first arc of ``T - t2`` then ``t2`` along the curve into the
    origin, for ``t2`` in ``[0, T]``, on both sides of the curve.

    Returns
    -------
    array, shape (2 n, 2)
        Boundary points ``(x1, x2)``, counter-clockwise, not repeated at the end.
    """
    u_lo, u_hi = _bounds(u_lo, u_hi)
    if not T > 0:
        raise InputError(f"T = {T!r} is invalid: must be > 0")
    t2 = np.linspace(0.0, T, n, endpoint=False)
    pts = []
    for u_first, u_last in ((u_lo, u_hi), (u_hi, u_lo)):
        t1 = T - t2
        xm2 = -u_last * t2                       # on the curve, t2 before the origin
        xm1 = 0.5 * u_last * t2**2
        x2 = xm2 - u_first * t1
        x1 = xm1 - x2 * t1 - 0.5 * u_first * t1**2
        pts.append(np.column_stack([x1, x2]))
    poly = np.vstack(pts)
    area2 = np.sum(poly[:, 0] * np.roll(poly[:, 1], -1) - np.roll(poly[:, 0], -1) * poly[:, 1])
    return poly if area2 > 0 else poly[::-1]


def frs_boundary(T: float, u_lo: float = -1.0, u_hi: float = 1.0, n: int = 200) -> np.ndarray:
    """Closed boundary ``{t_F = T}`` of the forward reachable set from the origin, (2 n, 2)."""
    b = brs_boundary(T, u_lo, u_hi, n)
    return (b * np.array([1.0, -1.0]))[::-1]
