"""`sfe study --log`: identification with the manoeuvres held out, the envelope of the identified
model, validation against the log's manoeuvres, caching keyed by the log's content."""

from __future__ import annotations

import json
import shutil
from dataclasses import replace
from pathlib import Path

import pytest

from reach.plant import THESIS_SCHEME
from reach.synthetic_log import ManoeuvreConfig, synth_truth, write_synth
from sysid import load_model
from verification.cli import main

TRUE = load_model("neutral")
REAL_LOG = (Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "betaflight"
            / "LOG00016.BFL")
SMALL = """
[study]
windows = [0.05, 0.1]
n_traj = 300
brs_n_traj = 30
"""


pytestmark = [pytest.mark.usefixtures("fixed_code_hash"),
              pytest.mark.xdist_group("study_log")]  # one worker builds the module fixtures


@pytest.fixture(scope="module")
def log_study(tmp_path_factory):
    root = tmp_path_factory.mktemp("logstudy")
    log = write_synth(root / "drone.csv", TRUE, 3, ManoeuvreConfig(n=2, free_s=6.0))
    cfg = root / "study.toml"
    cfg.write_text(SMALL)
    out = root / "out"
    assert main(["study", "--log", str(log), "--config", str(cfg), "--out", str(out),
                 "--quiet"]) == 0
    return log, cfg, out


def test_log_study_identifies_validates_and_reports(log_study):
    log, _, out = log_study
    s = json.loads((out / "summary.json").read_text())
    (ident,) = s["identification"]
    # both manoeuvres were held out of the fit that the validation then judges
    assert ident["manoeuvres_held_out"] == 2 and ident["held_out"] > 0
    truth = synth_truth(TRUE)
    # per unit inertia: the fit recovers M / I_yy of the model that flew the log (noise and
    # the finite log leave well under 2 %)
    assert ident["M1"] == pytest.approx(truth["M1"] / TRUE.I_yy, rel=0.02)
    assert ident["M2"] == pytest.approx(truth["M2"] / TRUE.I_yy, rel=0.02)
    model = load_model(out / s["models"]["drone"], "own")
    assert model.I_yy == 1.0 and model.tau_s is not None          # per unit inertia
    # the envelope parts ran on the identified model with its own lags and without
    assert {r["actuator"] for r in s["frs"]} == {"own", "none"}
    assert {r["model"] for r in s["brs"]} == {"drone"}
    # a CSV log has no rate settings: the protection part says so instead of replaying it
    (skip,) = s["protection_skipped"]
    assert s["protection"] == [] and "no rate settings" in skip["reason"]
    rows = {r["prediction"]: r for r in s["validation"]}
    assert set(rows) == {"hover", "initial"} and rows["initial"]["manoeuvres"] == 2
    # the recoveries of the identified model's own flight respect its minimum times
    brs = s["brs_validation"]["drone"]
    assert brs["n_followed"] >= 1 and brs["fraction_held"] == 1.0
    md = (out / "report.md").read_text()
    for title in ("Identification from the flight log", "FRS per configuration",
                  "Validation against the flight's manoeuvres"):
        assert title in md
    assert "Tuning" not in md and "--log" in md
    # the monitor: the flight sample by sample against the identified model's SFE
    (mon,) = s["monitor"]
    assert mon["n_samples"] > 1000 and mon["max_t_star_s"] < 0.3
    assert "The flight against its envelope" in md
    # the synthetic flight has no roll rate: the roll part says so and studies nothing
    (roll,) = s["roll"]
    assert "no roll rate" in roll["skipped"] and "the roll axis is not studied" in md
    for name in ("identification", "validation", "frs"):
        assert (out / "tables" / f"{name}.csv").exists()


def test_identified_envelope_matches_the_flying_model(log_study):
    # the FRS of the identified per-unit model against that of the model that flew the log,
    # computed here with the same sampler settings: equal within the fit's errors
    from reach.frs import estimate, sample

    _, _, out = log_study
    s = json.loads((out / "summary.json").read_text())
    ours = next(r for r in s["frs"] if r["actuator"] == "own")
    ref = estimate(sample(TRUE, 0.1, 300, dt=0.001, seed=0, scheme=THESIS_SCHEME))[1]
    # the lags fitted from commands and speeds are within 0.1 %, M1 and M2 within 2 %: the
    # area follows within 3 %
    assert ours["area_rad2_s"] == pytest.approx(ref.area_rad2_s, rel=0.03)
    nolag = next(r for r in s["frs"] if r["actuator"] == "none")
    ref0 = estimate(sample(replace(TRUE).with_actuator("none"), 0.1, 300, dt=0.001,
                           scheme=THESIS_SCHEME, seed=0))[1]
    assert nolag["area_rad2_s"] == pytest.approx(ref0.area_rad2_s, rel=0.02)


