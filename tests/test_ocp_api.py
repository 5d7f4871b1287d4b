"""The public `ocp` API: exports, model types, wraps, the shared result type, units, errors.

References are computed here independently of the solver: a linear program over all
piecewise-constant inputs (feasibility of reaching a target in a given time) and the matrix
exponential of the lumped model.
"""

import subprocess
import sys
import warnings

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import linprog

import ocp
from sysid.errors import InputError
from sysid.models import DoubleIntegrator, load_model
from sysid.units import ImplausibleInputWarning

#: neutral's FRS corner (issue 13): flips through 360 deg with wraps
CORNER = (np.radians(47.19), np.radians(1231.0), 331.78)


def lumped_matrices(tau):
    A = np.array([[0, 1, 0], [0, 0, 1], [0, 0, -1 / tau]], float)
    return A, np.array([0, 0, 1 / tau])


def zoh(tau, h):
    A, B = lumped_matrices(tau)
    M = expm(np.block([[A, B[:, None]], [np.zeros((1, 4))]]) * h)
    return M[:3, :3], M[:3, 3]


def lp_reaches(x0, target, tau, u_lo, u_hi, T, n=200):
    """Can a piecewise-constant input on n steps bring x0 to ``target`` in T? (LP)"""
    Ad, Bd = zoh(tau, T / n)
    cols, P = [], np.eye(3)
    for _ in range(n):
        cols.append(P @ Bd)
        P = Ad @ P
    G = np.column_stack(cols[::-1])
    r = linprog(np.zeros(n), A_eq=G, b_eq=np.asarray(target) - P @ x0,
                bounds=[(u_lo, u_hi)] * n, method="highs")
    return r.status == 0


def test_import_is_light_and_exports_resolve():
    code = ("import sys, ocp; assert 'casadi' not in sys.modules; "
            "ocp.min_time; assert 'casadi' not in sys.modules; ocp.solve_recovery; "
            "assert 'casadi' in sys.modules")
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0
    assert len(set(ocp.__all__)) == len(ocp.__all__) and "SCHEMES" not in ocp.__all__
    for name in ocp.__all__:
        obj = getattr(ocp, name)
        if callable(obj):
            assert obj.__doc__, name
    from ocp.shooting import solve_recovery
    assert ocp.solve_recovery is solve_recovery
    with pytest.raises(AttributeError):
        _ = ocp.no_such_name


def test_min_time_of_a_pitch_model_has_its_lag():
    """From 30 deg, 500 deg/s on neutral (default lags): the lagged time, not the no-lag one."""
    pm = load_model("neutral", "default")
    th, q = np.radians(30.0), np.radians(500.0)
    t = float(ocp.min_time(pm, th, q, wraps=0).time[0])
    tau = float(np.mean(pm.tau_s))                       # the lumped model's lag, science §1.3
    x0 = np.array([th, q, 0.0])
    # the LP over every input on a 200-step grid: no faster input, and one within the grid's
    # resolution (3 %: one step of 1 ms around each switch)
    assert not lp_reaches(x0, np.zeros(3), tau, pm.u_lo, pm.u_hi, t * (1 - 1e-3))
    assert lp_reaches(x0, np.zeros(3), tau, pm.u_lo, pm.u_hi, t * 1.03)
    assert t == pytest.approx(0.193, abs=5e-4)           # issue 13's printed digits
    t_nolag = float(ocp.time_to_origin(th, q, pm.u_lo, pm.u_hi)[0])
    assert t_nolag < 0.6 * t                             # 0.097 s: what the bug returned
    with pytest.raises(TypeError, match="PitchModel, LumpedModel or DoubleIntegrator"):
        ocp.min_time("neutral", th, q)
    with pytest.raises(TypeError):
        ocp.ExactLaw("neutral", 0.001)


@pytest.mark.parametrize("wraps,target_k", [(1, 1), (0, 0)])
def test_wraps_choose_the_target(wraps, target_k):
    """The corner flips through 360 deg with wraps = 1 (issue 13: about 0.231 s) and targets
    0 deg with wraps = 0 (about 0.375 s); both times are minimal by the LP."""
    m = load_model("neutral").lumped()
    sol = ocp.min_time(m, *CORNER, wraps=wraps)
    t, k = float(sol.time[0]), int(sol.wrap[0])
    assert k == target_k and sol[0].target_theta == pytest.approx(2 * np.pi * target_k)
    assert t == pytest.approx({1: 0.231, 0: 0.375}[wraps], abs=5e-4)   # printed digits
    target = np.array([2 * np.pi * target_k, 0.0, 0.0])
    assert not lp_reaches(np.array(CORNER), target, m.tau, m.u_lo, m.u_hi, t * (1 - 1e-3))
    assert lp_reaches(np.array(CORNER), target, m.tau, m.u_lo, m.u_hi, t * 1.03)
    # the chosen target reaches the same LP-bracketed time, whichever wrap gave it
    to = ocp.min_time(m, *CORNER, target=2 * np.pi * target_k)
    assert float(to.time[0]) == pytest.approx(t, rel=1e-9)
    assert float(to.target_theta[0]) == pytest.approx(2 * np.pi * target_k)
    # the default search (one wrap) finds the flip without being told
    assert int(ocp.min_time(m, *CORNER).wrap[0]) == 1


