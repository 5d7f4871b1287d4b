"""Direct multiple shooting (ocp.shooting) against the exact minimum-time solutions."""

import math

import numpy as np
import pytest

from ocp.double_integrator import time_to_origin
from ocp.lumped import min_time
from ocp.shooting import IpoptSettings, ShootingProblem, shooting_problem, solve_recovery
from ocp.switches import switch_times
from reach.frs import sample
from sysid.models import CONFIG_NAMES, DoubleIntegrator, LumpedModel, load_model

N = 80


def frs_states(name: str, n: int, seed: int = 0, actuator: str = "default"):
    """End states (theta, q, a) of the T = 0.1 s FRS, the two constant-input corners first."""
    s = sample(load_model(name, actuator), 0.1, n, sampler="switch", seed=seed)
    return np.column_stack([s.theta, s.q, s.a])


def check_switches(sol, exact, i, h):
    """OCP switch times agree with the exact ones within one interval (arcs < h/100 dropped)."""
    ref = exact.switches(i, min_arc=0.01 * h)
    assert len(sol.switch_times) == len(ref), (sol.switch_times, ref)
    if ref:
        assert np.max(np.abs(np.array(sol.switch_times) - ref)) <= h


@pytest.fixture(scope="module")
def neutral_lumped():
    return load_model("neutral", "default").lumped()


@pytest.fixture(scope="module")
def neutral_problem(neutral_lumped):
    return ShootingProblem(neutral_lumped, N=N)


def test_lumped_frs_states_warm_and_naive(neutral_lumped, neutral_problem):
    """Acceptance (issue 5): >= 50 FRS states, N >= 60, t_f within 0.5 %, switches within one
    interval, 100 % warm-start success and >= 90 % naive-start success."""
    X = frs_states("neutral", 50, seed=3)
    exact = min_time(neutral_lumped, *X.T)
    assert np.all(np.isfinite(exact.time))
    warm = neutral_problem.solve_many(X, warm="analytic")
    assert all(s.success for s in warm), {s.status for s in warm}
    t = np.array([s.time for s in warm])
    rel = np.abs(t - exact.time) / exact.time
    assert rel.max() < 5e-3
    # the discretized problem can only be slower than the continuous optimum (up to tolerance)
    assert np.all(t >= exact.time * (1 - 1e-6))
    for i, s in enumerate(warm):
        check_switches(s, exact, i, s.time / N)
    naive = neutral_problem.solve_many(X, warm="naive")
    ok = np.array([s.success for s in naive])
    assert ok.mean() >= 0.9
    assert np.all(np.array([s.warm for s in naive]) != "analytic")
    tn = np.array([s.time for s in naive])[ok]
    assert np.max(np.abs(tn - exact.time[ok]) / exact.time[ok]) < 5e-3


@pytest.mark.slow
@pytest.mark.parametrize("name", CONFIG_NAMES)
@pytest.mark.parametrize("actuator", ["default", "updated"])
def test_lumped_all_configs_200_states(name, actuator):
    m = load_model(name, actuator).lumped()
    X = frs_states(name, 200, seed=11, actuator=actuator)
    exact = min_time(m, *X.T)
    prob = ShootingProblem(m, N=N)
    for warm, need in (("analytic", 1.0), ("naive", 0.9)):
        sols = prob.solve_many(X, warm=warm)
        ok = np.array([s.success for s in sols])
        assert ok.mean() >= need
        t = np.array([s.time for s in sols])
        assert np.nanmax(np.abs(t - exact.time) / exact.time) < 5e-3
        if warm == "analytic":
            for i, s in enumerate(sols):
                check_switches(s, exact, i, s.time / N)


