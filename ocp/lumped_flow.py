"""Exact flows of the lumped lag model (science §1.3, 3.2): the state after a held command,
after a sequence of bang arcs, and the extremal states that reach the origin in a given time.

Model ``theta' = q, q' = a, a' = (u - a) / tau`` (the no-lag model: ``q' = u``). Angles in rad,
rates in rad/s, ``a`` and ``u`` in rad/s^2, times in s.
"""

from __future__ import annotations

import numpy as np

from sysid.errors import InputError
from sysid.models import DoubleIntegrator, LumpedModel, PitchModel, as_lumped

__all__ = ["flow", "model_flow", "follow_arcs", "arc_flow", "extremal_states"]


def flow(theta, q, a, u, t, tau: float, exp=None):
    """Exact state after holding the command ``u`` for ``t`` seconds (science §3.2 phase 1).

    All arguments broadcast; angles in rad, rates in rad/s, ``a`` and ``u`` in rad/s^2,
    ``t`` and ``tau`` in s. ``exp`` (default numpy's) may be ``casadi.exp`` to build the same
    flow as a symbolic expression (the OCP's exact interval integrator).
    """
    if exp is None:
        t, a = np.asarray(t, float), np.asarray(a, float)
        exp = np.exp
    e = exp(-t / tau)
    d = a - u
    a1 = u + d * e
    q1 = q + u * t + d * tau * (1 - e)
    th1 = theta + q * t + 0.5 * u * t**2 + d * tau * (t - tau * (1 - e))
    return th1, q1, a1


def model_flow(model: LumpedModel | DoubleIntegrator | PitchModel, theta, q, a, u, t,
               exp=None):
    """Exact flow of either model under a held command ``u`` [rad/s^2] for ``t`` [s].

    Returns ``(theta [rad], q [rad/s], a [rad/s^2])``. The lumped model uses :func:`flow`; the
    double integrator (no lag) has ``a = u``. A :class:`~sysid.models.PitchModel` is taken as
    its lumped model (:func:`sysid.models.as_lumped`). ``exp = casadi.exp`` builds the flow as
    a symbolic expression of symbolic arguments (see :func:`flow`).
    """
    model = as_lumped(model)
    if isinstance(model, LumpedModel):
        return flow(theta, q, a, u, t, model.tau, exp)
    if exp is not None:                  # symbolic: no numpy arrays
        return theta + q * t + 0.5 * u * t**2, q + u * t, u
    t = np.asarray(t, float)
    q1 = q + u * t
    return theta + q * t + 0.5 * u * t**2, q1, np.broadcast_to(u, np.shape(q1)).astype(float)


def follow_arcs(theta, q, a, arcs_u: np.ndarray, arcs_t: np.ndarray, tau: float):
    """Apply arcs ``(u_k [rad/s^2], t_k [s])``, shape (n, k) each, with the exact lumped flow
    of lag ``tau`` [s]; returns the end state ``(theta, q, a)`` (n,) [rad, rad/s, rad/s^2]."""
    for k in range(arcs_u.shape[-1]):
        theta, q, a = flow(theta, q, a, arcs_u[..., k], arcs_t[..., k], tau)
    return theta, q, a