def test_exact_trajectory_against_matrix_exponential():
    m = load_model("half-aft").lumped()
    x0 = np.array([0.4, -6.0, 120.0])
    sol = ocp.min_time(m, *x0)[0]
    assert isinstance(sol, ocp.RecoverySolution) and sol.success and sol.status == "exact"
    t = np.sort(np.random.default_rng(1).uniform(0.0, sol.time, 40))
    times, x, u = sol.trajectory(t)
    assert x.shape == (40, 3) and u.shape == (40, 1) and np.array_equal(times, t)
    # independent: propagate each arc with expm
    ends = np.cumsum([d for _, d in sol.arcs])
    for ti, xi, ui in zip(t, x, u[:, 0]):
        state, start = x0.copy(), 0.0
        for (cmd, _), end in zip(sol.arcs, ends):
            h = min(ti, end) - start
            if h <= 0:
                break
            Ad, Bd = zoh(m.tau, h)
            state, start = Ad @ state + Bd * cmd, end
        np.testing.assert_allclose(xi, state, rtol=1e-9, atol=1e-9)
        k = min(np.searchsorted(ends, ti, side="right"), len(ends) - 1)
        assert ui == sol.arcs[k][0]
    _, x_end, _ = sol.trajectory([sol.time])
    np.testing.assert_allclose(x_end[0], [sol.target_theta, 0.0, 0.0], atol=1e-6)
    with pytest.raises(InputError):
        sol.trajectory([sol.time * 1.5])


def test_double_integrator_trajectory_has_two_states():
    sol = ocp.min_time(DoubleIntegrator(-1.0, 1.0), 0.0, 1.0)[0]
    assert sol.time == pytest.approx(1 + np.sqrt(2))                 # science §1.1 closed form
    t, x, u = sol.trajectory()
    assert sol.state_names == ("theta", "q") and x.shape == (201, 2)
    # x1 = t - t^2 / 2 on the first (u = -1) arc, closed form
    first = t <= sol.switch_times[0]
    np.testing.assert_allclose(x[first, 0], t[first] - t[first] ** 2 / 2, atol=1e-12)


def test_box_entry_time_against_dense_sampling():
    m = load_model("neutral").lumped()
    sol = ocp.min_time(m, 0.7, -4.0, 50.0)[0]
    h = 1e-5
    grid = np.arange(0.0, sol.time, h)
    _, x, _ = sol.trajectory(grid)
    inside = (np.abs(x[:, 0] - sol.target_theta) < ocp.SAFE_THETA) & \
        (np.abs(x[:, 1]) < ocp.SAFE_Q)
    ref = grid[np.argmax(inside)]
    # the dense grid finds the first inside sample, at most one spacing after the entry
    assert ref - h <= ocp.box_entry_time(sol) <= ref + 1e-12


@pytest.fixture(scope="module")
def ocp_and_exact():
    m = load_model("neutral").lumped()
    return {w: (ocp.solve_recovery(m, *CORNER, wraps=w, N=80), ocp.min_time(m, *CORNER,
                                                                            wraps=w)[0])
            for w in (0, 1)}


@pytest.mark.parametrize("wraps", [0, 1])
def test_ocp_and_exact_share_the_result_type(ocp_and_exact, wraps):
    o, e = ocp_and_exact[wraps]
    assert isinstance(o, ocp.RecoverySolution) and isinstance(e, ocp.RecoverySolution)
    assert o.success and o.target_theta == e.target_theta
    # N = 80 intervals: the OCP is at most one interval's impulse slower (0.5 %, science §4)
    assert e.time <= o.time <= e.time * 1.005
    assert len(o.switch_times) == len(e.switch_times)
    assert np.max(np.abs(np.subtract(o.switch_times, e.switch_times))) <= o.time / 80
    assert set(e.summary()) <= set(o.summary())
    for key in ("target_theta_deg", "time_s", "switch_times_s", "status", "arcs"):
        assert key in e.summary()
    # the OCP trajectory between nodes: its controls held from the nodes, exact flow (expm)
    t_mid = (np.arange(80) + 0.37) * o.time / 80
    _, x, u = o.trajectory(t_mid)
    for k in (3, 40, 77):
        Ad, Bd = zoh(load_model("neutral").lumped().tau, 0.37 * o.time / 80)
        ref = Ad @ o.x[k] + Bd * o.u[k, 0]
        np.testing.assert_allclose(x[k], ref, rtol=1e-6, atol=1e-6)   # RK4 on 2 ms: ~1e-9
        assert u[k, 0] == o.u[k, 0]
    # and the box entry times agree within one interval
    assert abs(ocp.box_entry_time(o) - ocp.box_entry_time(e)) <= o.time / 80


def test_user_errors_and_units():
    m = load_model("neutral").lumped()
    with pytest.raises(InputError, match="wraps"):
        ocp.min_time(m, 0.1, 0.0, wraps=-1)
    with pytest.raises(InputError, match="finite"):
        ocp.min_time(m, np.inf, 0.0)
    with pytest.raises(InputError, match="law"):
        ocp.make_law("pid", m, 0.001)
    with pytest.warns(ImplausibleInputWarning, match="q"):
        ocp.min_time(m, 0.5, 500.0)                       # 500 deg/s passed as rad/s
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ocp.min_time(m, 0.5, np.radians(500.0))
