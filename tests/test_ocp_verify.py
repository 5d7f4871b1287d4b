"""`sfe verify ocp`: pure JSON on stdout, the contract keys, the report files, and a report whose
every figure and conclusion agrees with the run's JSON (non-default model, actuator set, dt and
intervals), with the model figures checked against the model files themselves."""

import json
import math
import re
import subprocess
import sys

import pytest

from sysid.models import CONFIG_NAMES, load_model

#: one xdist worker runs this module, so its module fixtures are built once
pytestmark = pytest.mark.xdist_group("ocp_verify")


def run_cli(*argv: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "verification.cli", "verify", "ocp", *argv],
                          capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="module")
def updated(tmp_path_factory):
    out = tmp_path_factory.mktemp("ocp")
    p = run_cli("--json", "--n", "5", "--model", "half-forward", "--actuator", "updated",
                "--N-intervals", "40", "--dt", "0.002", "--wraps", "0", "--out", str(out))
    assert p.returncode == 0, p.stderr
    res = json.loads(p.stdout)                      # fails if anything else leaked to stdout
    return res, (out / "ocp_report.md").read_text(), out


def test_json_contract(updated):
    res, _, _ = updated
    for key in ("n", "success_rate", "max_rel_error", "median_rel_error", "median_solve_s",
                "rows", "success_rate_warm", "success_rate_naive", "success_rate_naive_direct",
                "build_s", "per_motor", "check_not_below_exact", "wraps"):
        assert key in res
    assert res["n"] == 5 and len(res["rows"]) == 5
    assert res["model"] == "half-forward" and res["actuator"] == "updated"
    assert res["N_intervals"] == 40 and res["dt_s"] == 0.002 and res["formulation"] == "lumped"
    assert res["wraps"] == 0
    assert res["success_rate"] == 1.0 and res["max_rel_error"] < 5e-3
    for r in res["rows"]:
        assert math.isclose(r["rel_error"], abs(r["t_ocp_s"] - r["t_analytic_s"])
                            / r["t_analytic_s"], rel_tol=1e-9)
    assert len(res["per_motor"]) == 10 and res["per_motor_success_rate"] == 1.0


def test_report_files(updated):
    _, md, out = updated
    for name in ("ocp_report.md", "ocp.json", "ocp_rows.csv", "ocp_trajectories.npz",
                 "ocp_times.png", "ocp_trajectories.png", "ocp_bang_bang.png",
                 "ocp_per_motor.png", "sfe-manifest.json"):
        assert (out / name).stat().st_size > 0, name
    assert "Per-motor model" in md and "ocp_times.png" in md


def _fmt(v, spec):
    return "n/a" if v is None else format(v, spec)


def test_report_text_agrees_with_the_run(updated):
    res, md, _ = updated
    rows = res["rows"]
    assert md.startswith("# OCP verification: half-forward (updated), lumped")
    assert "N = 40" in md and "dt = 0.002 s" in md and f"{res['n']} end states" in md
    # the start table, from the JSON
    for name, key in (("analytic warm", "warm"), ("naive", "naive")):
        line = next(ln for ln in md.splitlines() if ln.startswith(f"| {name} |"))
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert cells[1] == f"{res[f'success_rate_{key}']:.0%}"
        assert float(cells[2]) == pytest.approx(res[f"max_rel_error_{key}"], rel=5e-3)
        assert float(cells[3]) == pytest.approx(res[f"median_rel_error_{key}"], rel=5e-3)
    # flips: recomputed from the rows (target differs from the multiple nearest to theta)
    flips = sum(r["target_theta_analytic_deg"] != 360.0 * round(r["theta_deg"] / 360.0)
                for r in rows)
    assert f"for {flips} of the {res['n']} states" in md
    # "never below the exact time": recomputed from both starts' times in the rows
    diffs = [(t - r["t_analytic_s"]) / r["t_analytic_s"] for r in rows
             for t in (r["t_ocp_s"], r["t_other_start_s"]) if t is not None]
    held = min(diffs) >= -1e-6
    m = re.search(r"this (held|did NOT hold) within a relative tolerance of 1e-06: "
                  r"\(t_ocp - t_exact\) / t_exact ranged from (\S+) to (\S+),", md)
    assert m and (m.group(1) == "held") == held
    assert float(m.group(2)) == pytest.approx(min(diffs), rel=5e-3)
    assert float(m.group(3)) == pytest.approx(max(diffs), rel=5e-3)
    # switch agreement and bang-bang structure, from the JSON
    assert f"within one interval for {res['switch_agreement_rate']:.0%}" in md
    bb = res["check_bang_bang"]
    assert f"This held for {bb['held_states']} of the {bb['n_checked']} successful" in md


