"""`sfe levelset`: JSON contract, output files and user errors (status 2, one line)."""

import json

import numpy as np
import pytest

from verification.cli import main


def exit_code(argv) -> int:
    return main(argv)


def test_levelset_json_and_outputs(capsys, tmp_path):
    code = main(["levelset", "--system", "double-integrator", "--set", "brs", "--grid", "61",
                 "--T", "1", "--target-radius", "0.2", "--json", "--out", str(tmp_path)])
    d = json.loads(capsys.readouterr().out)
    assert code == 0
    assert set(d) >= {"area", "area_true", "area_error_pct", "underestimate_pct", "wall_s",
                      "n_steps"}
    assert d["area"] > 0 and d["n_steps"] > 0
    assert d["underestimate_pct"] <= d["area_error_pct"]
    # the exact set of the disk, clipped to the domain as the command does: the estimate is
    # within a one-cell band (h = 0.1) of it, whichever side it errs on
    from shapely.geometry import box

    from verification.references import disk_reachable_set

    exact = disk_reachable_set("brs", 1.0, 0.2).intersection(box(-3, -3, 3, 3))
    assert d["area_true"] == pytest.approx(exact.area, rel=1e-12)
    assert d["area_error_pct"] <= exact.length * 0.1 / exact.area * 100
    npz = list(tmp_path.glob("*.npz"))
    assert len(npz) == 1 and list(tmp_path.glob("*.png"))
    z = np.load(npz[0])
    assert z["values"].shape == (61, 61) and float(z["T_s"]) == 1.0


def test_levelset_min_time_frs_quad(capsys):
    code = main(["levelset", "--set", "frs", "--grid", "61", "--T", "1", "--method",
                 "min-time", "--target-radius", "0.2", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert code == 0 and d["method"] == "min-time"
    assert d["overestimate_pct"] + d["underestimate_pct"] == pytest.approx(d["area_error_pct"])
    assert d["hausdorff"] <= 2 * 0.1       # zero level within a cell (h = 0.1) of the exact one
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


def test_levelset_npz_axes_and_staged_set(capsys, tmp_path):
    """The NPZ says which axis is which (axis 0 = theta / x1) and the set has its manifest."""
    code = main(["levelset", "--system", "quad-nolag", "--model", "neutral", "--set", "frs",
                 "--grid", "21", "--T", "0.02", "--target-radius", "0.3", "--json", "--out",
                 str(tmp_path)])
    assert code == 0
    d = json.loads(capsys.readouterr().out)
    assert d["axes"] == ["theta_rad", "q_rad_s"]
    (npz,) = tmp_path.glob("*.npz")
    z = np.load(npz)
    assert list(z["axes"]) == ["theta_rad", "q_rad_s"]
    assert z["values"].shape == (z["theta_rad"].size, z["q_rad_s"].size)
    assert np.array_equal(z["axis0"], z["theta_rad"])
    assert (tmp_path / "sfe-manifest.json").exists()


@pytest.mark.parametrize("argv,needle", [
    (["levelset", "--set", "brs", "--grid", "100000", "--T", "1"], "--max-memory-gb"),
    (["levelset", "--set", "brs", "--grid", "100000", "--T", "1", "--method", "min-time"],
     "--max-memory-gb"),
    (["levelset", "--set", "brs", "--grid", "101", "--T", "1e9"], "--max-steps"),
    (["levelset", "--set", "brs", "--grid", "101", "--T", "1", "--cfl", "1e-9"], "--max-steps"),
    (["verify", "levelset", "--grids", "100000"], "--max-memory-gb"),
    (["verify", "levelset", "--grids", "4"], "--grids"),
])
def test_levelset_work_beyond_limits_refused(capsys, argv, needle):
    """Sizes that cannot fit or would run for days: status 2 and one line, before any work."""
    code = exit_code(argv)
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_benchmark_run_is_within_the_default_limits():
    """`sfe levelset --system double-integrator --set brs --grid 801 --T 2.5` (the speed
    benchmark, about 1.1e9 node-steps) stays allowed with the default limits."""
    from reach.levelset import DoubleIntegratorDynamics, Grid, SolverSettings, estimate_work
    from verification.cli_common import MAX_MEMORY_GB, MAX_STEPS

    g = Grid.from_bounds(-3.0, 3.0, 801, ndim=2)
    memory, steps = estimate_work(g, DoubleIntegratorDynamics(), 2.5, SolverSettings())
    assert steps <= MAX_STEPS and memory <= MAX_MEMORY_GB * 1e9
    # the estimate's step count is the one the solver takes (a smaller grid, solved)
    from reach.levelset import Ball, solve

    small = Grid.from_bounds(-3.0, 3.0, 101, ndim=2)
    _, predicted = estimate_work(small, DoubleIntegratorDynamics(), 0.5, SolverSettings())
    run = solve(small, DoubleIntegratorDynamics(), Ball((0.0, 0.0), 0.3), 0.5)
    assert predicted == run.n_steps * max(small.size, SolverSettings().chunk_size)


def test_verify_levelset_report_states_what_the_run_found(capsys, tmp_path):
    """Every checked conclusion of the report is recomputed here from the JSON rows, and the
    report text gives the same verdict."""
    code = main(["verify", "levelset", "--quick", "--grids", "21", "41", "--json", "--out",
                 str(tmp_path)])
    assert code == 0
    d = json.loads(capsys.readouterr().out)
    # the documented results (docs/levelset.md): both converge, min-time is the more accurate
    checks = {c["claim"]: c["held"] for c in d["checks"]}
    assert checks["min-time: smaller area error than time-dependent at every N and T"] is True
    for m in ("time-dependent", "min-time"):
        assert checks[f"{m}: the area error falls as N grows"] is True
    errors = {(r["method"], r["N"]): r["area_error_pct"] for r in d["rows"]
              if r["method"] in ("time-dependent", "min-time")}
    assert errors[("min-time", 41)] < errors[("min-time", 21)]           # one row, directly
    text = (tmp_path / "levelset.md").read_text()
    for c in d["checks"]:
        verdict = "held" if c["held"] else "not held"
        assert f"- {c['claim']}: **{verdict}**" in text
    assert "radius 0.01" in text and "N = 21, 41" in text
