import json

import numpy as np
import pytest
from shapely.geometry import box

from reach.geometry import area_error_pct, hausdorff_normalized
from verification.cli import main
from verification.experiments.frs_mc import THESIS_WORST_PCT
from verification.references import brs_mask, brs_polygon, frs_polygon, misclassified


def run_json(capsys, argv):
    code = main(argv)
    return code, json.loads(capsys.readouterr().out)


def test_references_consistent():
    for T in (1.0, 2.5):
        p = brs_polygon(T, -2.0, 0.5, 1000)
        x1, x2 = np.meshgrid(np.linspace(-10, 10, 801), np.linspace(-6, 6, 801))
        mask = brs_mask(x1, x2, T, -2.0, 0.5)
        cell = (20 / 800) * (12 / 800)
        assert mask.sum() * cell == pytest.approx(p.area, rel=0.02)
        # FRS is the BRS mirrored in x2
        f = frs_polygon(T, -2.0, 0.5, 1000)
        assert f.area == pytest.approx(p.area, rel=1e-9)


def test_misclassified_and_metrics_on_known_sets():
    a = np.array([[True, False], [True, True]])
    assert misclassified(a, np.ones((2, 2), bool)) == (1, 4, 25.0)
    sq, shifted = box(0, 0, 1, 1), box(0.5, 0, 1.5, 1)
    assert area_error_pct(sq, shifted) == pytest.approx(100.0)
    assert hausdorff_normalized(sq, shifted) == pytest.approx(0.5)


def test_verify_frs_mc_quick(capsys, tmp_path):
    code, d = run_json(capsys, ["verify", "frs-mc", "--quick", "--json", "--out",
                                str(tmp_path)])
    assert code == 0
    rows = d["rows"]
    # the thesis sampler, as the thesis ran it, is no worse than the thesis' own worst average
    thesis = [r for r in rows if r["sampler"] == "thesis" and r["n_traj"] == 500]
    assert thesis and all(r["area_error_pct_mean"] <= THESIS_WORST_PCT for r in thesis)
    # the switch sampler's hull is a polygon inscribed in the exact boundary, whose points are
    # parabolic in the switch time t1 (|d2x/dt1^2| = u_hi - u_lo): with switch times on the dt
    # grid and n >= 4 T/dt draws, chords span at most a few steps (3 dt taken), so the area
    # lost is at most perimeter x chord sagitta (u_hi - u_lo) h^2 / 8
    dense = [r for r in rows if r["sampler"] == "switch"
             and r["n_traj"] >= 4 * r["T_s"] / r["dt_s"]]
    assert dense
    for r in dense:
        ref = frs_polygon(r["T_s"], n=2000)
        sagitta = 2.0 * (3 * r["dt_s"]) ** 2 / 8
        assert r["area_error_pct_mean"] <= 100 * ref.length * sagitta / ref.area
    assert d["findings"] and all(isinstance(f, str) for f in d["findings"])
    md = (tmp_path / "frs_mc.md").read_text()
    assert "sfe verify frs-mc --quick" in md and (tmp_path / "frs_mc.png").exists()


def test_verify_brs_grid_quick(capsys, tmp_path):
    code, d = run_json(capsys, ["verify", "brs-grid", "--quick", "--json", "--out",
                                str(tmp_path)])
    assert code == 0
    rows = d["rows"]
    assert all(r["n_wrong"] == 0 for r in rows if r["law"] == "optimal")
    thesis = {r["margin_dt"]: r["n_wrong"] for r in rows if r["law"] == "thesis"}
    assert thesis[2] == min(thesis.values())
    assert (tmp_path / "brs_grid.png").exists() and (tmp_path / "brs_grid.csv").exists()
    # per node: the sampled exact law is within a few dt of the closed form everywhere, the
    # thesis law with a margin of 1 dt (switching late) is not
    sampled = next(r for r in rows if r["law"] == "optimal-sampled")
    assert sampled["err_max_dt"] <= 3.0 and sampled["n_unrecovered"] == 0
    late = next(r for r in rows if r["law"] == "thesis" and r["margin_dt"] == 1)
    assert late["err_max_dt"] > 10.0 and late["pct_err_above_10dt"] > 5.0
    assert d["checks"][0]["held"] is True
    assert (tmp_path / "brs_grid_time_errors.png").exists()
    assert "Return time at every node" in (tmp_path / "brs_grid.md").read_text()


