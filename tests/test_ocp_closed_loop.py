"""The exact law in closed loop on the lumped plant, against the exact minimum time.

The plant is stepped here with its own zero-order-hold discretization (matrix exponential of the
lumped model, independent of ``ocp.lumped.flow``). Along any trajectory ``t + T(x(t)) >= T0``
(Bellman: ``T`` is the optimal time-to-go), so the closed loop's predicted arrival can only be
late; sampling makes it late by an amount that must vanish as ``dt -> 0``.
"""

import numpy as np
import pytest
from scipy.linalg import expm

from ocp import ExactLaw, min_time
from sysid.models import load_model


def zoh(m, dt):
    """Exact ZOH matrices of theta' = q, q' = a, a' = (u - a) / tau."""
    A = np.array([[0, 1, 0], [0, 0, 1], [0, 0, -1 / m.tau]], float)
    B = np.array([0, 0, 1 / m.tau])
    M = expm(np.block([[A, B[:, None]], [np.zeros((1, 4))]]) * dt)
    return M[:3, :3], M[:3, 3]


def closed_loop_arrival(m, X, dt, near=0.02):
    """Predicted arrival ``t + T(x(t))`` [s] at the first step with ``T(x) <= near`` [s]."""
    Ad, Bd = zoh(m, dt)
    law = ExactLaw(m, dt)
    x = X.copy()
    arrival = np.full(len(X), np.nan)
    lower_bound_ok = True
    T0 = min_time(m, *X.T).time
    for k in range(int(1.5 / dt)):
        act = np.nonzero(np.isnan(arrival))[0]
        if act.size == 0:
            break
        left = min_time(m, *x[act].T).time
        lower_bound_ok &= bool(np.all(k * dt + left >= T0[act] - 1e-9))   # Bellman; tolerance
        done = left <= near
        arrival[act[done]] = k * dt + left[done]
        x[act] = x[act] @ Ad.T + law(*x[act].T)[:, None] * Bd[None, :]
    return arrival, T0, lower_bound_ok


@pytest.fixture(scope="module")
def runs():
    m = load_model("neutral").lumped()
    rng = np.random.default_rng(4)
    n = 8
    X = np.column_stack([rng.uniform(-1.0, 1.0, n), rng.uniform(-15, 15, n),
                         rng.uniform(m.u_lo, m.u_hi, n)])
    return {dt: closed_loop_arrival(m, X, dt) for dt in (4e-3, 5e-4)}


def test_closed_loop_never_beats_min_time(runs):
    for arrival, T0, lower_ok in runs.values():
        assert lower_ok
        assert np.all(np.isfinite(arrival))
        assert np.all(arrival >= T0 - 1e-9)


def test_closed_loop_time_approaches_min_time(runs):
    """The lateness shrinks as dt -> 0. A switch sampled up to one step early leaves the lagged
    state O(dt) off the optimal arc and correcting it costs a fractional power of dt (the same
    mechanism as the sqrt(tau) convergence in test_lumped; not the O(dt) of the double
    integrator), so only a positive order is asserted: 8x smaller steps cut the worst and the
    median lateness by at least a quarter (any order above 0.14)."""
    (a1, t1, _), (a2, t2, _) = runs[4e-3], runs[5e-4]
    assert np.max(a2 - t2) < 0.75 * np.max(a1 - t1)
    assert np.median(a2 - t2) < 0.75 * np.median(a1 - t1)