@pytest.mark.parametrize("N_int", [60, 120])
def test_no_lag_matches_closed_form(N_int):
    m = load_model("half-aft", "none").lumped()
    assert isinstance(m, DoubleIntegrator)
    X = frs_states("half-aft", 25, seed=5, actuator="none")[:, :2]
    t_ref, t1, _ = time_to_origin(X[:, 0], X[:, 1], m.u_lo, m.u_hi)
    prob = ShootingProblem(m, N=N_int)
    for warm in ("analytic", "naive"):
        sols = prob.solve_many(X, warm=warm, wraps=0)     # the closed form targets theta = 0
        assert all(s.success for s in sols)
        t = np.array([s.time for s in sols])
        assert np.max(np.abs(t - t_ref) / t_ref) < 5e-3
    for s, t_sw, t_all in zip(sols, t1, t_ref):
        if 0.01 * s.time / N_int < t_sw < t_all - 0.01 * s.time / N_int:
            assert len(s.switch_times) == 1
            assert abs(s.switch_times[0] - t_sw) <= s.time / N_int


def test_unit_double_integrator_textbook_point():
    """From (0, 1) with |u| <= 1: t = 1 + sqrt(2) (science §1.1), switch at 1 + sqrt(2)/2."""
    prob = ShootingProblem(DoubleIntegrator(), N=100)
    sol = prob.solve([0.0, 1.0])
    assert sol.success and sol.status == "Solve_Succeeded"
    assert abs(sol.time - (1 + math.sqrt(2))) / (1 + math.sqrt(2)) < 1e-3
    assert sol.switch_times == pytest.approx([1 + math.sqrt(2) / 2], abs=sol.time / 100)
    assert sol.u[0, 0] == pytest.approx(-1.0, abs=1e-6)          # brake first
    assert sol.at_bound_fraction >= 0.98


def test_trajectory_is_consistent(neutral_problem, neutral_lumped):
    """Nodes start at x0, end at the origin and obey the exact flow between nodes."""
    from ocp.lumped import flow

    x0 = np.array([np.radians(-20.0), np.radians(300.0), 150.0])
    sol = neutral_problem.solve(x0)
    assert sol.success
    assert sol.x.shape == (N + 1, 3) and sol.u.shape == (N, 1) and sol.t.shape == (N + 1,)
    np.testing.assert_allclose(sol.x[0], x0, atol=1e-9)
    np.testing.assert_allclose(sol.x[-1], 0.0, atol=1e-6)
    h = sol.time / N
    nxt = np.column_stack(flow(*sol.x[:-1].T, sol.u[:, 0], h, neutral_lumped.tau))
    scale = np.array([1.0, 20.0, 400.0])
    assert np.max(np.abs(nxt - sol.x[1:]) / scale) < 1e-6           # RK4 error at h ~ 5 ms
    assert np.all(sol.u >= neutral_lumped.u_lo - 1e-6)
    assert np.all(sol.u <= neutral_lumped.u_hi + 1e-6)


def test_solve_recovery_api_and_cache():
    m = load_model("aft", "default").lumped()
    sol = solve_recovery(m, np.radians(10.0), np.radians(-100.0), 50.0)
    ref = min_time(m, np.radians(10.0), np.radians(-100.0), 50.0)
    assert sol.success and sol.status == "Solve_Succeeded"
    assert abs(sol.time - ref.time[0]) / ref.time[0] < 5e-3
    assert isinstance(sol.switch_times, tuple) and all(isinstance(t, float)
                                                       for t in sol.switch_times)
    assert sol.iterations > 0 and 0 < sol.solve_s < 5
    assert shooting_problem(m, 80) is shooting_problem(m, 80)        # built once
    d = sol.summary()
    assert d["time_s"] == pytest.approx(sol.time) and d["status"] == sol.status
    # a PitchModel goes through .lumped(); the no-lag model ignores a
    assert solve_recovery(load_model("aft", "default"), np.radians(10.0), np.radians(-100.0),
                          50.0).time == pytest.approx(sol.time, rel=1e-6)
    nl = solve_recovery(load_model("aft", "none").lumped(), 0.2, -3.0, a0=123.0, N=60)
    t_nl = time_to_origin(0.2, -3.0, m.u_lo, m.u_hi)[0]
    assert nl.success and abs(nl.time - t_nl) / t_nl < 5e-3


