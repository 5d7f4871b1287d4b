"""Grid, sets, derivatives and zero-level extraction of reach.levelset."""

import numpy as np
import pytest

from reach.levelset import Ball, Box, Grid, one_sided, pad, sublevel_polygon
from reach.levelset.derivatives import FD_SCHEMES, GHOST, sum_and_difference, weno_epsilon
from reach.levelset.integration import ORDERS, TVD_STAGES, stage_update


def test_grid_spacing_and_periodic():
    g = Grid.from_bounds(-3.0, 3.0, 801, ndim=2)
    assert g.shape == (801, 801) and g.spacing[0] == pytest.approx(0.0075)
    assert g.axes[0][400] == pytest.approx(0.0)
    gp = Grid.from_bounds([0.0, -1.0], [2 * np.pi, 1.0], [64, 11], periodic=[True, False])
    assert gp.spacing[0] == pytest.approx(2 * np.pi / 64) and gp.axes[0][-1] < 2 * np.pi
    assert gp.wrap((np.array([2 * np.pi + 0.1]), np.array([0.0])))[0][0] == pytest.approx(0.1)


@pytest.mark.parametrize("kw", [dict(lo=1.0, hi=0.0, n=11), dict(lo=0.0, hi=1.0, n=4)])
def test_grid_rejects_bad_input(kw):
    with pytest.raises(ValueError):
        Grid.from_bounds(kw["lo"], kw["hi"], kw["n"], ndim=2)