def test_box_entry_time_is_the_optimal_paths_first_entry():
    # checked against a fine simulation of the closed-form optimal path from a few states
    from ocp.double_integrator import time_to_origin
    from verification.references import box_entry_time

    for x1, x2 in ((0.0, -0.1), (1.2, 0.3), (-2.0, 1.5), (0.004, 0.002), (0.5, -2.0)):
        t, t1, u1 = (float(v) for v in time_to_origin(x1, x2))
        s = np.linspace(0.0, t, 400001)
        v = x2 + np.where(s < t1, u1 * s, u1 * t1 - u1 * (s - t1))
        p = x1 + np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(s))])
        inside = (np.abs(p) < 0.01) & (np.abs(v) < 0.01)
        ref = s[np.argmax(inside)] if inside.any() else t
        assert float(box_entry_time(np.array(x1), np.array(x2), 0.01)) == \
            pytest.approx(ref, abs=2e-4)


@pytest.mark.slow
def test_verify_all_quick(capsys, tmp_path):
    code, d = run_json(capsys, ["verify", "all", "--quick", "--json", "--out", str(tmp_path)])
    assert code == 0
    names = {r["experiment"] for r in d["experiments"]}
    assert {"frs-mc", "brs-grid", "ocp", "levelset", "levelset-lumped"} <= names
    html = (tmp_path / "index.html").read_text()
    assert all(r["command"].split(" --out")[0] in html for r in d["experiments"])
    assert all((tmp_path / r["report"]).exists() for r in d["experiments"])


def test_verify_levelset_quick(capsys, tmp_path):
    code, d = run_json(capsys, ["verify", "levelset", "--quick", "--json", "--out",
                                str(tmp_path)])
    assert code == 0
    rows = d["rows"]

    def err(method, n, T):
        (r,) = [r for r in rows if r["method"] == method and r["N"] == n and r["T_s"] == T]
        return r

    for T in (1.0, 2.5):
        td = [err("time-dependent", n, T) for n in (101, 201)]
        assert td[1]["area_error_pct"] < td[0]["area_error_pct"]    # improves with N
        assert err("exact grid BRS", 201, T)["area_error_pct"] < 1.0
        assert err("MC switch sampler", 1000, T)["area_error_pct"] < 0.1
    assert (tmp_path / "levelset.md").exists() and (tmp_path / "levelset.png").exists()


def test_the_default_brs_grid_run_fits_its_own_work_limits():
    # a documented default command must never be refused by its own defaults
    from sysid.models import DoubleIntegrator
    from verification.experiments import brs_grid

    opts = brs_grid.Config(quick=False)
    cfg = brs_grid.plan(opts)
    assert len(brs_grid.cases(cfg)) == 23
    brs_grid._check_size(opts, cfg, DoubleIntegrator(-1.0, 1.0), max(brs_grid.SETS) + 0.5)


def test_levelset_min_time_per_node_against_the_disk_time():
    # the min-time level set on a coarse small grid: every node within 1.5 s recovered, its
    # times within a few grid steps' worth of the closed-form time into its disk
    from verification.experiments.brs_grid import _levelset_row

    row = _levelset_row(1.5, 0.1, 2.0)
    assert row["n_unrecovered"] == 0 and row["n_nodes"] > 500
    assert row["err_median_s"] < 0.02 and row["err_max_s"] < 0.3


def test_disk_min_time_of_a_point_is_the_closed_form():
    from ocp.double_integrator import time_to_origin
    from verification.references import disk_min_time

    rng = np.random.default_rng(3)
    x1, x2 = rng.uniform(-1.5, 1.5, 200), rng.uniform(-1.5, 1.5, 200)
    ref = time_to_origin(x1, x2)[0]
    t = disk_min_time(x1, x2, 0.0, 3.0, ds=0.002)
    ok = ref <= 3.0
    assert np.max(np.abs(t[ok] - ref[ok])) <= 0.0025
    # a disk is reached no later than its centre
    assert np.all(disk_min_time(x1, x2, 0.2, 3.0)[ok] <= ref[ok] + 0.01)
