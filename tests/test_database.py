"""The envelope database: cells equal direct computation, support-function interpolation is the
Minkowski blend, queries agree with shapely, incremental builds, bad input."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon

from reach.database import (
    Q_REF,
    THETA_REF,
    DatabaseConfig,
    Envelope,
    build_database,
    model_at,
    polygon_of,
    support_function,
)
from reach.executor import task_seed
from reach.frs import sample
from sysid import load_model
from sysid.errors import InputError
from sysid.models import CONFIG_NAMES, load_tau_set
from verification.cli import main

ST = DatabaseConfig(T_forward=(0.05, 0.1), T_back=(0.15, 0.3), n_traj=300, nodes=31, K=120)


@pytest.fixture(scope="module")
def db(tmp_path_factory):
    path = tmp_path_factory.mktemp("db") / "env.zarr"
    res = build_database(path, s=(0.6, 1.0), settings=ST)
    assert res["computed"] == 10 and res["reused"] == 0
    return path


def test_cells_at_the_nodes_equal_direct_computation(db):
    import xarray as xr

    ds = xr.open_zarr(db, consolidated=False)
    # the neutral configuration with its default lags scaled by s, loaded independently of the
    # database's model interpolation, sampled with the seed rule of the database
    for s in (0.6, 1.0):
        base = load_model("neutral")
        model = replace(base, tau_s=tuple(s * t for t in load_tau_set("default")))
        for T in ST.T_forward:
            smp = sample(model, T, ST.n_traj, dt=ST.dt, scheme=ST.scheme,
                         seed=task_seed(ST.seed, -0.2, float(s), float(T)))
            stored = ds["support"].sel(x_c=-0.2, s=s, T_F=T).values
            assert np.array_equal(stored, support_function(smp.theta, smp.q, ST.K))
    params = ds["params"].sel(x_c=-0.2, s=1.0).values
    assert params[:4].tolist() == [base.I_yy, base.M0, base.M1, base.M2]


def test_model_interpolation_hits_every_node_and_is_linear_between():
    for name in CONFIG_NAMES:
        m = load_model(name)
        x = {"aft": -1.2, "half-aft": -1.1, "neutral": -0.2, "half-forward": 0.7,
             "forward": 1.7}[name]
        assert model_at(x).M1 == m.M1 and model_at(x).tau_s == m.tau_s
    a, b = load_model("neutral"), load_model("half-forward")
    mid = model_at(0.25)                    # half way from -0.2 to 0.7
    assert mid.M0 == pytest.approx(0.5 * (a.M0 + b.M0))
    assert mid.I_yy == pytest.approx(0.5 * (a.I_yy + b.I_yy))


def test_support_blend_is_the_minkowski_blend():
    # two smooth convex sets (tilted ellipses, as FRS boundaries are curved); their Minkowski
    # blend computed independently as the hull of all blended vertex pairs; the support-
    # function blend must give the same polygon up to the outer approximation of K directions
    # (relative area error of order (pi / K)^2 for smooth sets: 8e-5 at K = 360)
    phi = np.linspace(0, 2 * np.pi, 200, endpoint=False)
    A = np.column_stack([0.3 * np.cos(phi), 8.0 * np.sin(phi + 0.4)])
    B = np.column_stack([0.1 * np.cos(phi) + 0.5, 3.0 * np.sin(phi - 0.7) - 5.0])
    K, w = 360, 0.3
    hA = support_function(A[:, 0], A[:, 1], K)
    hB = support_function(B[:, 0], B[:, 1], K)
    pa = Polygon(A).convex_hull.exterior.coords[:-1]
    pb = Polygon(B).convex_hull.exterior.coords[:-1]
    pairs = np.array([(1 - w) * np.array(u) + w * np.array(v) for u in pa for v in pb])
    ref = Polygon(pairs).convex_hull
    got = polygon_of((1 - w) * hA + w * hB)
    assert got.symmetric_difference(ref).area / ref.area < 1e-3


def test_queries_agree_with_shapely_and_refuse_extrapolation(db):
    env = Envelope(db)
    poly = env.polygon(0.3, 0.8, 0.07)
    rng = np.random.default_rng(1)
    x0, y0, x1, y1 = poly.bounds
    th = rng.uniform(x0 - 0.2 * (x1 - x0), x1 + 0.2 * (x1 - x0), 20000)
    q = rng.uniform(y0 - 0.2 * (y1 - y0), y1 + 0.2 * (y1 - y0), 20000)
    got = env.contains(th, q, x_c=0.3, s=0.8, T=0.07)
    ref = shapely.contains_xy(poly, th, q)
    near = shapely.distance(poly.exterior, shapely.points(th, q)) < 1e-9 * (x1 - x0)
    assert np.array_equal(got[~near], ref[~near]) and 0.1 < got.mean() < 0.9
    # the margin inside is the distance to the boundary in scaled coordinates
    m = env.margin(th, q, x_c=0.3, s=0.8, T=0.07)
    assert np.array_equal(m[~near] >= 0, ref[~near])
    scaled = shapely.affinity.scale(poly, 1 / THETA_REF, 1 / Q_REF, origin=(0, 0))
    pts = shapely.points(th[ref] / THETA_REF, q[ref] / Q_REF)
    np.testing.assert_allclose(m[ref], shapely.distance(scaled.exterior, pts), atol=1e-5)
    for kw, axis in (({"x_c": 2.0, "s": 0.8, "T": 0.07}, "x_c"),
                     ({"x_c": 0.0, "s": 1.5, "T": 0.07}, "s"),
                     ({"x_c": 0.0, "s": 0.8, "T": 0.5}, "T_F")):
        with pytest.raises(InputError, match=f"{axis} = .* outside"):
            env.contains(np.zeros(1), np.zeros(1), **kw)
    with pytest.raises(InputError, match="T_back = -0.1 is invalid"):
        env.contains(np.zeros(1), np.zeros(1), x_c=0.0, s=0.8, T=0.07, T_back=-0.1)


def test_incremental_build_and_foreign_stores(db, tmp_path):
    copy = tmp_path / "env.zarr"
    shutil.copytree(db, copy)
    res = build_database(copy, s=(0.6, 1.0), settings=ST)
    assert res["computed"] == 0 and res["reused"] == 10
    res = build_database(copy, s=(0.6, 0.8, 1.0), settings=ST)
    assert res["computed"] == 5 and res["reused"] == 10
    with pytest.raises(InputError, match="other settings"):
        build_database(copy, s=(0.6,), settings=replace(ST, n_traj=200))
    assert not list(tmp_path.glob(".*.tmp"))
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "zarr.json").write_text("{not json")
    for bad in (tmp_path / "junk", tmp_path / "missing.zarr"):
        with pytest.raises(InputError):
            Envelope(bad)


def test_envelope_cli(db, tmp_path, capsys):
    assert main(["envelope", "info", str(db), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["s"] == [0.6, 1.0] and len(info["x_c_cm"]) == 5
    assert main(["envelope", "query", str(db), "--x-c", "0", "--s", "0.8", "--T", "0.07",
                 "--T-back", "0.2", "--theta", "0", "2", "--q", "1", "50", "--json"]) == 0
    q = json.loads(capsys.readouterr().out)
    assert q["in_frs"] == [True, True] and len(q["return_time_s"]) == 2
    # at grid nodes of a node cell the stored time is the exact solver's there
    from ocp import min_time

    qs = np.linspace(-ST.q_deg_s, ST.q_deg_s, ST.nodes)[[16, 20]]        # 133.3, 666.7 deg/s
    assert main(["envelope", "query", str(db), "--x-c", "-0.2", "--s", "1", "--T", "0.1",
                 "--T-back", "0.3", "--theta", "0", "0", "--q", *map(str, qs), "--json"]) == 0
    at_nodes = json.loads(capsys.readouterr().out)["return_time_s"]
    exact = min_time(model_at(-0.2, 1.0), np.zeros(2), np.radians(qs)).time
    assert at_nodes == pytest.approx(exact, rel=1e-6)
    for argv, needle in (
            (["query", str(db), "--x-c", "9", "--s", "1", "--T", "0.1", "--theta", "0",
              "--q", "0"], "x_c = 9"),
            (["query", str(db), "--x-c", "0", "--s", "1", "--T", "0.1", "--theta", "0", "1",
              "--q", "0"], "--theta"),
            (["info", str(tmp_path / "nothing.zarr")], "no such"),
            (["build", str(tmp_path / "x.zarr"), "--K", "10"], "--K")):
        code = main(["envelope"] + argv)
        err = capsys.readouterr().err
        assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_store_is_chunked_per_cell_and_needs_no_dask_scheduler(tmp_path, db):
    """Written from numpy arrays with per-cell chunks and read without dask: a global dask
    setting without a client (what a closed default client used to leave behind) does not
    matter."""
    import dask
    import xarray as xr

    with dask.config.set(scheduler="dask.distributed"):
        path = tmp_path / "small.zarr"
        build_database(path, x_c=(-0.2,), s=(1.0,),
                       settings=DatabaseConfig(T_forward=(0.03, 0.05), T_back=(0.1,), n_traj=20,
                                           nodes=11, K=180))
        env = Envelope(path)
        assert env.contains(0.0, 0.0, x_c=-0.2, s=1.0, T=0.05, T_back=0.1)
    ds = xr.open_zarr(db, consolidated=False)
    assert all(set(c) == {1} for c in ds["support"].chunks[:2])     # one chunk per cell


def test_too_few_support_directions_are_refused_before_any_work(tmp_path, capsys):
    """K = 8 circumscribes a thin FRS with a polygon several times its hull's area: the
    build refuses it; the excess it reports is the polygon's area against shapely's hull of
    the same sample."""
    from reach.database import SUPPORT_EXCESS_TOL, check_support_directions

    coarse = DatabaseConfig(T_forward=(0.05, 0.1), T_back=(0.15,), n_traj=300, nodes=11, K=8)
    with pytest.raises(InputError, match=r"K = 8 support directions overestimate"):
        build_database(tmp_path / "k8.zarr", x_c=(-0.2,), s=(1.0,), settings=coarse)
    assert not (tmp_path / "k8.zarr").exists()
    assert check_support_directions(ST, -0.2, 1.0) < SUPPORT_EXCESS_TOL
    # the excess of K = 8 against an independent computation: the octagon's area from the
    # hull's own extreme coordinates along the eight directions
    import shapely

    from reach.database import Q_REF, THETA_REF, support_excess, window_sample
    from reach.frs import estimate

    smp = window_sample(model_at(-0.2, 1.0), 0.05, coarse, -0.2, 1.0, 0.05)
    region, _ = estimate(smp)
    hull = np.asarray(region.exterior.coords) / [THETA_REF, Q_REF]
    half_planes = []
    for phi in 2 * np.pi * np.arange(8) / 8:
        d = np.array([np.cos(phi), np.sin(phi)])
        h = (hull @ d).max()
        # a big box's side cut by the half-plane d.x <= h
        half_planes.append(shapely.Polygon([h * d + 1e3 * np.array([-d[1], d[0]]),
                                            h * d - 1e3 * np.array([-d[1], d[0]]),
                                            h * d - 1e3 * np.array([-d[1], d[0]]) - 1e3 * d,
                                            h * d + 1e3 * np.array([-d[1], d[0]]) - 1e3 * d]))
    octagon = shapely.intersection_all(half_planes)
    expected = octagon.area * THETA_REF * Q_REF / region.area - 1
    h8 = np.array([(hull @ np.array([np.cos(p), np.sin(p)])).max()
                   for p in 2 * np.pi * np.arange(8) / 8])
    assert float(support_excess(h8, np.array(region.area))) == pytest.approx(expected, rel=1e-6)
    assert expected > 1.0


def test_info_reports_the_support_excess(db):
    info = Envelope(db).info()
    assert 0 <= info["support_excess_max"] < 0.15
