"""Per-motor 6-state multiple shooting at the FRS corners, against the lumped analytic time.

Why the times differ (both ways) from the lumped analytic time: the lumped model replaces the four
lags by one with the mean tau and treats the moment as linear in the lagging rotor speeds. The
per-motor model has individual taus (0.049 .. 0.080 s), the kinked moment (slopes M1 for
Uq > 0 and M2 for Uq < 0, which differ by up to 45 % for aft/forward), starts from the actual rotor
speeds at the corner and must bring every rotor back to its trim speed. The neutral configuration
(M1 ~ M2) agrees best. With M1 > M2 (aft) the moment is convex in Uq and lies below the chord the
lumped lag follows during a rotor transient: braking with negative moment is faster, pushing with
positive moment slower; with M1 < M2 (forward) the reverse.
"""

import numpy as np
import pytest

from ocp.lumped import min_time
from ocp.shooting import ShootingProblem
from reach.simulate import constant_input, simulate
from sysid.models import CONFIG_NAMES, load_model

#: one xdist worker runs this module, so its module fixtures are built once
pytestmark = pytest.mark.xdist_group("ocp_per_motor")

N = 80


def corner(m, sign):
    r = constant_input(m, sign, 0.1, 0.001, scheme="exact")
    return np.concatenate([[r.theta[0], r.q[0]], r.w[0]])


@pytest.fixture(scope="module")
def corner_results():
    out = {}
    for name in CONFIG_NAMES:
        m = load_model(name, "default")
        prob = ShootingProblem(m, N=N)
        for sign in (+1, -1):
            x0 = corner(m, sign)
            a0 = float(m.moment(x0[2:])) / m.I_yy
            # no flips: the kink argument below is about recovering towards theta = 0
            t_lumped = float(min_time(m.lumped(), x0[0], x0[1], a0, wraps=0).time[0])
            out[name, sign] = (m, x0, prob.solve(x0, wraps=0), t_lumped)
    return out


@pytest.mark.parametrize("name", CONFIG_NAMES)
@pytest.mark.parametrize("sign", [+1, -1])
def test_corners_solve_near_lumped_time(corner_results, name, sign):
    m, x0, sol, t_lumped = corner_results[name, sign]
    assert sol.success, sol.status
    assert sol.formulation == "per-motor" and sol.x.shape == (N + 1, 6)
    ratio = sol.time / t_lumped
    assert 0.85 < ratio < 1.15, ratio
    if name == "neutral":                      # M1 ~ M2: the lumped model is a good surrogate
        assert abs(ratio - 1) < 0.03
    # rotor commands and speeds stay within the limits; the end is hover trim
    assert np.all(sol.u >= m.rotor_min_eRPM - 1e-6) and np.all(sol.u <= m.rotor_max_eRPM + 1e-6)
    assert np.all(sol.x[:, 2:] >= m.rotor_min_eRPM - 1e-3)
    assert np.all(sol.x[:, 2:] <= m.rotor_max_eRPM + 1e-3)
    np.testing.assert_allclose(sol.x[-1, 2:], m.hover, atol=1e-4)
    # trajectory(t) through the interval dynamics meets the nodes (shooting gaps are closed to
    # the scaled constraint tolerance 1e-6: 1e-6 rad, ~1e-5 rad/s, ~1e-3 eRPM)
    _, x, u = sol.trajectory(sol.t)
    np.testing.assert_allclose(x, sol.x, atol=2e-3)
    assert u.shape == (N + 1, 4)
    # the recovery is mostly bang-bang in Uq
    assert sol.at_bound_fraction > 0.8
    assert len(sol.switch_times) >= 1


def test_kink_convexity_pattern(corner_results):
    """aft (M1 > M2, convex moment): braking the nose-up corner beats the lumped time, the
    nose-down corner is slower; forward (M1 < M2, concave): the reverse."""
    ratio = {k: v[2].time / v[3] for k, v in corner_results.items()}
    assert ratio["aft", +1] < 1 < ratio["aft", -1]
    assert ratio["forward", -1] < 1 < ratio["forward", +1]


@pytest.mark.parametrize("name", ["aft", "forward"])
def test_commands_recover_in_exact_simulation(corner_results, name):
    """The OCP's rotor commands, replayed in the exact (kinked, ZOH) simulator, end at hover.

    This checks the RK4 discretization and the kink smoothing together."""
    for sign in (+1, -1):
        m, x0, sol, _ = corner_results[name, sign]
        h = sol.time / N
        sim = simulate(m, sol.u[:, None, :], h, scheme="exact", theta0=x0[0], q0=x0[1],
                       w0=x0[2:])
        assert abs(np.degrees(sim.theta[0])) < 0.2          # deg (safe box: 5 deg)
        assert abs(np.degrees(sim.q[0])) < 0.5              # deg/s (safe box: 1 deg/s)
        assert np.max(np.abs(sim.w[0] - m.hover)) < 0.1     # eRPM


def test_kink_width_effect_is_small():
    """Shrinking the smoothing width 20 -> 2 eRPM changes t_f by < 0.01 % at the corners."""
    m = load_model("aft", "default")                        # largest M1 - M2 of the configs
    wide, narrow = ShootingProblem(m, N=60, kink_width=20.0), ShootingProblem(m, N=60,
                                                                               kink_width=2.0)
    for sign in (+1, -1):
        x0 = corner(m, sign)
        a, b = wide.solve(x0), narrow.solve(x0)
        assert a.success and b.success
        assert abs(a.time - b.time) / b.time < 1e-4


def test_naive_start_and_zero_moment_terminal():
    m = load_model("half-forward", "updated")
    x0 = corner(m, -1)
    trim = ShootingProblem(m, N=60)
    free = ShootingProblem(m, N=60, rotor_terminal="moment")
    warm, naive = trim.solve(x0), trim.solve(x0, warm="naive")
    assert warm.success and naive.success and naive.warm == "naive"
    assert naive.time == pytest.approx(warm.time, rel=1e-6)
    loose = free.solve(x0)
    assert loose.success
    # fewer terminal conditions can only help
    assert loose.time <= warm.time * (1 + 1e-6)
    # zero smoothed moment; the exact one differs by at most |M1 - M2| * 20 / 2 ~ 1e-4 N m
    assert abs(float(m.moment(loose.x[-1, 2:]))) < 1e-4


def test_per_motor_without_lag_equals_double_integrator():
    """Without rotor lags the per-motor model is the asymmetric double integrator."""
    from ocp.double_integrator import time_to_origin

    m = load_model("aft", "none")
    prob = ShootingProblem(m, N=60)
    assert prob.state_names == ("theta", "q")
    for th, q in ((0.5, -10.0), (-0.3, 25.0)):
        sol = prob.solve([th, q], wraps=0)          # the closed form targets theta = 0
        ref = time_to_origin(th, q, m.u_lo, m.u_hi)[0]
        assert sol.success
        assert abs(sol.time - ref) / ref < 5e-3
