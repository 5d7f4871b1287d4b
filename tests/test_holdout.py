"""Held-out identification: all manoeuvres out of one fit, or leave one manoeuvre out; and the
rotor-state estimate that lets the true model contain its own flight."""

from __future__ import annotations

import numpy as np
import pytest

from reach.synthetic_log import ManoeuvreConfig, fly_manoeuvres
from sysid.errors import LogError
from sysid.logs import FlightLog
from sysid.models import load_model
from verification import holdout
from verification.validation import ValidationConfig, rotor_state_log, validate, validate_log


def _log(seed: int, **kw) -> FlightLog:
    syn = fly_manoeuvres(load_model("neutral"), seed, ManoeuvreConfig(n=3, settle_s=1.5, **kw))
    return FlightLog(t=syn.t, q=np.radians(syn.q_deg_s[:, 0]), w=syn.w[:, 0],
                     cmd=syn.cmd[:, 0], stick=syn.stick[:, 0], theta=syn.theta[:, 0],
                     source=f"seed{seed}")


@pytest.fixture(scope="module")
def flight():
    return _log(2, free_s=10.0)


@pytest.mark.parametrize("seed", [2, 4])
def test_true_model_contains_its_own_flight(seed):
    # seeds whose one noisy starting rotor sample put the true model at 92-94 % (6 manoeuvres)
    m = load_model("neutral")
    syn = fly_manoeuvres(m, seed, ManoeuvreConfig(n=3))      # manoeuvre 2 fell to 66-76 %
    log = FlightLog(t=syn.t, q=np.radians(syn.q_deg_s[:, 0]), w=syn.w[:, 0],
                    cmd=syn.cmd[:, 0], stick=syn.stick[:, 0], theta=syn.theta[:, 0])
    _, v = validate_log(log, m, config=ValidationConfig(n_traj=300))
    assert v.summary["predictions"]["initial"]["containment"] == 1.0


def test_rotor_state_estimate_removes_the_speed_noise(flight):
    # on the stand the rotors sit at hover trim: what is left is the 10 eRPM speed noise
    m = load_model("neutral")
    est = rotor_state_log(flight, m).w
    noise = np.std(flight.w[:900] - m.hover)
    resid = np.std(est[50:900] - m.hover)
    assert noise == pytest.approx(10.0, rel=0.15) and resid < noise / 3


def test_leave_one_out_fits_one_model_per_manoeuvre(flight):
    m = load_model("neutral")
    model, models, rep, note = holdout.held_out_models(flight, holdout="each", I_yy=m.I_yy)
    det = validate_log(flight, model, config=ValidationConfig(n_traj=100))[0]
    assert len(models) == len(det.manoeuvres) >= 3 and "leave one manoeuvre out" in note
    assert len(rep.summary["held_out_s"]) == 1
    # each model differs (its own data) and validates its own manoeuvre
    assert len({mm.M1 for mm in models}) == len(models)
    v = validate(model, det, ValidationConfig(n_traj=100), models=models)
    assert v.summary["predictions"]["initial"]["containment"] > 0.9


def test_auto_falls_back_to_leave_one_out_and_says_why(flight, monkeypatch):
    real = holdout.fit_held_out

    def short_flight(log, detect=None, *a, spans=None, **kw):
        if spans is None:
            raise LogError("too little airborne excitation: 10 excited samples (need 500)")
        return real(log, detect, *a, spans=spans, **kw)

    monkeypatch.setattr(holdout, "fit_held_out", short_flight)
    _, models, _, note = holdout.held_out_models(flight, I_yy=load_model("neutral").I_yy)
    assert models is not None and "too little airborne excitation" in note
    with pytest.raises(LogError):
        holdout.held_out_models(flight, holdout="all")
