"""BRS validation against recoveries (verification.recoveries, verification.brs_validation):
a flight of the true model never recovers faster than its minimum time; a flight of a faster
drone does, and the check says so."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

from ocp.target import SAFE_BOX
from reach.synthetic_log import ManoeuvreConfig, fly_manoeuvres, write_synth
from sysid.logs import FlightLog
from sysid.manoeuvres import detect_manoeuvres
from sysid.models import load_model
from verification.brs_validation import check_recoveries
from verification.recoveries import RecoveryConfig, follow_recoveries
from verification.validation import rotor_state_log

TRUE = load_model("neutral")
#: a pilot who levels with (nearly) full stick: the recoveries come close to time-optimal
BRISK = {"n": 4, "level_stick": 0.99, "level_gain": 20.0}
#: the true drone 1.5x faster in time: accelerations 2.25x, lags / 1.5
FAST = replace(TRUE.with_coefficients(2.25 * TRUE.coefficients),
               tau_s=tuple(t / 1.5 for t in TRUE.tau_s))


def _check(flown, predicted=TRUE, seed=2, box=SAFE_BOX):
    syn = fly_manoeuvres(flown, seed, ManoeuvreConfig(**BRISK))
    log = FlightLog(t=syn.t, q=np.radians(syn.q_deg_s[:, 0]), w=syn.w[:, 0], cmd=syn.cmd[:, 0],
                    stick=syn.stick[:, 0], theta=syn.theta[:, 0], source="syn")
    rotor = rotor_state_log(log, predicted)
    recs = follow_recoveries(rotor, detect_manoeuvres(rotor), RecoveryConfig(box=box))
    return check_recoveries(predicted, recs)


@pytest.mark.parametrize("seed", [2, 5])
def test_the_true_model_bounds_every_recovery_from_below(seed):
    s = _check(TRUE, seed=seed).summary
    assert s["n_followed"] >= 3 and s["n_samples"] > 1000
    assert s["fraction_held"] == 1.0 and s["max_violation_s"] <= 0.0
    # the rate loop and the levelling pilot are slower than time-optimal
    assert s["ratio"]["median"] > 1.5
    # the integrated angle against the logged attitude: the gyro bias is removed
    assert max(r["drift_deg"] for r in s["recoveries"]) < 0.5


def test_a_faster_drone_violates_the_bound_and_is_reported():
    from verification.brs_validation_report import brs_text

    s = _check(FAST).summary
    assert s["n_followed"] >= 3 and s["fraction_held"] < 0.99 and s["max_violation_s"] > 0.005
    assert s["ratio"]["p10"] < 1.0
    assert "the model is too slow" in brs_text(s)


def test_the_bound_is_the_triangle_inequality_of_minimum_times():
    # each trace's bound is t*(x) - t*_k(entry) - 2 dt: at the entry sample itself the bound
    # is at most -2 dt, and where the flight is slow the margin is large
    chk = _check(TRUE)
    for index, tr in chk.traces.items():
        rec = next(r for r in chk.recoveries if r.manoeuvre.index == index)
        assert tr["t_measured"][-1] == pytest.approx(rec.manoeuvre.dt)
        assert np.all(tr["bound"] <= tr["t_star"])
        assert tr["tol_s"] >= 2 * rec.manoeuvre.dt


def test_cli_validate_brs_reports_recoveries_and_refuses_a_log_without_manoeuvres(
        tmp_path, capsys):
    from verification.cli import main

    log = write_synth(tmp_path / "flips.csv", TRUE, 2, ManoeuvreConfig(**BRISK))
    assert main(["validate", str(log), "--model", "neutral", "--brs", "--n-traj", "50",
                 "--json"]) == 0
    brs = json.loads(capsys.readouterr().out)["brs"]
    assert brs["n_manoeuvres"] == 4 and brs["fraction_held"] == 1.0
    assert brs["box_deg"] == [20.0, 20.0] and len(brs["recoveries"]) == 4
    quiet = tmp_path / "hover.csv"
    assert main(["sysid", "synth", "--model", "neutral", "--duration", "6", "--out",
                 str(quiet), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["validate", str(quiet), "--model", "neutral", "--brs"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no manoeuvres" in err[0]
