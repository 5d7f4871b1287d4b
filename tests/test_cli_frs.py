import json

import numpy as np
import pytest

from verification.cli import main

FRS_KEYS = {"area_rad2_s", "area_deg2_s", "theta_min_deg", "theta_max_deg", "q_min_deg_s",
            "q_max_deg_s", "centroid_deg", "n_traj", "wall_s"}


def exit_code(argv) -> int:
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def test_frs_contract_and_outputs(capsys, tmp_path):
    code = main(["frs", "--model", "neutral", "--T", "0.1", "--n-traj", "500", "--json",
                 "--out", str(tmp_path)])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and FRS_KEYS <= set(d) and d["n_traj"] == 500
    with np.load(tmp_path / "frs_neutral_default.npz") as z:
        assert z["theta"].shape == (500,)
        assert json.loads(str(z["params"]))["T_s"] == pytest.approx(0.1)
    assert (tmp_path / "frs.png").stat().st_size > 1000
    assert (tmp_path / "frs_neutral_default_boundary.csv").read_text().startswith("theta_deg")
    assert not list(tmp_path.glob(".*tmp"))


def test_frs_several_models_and_thesis_sampler(capsys):
    code = main(["frs", "--model", "aft", "forward", "--actuator", "none", "--sampler",
                 "thesis", "--pc", "0.4", "--n-switch", "90", "--n-traj", "300",
                 "--realizations", "2", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and [s["params"]["model"] for s in d["sets"]] == ["aft", "forward"]
    assert "area_rad2_s_std" in d["sets"][0]


def test_frs_tune_small(capsys, tmp_path):
    code = main(["frs-tune", "--model", "neutral", "--pc", "0.01", "0.5", "--n-switch", "50",
                 "100", "--realizations", "3", "--n-traj", "200", "--json", "--out",
                 str(tmp_path)])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and len(d["rows"]) == 4 and d["best"]["converged"]
    assert (tmp_path / "frs_tune_neutral_default.csv").exists()


def test_frs_sweep_pct(capsys):
    code = main(["frs-sweep", "--models", "neutral", "aft", "--actuators", "none", "default",
                 "--T", "0.1", "--n-traj", "200", "--json"])
    rows = json.loads(capsys.readouterr().out)["rows"]
    by = {(r["model"], r["actuator"]): r for r in rows}
    assert code == 0 and by[("neutral", "none")]["pct_vs_neutral_area_rad2_s"] == 0
    lag = by[("aft", "default")]
    assert lag["pct_vs_no_actuator_area_rad2_s"] == pytest.approx(
        100 * (lag["area_rad2_s"] / by[("aft", "none")]["area_rad2_s"] - 1))


@pytest.mark.parametrize("extra,needle", [
    (["--T", "0"], "--T"), (["--n-traj", "2"], "--n-traj"), (["--pc", "1.5"], "--pc"),
    (["--pc", "0"], "--pc"), (["--n-switch", "0"], "--n-switch"),
    (["--n-switch", "101"], "--n-switch"), (["--alpha", "-1"], "--alpha"),
    (["--sampler", "sobol"], "--sampler"), (["--model", "nope"], "unknown model"),
])
def test_frs_bad_input(capsys, extra, needle):
    argv = ["frs", "--model", "aft", "--n-traj", "50", *extra]
    code = exit_code(argv)
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