def test_signed_distances():
    b = Ball((0.0, 0.0), 0.5)
    assert float(b.signed_distance((np.array(1.0), np.array(0.0)))) == pytest.approx(0.5)
    bx = Box((-1.0, -1.0), (1.0, 1.0))
    d = bx.signed_distance((np.array([0.0, 2.0, 2.0]), np.array([0.0, 0.0, 2.0])))
    assert np.allclose(d, [-1.0, 1.0, np.sqrt(2.0)])
    u = (b | Ball((2.0, 0.0), 0.5)).signed_distance((np.array(2.0), np.array(0.0)))
    assert float(u) == pytest.approx(-0.5)
    with pytest.raises(ValueError, match="radius"):
        Ball((0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match="contains no grid node"):
        Ball((0.0, 0.0), 0.01).on_grid(Grid.from_bounds(-3.0, 3.0, 100, ndim=2))


def test_periodic_distance_wraps():
    g = Grid.from_bounds([-1.0, -1.0], [1.0, 1.0], [40, 41], periodic=[True, False])
    b = Ball((0.95, 0.0), 0.2)
    v = b.on_grid(g)
    assert v[0, 20] < 0       # node x1 = -1 is 0.05 from the centre through the wrap


def test_sublevel_polygon_disk_area():
    g = Grid.from_bounds(-1.0, 1.0, 201, ndim=2)
    x, y = g.coords
    p = sublevel_polygon(g, np.hypot(x, y) - 0.5)
    assert p.area == pytest.approx(np.pi * 0.25, rel=1e-3)
    ring = np.abs(np.hypot(x, y) - 0.6) - 0.2
    assert sublevel_polygon(g, ring).area == pytest.approx(np.pi * (0.8**2 - 0.4**2), rel=2e-3)
    assert sublevel_polygon(g, np.hypot(x, y) - 10).area == pytest.approx(4.0)
    assert sublevel_polygon(g, np.ones(g.shape)).is_empty


@pytest.mark.parametrize("scheme,order", [("first", 1), ("eno2", 2), ("weno3", 3),
                                          ("weno5", 5)])
def test_derivative_order_1d(scheme, order):
    errs, hs = [], []
    for n in (41, 81, 161):
        x = np.linspace(0.0, 1.0, n)
        h = x[1] - x[0]
        u = np.sin(2 * x) + x**3
        g = GHOST[scheme]
        dm, dp = one_sided(pad(u, 0, g, g, False), 0, h, scheme)
        exact = 2 * np.cos(2 * x) + 3 * x**2
        win = (x > 0.2) & (x < 0.8)
        errs.append(max(np.abs(dm - exact)[win].max(), np.abs(dp - exact)[win].max()))
        hs.append(h)
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert slope > order - 0.35          # a fit over 41-161 nodes, a few tenths pre-asymptotic


def test_derivatives_along_axis1_and_periodic():
    n = 64
    x = np.arange(n) * 2 * np.pi / n
    u = np.tile(np.sin(x), (5, 1))
    h = x[1]
    for s in FD_SCHEMES:
        g = GHOST[s]
        dm, dp = one_sided(pad(u, 1, g, g, True), 1, h, s)
        # Taylor remainders with |sin^(k)| <= 1: one-sided first order h/2; ENO2 and WENO3
        # (convex combinations of second-order stencils) h^2/3; WENO5 the linear scheme's
        # h^5/60 plus the weights' O(h^2) deviation on third-order candidates, within h^5/4
        tol = {"first": h / 2, "eno2": h**2 / 3, "weno3": h**2 / 3, "weno5": h**5 / 4}[s]
        tol += 1e-12                      # round-off
        assert np.abs(dm - np.cos(x)).max() < tol and np.abs(dp - np.cos(x)).max() < tol
    with pytest.raises(ValueError, match="unknown"):
        one_sided(u, 0, 1.0, "weno7")


@pytest.mark.parametrize("shape,axis", [((40,), 0), ((13, 29), 0), ((13, 29), 1),
                                        ((7, 9, 11), 1), ((7, 9, 11), 2)])
def test_sum_and_difference_match_one_sided(shape, axis):
    """The solver's ``D- + D+``, ``D+ - D-`` (WENO5 forms them directly, on flat buffers
    reused between calls) agree with ``D-``, ``D+`` of ``one_sided`` for every scheme."""
    rng = np.random.default_rng(3)
    u = rng.standard_normal(shape).cumsum(axis=axis)
    work: dict = {}
    for s in FD_SCHEMES:
        up = pad(u, axis, GHOST[s], GHOST[s], False)
        dm, dp = one_sided(up, axis, 0.1, s)
        for _ in range(2):                       # the second call runs on the cached plan
            ps, pd = sum_and_difference(up, axis, 0.1, s, work)
            scale = np.abs(dm).max()
            assert np.abs(ps - (dm + dp)).max() < 1e-13 * scale
            assert np.abs(pd - (dp - dm)).max() < 1e-13 * scale


def test_weno_epsilon_of_pieces_reproduces_whole_grid():
    """Passing the whole grid's epsilon makes a slab's WENO5 derivatives those of the whole."""
    x = np.linspace(-1.0, 1.0, 60)
    u = np.abs(np.sin(3 * x))[:, None] * np.linspace(1.0, 4.0, 50)[None, :]   # kinks
    up = pad(u, 0, 3, 3, False)
    dm, dp = one_sided(up, 0, x[1] - x[0], "weno5")
    d1 = np.diff(up, axis=0)
    eps = weno_epsilon(float(d1.min()), float(d1.max()))
    piece = up[17:46]                            # nodes 17 .. 39 of u with their ghosts
    pm, pp = one_sided(piece, 0, x[1] - x[0], "weno5", eps)
    assert np.abs(pm - dm[17:40]).max() < 1e-12
    assert np.abs(pp - dp[17:40]).max() < 1e-12


@pytest.mark.parametrize("order", ORDERS)
def test_tvd_stages_have_their_order(order):
    """``TVD_STAGES`` + ``stage_update`` on ``y' = -y``: the error at t = 1 falls as dt^order."""
    errs = []
    for n in (20, 40):
        y, dt = np.array([1.0]), 1.0 / n
        for _ in range(n):
            y0, s = y.copy(), y.copy()
            for a, b in TVD_STAGES[order]:
                s = stage_update(s, y0, s, -dt * s, a, b)
            y = s
        errs.append(abs(y[0] - np.exp(-1.0)))
    assert np.log2(errs[0] / errs[1]) == pytest.approx(order, abs=0.15)


def test_ghost_nodes_extrapolate_away_from_zero():
    """Ghost k is u0 + k sign(u0) |u0 - u1|: a positive value falling towards the boundary is
    continued upwards (plain extrapolation would cross zero and imply a set outside), a
    negative one downwards; the compiled padding is the same bit for bit."""
    from reach.levelset.kernels import _pad

    u = np.array([[-0.5, 3.0], [-0.2, 2.0], [0.4, 0.0], [0.1, 0.7]])
    up = pad(u, 0, 3, 3, False)
    assert np.allclose(up[:3, 0], [-1.4, -1.1, -0.8])       # low end: u0 = -0.5, |u0 - u1| = 0.3
    assert np.allclose(up[-3:, 0], [0.4, 0.7, 1.0])         # high end: u0 = 0.1 > 0, 0.3
    assert np.allclose(up[-3:, 1], [1.4, 2.1, 2.8])         # rises away from zero
    v = np.random.default_rng(4).standard_normal((7, 5))
    for axis in (0, 1):
        ref = pad(v, axis, 3, 3, False)
        src = np.ascontiguousarray(np.moveaxis(v, axis, 0))
        n, inner = src.shape[0], src.size // src.shape[0]
        dst = np.empty((n + 6) * inner)
        _pad(src.ravel(), np.uint64(1), np.uint64(n), np.uint64(inner), np.uint64(3),
             np.uint64(3), dst, np.arange(4, dtype=float))
        assert np.array_equal(dst.reshape((n + 6,) + src.shape[1:]), np.moveaxis(ref, axis, 0))


def test_dynamics_take_a_pitch_model_or_refuse_with_type_error():
    from reach.levelset.dynamics import DoubleIntegratorDynamics, LumpedLagDynamics
    from sysid.models import load_model

    lagged = LumpedLagDynamics(load_model("neutral"))
    assert lagged.tau == pytest.approx(load_model("neutral").tau_mean)
    plain = DoubleIntegratorDynamics(load_model("neutral", "none"))
    assert plain.model.u_hi == pytest.approx(load_model("neutral", "none").u_hi)
    for cls, bad in ((LumpedLagDynamics, load_model("neutral", "none")),
                     (DoubleIntegratorDynamics, load_model("neutral")),
                     (LumpedLagDynamics, 0.05)):
        with pytest.raises(TypeError):
            cls(bad)
