"""Order of accuracy of the time-dependent solver on a smooth problem with a known solution.

A disk expanding at constant speed: ``x' = c u, |u| <= 1`` from the disk of radius ``r0``, so
``V(x, t) = |x| - r0 - c t`` exactly (the initial signed distance keeps its shape). The error
is measured on an annulus away from the cone tip at the centre (whose smearing travels outward
at speed ``c``) and away from the domain boundary.
"""

import numpy as np
import pytest

from reach.levelset import Ball, Grid, IsotropicSpeed, SolverSettings, solve

C, R0, T = 1.0, 0.3, 0.2


def _error(n: int, scheme: str, order: int) -> tuple[float, float]:
    g = Grid.from_bounds(-1.0, 1.0, n, ndim=2)
    s = SolverSettings(scheme=scheme, time_order=order, cfl=0.5)
    r = solve(g, IsotropicSpeed(C), Ball((0.0, 0.0), R0), T, mode="frs", tube=False, settings=s)
    x, y = g.coords
    rad = np.hypot(x, y)
    exact = rad - R0 - C * T
    band = (rad > 0.45) & (rad < 0.75)
    return float(np.abs(r.values - exact)[np.broadcast_to(band, g.shape)].max()), g.spacing[0]


@pytest.mark.parametrize("scheme,time_order,space_order", [
    ("first", 1, 1), ("eno2", 2, 2), ("weno3", 3, 3), ("weno5", 3, 5)])
def test_expanding_disk_order(scheme, time_order, space_order):
    """V is linear in t, so the RK error (from d^2V/dt^2 and up) is negligible and the spatial
    order governs; a fit over 41-161 nodes is pre-asymptotic by up to half an order."""
    errs, hs = zip(*(_error(n, scheme, time_order) for n in (41, 81, 161)))
    slope = np.polyfit(np.log(hs), np.log(errs), 1)[0]
    assert slope > space_order - 0.5, (scheme, errs, slope)
    assert errs[-1] < errs[0]


def test_weno5_beats_first_order_at_equal_grid():
    assert _error(81, "weno5", 3)[0] < 0.01 * _error(81, "first", 1)[0]
