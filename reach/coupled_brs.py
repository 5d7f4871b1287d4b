"""The minimum time to bring pitch and roll back to level together, the two axes sharing the
rotors (SPEC §11): an interval that holds the exact time, exact where its ends meet.

Each axis is its lumped model (science §1.3) with the linear moment and one rotor lag for both
(:func:`shared_lag`: the rotors are shared); a differential
``|Uq| <= f D`` gives the pitch axis the accelerations ``(M0 - M2 f D) / I_yy`` to
``(M0 + M1 f D) / I_yy`` (:func:`split_lumped`), and the rotor box allows
``|Uq| + |Up| <= D`` (:mod:`reach.coupled`). The target is ``theta = phi = 0`` at rest (no wraps).

``upper``
    The best fixed split: pitch gets ``f`` of ``D`` and roll ``1 - f`` for the whole recovery,
    each axis flying its own exact minimum-time law (:func:`ocp.lumped.min_time`), ``f`` on a
    grid of :data:`SPLITS` values. It is a recovery the rotors can fly, so the exact time is at
    most this.
``lower``
    The largest of two kinds of bound, each a recovery no input in the box can beat:

    * each axis alone with its full authority (the uncoupled bound: the coupled recovery is
      never faster than the slower single axis);
    * for a direction ``c``, the combination ``y = c1 theta + c2 phi`` is a
      lumped model whose input lies between the extremes of ``c . a`` over the four corners of
      the acceleration set (the image of the square, a quadrilateral); ``y`` must reach zero too.

    From rest at ``theta = phi``, the direction ``(1, 1)`` gives the fixed split's time: there
    the interval closes and the split ``f = 1/2`` is exactly time-optimal (the double
    integrator's ``2 sqrt((|theta| + |phi|) / u)``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocp.lumped import min_time
from reach.coupled import check_linear, check_pair, differential_limit
from sysid.models import DoubleIntegrator, LumpedModel, PitchModel

__all__ = ["CoupledTime", "DIRECTIONS", "SPLITS", "coupled_min_time", "shared_lag",
           "split_lumped"]

#: fractions of ``D`` given to the pitch axis by the fixed-split upper bound
SPLITS: int = 21
#: directions ``c`` of the combined lower bounds, over [0, pi) (0 and pi/2 are the axes)
DIRECTIONS: int = 32


def _accel(model: PitchModel, u: float) -> float:
    """Angular acceleration [rad/s^2] of the linear model at the differential ``u``."""
    return (model.M0 + model.M1 * max(u, 0.0) + model.M2 * min(u, 0.0)) / model.inertia


def _lumped(lo: float, hi: float, tau: float | None) -> LumpedModel | DoubleIntegrator | None:
    if not lo < 0.0 < hi:
        return None
    return DoubleIntegrator(lo, hi) if tau is None else LumpedModel(lo, hi, tau)


def shared_lag(pitch: PitchModel, roll: PitchModel) -> float | None:
    """The one rotor lag [s] of both axes: the mean of the two models' mean lags (they are
    estimates of the same rotors' lag), the one that has lags, or None without lags."""
    taus = [m.tau_mean for m in (pitch, roll) if m.tau_mean is not None]
    return float(np.mean(taus)) if taus else None


def split_lumped(model: PitchModel, fraction: float, tau: float | None
                 ) -> LumpedModel | DoubleIntegrator | None:
    """The lumped model of ``model`` with its differential limited to ``fraction`` of ``D``
    and the lag ``tau`` [s] (None: none), or None when that cannot hold the trim.

    >>> from sysid import load_model
    >>> m = load_model("neutral")
    >>> s = split_lumped(m, 1.0, m.tau_mean)
    >>> (s.u_lo, s.u_hi, s.tau) == (m.u_lo, m.u_hi, m.tau_mean)
    True
    """
    d = fraction * differential_limit(model)
    return _lumped(_accel(model, -d), _accel(model, d), tau)