def test_per_motor_text_agrees_with_models_and_run(updated):
    res, md, _ = updated
    pm = res["per_motor"]
    models = {c: load_model(c, "updated") for c in CONFIG_NAMES}
    taus = [t for m in models.values() for t in m.tau_s]
    assert f"({min(taus):.3f}-{max(taus):.3f} s in this set)" in md       # not a fixed range
    table = {(ln.split("|")[1].strip(), ln.split("|")[2].strip()): ln.split("|")
             for ln in md.splitlines() if ln.startswith("| ") and ln.split("|")[2].strip()
             in ("up", "down")}
    assert len(table) == 10
    for r in pm:
        cells = [c.strip() for c in table[r["config"], r["corner"]]]
        m = models[r["config"]]
        assert float(cells[3]) == pytest.approx(m.M1 / m.M2, abs=5e-4)       # 3 decimals
        ratio = r["t_per_motor_s"] / r["t_lumped_analytic_s"]
        assert float(cells[11]) == pytest.approx(ratio, abs=5e-4)
    # the kink-pattern conclusion, recomputed from the rows
    kink = [ln for ln in md.splitlines() if ln.startswith("| ") and ln.count("|") == 7
            and ln.split("|")[1].strip() in CONFIG_NAMES]
    n_checked = n_held = 0
    for ln in kink:
        cells = [c.strip() for c in ln.strip("|").split("|")]
        rr = {r["corner"]: r for r in pm if r["config"] == cells[0]}
        flat = all(rr[c]["target_theta_deg"] == 0 and rr[c]["lumped_target_theta_deg"] == 0
                   for c in rr)
        m = models[cells[0]]
        up, down = rr["up"]["ratio"], rr["down"]["ratio"]
        expect = "could not be checked"
        if flat:
            ok = (up < 1 < down) if m.M1 > m.M2 else (down < 1 < up)
            expect = "held" if ok else "did NOT hold"
            n_checked, n_held = n_checked + 1, n_held + ok
        assert cells[5] == expect
    assert f"held for {n_held} of the {n_checked} configurations" in md
    # replay: the largest end errors and the count inside the safe box (5 deg, 1 deg/s)
    th = max(abs(r["replay_theta_deg"]) for r in pm)
    q = max(abs(r["replay_q_deg_s"]) for r in pm)
    inside = sum(abs(r["replay_theta_deg"]) < 5 and abs(r["replay_q_deg_s"]) < 1 for r in pm)
    assert f"end within {th:.3f} deg and {q:.3f} deg/s" in md
    assert f"{inside} of 10 end inside the safe box" in md


def test_no_lag_and_naive_flag(tmp_path):
    p = run_cli("--quick", "--json", "--n", "4", "--actuator", "none", "--naive",
                "--no-per-motor", "--N-intervals", "30", "--out", str(tmp_path))
    assert p.returncode == 0, p.stderr
    res = json.loads(p.stdout)
    assert res["formulation"] == "no-lag" and res["start"] == "naive" and res["wraps"] == 1
    assert res["N_intervals"] == 30 and "per_motor" not in res
    assert res["success_rate"] >= 0.75 and res["max_rel_error"] < 5e-3
    assert all(r["a_rad_s2"] == 0.0 for r in res["rows"])
    assert all(r["target_theta_deg"] == r["target_theta_analytic_deg"] for r in res["rows"]
               if r["success"])
    md = (tmp_path / "ocp_report.md").read_text()
    assert "(none), no-lag" in md and "Per-motor" not in md and "within 1 wrap(s)" in md
    assert f"the success rate is {res['success_rate_naive_direct']:.0%}" in md


@pytest.mark.parametrize("argv,needle", [
    (["--model", "sideways"], "sideways"),
    (["--n", "1000000000"], "--max-memory-gb"),
    (["--n", "10000000", "--no-per-motor"], "--max-memory-gb"),
    (["--n", "1e9"], "--n"),
])
def test_bad_or_oversized_input_is_a_user_error(argv, needle):
    p = run_cli("--json", *argv)
    assert p.returncode == 2
    assert p.stdout == "" and needle in p.stderr and "Traceback" not in p.stderr
    assert len(p.stderr.strip().splitlines()) == 1
