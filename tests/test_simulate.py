import control
import numpy as np
import pytest

from reach.simulate import Plant, constant_input, n_steps, simulate
from sysid.models import CONFIG_NAMES, PitchModel, load_model

# science §1.4 (thesis Table XII, model without actuator dynamics), T = 0.1 s, dt = 0.001 s:
# theta min/max [deg], q min/max [deg/s]
TABLE_XII = {
    "aft": (-64.23, 120.91, -1271.92, 2394.18),
    "half-aft": (-99.35, 133.11, -1967.32, 2635.83),
    "neutral": (-124.32, 117.65, -2461.80, 2329.66),
    "half-forward": (-122.24, 96.91, -2420.67, 1919.04),
    "forward": (-95.27, 51.68, -1886.57, 1023.41),
}


@pytest.mark.parametrize("name", CONFIG_NAMES)
def test_constant_input_extremes_reproduce_thesis(name):
    # Table XII was computed with the thesis' semi-implicit Euler
    m = load_model(name, "none")
    up, down = (constant_input(m, s, 0.1, scheme="euler") for s in (1, -1))
    got = np.degrees([down.theta[0], up.theta[0], down.q[0], up.q[0]])
    np.testing.assert_allclose(got, TABLE_XII[name], rtol=0.015)


@pytest.mark.parametrize("name", CONFIG_NAMES)
def test_actuator_dynamics_shrink_extremes_as_thesis(name):
    # science §1.4: about 60 % (angle) and 47 % (rate) smaller with the default lags
    lag, nolag = load_model(name, "default"), load_model(name, "none")
    for s in (1, -1):
        with_lag, no_lag = (constant_input(x, s, 0.1, scheme="euler") for x in (lag, nolag))
        r_th = 1 - with_lag.theta[0] / no_lag.theta[0]
        r_q = 1 - with_lag.q[0] / no_lag.q[0]
        assert r_th == pytest.approx(0.60, abs=0.03)
        assert r_q == pytest.approx(0.47, abs=0.03)


def test_no_lag_exact_scheme_is_parabola():
    m = load_model("half-aft", "none")
    r = simulate(m, np.ones((250, 1)), 0.002, scheme="exact", history=True)
    a = (m.M0 + m.M1 * 3800) / m.I_yy
    np.testing.assert_allclose(r.theta[:, 0], 0.5 * a * r.t**2, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.q[:, 0], a * r.t, rtol=0, atol=1e-9)


def test_rotor_step_response_matches_python_control():
    m = load_model("neutral", "default")
    dt = 0.001
    cmd = np.tile(m.bang_commands(1), (300, 1, 1))
    r = simulate(m, cmd, dt, scheme="exact", history=True)
    w0, c = m.hover, m.bang_commands(1)
    for i, tau in enumerate(m.tau_s):
        _, y = control.step_response(control.tf([1.0], [tau, 1.0]), T=r.t)
        np.testing.assert_allclose((r.w[:, 0, i] - w0[i]) / (c[i] - w0[i]), y, atol=1e-9)
        np.testing.assert_allclose(y, 1 - np.exp(-r.t / tau), atol=1e-9)


def test_exact_lag_scheme_against_fine_euler():
    # independent check: the Euler scheme converges to the exact one as dt -> 0 (first order)
    m = load_model("aft", "default")
    rng = np.random.default_rng(3)
    coarse = np.sign(rng.standard_normal((20, 5)))
    exact = simulate(m, coarse, 0.005, scheme="exact")
    errs = []
    for refine in (50, 500):
        fine = simulate(m, np.repeat(coarse, refine, axis=0), 0.005 / refine, scheme="euler")
        errs.append(np.max(np.abs(fine.theta - exact.theta)))
    # first order: 10x finer -> 10x smaller; a wrong limit would stall the ratio near 1
    assert 8 < errs[0] / errs[1] < 12
    assert errs[1] < 1e-4


def test_rotor_speeds_stay_in_limits():
    m = load_model("forward", "updated")
    rng = np.random.default_rng(0)
    cmds = rng.uniform(-1000, 4000, size=(200, 50, 4))
    for scheme, dt in (("euler", 0.001), ("euler", 0.05), ("exact", 0.01)):
        r = simulate(m, cmds, dt, scheme=scheme, history=True)
        assert r.w.min() >= 200 and r.w.max() <= 2100


def test_hover_is_near_equilibrium():
    m = load_model("half-forward", "default")
    r = simulate(m, np.zeros((100, 1)), 0.001)
    assert abs(r.q[0]) < 1e-3 * 0.1 / m.I_yy  # |M| < 1e-3 N m for 0.1 s


def test_bad_steps():
    with pytest.raises(ValueError, match="T"):
        n_steps(0.0, 0.001)
    with pytest.raises(ValueError, match="dt"):
        Plant(load_model("aft"), -1.0)
    with pytest.raises(ValueError, match="scheme"):
        Plant(load_model("aft"), 0.01, "midpoint")


def test_explicit_commands_equal_signs():
    m = load_model("neutral")
    signs = np.sign(np.random.default_rng(1).standard_normal((30, 4)))
    cmds = np.stack([[m.bang_commands(s) for s in row] for row in signs])
    a, b = simulate(m, signs, 0.001), simulate(m, cmds, 0.001)
    np.testing.assert_array_equal(a.theta, b.theta)
    assert isinstance(m, PitchModel)


def test_double_integrator_sums_equal_step_loop():
    from reach.simulate import simulate_double_integrator
    from sysid.models import DoubleIntegrator

    di = DoubleIntegrator(-2.0, 0.5)
    signs = np.sign(np.random.default_rng(5).standard_normal((300, 7)))
    signs[10:20, 0] = 0.0
    dt = 0.01
    for scheme in ("euler", "exact"):
        x1, x2 = np.full(7, 0.3), np.full(7, -0.2)
        for s in signs:                       # the recursions written out step by step
            u = np.where(s > 0, 0.5, np.where(s < 0, -2.0, 0.0))
            if scheme == "euler":
                x2 = x2 + dt * u
                x1 = x1 + dt * x2
            else:
                x1, x2 = x1 + dt * x2 + 0.5 * dt * dt * u, x2 + dt * u
        got = simulate_double_integrator(di, signs, dt, scheme=scheme, theta0=0.3, q0=-0.2)
        np.testing.assert_allclose(got[0], x1, atol=1e-12)
        np.testing.assert_allclose(got[1], x2, atol=1e-12)
