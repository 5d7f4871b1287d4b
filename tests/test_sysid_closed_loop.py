"""Closed-loop identification (science §10): IV/2SLS and output error against OLS, the
authority check, the coloured disturbance of synthetic rate-mode logs and the bias window."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from reach.synth_manoeuvres import _disturbance
from reach.synthetic_log import ManoeuvreConfig, fly_manoeuvres
from sysid.authority import authority_check
from sysid.closed_loop import tsls
from sysid.errors import InputError
from sysid.logs import FlightLog
from sysid.models import load_model
from sysid.preprocess import PrepConfig, prepare, stationary_bias
from verification.holdout import fit_held_out

#: one xdist worker runs this module, so its module fixtures are built once
pytestmark = pytest.mark.xdist_group("sysid_closed_loop")

#: a rate-mode flight with propwash-like disturbance: 0.05 N m std, 2 Hz bandwidth
CLOSED_LOOP = ManoeuvreConfig(n=6, free_s=40.0, disturbance_Nm=0.05, disturbance_hz=2.0)


@pytest.fixture(scope="module")
def truth():
    return load_model("neutral")


@pytest.fixture(scope="module")
def rate_mode_log(truth):
    syn = fly_manoeuvres(truth, 0, CLOSED_LOOP)
    return FlightLog(t=syn.t, q=np.radians(syn.q_deg_s[:, 0]), w=syn.w[:, 0],
                     cmd=syn.cmd[:, 0], throttle=syn.throttle[:, 0], stick=syn.stick[:, 0],
                     theta=syn.theta[:, 0], source="closed-loop")


@pytest.fixture(scope="module")
def fits(rate_mode_log, truth):
    return {m: fit_held_out(rate_mode_log, I_yy=truth.I_yy, method=m)[1].summary
            for m in ("ols", "iv")}


def test_tsls_is_consistent_where_ols_is_biased():
    # y = 2 u + d, with u answering the disturbance d (a loop): OLS -> 2 - 0.8 / (1 + 0.64)
    rng = np.random.default_rng(1)
    s, d = rng.normal(size=(2, 200_000))
    u = s - 0.8 * d
    y = 2.0 * u + d
    A = np.column_stack([np.ones_like(u), u])
    b_ols = np.linalg.lstsq(A, y, rcond=None)[0][1]
    res, F = tsls(A, np.column_stack([np.ones_like(s), s]), y, ("c", "b"))
    assert b_ols == pytest.approx(2.0 - 0.8 / 1.64, abs=0.01)
    assert abs(res.theta[1] - 2.0) < 3 * res.std[1]
    assert F["b"] > 1e4


def test_ou_disturbance_has_its_stationary_std_and_bandwidth():
    cfg = ManoeuvreConfig(disturbance_Nm=0.03, disturbance_hz=5.0)
    x = _disturbance(np.random.default_rng(0), cfg, 400_000)
    a = math.exp(-2 * math.pi * 5.0 * cfg.dt)
    assert x.std() == pytest.approx(0.03, rel=0.03)
    assert np.corrcoef(x[1:], x[:-1])[0, 1] == pytest.approx(a, abs=0.002)


def test_ols_is_biased_in_closed_loop_and_iv_is_not(fits, truth):
    for key, true in (("M1", truth.M1), ("M2", truth.M2)):
        ols, iv = fits["ols"], fits["iv"]
        assert ols["coefficients"][key] < 0.9 * true          # biased by more than 10 %
        err = iv["coefficients"][key] - true
        assert abs(err) < 3 * iv["std"][key]                   # within its calibrated std
        assert abs(err) < abs(ols["coefficients"][key] - true)
    assert fits["iv"]["method"] == "iv"
    assert min(fits["iv"]["estimators"]["iv"]["details"]["first_stage_F"].values()) > 10


def test_default_is_iv_with_a_stick_and_keeps_every_estimator(rate_mode_log, truth):
    _, rep = fit_held_out(rate_mode_log, I_yy=truth.I_yy)
    s = rep.summary
    assert s["method"] == "iv" and "consistent in closed loop" in s["method_reason"]
    assert set(s["estimators"]) == {"ols", "iv", "oe"}
    assert all(s["estimators"][m]["authority"]["held_out"] for m in s["estimators"])


def test_authority_of_the_true_model_is_one(rate_mode_log, truth):
    prep = prepare(rate_mode_log, PrepConfig(I_yy=truth.I_yy))
    from sysid.manoeuvres import detect_manoeuvres

    events = [(m.t_start, m.direction, m.t_full)
              for m in detect_manoeuvres(rate_mode_log).manoeuvres]
    right = authority_check(prep, truth, events)
    from dataclasses import replace

    weak = authority_check(prep, replace(truth, M1=truth.M1 / 3, M2=truth.M2 / 3,
                                         M0=truth.M0 / 3), events)
    assert right["n_events"] == len(events) >= CLOSED_LOOP.n - 2   # some start too fast
    for d in ("up", "down"):
        assert 0.8 < right["ratio_median"][d] < 1.25
        assert weak["ratio_median"][d] == pytest.approx(3 * right["ratio_median"][d], rel=0.05)
    # a third of the authority predicts a third of each change: R^2 about 1 - (2/3)^2 / ...
    assert right["rate_change_r2"]["0.05"] > 0.85
    assert right["rate_change_r2"]["0.05"] > weak["rate_change_r2"]["0.05"] + 0.2


def test_iv_without_a_stick_is_refused(rate_mode_log, truth):
    from dataclasses import replace

    with pytest.raises(InputError, match="needs the axis.s stick"):
        fit_held_out(replace(rate_mode_log, stick=None), I_yy=truth.I_yy, method="iv")


def test_weak_instruments_are_refused(rate_mode_log, truth):
    from dataclasses import replace

    from sysid.errors import LogError

    noise = np.random.default_rng(0).uniform(-1, 1, rate_mode_log.n)   # moves no motor
    with pytest.raises(LogError, match="weak instruments: first-stage F"):
        fit_held_out(replace(rate_mode_log, stick=noise), I_yy=truth.I_yy, method="iv")


def test_cli_iv_without_a_stick_is_one_line_status_2(tmp_path):
    log = tmp_path / "open.csv"
    subprocess.run([sys.executable, "-m", "verification.entry", "sysid", "synth", "--model",
                    "neutral", "--duration", "8", "--out", str(log)], check=True,
                   capture_output=True)
    r = subprocess.run([sys.executable, "-m", "verification.entry", "sysid", "fit", str(log),
                        "--method", "iv"], capture_output=True, text=True)
    assert r.returncode == 2
    assert len(r.stderr.strip().splitlines()) == 1 and "needs the axis's stick" in r.stderr


def test_bias_from_another_window_when_the_log_starts_with_a_gap():
    t = np.concatenate([[0.0], np.arange(1000) * 0.002 + 0.5])
    q = np.full(t.size, 0.01)
    q[0] = 5.0
    bias, note = stationary_bias(t, q, (0.0, 0.25))
    assert bias == pytest.approx(0.01) and "instead" in note
    moving = np.concatenate([[0.0], np.sin(np.arange(1000) * 0.05) * 3.0])
    bias, note = stationary_bias(t, moving, (0.0, 0.25))
    assert bias == 0.0 and "no gyro bias removed" in note


@pytest.mark.slow
def test_twenty_seeds_ols_biased_iv_unbiased_and_calibrated():
    """Over 20 rate-mode flights (docs/sysid.md, `python -m bench.closed_loop`), from rotor
    speeds and from motor commands only: OLS is biased by more than 10 %; IV is unbiased within
    3 % on average with a calibrated std; the lag is within 5 % on average. Each flight is
    flown once and fitted both ways (the flight is most of the cost)."""
    from dataclasses import replace

    m = replace(load_model("neutral"), tau_s=(0.03,) * 4, actuator="custom")
    cfg = replace(CLOSED_LOOP, free_s=60.0)
    variants = (True, False)                  # from rotor speeds; from motor commands only
    err = {(v, k): [] for v in variants for k in ("ols", "iv")}
    sd, tau = {v: [] for v in variants}, {v: [] for v in variants}
    for seed in range(20):
        syn = fly_manoeuvres(m, seed, cfg)
        common = dict(t=syn.t, q=np.radians(syn.q_deg_s[:, 0]), throttle=syn.throttle[:, 0],
                      stick=syn.stick[:, 0], theta=syn.theta[:, 0], source=f"s{seed}")
        for speeds in variants:
            log = (FlightLog(w=syn.w[:, 0], cmd=syn.cmd[:, 0], **common) if speeds else
                   FlightLog(w=syn.cmd[:, 0], input="motor", **common))
            for method in ("ols", "iv"):
                s = fit_held_out(log, I_yy=m.I_yy, method=method, structure="linear")[1].summary
                err[(speeds, method)].append([s["coefficients"]["M1"] / m.M1 - 1,
                                              s["coefficients"]["M2"] / m.M2 - 1])
            sd[speeds].append([s["std"]["M1"] / m.M1, s["std"]["M2"] / m.M2])
            tau[speeds].append(np.mean(s["tau_s"]) / 0.03 - 1)
    for speeds in variants:
        ols, iv = np.mean(err[(speeds, "ols")], axis=0), np.array(err[(speeds, "iv")])
        assert np.all(ols < -0.1), (speeds, ols)
        assert np.all(np.abs(iv.mean(axis=0)) < 0.03), (speeds, iv.mean(axis=0))
        ratio = iv.std(axis=0, ddof=1) / np.mean(sd[speeds], axis=0)
        assert np.all((0.7 < ratio) & (ratio < 1.5)), (speeds, ratio)
        assert abs(np.mean(tau[speeds])) < 0.05, (speeds, np.mean(tau[speeds]))


def test_an_unusable_rotor_thrust_model_falls_back_to_the_linear_one(rate_mode_log, truth,
                                                                     monkeypatch):
    from dataclasses import replace

    import sysid.identify as ident
    from sysid.errors import ModelError

    real = ident.identified_model

    def no_thrust_trim(fit, *a, **kw):
        if fit.structure == "thrust":
            raise ModelError("the rotor-thrust fit has no trim within the rotor limits")
        return real(fit, *a, **kw)

    monkeypatch.setattr(ident, "identified_model", no_thrust_trim)
    motor = replace(rate_mode_log, w=rate_mode_log.cmd, cmd=None, input="motor")
    model, rep = fit_held_out(motor, I_yy=truth.I_yy)
    assert model.structure == "linear" and rep.summary["usable"]
    assert "rotor-thrust model is not usable" in rep.summary["structure_reason"]
