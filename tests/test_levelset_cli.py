"""`sfe levelset`: JSON contract, output files and user errors (status 2, one line)."""

import json

import numpy as np
import pytest

from verification.cli import main


def exit_code(argv) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse errors
        return exc.code


def test_levelset_json_and_outputs(capsys, tmp_path):
    code = main(["levelset", "--system", "double-integrator", "--set", "brs", "--grid", "61",
                 "--T", "1", "--target-radius", "0.2", "--json", "--out", str(tmp_path)])
    d = json.loads(capsys.readouterr().out)
    assert code == 0
    assert set(d) >= {"area", "area_true", "area_error_pct", "underestimate_pct", "wall_s",
                      "n_steps"}
    assert 0 < d["area"] < d["area_true"] and d["n_steps"] > 0
    assert d["underestimate_pct"] <= d["area_error_pct"] <= 100
    npz = list(tmp_path.glob("*.npz"))
    assert len(npz) == 1 and list(tmp_path.glob("*.png"))
    z = np.load(npz[0])
    assert z["values"].shape == (61, 61) and float(z["T_s"]) == 1.0


def test_levelset_min_time_frs_quad(capsys):
    code = main(["levelset", "--set", "frs", "--grid", "61", "--T", "1", "--method",
                 "min-time", "--target-radius", "0.2", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["method"] == "min-time" and d["area_error_pct"] < 60
    code = main(["levelset", "--system", "quad-nolag", "--model", "neutral", "--set", "frs",
                 "--grid", "41", "--T", "0.05", "--target-radius", "0.3", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["u_hi"] > 100 and d["area"] > 0


@pytest.mark.parametrize("extra,needle", [
    (["--grid", "4", "--T", "1"], "--grid"),
    (["--grid", "21", "--T", "0"], "--T"),
    (["--grid", "21", "--T", "-1"], "--T"),
    (["--grid", "21", "--T", "1", "--scheme", "weno7"], "--scheme"),
    (["--grid", "21", "--T", "1", "--target-radius", "0"], "--target-radius"),
    (["--grid", "20", "--T", "1"], "contains no grid node"),
    (["--grid", "21", "--T", "1", "--domain", "1", "-1"], "--domain"),
    (["--grid", "21", "--T", "1", "--cfl", "2"], "--cfl"),
    (["--grid", "21", "--T", "1", "--system", "quad-nolag"], "--model"),
    (["--grid", "21", "--T", "1", "--system", "quad-nolag", "--model", "x"], "unknown model"),
])
def test_levelset_bad_input(capsys, extra, needle):
    code = exit_code(["levelset", "--set", "brs", *extra])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1
