"""The FRS sampler and simulator from a given initial state (theta0, q0, rotor speeds)."""

from __future__ import annotations

import numpy as np
import pytest

from reach.frs import end_states, sample
from reach.simulate import simulate
from sysid import DoubleIntegrator, InputError, load_model


def test_no_lag_corners_from_an_initial_state_match_the_closed_form():
    # without lag the constant bang input is a constant acceleration: theta(T) = theta0 + q0 T
    # + u T^2 / 2 exactly for the exact (ZOH) scheme; tolerance: round-off of 100 steps
    m = load_model("neutral", "none")
    theta0, q0, T = 0.3, -2.0, 0.1
    s = sample(m, T, 50, scheme="exact", theta0=theta0, q0=q0)
    for col, u in ((0, m.u_hi), (1, m.u_lo)):
        assert s.theta[col] == pytest.approx(theta0 + q0 * T + 0.5 * u * T * T, rel=1e-10)
        assert s.q[col] == pytest.approx(q0 + u * T, rel=1e-10)
    assert s.params["initial_state"] == {"theta0_rad": 0.3, "q0_rad_s": -2.0, "w0_eRPM": None}


def test_restarting_from_a_mid_window_state_continues_the_trajectory():
    # time invariance: 2T from hover = T from hover, then T from the state reached (exact
    # scheme; round-off only)
    m = load_model("aft", "default")
    k = 60
    full = simulate(m, np.ones((2 * k, 1), np.int8), 0.001, scheme="exact", history=True)
    th, q, w = full.theta[k, 0], full.q[k, 0], full.w[k, 0]
    s = sample(m, k * 0.001, 20, scheme="exact", theta0=th, q0=q, w0=w)
    assert s.theta[0] == pytest.approx(full.theta[-1, 0], rel=1e-12)
    assert s.q[0] == pytest.approx(full.q[-1, 0], rel=1e-12)
    np.testing.assert_allclose(s.w[0], full.w[-1, 0], rtol=1e-12)


def test_hover_default_is_bit_identical_and_unrecorded():
    m = load_model("neutral")
    a = sample(m, 0.05, 100, seed=3)
    b = sample(m, 0.05, 100, seed=3, theta0=0.0, q0=0.0, w0=None)
    np.testing.assert_array_equal(a.points, b.points)
    assert a.params == b.params and "initial_state" not in a.params
    c = sample(m, 0.05, 100, seed=3, w0=m.hover)      # hover given explicitly: same states
    np.testing.assert_array_equal(a.points, c.points)
    assert c.params["initial_state"]["w0_eRPM"] == list(m.hover)


def test_double_integrator_initial_state_and_no_rotors():
    di = DoubleIntegrator(-1.0, 1.0)
    x1, x2, _, _ = end_states(di, np.ones((100, 1), np.int8), 0.01, "exact", theta0=1.0,
                              q0=0.5)
    assert x1[0] == pytest.approx(1.0 + 0.5 * 1.0 + 0.5, rel=1e-12)
    assert x2[0] == pytest.approx(1.5, rel=1e-12)
    with pytest.raises(InputError, match="no rotors"):
        end_states(di, np.ones((10, 1), np.int8), 0.01, theta0=0.0, w0=np.ones(4))