def test_failed_solve_is_reported():
    m = load_model("neutral", "default").lumped()
    prob = ShootingProblem(m, N=60, settings=IpoptSettings(max_iter=1))
    sol = prob.solve([0.5, -5.0, 0.0], warm="naive", direct=True)
    assert not sol.success
    assert sol.status == "Maximum_Iterations_Exceeded"
    assert math.isnan(sol.time) and sol.switch_times == ()
    assert sol.summary()["time_s"] is None


def test_infeasible_box_is_reported():
    """t_max below the minimum time: no trajectory exists; IPOPT must not claim success."""
    m = load_model("neutral", "default").lumped()
    prob = ShootingProblem(m, N=40, t_max=0.05, terminal="box")
    sol = prob.solve([1.0, 10.0, 0.0])                           # needs ~0.4 s
    assert not sol.success and math.isnan(sol.time)
    assert sol.status not in ("Solve_Succeeded", "Solved_To_Acceptable_Level")


def test_box_terminal_is_faster_and_inside_box(neutral_problem, neutral_lumped):
    x0 = np.array([np.radians(40.0), np.radians(-600.0), -200.0])
    exact = neutral_problem.solve(x0)
    box = neutral_problem.solve(x0, terminal="box")
    assert exact.success and box.success and box.terminal == "box"
    assert box.time < exact.time
    th, q, a = box.x[-1]
    # IPOPT relaxes bounds by 1e-8 of the scaled variable (q scale ~ 20 rad/s)
    assert abs(th) <= np.radians(5.0) + 1e-6 and abs(q) <= np.radians(1.0) + 1e-6
    assert abs(a) < 1e-6


@pytest.mark.parametrize("integ", ["cvodes", "collocation"])
def test_casadi_integrator_option(integ, neutral_lumped):
    x0 = [np.radians(25.0), np.radians(-150.0), 80.0]
    ref = min_time(neutral_lumped, *x0).time[0]
    prob = ShootingProblem(neutral_lumped, N=30, integrator=integ)
    sol = prob.solve(x0)
    assert sol.success
    assert abs(sol.time - ref) / ref < 1e-2


def test_no_ipopt_output_on_stdout(capfd):
    m = LumpedModel(-300.0, 350.0, 0.04)
    prob = ShootingProblem(m, N=20)
    prob.solve([0.3, 2.0, 0.0])
    prob.solve([0.3, 2.0, 0.0], warm="naive")
    out, _ = capfd.readouterr()
    assert out == ""


def test_switch_times_helper():
    h = 0.1
    # hi for 2.35 intervals, then lo
    sig = np.array([1, 1, 0.35 * 2 - 1, -1, -1, -1], float)
    assert switch_times(sig, h, -1.0, 1.0) == pytest.approx([0.235])
    # lo, a short hi arc inside one interval, lo again
    sig = np.array([-1, -1, 0.2, -1], float)                      # 60 % hi inside interval 2
    assert switch_times(sig, h, -1.0, 1.0) == pytest.approx([0.22, 0.28])
    # trailing partial arc
    sig = np.array([1, 1, -1, 0.0], float)
    assert switch_times(sig, h, -1.0, 1.0) == pytest.approx([0.2, 0.35])
    assert switch_times(np.ones(5), h, -1.0, 1.0) == []


def test_bad_arguments():
    m = load_model("neutral", "default").lumped()
    with pytest.raises(ValueError, match="N ="):
        ShootingProblem(m, N=1)
    with pytest.raises(ValueError, match="integrator"):
        ShootingProblem(m, integrator="euler")
    with pytest.raises(TypeError):
        ShootingProblem("neutral")
    prob = ShootingProblem(m, N=10)
    with pytest.raises(ValueError, match="x0"):
        prob.solve([0.0, 1.0])
    with pytest.raises(ValueError, match="warm"):
        prob.solve([0.0, 1.0, 0.0], warm="cold")
