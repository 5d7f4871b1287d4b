"""The 3-D level-set baseline of the lumped model and its pieces: scaled dynamics, convex-hull
sets, the exact references (`sfe verify levelset --system lumped`)."""

import json
import pickle

import numpy as np
import pytest
from scipy.spatial import Delaunay
from shapely.geometry import MultiPoint

from ocp.lumped import extremal_states, flow, min_time
from reach.levelset import (
    Ball,
    Box,
    ConvexHullSet,
    DoubleIntegratorDynamics,
    Grid,
    IsotropicSpeed,
    LumpedLagDynamics,
    ScaledDynamics,
    solve,
    solve_min_time,
)
from sysid.errors import InputError
from sysid.models import LumpedModel, load_model
from verification import levelset_lumped as lumped
from verification.cli import main

CUBE = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], float)


def test_scaled_dynamics_field_is_the_flow_derivative():
    base = LumpedLagDynamics(LumpedModel(-2.0, 3.0, 0.05))
    dyn = ScaledDynamics(base, (0.5, 4.0, 60.0))
    z = (np.array([0.3, -0.6]), np.array([0.2, 0.9]), np.array([-0.4, 0.1]))
    h = 1e-6
    for u in ([-2.0], [3.0]):
        fd = [(a - b) / (2 * h) for a, b in zip(dyn.flow(z, u, h), dyn.flow(z, u, -h))]
        assert np.allclose(fd, dyn.f(z, u), rtol=1e-6, atol=1e-8)
    back = dyn.to_scaled(dyn.to_state(z))
    assert all(np.allclose(a, b, rtol=1e-15) for a, b in zip(back, z))
    with pytest.raises(InputError):
        ScaledDynamics(base, (1.0, 0.0, 1.0))


def test_solvers_do_not_depend_on_the_units():
    """The double integrator on [-3, 3]^2 and on its scaled copy [-1, 1]^2 (scale 3): the
    time-dependent values scale by 1/3, the minimum times are the same (but where rounding
    decides whether a grazing arrival at the target is found: here one node per input,
    whose difference the iteration passes on to a few neighbours)."""
    di = DoubleIntegratorDynamics()
    g, gz = Grid.from_bounds(-3.0, 3.0, 41, ndim=2), Grid.from_bounds(-1.0, 1.0, 41, ndim=2)
    dz = ScaledDynamics(di, (3.0, 3.0))
    a = solve(g, di, Ball((0.0, 0.0), 0.3), 1.0)
    b = solve(gz, dz, Ball((0.0, 0.0), 0.1), 1.0)
    assert np.allclose(a.values / 3.0, b.values, rtol=1e-9, atol=1e-12)
    ma = solve_min_time(g, di, Ball((0.0, 0.0), 0.3), 1.5)
    mb = solve_min_time(gz, dz, Ball((0.0, 0.0), 0.1), 1.5)
    assert np.array_equal(np.isfinite(ma.times), np.isfinite(mb.times))
    fin = np.isfinite(ma.times)
    same = np.isclose(ma.times[fin], mb.times[fin], rtol=1e-9, atol=1e-12)
    assert fin.sum() > 200 and np.mean(same) > 0.9


def test_hull_of_a_cube_is_the_box_inside_and_a_lower_bound_outside():
    hull, box = ConvexHullSet(CUBE), Box((-1.0,) * 3, (1.0,) * 3)
    x = tuple(np.random.default_rng(1).uniform(-3, 3, (3, 20000)))
    d, e = hull.signed_distance(x), box.signed_distance(x)
    inside = e <= 0
    assert np.allclose(d[inside], e[inside], atol=1e-12)      # exact inside
    assert np.all(d[~inside] > 0) and np.all(d[~inside] <= e[~inside] + 1e-12)
    b = hull.distance_bound(x)              # the sphere tracing's bound: same sign, not more
    assert np.array_equal(b <= 0, d <= 0) and np.all(b <= e + 1e-12)
    assert np.array_equal(b[inside], d[inside])
    face = (np.array([2.5]), np.array([0.2]), np.array([-0.3]))   # straight off a face
    assert hull.signed_distance(face)[0] == pytest.approx(1.5, abs=1e-12)
    assert hull.volume == pytest.approx(8.0)
    sec = hull.section(2, 0.3)                 # the square's boundary (faces are triangles)
    assert sec.shape[1] == 2 and np.allclose(np.max(np.abs(sec), axis=1), 1.0)
    assert MultiPoint(sec).convex_hull.area == pytest.approx(4.0)
    assert hull.section(2, 1.5).shape == (0, 2)


