"""The closed-form references against a brute-force search written here from the dynamics.

The forward tube of the disk ``|x0| <= r`` is ``union over s in [0, T] of Phi(s) D + E(s)``,
with ``Phi(s) = [[1, s], [0, 1]]`` the drift and ``E(s)`` the set reached from the origin at
exactly time ``s``. ``E(s)`` is convex and its extreme points come from inputs with at most one
switch (a linear functional of ``(x1, x2) = (int (s - t) u dt, int u dt)`` is extremized by the
sign of a linear function of ``t``), so the convex hull of one-switch endpoints (both orders)
plus the drifted circle gives each ``Phi(s) D + E(s)`` exactly up to sampling.
"""

import numpy as np
import pytest
import shapely
from scipy.spatial import ConvexHull
from shapely.geometry import Polygon, box

from sysid.errors import InputError
from verification.references import brs_polygon, disk_reachable_set, frs_polygon

T, R = 1.0, 0.2
N_CIRCLE, N_SWITCH, N_S = 96, 121, 161


def one_switch_endpoints(s: float, u_lo: float, u_hi: float) -> np.ndarray:
    """End states from the origin after ``u_a`` on [0, t1] then ``u_b`` on [t1, s] (exact)."""
    t1 = np.linspace(0.0, s, N_SWITCH)
    pts = []
    for ua, ub in ((u_lo, u_hi), (u_hi, u_lo)):
        x2 = ua * t1 + ub * (s - t1)
        x1 = ua * (s * t1 - t1**2 / 2) + ub * (s - t1) ** 2 / 2
        pts.append(np.column_stack([x1, x2]))
    return np.concatenate(pts)


def brute_force_tube(u_lo: float, u_hi: float):
    """Union over sampled ``s`` of hull(drifted circle + one-switch endpoints)."""
    ang = np.linspace(0.0, 2 * np.pi, N_CIRCLE, endpoint=False)
    circle = R * np.column_stack([np.cos(ang), np.sin(ang)])
    parts = []
    for s in np.linspace(0.0, T, N_S):
        drifted = circle + np.outer(circle[:, 1], [s, 0.0])
        pts = (drifted[:, None, :] + one_switch_endpoints(s, u_lo, u_hi)[None]).reshape(-1, 2)
        parts.append(Polygon(pts[ConvexHull(pts).vertices]))
    return shapely.union_all(parts)


def sampling_bound(u_lo: float, u_hi: float, n_s_ref: int) -> float:
    """Largest distance [state units] either inner approximation can miss the true tube by.

    Circle chords: ``r (1 - cos(pi / n))`` times the drift's gain ``<= 1 + T``. Switch times
    ``T / (N - 1)`` apart: an endpoint moves ``<= (u_hi - u_lo) sqrt(1 + T^2)`` per unit of t1,
    half a spacing at most. Horizons ``ds`` apart: states move at ``<= |(x2, u)|``, half a
    spacing at most; the reference samples ``s`` at ``T / n_s_ref``.
    """
    u_max = max(-u_lo, u_hi)
    speed = np.hypot(R + T * u_max, u_max)
    circle = R * (1 - np.cos(np.pi / N_CIRCLE)) * (1 + T)
    switch = 0.5 * T / (N_SWITCH - 1) * (u_hi - u_lo) * np.hypot(1.0, T)
    mine = circle + switch + 0.5 * T / (N_S - 1) * speed
    ref = 0.5 * T / n_s_ref * speed + R * (1 - np.cos(np.pi / 256)) * (1 + T)
    return mine + ref


def directed(a, b, step: float = 2e-4) -> float:
    """Largest distance from ``a``'s boundary (densified) to ``b``'s boundary."""
    pts = shapely.points(shapely.get_coordinates(shapely.segmentize(a.boundary, step)))
    return float(shapely.distance(pts, b.boundary).max())


@pytest.mark.parametrize("u_lo,u_hi", [(-1.0, 1.0), (-0.7, 1.3)])
def test_disk_tube_matches_brute_force(u_lo, u_hi):
    n_s_ref = 256
    ref = disk_reachable_set("frs", T, R, u_lo, u_hi, n=400, n_s=n_s_ref)
    brute = brute_force_tube(u_lo, u_hi)
    bound = sampling_bound(u_lo, u_hi, n_s_ref)
    # boundaries within the two sampling errors of each other, both ways (Hausdorff)
    assert max(directed(brute, ref), directed(ref, brute)) <= bound
    # the extremes of theta and q as well
    assert np.allclose(brute.bounds, ref.bounds, atol=bound, rtol=0)
    # areas: two sets within `bound` of each other differ by at most perimeter x bound
    assert abs(brute.area - ref.area) <= ref.length * bound


