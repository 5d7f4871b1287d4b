"""3-D lumped lag model (theta, q, a): runs, and its BRS is bounded by the no-lag set.

The (theta, q) part of a lumped trajectory is a double-integrator trajectory driven by
``a(t)``, which stays in ``[u_lo, u_hi]`` when it starts there. So the ``a = 0`` slice of the
lumped BRS of a ball is inside the double integrator's BRS of the disk of the same radius, and
it grows towards it as ``tau -> 0``.
"""

import numpy as np
import pytest

from reach.levelset import Ball, Grid, LumpedLagDynamics, SolverSettings, solve, sublevel_polygon
from reach.levelset.dynamics import dynamics_for_model
from reach.levelset.mintime import solve_min_time
from sysid.models import LumpedModel, load_model
from verification.references import disk_reachable_set

G3 = Grid.from_bounds([-1.0, -1.5, -1.2], [1.0, 1.5, 1.2], [31, 31, 25])
G2 = Grid.from_bounds([-1.0, -1.5], [1.0, 1.5], [31, 31])
R, T = 0.15, 0.6


def _one_cell(region) -> float:
    """Area of a band one (largest) cell wide along the boundary: how far a zero level located
    to within a node spacing may stray outside the set."""
    return region.length * max(G2.spacing)


def _slice_area(values):
    return sublevel_polygon(G2, values[:, :, 12])


@pytest.fixture(scope="module")
def exact():
    return disk_reachable_set("brs", T, R)


def test_lumped_brs_inside_no_lag_set_and_grows_as_tau_shrinks(exact):
    areas = []
    for tau in (0.1, 0.03):
        dyn = LumpedLagDynamics(LumpedModel(-1.0, 1.0, tau))
        r = solve(G3, dyn, Ball((0.0, 0.0, 0.0), R), T,
                  settings=SolverSettings(scheme="eno2", time_order=2, dissipation="local"))
        a = _slice_area(r.values)
        assert a.difference(exact).area <= _one_cell(exact)
        areas.append(a.area)
    assert areas[0] < areas[1] < exact.area


def test_lumped_min_time_consistent_with_time_dependent(exact):
    dyn = LumpedLagDynamics(LumpedModel(-1.0, 1.0, 0.1))
    m = solve_min_time(G3, dyn, Ball((0.0, 0.0, 0.0), R), T)
    a = _slice_area(m.value(T))
    assert m.converged and 0 < a.area < exact.area
    assert a.difference(exact).area <= _one_cell(exact)


def test_lumped_exact_flow_matches_rk4():
    dyn = LumpedLagDynamics(LumpedModel(-2.0, 3.0, 0.05))
    x = (np.array([0.1, -0.2]), np.array([1.0, 0.5]), np.array([0.3, -1.0]))
    exact = dyn.flow(x, np.array([3.0]), 0.07)
    rk = super(LumpedLagDynamics, dyn).flow(x, np.array([3.0]), 0.07, substeps=200)
    assert np.allclose(exact, rk, atol=1e-10)
    back = dyn.flow(exact, np.array([3.0]), -0.07)
    assert np.allclose(back, x, atol=1e-12)


def test_dynamics_for_models():
    m = load_model("neutral", "none")
    di = dynamics_for_model(m)
    assert di.n_states == 2 and di.u_hi[0] == pytest.approx(m.u_hi)
    lag = dynamics_for_model(load_model("neutral", "default"))
    assert lag.n_states == 3 and lag.tau == pytest.approx(np.mean(load_model("neutral").tau_s))
    # optimal control from the gradient: BRS minimizes p . f, so u = u_lo where B^T p > 0
    u = lag.optimal_control((0.0, 0.0, 0.0), (0.0, 0.0, np.array([1.0, -1.0])), maximize=False)
    assert np.allclose(u[0], [lag.u_lo[0], lag.u_hi[0]])