def test_hull_sign_matches_an_independent_point_location():
    pts = np.random.default_rng(2).normal(size=(3000, 3)) * (1.0, 0.3, 2.0)
    hull = ConvexHullSet(pts)
    x = np.random.default_rng(3).uniform(-4, 4, (50000, 3))
    inside = Delaunay(pts).find_simplex(x) >= 0
    d = hull.signed_distance(tuple(x.T))
    assert np.mean((d <= 0) != inside) < 1e-3
    # the sign alone, by the facet planes without the neighbour search: the same answer
    # everywhere, the hull's own vertices (distance 0) included
    assert np.array_equal(hull.contains(tuple(x.T)), d <= 0)
    v = pts[hull._hull.qhull.vertices]
    assert np.array_equal(hull.contains(tuple(v.T)), hull.signed_distance(tuple(v.T)) <= 0)
    again = pickle.loads(pickle.dumps(hull))
    assert np.array_equal(again.signed_distance(tuple(x.T)), d)
    with pytest.raises(InputError):
        ConvexHullSet(np.column_stack([pts[:, :2], np.zeros(len(pts))]))      # flat


def test_hull_on_grid_is_computed_per_grid_and_handed_out_as_a_copy():
    hull = ConvexHullSet(CUBE * 0.5)
    a, b = Grid.from_bounds(-1.0, 1.0, 21, ndim=3), Grid.from_bounds(-1.0, 1.0, 25, ndim=3)
    va = hull.on_grid(a)
    va[10, 10, 10] = 99.0                          # a caller's change stays its own
    for g in (a, b, a):
        want = hull.signed_distance(np.meshgrid(*g.axes, indexing="ij"))
        assert np.array_equal(hull.on_grid(g), want)


@pytest.fixture(scope="module")
def neutral():
    return lumped.lumped_model(load_model("neutral"))


def test_brs_reference_agrees_with_the_extremal_hull(neutral):
    """Two independent routes to {t* <= T}: the exact solver on nodes, and the convex hull of
    the states that reach hover in exactly T."""
    p = lumped.problems(neutral, (0.08,))["brs"]
    grid = p.grid(41)
    z = np.meshgrid(*grid.axes, indexing="ij")
    t = min_time(neutral, *p.dynamics().to_state(z), wraps=0).time
    hull = ConvexHullSet(extremal_states(neutral, 0.08, 60) / np.asarray(p.half))
    exact, approx = t <= 0.08, hull.signed_distance(z) <= 0
    assert exact.sum() > 500
    assert np.sum(exact != approx) <= 0.01 * exact.sum()


def test_mc_frs_ends_on_the_boundary_of_the_reachable_set(neutral):
    x = lumped.mc_frs(neutral, 0.08, n=400, dt=1e-4)
    up = flow(0.0, 0.0, 0.0, neutral.u_hi, 0.08, neutral.tau)         # column 0: always up
    assert np.allclose(x[0], up, rtol=1e-9)
    scale = np.abs(extremal_states(neutral, 0.08, 40, "forward")).max(axis=0)
    hull = ConvexHullSet(extremal_states(neutral, 0.08, 80, "forward") / scale)
    d = hull.signed_distance(tuple((x / scale).T))
    assert np.max(np.abs(d)) < 2e-3             # two switches: on the boundary, not inside


def test_a_slice_interpolates_linearly():
    g = Grid.from_bounds(-1.0, 1.0, 11, ndim=3)
    th, q, a = (np.asarray(c) for c in g.coords)
    v = np.broadcast_to(th + 2 * q + 5 * a, g.shape)
    sl = lumped._interp_a(v, g, 0.33)
    assert np.allclose(sl, (th + 2 * q)[:, :, 0] + 5 * 0.33)


def test_verify_levelset_lumped_small(capsys, tmp_path):
    code = main(["verify", "levelset", "--system", "lumped", "--model", "neutral", "--grids",
                 "21", "31", "--json", "--quiet", "--out", str(tmp_path)])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["system"] == "lumped"
    rows = d["rows"]
    assert len(rows) == 2 * 2 * 2 * len(lumped.TIMES)
    for r in rows:
        if r["method"] == "time-dependent":       # the scheme's dissipation shrinks the set
            assert r["extra_pct"] <= 5.0 and r["missed_pct"] > r["extra_pct"]
    held = {c["claim"]: c["held"] for c in d["checks"]}
    assert held["BRS, min-time: the misclassified fraction falls as N grows"]
    for name in ("md", "csv", "json", "png"):
        assert (tmp_path / f"levelset_lumped.{name}").exists()


@pytest.mark.parametrize("argv, words", [
    (["--system", "lumped"], "--model"),
    (["--system", "lumped", "--model", "neutral", "--actuator", "none"], "actuator lags"),
    (["--model", "neutral"], "--system lumped"),
    (["--system", "lumped", "--model", "neutral", "--grids", "3"], "N >= 5"),
])
def test_verify_levelset_lumped_bad_input(capsys, argv, words):
    code = main(["verify", "levelset", "--quiet"] + argv)
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and words in err[0]


def test_model_types_follow_the_api_convention(neutral):
    # a pitch model is its lumped model with its lag; without lags, or not a model: TypeError
    pitch = load_model("neutral")
    assert np.array_equal(extremal_states(pitch, 0.05, 5), extremal_states(neutral, 0.05, 5))
    with pytest.raises(TypeError):
        extremal_states(load_model("neutral", "none"), 0.05, 5)
    with pytest.raises(TypeError):
        ScaledDynamics(IsotropicSpeed(1.0, 3), (1.0, 1.0, 1.0))
