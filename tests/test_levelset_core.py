"""Grid, sets, derivatives and zero-level extraction of reach.levelset."""

import numpy as np
import pytest

from reach.levelset import Ball, Box, Grid, one_sided, pad, sublevel_polygon
from reach.levelset.derivatives import GHOST, SCHEMES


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
    assert slope > order - 0.35


def test_derivatives_along_axis1_and_periodic():
    n = 64
    x = np.arange(n) * 2 * np.pi / n
    u = np.tile(np.sin(x), (5, 1))
    for s in SCHEMES:
        g = GHOST[s]
        dm, dp = one_sided(pad(u, 1, g, g, True), 1, x[1], s)
        tol = {"first": 0.06, "eno2": 5e-3, "weno3": 5e-3, "weno5": 2e-6}[s]
        assert np.abs(dm - np.cos(x)).max() < tol and np.abs(dp - np.cos(x)).max() < tol
    with pytest.raises(ValueError, match="unknown"):
        one_sided(u, 0, 1.0, "weno7")
