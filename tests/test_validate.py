"""Validation of the predicted envelope against full-stick manoeuvres (science §8): synthetic
truth, the under-estimating lag and its fit, metrics, and `sfe validate`."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from reach.synthetic_log import ManoeuvreConfig, write_synth
from sysid import load_model, read_log
from sysid.manoeuvres import Manoeuvre
from verification.cli import main
from verification.validation import ValidationConfig, rotor_ranges, validate_log

CFG = ManoeuvreConfig(n=2)
VCFG = ValidationConfig(n_traj=300)
TRUE = load_model("neutral")
REAL = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "betaflight"


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("logs")
    half = replace(TRUE, tau_s=tuple(0.5 * t for t in TRUE.tau_s))
    return {"true": write_synth(d / "true.csv", TRUE, 0, CFG),
            # free flight before the manoeuvres: identification data once they are held out
            "half": write_synth(d / "half.csv", half, 1, replace(CFG, free_s=6.0))}


@pytest.fixture(scope="module")
def true_val(logs):
    return validate_log(read_log(logs["true"]), TRUE, config=VCFG)


def _saturated(val, pred):
    return [row for row in val.summary["predictions"][pred]["errors"] if row["saturated"]]


def test_true_model_contains_the_flight(true_val):
    det, val = true_val
    assert len(det.manoeuvres) == CFG.n
    for pred in ("hover", "initial"):
        s = val.summary["predictions"][pred]
        assert s["containment"] == 1.0
        # the tolerances (0.5 deg, 10 deg/s) are above the noise: a violation, if any, is
        # measurement noise on a state that lies on the set's corner
        assert s["max_violation_deg"] < 0.5 and s["max_violation_deg_s"] < 10.0


def test_true_model_corner_errors_while_saturated(true_val):
    det, val = true_val
    rows = _saturated(val, "initial")
    assert {r["T_s"] for r in rows} >= {0.04, 0.08}
    for r in rows:                      # from the measured initial state: <= 3 %
        assert abs(r["err_theta_pct"]) <= 3.0 and abs(r["err_q_pct"]) <= 3.0
    # from hover: the same, plus what prediction (a) ignores by construction, the initial
    # angle and rate (theta0 + q0 T, and q0)
    start = {m.index: m for m in det.manoeuvres}
    for r in _saturated(val, "hover"):
        m = start[r["manoeuvre"]]
        off_theta = abs(math.degrees(m.theta[0])) + abs(math.degrees(m.q[0])) * r["T_s"]
        assert abs(r["err_theta_deg"]) <= 0.03 * abs(r["theta_meas_deg"]) + off_theta
        assert abs(r["err_q_deg_s"]) <= 0.03 * abs(r["q_meas_deg_s"]) + abs(math.degrees(m.q[0]))


def test_half_lags_underestimate_and_fit_removes_most(logs, capsys):
    det, val = validate_log(read_log(logs["half"]), TRUE, config=VCFG)
    assert len(det.manoeuvres) == CFG.n
    nominal = val.summary["predictions"]["initial"]
    assert nominal["containment"] < 0.5
    rows = _saturated(val, "initial")
    assert rows and all(r["err_q_pct"] < -5 and r["err_theta_pct"] < -5 for r in rows)
    # --fit identifies the log's own (faster) lags from its commands and rotor speeds
    assert main(["validate", str(logs["half"]), "--fit", "--n-traj", "300", "--json"]) == 0
    fitted = json.loads(capsys.readouterr().out)
    fs = fitted["predictions"]["initial"]
    # the fitted lags are within 0.1 % of the log's (output-error actuator fit), so from the
    # measured initial state the fitted envelope contains the flight again (tolerances 0.5
    # deg, 10 deg/s, above the noise)
    assert fs["containment"] >= 0.99 > nominal["containment"] + 0.4
    before = np.mean([abs(r["err_q_pct"]) for r in rows])
    after = np.mean([abs(r["err_q_pct"]) for r in fs["errors"] if r["saturated"]])
    assert after < 0.2 * before
    np.testing.assert_allclose(fitted["fit"]["tau_s"], [0.5 * t for t in TRUE.tau_s], rtol=0.01)
    # the manoeuvres the model is judged on did not identify it: each window is held out
    spans = fitted["fit"]["held_out_s"]
    starts = [m["t_start_s"] for m in fitted["manoeuvres"]]
    assert len(spans) == CFG.n and [s[0] for s in spans] == pytest.approx(starts)
    assert all(s[1] - s[0] == pytest.approx(max(VCFG.windows_s), abs=2e-3) for s in spans)
    assert fitted["fit"]["samples"]["by_label"]["held out"] >= 0.99 * CFG.n * 0.2 * 500


def test_held_out_spans_never_train_or_validate(logs):
    from sysid.identify import fit_log
    from sysid.preprocess import PrepConfig

    log = read_log(logs["half"])
    spans = ((9.5, 9.7), (12.3, 12.5))
    _, rep = fit_log(log, config=PrepConfig(holdout_s=spans))
    prep = rep.prep
    used = prep.phases.mask("train", "validation")
    held = prep.phases.mask("held out")
    inside = np.zeros(prep.t.size, bool)
    for a, b in spans:
        inside |= (prep.t >= a) & (prep.t <= b)
    assert not np.any(used & inside)
    assert np.array_equal(held, inside)          # the spans lie inside the flight
    with pytest.raises(ValueError, match="holdout_s"):
        PrepConfig(holdout_s=((2.0, 1.0),))


def test_rotor_range_is_the_mean_of_the_measured_extremes():
    # thesis Table XIV method, against hand-computed means: pitch up takes the aft minima and
    # the front maxima (motors 2 and 4 are front)
    t = np.arange(5) * 0.01

    def man(direction, cmd):
        return Manoeuvre(1, direction, 0.0, 0.0, 0.1, 0.04, 0.04, t, np.zeros(5), np.zeros(5),
                         np.asarray(cmd, float), None, "assumed 0")
    up1 = man(1, [[500, 1800, 600, 1700]] * 5)
    up2 = man(1, [[300, 1900, 400, 2000]] * 5)
    down = man(-1, [[2000, 250, 1900, 350]] * 5)
    r = rotor_ranges([up1, up2, down])
    assert r["up"] == (pytest.approx((500 + 300) / 2), pytest.approx((1800 + 2000) / 2))
    assert r["down"] == (pytest.approx(250), pytest.approx(2000))


def test_validate_cli_outputs_and_errors(logs, tmp_path, capsys):
    out = tmp_path / "v"
    assert main(["validate", str(logs["true"]), "--model", "neutral", "--n-traj", "100",
                 "--out", str(out), "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["n_manoeuvres"] == 2
    for name in ("summary.json", "tables.txt", "errors_hover.csv", "errors_initial.csv",
                 "manoeuvres.csv", "traces_initial.png", "frs_hover.png", "sfe-manifest.json"):
        assert (out / name).is_file(), name
    bad = [(["--model", "neutral", "--start-stick", "0.95"], "--start-stick"),
           (["--model", "neutral", "--max-steps", "10"], "--max-steps"),
           (["--fit", "--actuator", "updated"], "--actuator"),
           (["--model", "nosuch"], "nosuch")]
    for extra, word in bad:
        assert main(["validate", str(logs["true"]), *extra]) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and word in err, err


def test_log_without_manoeuvres_says_so(tmp_path, capsys):
    from reach.synthetic_log import SynthConfig

    path = write_synth(tmp_path / "open.csv", TRUE, 0, SynthConfig(duration_s=2.0))
    assert main(["validate", str(path), "--model", "neutral", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["n_manoeuvres"] == 0 and "no pitch stick channel" in s["reason"]
    assert main(["validate", str(path), "--model", "neutral"]) == 0
    assert capsys.readouterr().out.startswith("0 manoeuvres: ")


@pytest.mark.slow
@pytest.mark.skipif(not (REAL / "LOG00016.BFL").is_file(),
                    reason="real logs not found at ../shared/data/betaflight (outside the repo)")
def test_real_log_manoeuvres_and_fit(capsys):
    # LOG00016: 12 full-stick stretches; two start at 274 and 112 deg/s and are rejected
    assert main(["validate", str(REAL / "LOG00016.BFL"), "--fit", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["n_manoeuvres"] + len(s["rejected"]) == 12
    assert s["n_manoeuvres"] == 10
    assert all(m["theta0_source"] == "assumed 0" for m in s["manoeuvres"])
    # the numbers docs/validation.md quotes for this flight (held-out fit, IV + thrust)
    assert s["predictions"]["initial"]["containment"] == 1.0
    assert s["predictions"]["hover"]["containment"] == pytest.approx(0.944, abs=0.005)


def test_both_predictions_against_closed_form_manoeuvres():
    # without lag a saturated manoeuvre is theta0 + q0 t + u t^2 / 2: prediction (b) starts
    # there and must match it (round-off), prediction (a) starts at hover and must be short by
    # exactly theta0 + q0 T and q0 -- an underestimation, so negative in both directions
    from sysid.manoeuvres import Detection
    from verification.validation import validate

    m = load_model("neutral", "none")
    t = np.arange(201) * 0.001
    mans = []
    for i, (d, u) in enumerate(((1, m.u_hi), (-1, m.u_lo))):
        th0, q0 = 0.02 * d, 3.0 * d
        cmd = np.tile(m.bang_commands(d), (t.size, 1))
        mans.append(Manoeuvre(i + 1, d, 1.0 + i, 1.0 + i, 0.3, 0.2, 0.2, t,
                              th0 + q0 * t + 0.5 * u * t * t, q0 + u * t, cmd, cmd, "attitude"))
    val = validate(m, Detection(mans), ValidationConfig(n_traj=50))
    for r in val.summary["predictions"]["initial"]["errors"]:
        assert abs(r["err_theta_deg"]) < 1e-9 and abs(r["err_q_deg_s"]) < 1e-7
    for r in val.summary["predictions"]["hover"]["errors"]:
        mm = mans[r["manoeuvre"] - 1]
        assert r["err_theta_deg"] == pytest.approx(
            -math.degrees(abs(mm.theta[0]) + abs(mm.q[0]) * r["T_s"]), rel=1e-9)
        assert r["err_q_deg_s"] == pytest.approx(-math.degrees(abs(mm.q[0])), rel=1e-9)
    assert val.summary["predictions"]["initial"]["containment"] == 1.0
