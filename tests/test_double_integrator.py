import numpy as np
import pytest
from shapely.geometry import Polygon

from ocp.double_integrator import (
    brs_boundary,
    feedback,
    frs_boundary,
    switching_curve,
    time_from_origin,
    time_to_origin,
)


def spec_tb(x1, x2):
    """science §1.1 (Athans & Falb) for |u| <= 1, written out independently."""
    s = x1 + x2 * np.abs(x2) / 2
    with np.errstate(invalid="ignore"):
        pos = x2 + np.sqrt(4 * x1 + 2 * x2**2)
        neg = -x2 + np.sqrt(-4 * x1 + 2 * x2**2)
    return np.where(s > 0, pos, np.where(s < 0, neg, np.abs(x2)))


def test_symmetric_matches_spec():
    rng = np.random.default_rng(0)
    x1, x2 = rng.uniform(-3, 3, (2, 20000))
    np.testing.assert_allclose(time_to_origin(x1, x2)[0], spec_tb(x1, x2), atol=1e-12)
    assert time_to_origin(0.0, 1.0)[0] == pytest.approx(1 + np.sqrt(2))   # the typo check
    np.testing.assert_allclose(time_from_origin(x1, x2), spec_tb(x1, -x2), atol=1e-12)


@pytest.mark.parametrize("u_lo,u_hi", [(-1, 1), (-2.0, 0.5), (-429.6, 408.4)])
def test_asymmetric_arcs_land_on_origin(u_lo, u_hi):
    rng = np.random.default_rng(1)
    x1, x2 = rng.uniform(-3, 3, (2, 5000))
    t, t1, u1 = time_to_origin(x1, x2, u_lo, u_hi)
    u2 = np.where(u1 == u_lo, u_hi, u_lo)
    y1, y2 = x1 + x2 * t1 + 0.5 * u1 * t1**2, x2 + u1 * t1
    t2 = t - t1
    z1, z2 = y1 + y2 * t2 + 0.5 * u2 * t2**2, y2 + u2 * t2
    assert np.max(np.abs(z1)) < 1e-9 and np.max(np.abs(z2)) < 1e-9
    # the second arc runs along the switching curve
    np.testing.assert_allclose(y1, switching_curve(y2, u_lo, u_hi), atol=1e-9)
    assert np.all(t1 >= 0) and np.all(t2 >= -1e-12)


def test_feedback_signs():
    assert feedback(1.0, 0.0) == -1 and feedback(-1.0, 0.0) == 1 and feedback(0.0, 0.0) == 0
    assert feedback(switching_curve(-1.0, -2, 3), -1.0, -2, 3) == 3


@pytest.mark.parametrize("T", [1.0, 2.5])
def test_boundaries(T):
    for u_lo, u_hi in ((-1, 1), (-2.0, 0.5)):
        b = brs_boundary(T, u_lo, u_hi, 400)
        np.testing.assert_allclose(time_to_origin(b[:, 0], b[:, 1], u_lo, u_hi)[0], T,
                                   atol=1e-9)
        f = frs_boundary(T, u_lo, u_hi, 400)
        np.testing.assert_allclose(time_from_origin(f[:, 0], f[:, 1], u_lo, u_hi), T,
                                   atol=1e-9)
        assert Polygon(b).is_valid and Polygon(f).exterior.is_ccw
    # symmetric area by Monte Carlo on the closed form, independent of the polygon
    rng = np.random.default_rng(4)
    pts = rng.uniform([-T**2, -T], [T**2, T], (400000, 2))
    frac = np.mean(time_to_origin(pts[:, 0], pts[:, 1])[0] <= T)
    assert Polygon(brs_boundary(T)).area == pytest.approx(frac * 4 * T**3, rel=0.01)