def test_origin_sets_match_brute_force():
    """``E(s)`` hulls over s reproduce BRS/FRS of the origin (the unit case: area 2 T^3 / 3)."""
    parts = [Polygon(p[ConvexHull(p).vertices])
             for s in np.linspace(0.05, T, N_S) for p in [one_switch_endpoints(s, -1.0, 1.0)]]
    brute = shapely.union_all(parts)
    frs = frs_polygon(T, n=1000)
    bound = 0.5 * T / (N_S - 1) * np.hypot(T, 1.0) + T / (N_SWITCH - 1) * np.sqrt(2)
    assert max(directed(brute, frs), directed(frs, brute)) <= bound
    assert frs.area == pytest.approx(2 * T**3 / 3, rel=1e-5)   # 2 n-gon of the exact curve
    assert brs_polygon(T, n=1000).area == pytest.approx(frs.area, rel=1e-12)


def test_domain_clip_is_the_intersection():
    dom = ((-0.3, 0.2), (-2.0, 0.4))
    full = disk_reachable_set("brs", 1.0, 0.1, n=200, n_s=16)
    clipped = disk_reachable_set("brs", 1.0, 0.1, n=200, n_s=16, domain=dom)
    window = box(-0.3, -2.0, 0.2, 0.4)
    assert clipped.area == pytest.approx(full.intersection(window).area, rel=1e-12)
    assert window.buffer(1e-12).contains(clipped)
    assert brs_polygon(1.0, domain=dom).area == pytest.approx(
        brs_polygon(1.0).intersection(window).area, rel=1e-12)


@pytest.mark.parametrize("dom", [((1.0, 0.0), (0.0, 1.0)), ((0.0, np.inf), (0.0, 1.0)),
                                 ((0.0,), (0.0, 1.0)), "box"])
def test_bad_domain_is_an_input_error(dom):
    with pytest.raises(InputError, match="domain"):
        frs_polygon(1.0, domain=dom)


def test_bad_set_name_is_an_input_error():
    with pytest.raises(InputError, match="brs or frs"):
        disk_reachable_set("tube", 1.0, 0.1)


def test_hausdorff_equals_shapelys_all_pairs_value():
    """The k-d tree Hausdorff distance against GEOS' all-pairs discrete one, on hulls of MC
    sets against the closed form (long hull edges, dense reference) and on disjoint parts."""
    from shapely.geometry import Point

    from reach.frs import estimate, sample
    from reach.geometry import hausdorff
    from sysid.models import DoubleIntegrator

    def geos(a, b, resolution=1e-3):
        x0, y0, x1, y1 = a.union(b).bounds
        step = resolution * float(np.hypot(x1 - x0, y1 - y0))
        return float(shapely.hausdorff_distance(shapely.segmentize(a.boundary, step),
                                                shapely.segmentize(b.boundary, step)))

    cases = [(box(0, 0, 1, 1), box(0.5, 0, 1.5, 1)),
             (Point(0, 0).buffer(1), box(-0.2, -3, 0.3, 0.1).union(box(2, 2, 3, 3)))]
    for T, smp, scheme in ((1.0, "thesis", "euler"), (2.5, "switch", "exact")):
        s = sample(DoubleIntegrator(-1.0, 1.0), T, 200, sampler=smp, dt=0.01, scheme=scheme)
        cases.append((estimate(s, "hull")[0], frs_polygon(T, n=2000)))
    for a, b in cases:
        assert hausdorff(a, b) == pytest.approx(geos(a, b), rel=1e-10)   # rounding only


def test_directed_hausdorff_finds_a_long_segment_behind_a_cluster():
    """Points whose nearest midpoints all belong to a cluster of tiny segments, while the
    nearest segment is a long one with a far midpoint: the refinement must find it."""
    from reach.geometry import _directed_hausdorff

    rng = np.random.default_rng(0)
    cluster = np.array([0.9, 0.4]) + 1e-3 * rng.standard_normal((20, 2))
    s0 = np.vstack([[-1.0, 0.0], cluster])
    s1 = np.vstack([[1.0, 0.0], cluster + 1e-3])
    pts = np.vstack([[0.9, 0.1], rng.uniform(-1, 1, (200, 2))])
    lines = shapely.multilinestrings([np.stack([a, b]) for a, b in zip(s0, s1)])
    expected = float(shapely.distance(shapely.points(pts), lines).max())   # all pairs
    assert _directed_hausdorff(pts, s0, s1) == pytest.approx(expected, rel=1e-12)
    assert _directed_hausdorff(pts[:1], s0, s1) == pytest.approx(0.1, rel=1e-12)
