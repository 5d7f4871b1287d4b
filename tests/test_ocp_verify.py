"""`sfe verify ocp`: pure JSON on stdout, the contract keys, and the report files."""

import json
import math
import subprocess
import sys

import pytest


def run_cli(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "verification.cli", "verify", "ocp", *argv],
                          capture_output=True, text=True, timeout=120)


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("ocp")
    p = run_cli("--quick", "--json", "--n", "6", "--model", "aft", "--out", str(out))
    return p, out


def test_json_contract(quick):
    p, _ = quick
    assert p.returncode == 0, p.stderr
    res = json.loads(p.stdout)                      # fails if anything else leaked to stdout
    for key in ("n", "success_rate", "max_rel_error", "median_rel_error", "median_solve_s",
                "rows", "success_rate_warm", "success_rate_naive", "success_rate_naive_direct",
                "build_s", "per_motor"):
        assert key in res
    assert res["n"] == 6 and len(res["rows"]) == 6
    row_keys = {"theta_deg", "q_deg_s", "a_rad_s2", "t_ocp_s", "t_analytic_s", "rel_error",
                "status", "solve_s"}
    assert all(row_keys <= set(r) for r in res["rows"])
    assert res["success_rate"] == 1.0 and res["max_rel_error"] < 5e-3
    assert res["model"] == "aft" and res["formulation"] == "lumped"
    # the rows' errors are consistent with their times
    for r in res["rows"]:
        assert math.isclose(r["rel_error"], abs(r["t_ocp_s"] - r["t_analytic_s"])
                            / r["t_analytic_s"], rel_tol=1e-9)
    assert len(res["per_motor"]) == 10 and res["per_motor_success_rate"] == 1.0


def test_report_files(quick):
    _, out = quick
    for name in ("ocp_report.md", "ocp.json", "ocp_rows.csv", "ocp_trajectories.npz",
                 "ocp_times.png", "ocp_trajectories.png", "ocp_bang_bang.png",
                 "ocp_per_motor.png"):
        assert (out / name).stat().st_size > 0, name
    md = (out / "ocp_report.md").read_text()
    assert "Per-motor model" in md and "ocp_times.png" in md


def test_no_lag_and_naive_flag():
    p = run_cli("--quick", "--json", "--n", "4", "--actuator", "none", "--naive",
                "--no-per-motor", "--N-intervals", "60")
    assert p.returncode == 0, p.stderr
    res = json.loads(p.stdout)
    assert res["formulation"] == "no-lag" and res["start"] == "naive"
    assert res["N_intervals"] == 60 and "per_motor" not in res
    assert res["success_rate"] >= 0.75 and res["max_rel_error"] < 5e-3
    assert all(r["a_rad_s2"] == 0.0 for r in res["rows"])


def test_bad_model_is_a_user_error():
    p = run_cli("--json", "--model", "sideways")
    assert p.returncode == 2
    assert p.stdout == "" and "sideways" in p.stderr and "Traceback" not in p.stderr