def test_log_study_cache_follows_the_log_content(log_study, capsys, tmp_path):
    log, cfg, out = log_study
    assert main(["study", "--log", str(log), "--config", str(cfg), "--out", str(out),
                 "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert set(s["reused_parts"]) == {"identification", "frs", "windows", "brs", "brs_maps",
                                      "envelope", "uncertain", "validation", "monitor",
                                      "protection", "roll"}
    # another flight at the same path: everything that depends on it runs again
    copy = tmp_path / "out"
    shutil.copytree(out, copy)
    write_synth(log, TRUE, 4, ManoeuvreConfig(n=2, free_s=6.0))
    assert main(["study", "--log", str(log), "--config", str(cfg), "--out", str(copy),
                 "--json", "--quiet"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["reused_parts"] == []


@pytest.mark.parametrize("extra,needle", [
    (["--log", "/nonexistent/flight.bfl"], "flight.bfl"),
    (["--axis", "roll"], "no roll data"),
])
def test_log_study_bad_input(tmp_path, capsys, extra, needle):
    code = main(["study", "--out", str(tmp_path / "o")] + extra)
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1


def test_roll_study_of_a_log_without_a_roll_rate_is_one_line(tmp_path, capsys, log_study):
    log, cfg, _ = log_study
    code = main(["study", "--log", str(log), "--axis", "roll", "--config", str(cfg), "--out",
                 str(tmp_path / "o"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "no roll rate" in err[0]
    assert not (tmp_path / "o" / "summary.json").exists()


def test_log_study_refuses_thesis_parts(tmp_path, capsys, log_study):
    log, _, _ = log_study
    cfg = tmp_path / "s.toml"
    cfg.write_text('parts = ["tuning"]\n')
    code = main(["study", "--log", str(log), "--config", str(cfg), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err
    assert code == 2 and "tuning" in err and "log study" in err


def _real_study(tmp_path, parts: str, *extra: str):
    """One log study of LOG00016 with the small settings and ``parts`` (a TOML list): the
    summary and the output directory."""
    cfg = tmp_path / "study.toml"
    cfg.write_text(SMALL + f"parts = {parts}\n")
    out = tmp_path / "out"
    assert main(["study", "--log", str(REAL_LOG), *extra, "--config", str(cfg), "--out",
                 str(out), "--quiet"]) == 0
    return json.loads((out / "summary.json").read_text()), out


@pytest.mark.slow
@pytest.mark.skipif(not REAL_LOG.exists(), reason=f"real Betaflight log not found: {REAL_LOG}")
def test_log_study_of_a_real_flight_has_the_roll_and_coupled_sections(tmp_path):
    # the roll part alone on LOG00016: its roll axis identified, validated from the measured
    # initial states, and the coupled figures, with a model file holding both axes
    s, out = _real_study(tmp_path, '["roll"]')
    (roll,) = s["roll"]
    assert roll["manoeuvres"] >= 5 and 0.5 < roll["containment"]["initial"] <= 1.0
    assert roll["authority_events"] >= 5 and roll["coupled"]["hull_volume_4d"] > 0
    for key in ("angles", "rates"):
        t = roll["coupled_min_time"][key]
        assert t["upper_over_uncoupled_median"] >= 1.0 and t["interval_width_max"] < 0.2
    md = (out / "report.md").read_text()
    assert "Pitch and roll sharing the rotors" in md and "full-stick rolls" in md
    for fig in ("coupled_frs_LOG00016.png", "roll_frs_LOG00016.png",
                "coupled_time_angles_LOG00016.png"):
        assert (out / "figures" / fig).exists()
    (model,) = [m for m in s["coupled_models"]]
    path = out / "models" / f"{model['name']}.toml"
    assert load_model(path, axis="roll").axis == "roll" and load_model(path).axis == "pitch"


@pytest.mark.slow
@pytest.mark.skipif(not REAL_LOG.exists(), reason=f"real Betaflight log not found: {REAL_LOG}")
def test_roll_axis_log_study_runs_the_envelope_parts_on_the_roll_model(tmp_path):
    s, out = _real_study(tmp_path, '["frs", "validation"]', "--axis", "roll")
    model = load_model(out / s["models"]["LOG00016"])
    assert model.axis == "roll" and s["config"]["axis"] == "roll"
    rows = {r["prediction"]: r for r in s["validation"]}
    assert rows["initial"]["manoeuvres"] >= 5
    assert "quadcopter roll axis" in (out / "report.md").read_text()


@pytest.mark.slow
@pytest.mark.skipif(not REAL_LOG.exists(), reason=f"real Betaflight log not found: {REAL_LOG}")
def test_log_study_replays_the_real_flight_with_and_without_protection(tmp_path):
    s, out = _real_study(tmp_path, '["protection"]')
    (rep,) = s["protection"]
    deg = rep["scenarios"]["degraded"]
    assert deg["degrade"] == {**deg["degrade"], "motor": 2, "fraction": 0.6, "t_s": 30.0}
    assert deg["protected_within_T_back"] and not deg["unprotected_within_T_back"]
    assert rep["scenarios"]["nominal"]["transparency"]["max_rate_difference_deg_s"] == 0.0
    for sc in ("nominal", "degraded"):
        assert (out / "figures" / f"protection_LOG00016_{sc}.png").exists()
    assert "Protection in closed loop" in (out / "report.md").read_text()
