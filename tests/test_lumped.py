import numpy as np
import pytest
from scipy.linalg import expm
from scipy.optimize import linprog

from ocp.double_integrator import time_to_origin
from ocp.lumped import extremal_states, flow, follow_arcs, min_time
from sysid.errors import InputError
from sysid.models import CONFIG_NAMES, LumpedModel, load_model


def random_states(m, n, seed):
    rng = np.random.default_rng(seed)
    return (rng.uniform(-2.5, 2.5, n), rng.uniform(-45, 45, n), rng.uniform(m.u_lo, m.u_hi, n))


def A_B(tau):
    A = np.array([[0, 1, 0], [0, 0, 1], [0, 0, -1 / tau]], float)
    return A, np.array([0, 0, 1 / tau])


def test_flow_matches_matrix_exponential():
    tau, u, t = 0.05, 300.0, 0.037
    A, B = A_B(tau)
    x0 = np.array([0.3, -2.0, 50.0])
    M = expm(np.block([[A, B[:, None]], [np.zeros((1, 4))]]) * t)
    ref = M[:3, :3] @ x0 + M[:3, 3] * u
    np.testing.assert_allclose(flow(*x0, u, t, tau), ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("name", CONFIG_NAMES)
def test_arcs_reach_origin(name):
    m = load_model(name, "default").lumped()
    th, q, a = random_states(m, 1500, 7)
    sol = min_time(m, th, q, a)
    assert np.all(np.isfinite(sol.time))
    assert np.all(sol.arc_t >= 0)
    np.testing.assert_allclose(sol.arc_t.sum(axis=1), sol.time, rtol=1e-12)
    end = np.stack(follow_arcs(th, q, a, sol.arc_u, sol.arc_t, m.tau))
    end[0] -= sol.target_theta                      # default wraps: hover at 2 pi k
    assert np.max(np.abs(end)) < 1e-6
    # arcs alternate bounds: uA, uB, uA
    assert np.all(sol.arc_u[:, 0] == sol.arc_u[:, 2]) and np.all(sol.arc_u[:, 0] != sol.arc_u[:, 1])


def lp_feasible(x0, m, T, n=300):
    """Independent check: can any piecewise-constant input on n steps reach the origin in T?"""
    A, B = A_B(m.tau)
    h = T / n
    M = expm(np.block([[A, B[:, None]], [np.zeros((1, 4))]]) * h)
    Ad, Bd = M[:3, :3], M[:3, 3]
    cols, P = [], np.eye(3)
    for _ in range(n):
        cols.append(P @ Bd)
        P = Ad @ P
    G = np.column_stack(cols[::-1])           # x_N = Ad^n x0 + G u
    r = linprog(np.zeros(n), A_eq=G, b_eq=-P @ x0, bounds=[(m.u_lo, m.u_hi)] * n,
                method="highs")
    return r.status == 0


def lp_min_time(x0, m, t_guess, n=300):
    """Bisection on T of :func:`lp_feasible`."""
    def feasible(T):
        return lp_feasible(x0, m, T, n)

    lo, hi = 0.8 * t_guess, 1.1 * t_guess
    assert not feasible(lo) and feasible(hi)
    for _ in range(16):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    return hi


def test_no_faster_control_exists():
    m = load_model("half-aft", "default").lumped()
    th, q, a = random_states(m, 12, 11)
    sol = min_time(m, th, q, a, wraps=0)              # the LP targets theta = 0
    for i in range(th.size):
        t_lp = lp_min_time(np.array([th[i], q[i], a[i]]), m, sol.time[i])
        # the LP searches every piecewise-constant input on a 300-step grid: never faster,
        # and only slower by the grid resolution
        assert t_lp >= sol.time[i] * (1 - 1e-4)
        assert t_lp <= sol.time[i] * (1 + 0.02)


@pytest.mark.parametrize("n", [100, pytest.param(500, marks=pytest.mark.slow)])
def test_no_faster_control_on_random_states(n):
    """Random states of two models (1000 in the slow run): no input on a dense 200-step
    grid is faster than the solver (LP infeasible at 0.1 % less time) and the grid reaches
    it within its resolution."""
    for name in ("neutral", "forward"):
        m = load_model(name, "default").lumped()
        th, q, a = random_states(m, n, 23)
        sol = min_time(m, th, q, a, wraps=0)          # the LP targets theta = 0
        for i in range(n):
            x0 = np.array([th[i], q[i], a[i]])
            assert not lp_feasible(x0, m, sol.time[i] * (1 - 1e-3), 200)
            assert lp_feasible(x0, m, sol.time[i] * 1.03, 200)


@pytest.mark.parametrize("T", [0.02, 0.1])
def test_states_on_switching_surfaces_get_their_time(T):
    """Every bang-bang control with up to two switches is extremal, hence time-optimal for
    this linear system: the states it brings to hover in exactly T have min_time == T. The
    lattice includes zero-length arcs (states on the switching surfaces and on the
    constant-input curves), where the root of F is at the lower bound or a tangency (these
    came out NaN before)."""
    m = load_model("neutral", "default").lumped()
    x = extremal_states(m, T, 25)
    t = min_time(m, *x.T, wraps=0).time
    assert np.all(np.isfinite(t))
    assert np.max(np.abs(t - T)) <= 1e-7 * T


def test_extremal_states_forward_end_where_the_arcs_say():
    m = LumpedModel(-2.0, 3.0, 0.05)
    fwd = extremal_states(m, 0.3, 4, "forward")
    # lattice point (i, j) = (0, 3) of pattern (u_hi, u_lo, u_hi): t1 = 0, t2 = T, t3 = 0
    const = flow(0.0, 0.0, 0.0, m.u_lo, 0.3, m.tau)
    assert np.allclose(fwd[3], const, rtol=1e-12, atol=1e-12)
    with pytest.raises(InputError):
        extremal_states(m, 0.3, 1)


def test_converges_to_double_integrator_as_tau_vanishes():
    base = load_model("aft", "none")
    rng = np.random.default_rng(2)
    th, q = rng.uniform(-2, 2, 500), rng.uniform(-30, 30, 500)
    t_di = time_to_origin(th, q, base.u_lo, base.u_hi)[0]
    errs = []
    for tau in (1e-2, 1e-3, 1e-4):
        sol = min_time(LumpedModel(base.u_lo, base.u_hi, tau), th, q, 0.0, wraps=0)
        errs.append(np.max(np.abs(sol.time - t_di)))
    # near the switching curve the lag makes the vehicle brake ~tau late; correcting the
    # O(tau) overshoot costs O(sqrt(tau)), so the worst case converges like sqrt(tau)
    assert errs[0] / errs[1] > 2.5 and errs[1] / errs[2] > 2.5
    assert errs[2] < 5e-3


def test_wraps_reduce_time():
    m = load_model("neutral").lumped()
    th = np.radians([190.0, -185.0, 10.0])
    plain, wrapped = min_time(m, th, 0.0, 0.0, wraps=0), min_time(m, th, 0.0, 0.0, wraps=1)
    assert np.all(wrapped.time <= plain.time + 1e-12)
    assert wrapped.time[0] < plain.time[0] and wrapped.wrap[0] == 1 and wrapped.wrap[1] == -1
    assert wrapped.time[2] == plain.time[2]


def test_nonfinite_rejected():
    with pytest.raises(InputError, match="finite"):
        min_time(load_model("aft").lumped(), [np.nan], [0.0])


def command_at(sol, s):
    """Command (n, m) of each solution at times s (n, m) from its start."""
    k = np.sum(s[..., None] >= np.cumsum(sol.arc_t, axis=1)[:, None, :], axis=-1)
    return np.take_along_axis(sol.arc_u, np.minimum(k, 2), axis=1)


@pytest.mark.filterwarnings("ignore::sysid.units.ImplausibleInputWarning")
@pytest.mark.parametrize("name", ["neutral", "aft"])
def test_compiled_and_numpy_backends_agree(name):
    """The numba kernel (window bracket, Newton, wraps by lower bound) and the numpy path
    (grid scan, Illinois) give the same wrap, the same commands and the same time to 1e-12 s
    on the extremal lattice (zero-length arcs, tangencies) and on random states with wraps."""
    m = load_model(name, "default").lumped()
    lattice = np.vstack([extremal_states(m, T, 25) for T in (0.02, 0.1, 0.4)]).T
    th, q, a = (np.concatenate(v) for v in zip(lattice, random_states(m, 20_000, 3)))
    fast, ref = (min_time(m, th, q, a, backend=b) for b in ("numba", "numpy"))
    assert np.array_equal(np.isnan(fast.time), np.isnan(ref.time))
    assert np.nanmax(np.abs(fast.time - ref.time)) <= 1e-12
    assert np.array_equal(fast.wrap, ref.wrap)
    # a two-arc control is both patterns (t1 = 0 of one, t3 = 0 of the other): compare the
    # commands along the recovery, away from the switches
    s = np.linspace(0.01, 0.99, 99) * np.nan_to_num(ref.time)[:, None]
    u_fast, u_ref = (command_at(sol, s) for sol in (fast, ref))
    ends = np.cumsum(ref.arc_t, axis=1)
    near = np.min(np.abs(s[..., None] - ends[:, None, :]), axis=-1) < 1e-9
    assert np.array_equal(u_fast[~near], u_ref[~near])
    with pytest.raises(InputError, match="backend"):
        min_time(m, th[:2], q[:2], a[:2], backend="fortran")


@pytest.mark.slow
@pytest.mark.filterwarnings("ignore::sysid.units.ImplausibleInputWarning")
def test_compiled_and_numpy_backends_agree_on_a_million_states():
    """The issue's claim at full size: 1e6 random states, times within 1e-12 s, same wraps."""
    m = load_model("neutral", "default").lumped()
    th, q, a = random_states(m, 1_000_000, 11)
    fast, ref = (min_time(m, th, q, a, backend=b) for b in ("numba", "numpy"))
    assert np.array_equal(np.isnan(fast.time), np.isnan(ref.time))
    assert np.nanmax(np.abs(fast.time - ref.time)) <= 1e-12
    assert np.array_equal(fast.wrap, ref.wrap)


def test_lower_bound_bounds_the_exact_time():
    """Both backends' wrap-pruning bound never exceeds the exact time (a state whose ``a``
    is outside the command range gets only the ``(y, p)`` bound)."""
    from ocp.lumped_kernel import lower_bound as bound_one
    from ocp.lumped_numpy import lower_bound

    m = load_model("neutral", "default").lumped()
    th, q, a = random_states(m, 5000, 4)
    a = a * 1.5                                           # a third outside the range
    t = min_time(m, th, q, a, wraps=0, backend="numpy").time
    b = lower_bound(th, q, a, m)
    assert np.all(b <= t + 1e-12)
    assert np.mean(b > time_to_origin(th + m.tau * q, q + m.tau * a, m.u_lo, m.u_hi)[0]) > 0.05
    one = [bound_one(*s, m.u_lo, m.u_hi, m.tau) for s in zip(th[:50], q[:50], a[:50])]
    assert np.array_equal(one, b[:50])