@dataclass(frozen=True)
class CoupledTime:
    """The interval of :func:`coupled_min_time`, each array of shape (n,) [s].

    Attributes
    ----------
    lower, upper : the bounds on the exact coupled minimum time
    uncoupled : the slower axis alone with its full authority and the shared lag (part of
        ``lower``)
    split : the pitch share of ``D`` at ``upper``
    """

    lower: np.ndarray
    upper: np.ndarray
    uncoupled: np.ndarray
    split: np.ndarray

    def exact(self, tol: float = 1e-9) -> np.ndarray:
        """Where the interval is closed to ``tol`` relative: the exact time is known."""
        return self.upper - self.lower <= tol * np.maximum(self.upper, 1e-300)


def _times(model, x, v, a) -> np.ndarray:
    if model is None:
        return np.full(np.shape(x), np.inf)
    return min_time(model, x, v, a, wraps=0).time


def coupled_min_time(pitch: PitchModel, roll: PitchModel, theta, q, phi, p, a_q=0.0, a_p=0.0,
                     splits: int = SPLITS, directions: int = DIRECTIONS) -> CoupledTime:
    """Bounds on the minimum time to level of both axes (module docstring).

    Parameters
    ----------
    pitch, roll : PitchModel
        The two axes of one rotor box, linear structure.
    theta, q, phi, p : arrays (n,) or scalars
        Pitch angle [rad], pitch rate [rad/s], roll angle [rad], roll rate [rad/s].
    a_q, a_p : arrays (n,) or scalars
        Angular accelerations [rad/s^2] (the lumped lag states; ignored without lags).
    splits, directions : int
        Grid sizes of the fixed split and of the combined directions.

    Examples
    --------
    Both axes at rest 20 deg off level, no lags: the interval closes at the even split:

    >>> from sysid import load_model
    >>> from sysid.axis_view import axis_model
    >>> m = load_model("neutral", "none")
    >>> r = axis_model(m, "roll")
    >>> t = coupled_min_time(m, r, np.radians(20.0), 0.0, np.radians(20.0), 0.0)
    >>> bool(t.exact()[0]), float(t.split[0])
    (True, 0.5)
    """
    check_pair(pitch, roll)
    check_linear(pitch, roll)
    theta, q, phi, p, a_q, a_p = (np.atleast_1d(v).astype(float) for v in
                                  np.broadcast_arrays(theta, q, phi, p, a_q, a_p))
    tau = shared_lag(pitch, roll)
    fractions = np.linspace(0.0, 1.0, splits)
    t_p = np.stack([_times(split_lumped(pitch, f, tau), theta, q, a_q) for f in fractions])
    t_r = np.stack([_times(split_lumped(roll, 1.0 - f, tau), phi, p, a_p) for f in fractions])
    worst = np.maximum(t_p, t_r)
    best = np.argmin(worst, axis=0)
    upper = worst[best, np.arange(theta.size)]
    uncoupled = np.maximum(t_p[-1], t_r[0])
    lower = np.maximum(uncoupled, _combined_bound(pitch, roll, (theta, q, a_q), (phi, p, a_p),
                                                  directions, tau))
    return CoupledTime(lower, upper, uncoupled, fractions[best])


def _combined_bound(pitch, roll, xq, xp, directions: int, tau: float | None) -> np.ndarray:
    """The largest direction bound (module docstring) over ``directions`` angles."""
    d = differential_limit(pitch)
    corners = np.array([[_accel(pitch, u), _accel(roll, v)]
                        for u, v in ((d, 0.0), (-d, 0.0), (0.0, d), (0.0, -d))])
    out = np.zeros(xq[0].shape)
    for ang in np.linspace(0.0, np.pi, directions, endpoint=False):
        c = np.array([np.cos(ang), np.sin(ang)])
        proj = corners @ c
        model = _lumped(proj.min(), proj.max(), tau)
        if model is None:                # the trim on the set's edge: no bound this way
            continue
        y = [c[0] * a + c[1] * b for a, b in zip(xq, xp, strict=True)]
        out = np.maximum(out, _times(model, *y))
    return out