def arc_flow(model: LumpedModel | DoubleIntegrator | PitchModel, theta: float, q: float, a: float,
             arc_u: np.ndarray, arc_t: np.ndarray, t: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """States and commands at times ``t`` along held arcs, by the exact flow.

    Parameters
    ----------
    model : LumpedModel, DoubleIntegrator or PitchModel (:func:`sysid.models.as_lumped`)
    theta, q, a : float
        Start state [rad, rad/s, rad/s^2] (``a`` is ignored without a lag).
    arc_u, arc_t : arrays (k,)
        Arc commands [rad/s^2] and durations [s] (zeros allowed).
    t : array (m,)
        Times from the start [s], in ``[0, sum(arc_t)]``.

    Returns
    -------
    theta, q, a, u : arrays (m,)
        State [rad, rad/s, rad/s^2] at ``t`` and the command [rad/s^2] held from ``t`` on
        (at the end: the last arc of positive length). Without a lag ``a = u``.
    """
    model = as_lumped(model)
    arc_u, arc_t = np.asarray(arc_u, float), np.asarray(arc_t, float)
    t = np.asarray(t, float)
    ends = np.cumsum(arc_t)
    dur = np.clip(t[:, None] - (ends - arc_t)[None, :], 0.0, arc_t[None, :])   # (m, k)
    th, qq, aa = (np.full(t.shape, float(v)) for v in (theta, q, a))
    for k in range(arc_u.size):
        th, qq, aa = model_flow(model, th, qq, aa, arc_u[k], dur[:, k])
    positive = np.nonzero(arc_t > 0)[0]
    last = int(positive[-1]) if positive.size else 0
    k = np.minimum(np.searchsorted(ends, t, side="right"), last)
    u = arc_u[k]
    if isinstance(model, DoubleIntegrator):
        aa = u.copy()
    return th, qq, aa, u


def extremal_states(model: LumpedModel | PitchModel, T: float, n: int,
                    direction: str = "backward") -> np.ndarray:
    """States joined to hover in exactly ``T`` by bang-bang arcs with up to two switches.

    For the lumped model (linear, one bounded input) the set reachable from hover in time
    ``T`` is convex, every state on its boundary is reached by such arcs, and so is every
    state on the boundary of the set that reaches hover in ``T`` (``{min_time <= T}``: hover
    is an equilibrium, so these sets grow with ``T``). Their convex hull is therefore an
    inner approximation of either set that converges as ``n`` grows.

    Parameters
    ----------
    model : LumpedModel or PitchModel
        A pitch model is taken as its lumped model with its mean lag
        (:func:`sysid.models.as_lumped`); one without lags, and anything else, is a TypeError.
    T : float
        Duration [s], > 0.
    n : int
        Points per edge of the lattice of arc durations ``t1 + t2 + t3 = T`` (>= 2); both
        patterns ``(u_hi, u_lo, u_hi)`` and ``(u_lo, u_hi, u_lo)``.
    direction : {"backward", "forward"}
        ``backward``: states that reach hover (from which the arcs end at hover);
        ``forward``: states reached from hover.

    Returns
    -------
    array, shape (n (n + 1), 3)
        ``(theta [rad], q [rad/s], a [rad/s^2])`` per row.
    """
    model = as_lumped(model)
    if not isinstance(model, LumpedModel):
        raise TypeError("extremal_states expects a model with a lag (LumpedModel or "
                        f"PitchModel with rotor lags), got {type(model).__name__}")
    if direction not in ("backward", "forward"):
        raise InputError(f"direction = {direction!r} is invalid: choose backward or forward")
    if not (np.isfinite(T) and T > 0) or int(n) != n or n < 2:
        raise InputError(f"T = {T!r}, n = {n!r} is invalid: need T > 0 and an integer n >= 2")
    i, j = np.triu_indices(int(n))                        # i <= j: a lattice of the simplex
    t1, t2 = i / (n - 1) * T, (j - i) / (n - 1) * T
    t3 = np.maximum(T - t1 - t2, 0.0)
    out = []
    for ua, ub in ((model.u_hi, model.u_lo), (model.u_lo, model.u_hi)):
        x = (np.zeros(t1.size),) * 3
        if direction == "forward":
            x = follow_arcs(*x, np.array([ua, ub, ua]), np.column_stack([t1, t2, t3]),
                            model.tau)
        else:                                # the arcs in reverse order, backward in time
            x = follow_arcs(*x, np.array([ua, ub, ua]), -np.column_stack([t3, t2, t1]),
                            model.tau)
        out.append(np.column_stack(x))
    return np.vstack(out)
