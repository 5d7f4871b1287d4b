"""The safe flight envelope SFE(T_F, T_B) = FRS(T_F) ∩ BRS(T_B): closed forms of the double
integrator, limits, and `sfe envelope sfe`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from reach.envelope import brs_region, safe_envelope
from reach.geometry import compare_sets
from reach.grid_brs import exact_map
from sysid import load_model
from sysid.models import DoubleIntegrator
from verification.cli import main
from verification.references import brs_polygon, frs_polygon

DI = DoubleIntegrator(-1.0, 1.0)


@pytest.mark.parametrize("T_F,T_B", [(1.0, 1.0), (1.0, 2.0), (2.0, 1.0), (0.5, 3.0)])
def test_double_integrator_sfe_is_the_closed_form(T_F, T_B):
    # the exact sets: FRS(T_F) and BRS(T_B) of the unit double integrator from their closed-form
    # boundaries (verification.references), intersected by shapely
    ref = frs_polygon(T_F).intersection(brs_polygon(T_B))
    env = safe_envelope(DI, T_F, T_B, n_traj=1000, nodes=201)
    cmp = compare_sets(env.region, ref)
    # 1000 one-switch corners of the FRS and a 201^2 level line: both errors are far below
    # 0.1 % (measured 0.001-0.05 %; the largest where the BRS cuts the FRS's tips)
    assert cmp["area_error_pct"] < 0.1
    assert cmp["hausdorff_normalized"] < 0.003
    assert env.area_fraction == pytest.approx(ref.area / frs_polygon(T_F).area, rel=1e-3)


def test_brs_region_is_the_level_set_and_converges_at_second_order():
    # against the closed-form area 2 T^3 / 3 (verification.references.brs_polygon): the level
    # line interpolates linearly between nodes, so the error falls about 4x per halving of h
    # (measured 1.08 / 0.30 / 0.088 % at 81 / 161 / 321 nodes for T = 1)
    err = {}
    for n in (81, 161):
        x = np.linspace(-2.0, 2.0, n)
        m = exact_map(DI, x, x, wraps=0)
        err[n] = [abs(brs_region(m, T).area / brs_polygon(T).area - 1) for T in (1.0, 1.5)]
    assert max(err[161]) < 5e-3
    assert all(a / b > 3.0 for a, b in zip(err[81], err[161]))
    assert brs_region(m, 1e-9).area < 1e-6


def test_long_back_window_keeps_the_whole_frs_and_grows_monotonically():
    m = load_model("neutral")
    areas = [safe_envelope(m, 0.1, T_B, n_traj=300, nodes=81).region.area
             for T_B in (0.1, 0.15, 0.2, 0.4)]
    assert all(b >= a - 1e-12 for a, b in zip(areas, areas[1:]))
    env = safe_envelope(m, 0.1, 0.4, n_traj=300, nodes=81)
    # every state of FRS(0.1 s) returns well within 0.4 s (the slowest FRS corner returns in
    # about 0.23-0.37 s, docs/recovery.md): the SFE is the FRS
    assert env.area_fraction == pytest.approx(1.0, abs=1e-9)
    assert env.states_returning == 1.0


def test_sfe_cli(tmp_path, capsys):
    out = tmp_path / "e"
    assert main(["envelope", "sfe", "--model", "neutral", "--T-back", "0.15", "--n-traj", "300",
                 "--nodes", "81", "--out", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    # independently: the share of the FRS hull (a = 0) whose exact return time is <= T_B,
    # by uniform points in the hull and the exact solver
    import shapely

    from ocp import min_time
    from reach import estimate, sample
    from sysid import load_model

    m = load_model("neutral")
    hull, _ = estimate(sample(m, 0.1, 300))
    x0, y0, x1, y1 = hull.bounds
    rng = np.random.default_rng(0)
    pts = rng.uniform((x0, y0), (x1, y1), (40000, 2))
    pts = pts[shapely.contains_xy(hull, pts[:, 0], pts[:, 1])]
    share = float(np.mean(min_time(m, pts[:, 0], pts[:, 1]).time <= 0.15))
    assert 0.05 < share < 0.95                     # a real cut, not all or nothing
    assert s["area_fraction"] == pytest.approx(share, abs=0.03)
    assert (out / "sfe.png").stat().st_size > 1000 and (out / "sfe.json").exists()
    for argv, needle in ((["--T-back", "0"], "--T-back"), (["--nodes", "3"], "--nodes"),
                         (["--model", "sideways"], "unknown model")):
        code = main(["envelope", "sfe", "--model", "neutral"] + argv)
        err = capsys.readouterr().err
        assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
