"""Grid BRS (reach.grid_brs) against references that do not call the solver it uses."""

import numpy as np
import pytest
from scipy.optimize import linprog

from ocp.lumped import min_time
from reach.grid_brs import ReturnTimeMap, exact_map, grid_axes
from sysid.errors import InputError
from sysid.models import DoubleIntegrator, load_model


def lp_reaches_origin(x1: float, x2: float, T: float, u_lo: float, u_hi: float,
                      pieces: int = 200) -> bool:
    """Whether some input u in [u_lo, u_hi], piecewise constant on `pieces` equal intervals,
    takes the double integrator from (x1, x2) to the origin at time T (an LP feasibility
    problem written from x(T) = x0 + [x2 T, 0] + sum_i u_i [int (T - s) ds, h])."""
    h = T / pieces
    t = h * np.arange(pieces)
    a_eq = np.vstack([h * (T - t) - 0.5 * h * h, np.full(pieces, h)])
    b_eq = -np.array([x1 + x2 * T, x2])
    res = linprog(np.zeros(pieces), A_eq=a_eq, b_eq=b_eq, bounds=[(u_lo, u_hi)] * pieces,
                  method="highs")
    return res.status == 0


def test_double_integrator_times_against_lp_feasibility():
    # Independent of time_to_origin: t(x) is the minimum time iff the origin is reachable at
    # 1.01 t and not at 0.99 t. Below t no admissible input can succeed (LP inputs are
    # admissible), so the lower check is exact; the upper one allows for the LP's piecewise-
    # constant inputs, whose minimum time exceeds the true one by at most about one piece
    # (T / 200 = 0.5 %), inside the 1 % band.
    di = DoubleIntegrator(-1.5, 0.8)                     # asymmetric: catches swapped bounds
    x1, x2 = np.linspace(-2.0, 2.0, 9), np.linspace(-1.8, 2.2, 7)
    m = exact_map(di, x1, x2, wraps=0)
    assert m.time.shape == (9, 7)                        # axis 0 = x1
    checked = 0
    for i, a in enumerate(x1):
        for j, b in enumerate(x2):
            t = m.time[i, j]
            assert np.isfinite(t)
            if t < 0.2:                                  # too close to the origin to resolve
                continue
            assert lp_reaches_origin(a, b, 1.01 * t, di.u_lo, di.u_hi), (a, b, t)
            assert not lp_reaches_origin(a, b, 0.99 * t, di.u_lo, di.u_hi), (a, b, t)
            checked += 1
    assert checked > 50


def test_axis_convention_and_model_conversion():
    pm = load_model("neutral")
    th, q = np.radians(np.linspace(-40, 40, 5)), np.radians(np.linspace(-600, 600, 3))
    m = exact_map(pm, th, q)                             # a PitchModel: its lumped model
    assert m.time.shape == (5, 3) and m.wraps == 1
    direct = min_time(pm.lumped(), th[3], q[0]).time[0]
    assert m.time[3, 0] == pytest.approx(direct, rel=1e-12)
    np.testing.assert_array_equal(m.time, exact_map(pm.lumped(), th, q).time)
    with pytest.raises(TypeError, match="PitchModel"):
        exact_map("neutral", th, q)


def test_target_angle_is_stated():
    lm = load_model("neutral").lumped()
    th, q = np.radians([-350.0, 10.0, 350.0]), np.array([0.0, 0.1])
    wrapped = exact_map(lm, th, q, wraps=1)
    # 350 deg at rest is 10 deg from 360 deg: the flip target is nearer and faster
    np.testing.assert_array_equal(wrapped.target_k[:, 0], [-1.0, 0.0, 1.0])
    plain = exact_map(lm, th, q, wraps=0)
    np.testing.assert_array_equal(plain.target_k, np.zeros((3, 2)))
    assert wrapped.time[2, 0] < plain.time[2, 0]


def test_area_counts_each_node_with_its_share_of_the_domain():
    x1, x2 = np.linspace(0.0, 3.0, 4), np.linspace(-1.0, 1.0, 5)
    full = ReturnTimeMap(x1, x2, np.zeros((4, 5)), 0.0, "test")
    # a saturated map covers exactly its domain (not nodes x cell = 20 x 0.5 = 10)
    assert full.brs_area(1.0) == pytest.approx(3.0 * 2.0)
    assert full.reaches_edge(1.0) and full.domain_area == pytest.approx(6.0)
    inner = np.full((4, 5), np.nan)
    inner[1:3, 1:4] = 0.0                                # 2 x 3 interior nodes, cells 1 x 0.5
    part = ReturnTimeMap(x1, x2, inner, 0.0, "test")
    assert part.brs_area(1.0) == pytest.approx(2 * 3 * 0.5) and not part.reaches_edge(1.0)


def test_grid_axes_refuse_bad_ranges():
    x1, x2 = grid_axes((-1, -2), (1, 2), (0.5, 1.0))
    assert x1.tolist() == [-1, -0.5, 0, 0.5, 1] and x2.tolist() == [-2, -1, 0, 1, 2]
    for lo, hi, sp in (((0, 0), (0, 1), 0.1), ((-1e308, -1), (1e308, 1), 0.1),
                       ((0, 0), (1, 1), 0.0)):
        with pytest.raises(InputError):
            grid_axes(lo, hi, sp)


def test_negative_windows_are_refused():
    from reach.grid_brs import exact_map
    from sysid.errors import InputError
    from sysid.models import load_model

    grid = exact_map(load_model("neutral"), np.linspace(-1, 1, 5), np.linspace(-5, 5, 5), 0.0)
    assert grid.brs_area(0.0) >= 0.0
    for bad in (-0.1, float("nan"), "0.1"):
        with pytest.raises(InputError, match="window"):
            grid.brs_area(bad)
