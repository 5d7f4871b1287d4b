"""`sfe brs`, `sfe brs-map` and `sfe surfaces` against references computed here."""

import json

import numpy as np
import pytest

from ocp.lumped import min_time
from ocp.target import DEFAULT_WRAPS
from sysid.models import load_model
from verification.cli import main
from verification.references import brs_polygon


def run_json(capsys, argv):
    code = main(argv + ["--json"])
    return code, json.loads(capsys.readouterr().out)


def test_brs_lumped_plant(capsys, tmp_path):
    code, d = run_json(capsys, ["brs", "--model", "neutral", "--plant", "lumped", "--n-traj",
                                "60", "--out", str(tmp_path)])
    assert code == 0 and d["plant"].startswith("lumped lag model") and d["n_unrecovered"] == 0
    assert d["wraps"] == DEFAULT_WRAPS and d["target"].startswith("safe box")
    assert sum(d["targets_deg"].values()) == 60
    with np.load(tmp_path / "brs_neutral_default.npz") as z:
        t_rec, th, q, a = z["time_optimal"], z["theta"], z["q"], z["a"]
        k = z["target_k_optimal"]
    # the exact law on its own model reaches the box no later than the exact time to hover,
    # up to the sampled law's delay (two switches and the box test, a step each; dt = 1 ms)
    # and the box-width effect of a 1 ms step (the law may circle the box: see
    # test_reach_recovery); 50 ms bounds both
    t_min = min_time(load_model("neutral").lumped(), th, q, a).time
    assert np.all(t_rec <= t_min + 0.05)
    assert np.all(np.abs(np.round(th / (2 * np.pi)) - k) <= 1)      # targets near the start


def test_brs_lumped_plant_of_a_model_without_lag_is_the_double_integrator(capsys):
    code, d = run_json(capsys, ["brs", "--model", "neutral", "--actuator", "none", "--plant",
                                "lumped", "--n-traj", "30", "--law", "thesis"])
    assert code == 0 and d["plant"].startswith("double integrator")


def test_brs_map_double_integrator_defaults_fit_the_system(capsys):
    code, d = run_json(capsys, ["brs-map", "--model", "double-integrator", "--n", "121"])
    assert code == 0 and d["x1_range"] == [-3.0, 3.0] and d["x2_range"] == [-3.0, 3.0]
    assert [r["T_s"] for r in d["brs"]] == [1.0, 1.5, 2.0, 2.5] and d["wraps"] == 0
    h = 6.0 / 120
    for r in d["brs"]:
        ref = brs_polygon(r["T_s"])
        # the closed-form set reaches past the domain [-3, 3]^2 exactly when the map says so
        # (BRS(2.5) extends to |x1| = 3.125); compare the areas inside the domain
        assert r["reaches_edge"] == (max(map(abs, ref.bounds)) > 3.0)
        ref = brs_polygon(r["T_s"], domain=((-3.0, 3.0), (-3.0, 3.0))) if r["reaches_edge"] else ref
        # nodes whose share of the domain straddles the boundary can be miscounted: at most a
        # band of half a diagonal (h / sqrt 2) on either side of the closed-form boundary
        assert r["area"] == pytest.approx(ref.area, abs=ref.length * h / np.sqrt(2))


def test_brs_map_saturated_area_is_the_domain_and_flagged(capsys):
    code, d = run_json(capsys, ["brs-map", "--model", "neutral", "--n", "31"])
    domain = np.radians(120.0) * np.radians(2400.0)        # the default ranges in rad, rad/s
    assert code == 0 and d["domain_area"] == pytest.approx(domain)
    areas = [r["area"] for r in d["brs"]]
    assert areas == sorted(areas) and max(areas) <= domain * (1 + 1e-12)
    last = d["brs"][-1]                                     # BRS(0.3) covers the whole map
    assert last["area"] == pytest.approx(domain) and last["reaches_edge"]
    assert last["area_is_lower_bound"] and not d["brs"][0]["reaches_edge"]
    main(["brs-map", "--model", "neutral", "--n", "31"])
    assert "lower bound" in capsys.readouterr().out


def test_brs_map_outputs_are_theta_major(capsys, tmp_path):
    code, d = run_json(capsys, ["brs-map", "--model", "neutral", "--n", "9", "--theta", "-30",
                                "30", "--q", "-200", "400", "--out", str(tmp_path)])
    with np.load(tmp_path / "brs_map_neutral_optimal.npz") as z:
        assert z["axes"].tolist() == ["theta_rad", "q_rad_s"] and z["time"].shape == (9, 9)
        i, j = 7, 2
        ref = min_time(load_model("neutral").lumped(), z["x1"][i], z["x2"][j]).time[0]
        assert z["time"][i, j] == pytest.approx(ref, rel=1e-12)


def test_surfaces_writes_both_figures(capsys, tmp_path):
    code, d = run_json(capsys, ["surfaces", "--model", "aft", "--out", str(tmp_path)])
    assert code == 0 and [p.split("/")[-1] for p in d["figures"]] == [
        "switching_curves.png", "surface_slices_aft.png"]
    for p in d["figures"]:
        assert open(p, "rb").read(8) == b"\x89PNG\r\n\x1a\n"
    manifest = json.loads((tmp_path / "sfe-manifest.json").read_text())
    assert sorted(manifest["files"]) == ["surface_slices_aft.png", "switching_curves.png"]
