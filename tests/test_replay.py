"""The closed-loop replay (verification.replay, `sfe protect`): the header's rate curve and PID,
transparency inside the envelope, and a degraded rotor that the filter keeps recoverable."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from reach.synthetic_log import ManoeuvreConfig, fly_manoeuvres, write_synth
from sysid.errors import InputError, LogError
from sysid.logs import FlightLog
from sysid.models import load_model
from sysid.rate_settings import RateCurve, rate_curve, rate_pid
from verification.replay import Degrade, ReplayConfig, parse_degrade, replay_log

TRUE = load_model("neutral")
HEADER = {"rc_rates": [100, 100, 100], "rc_expo": [0, 0, 0], "rates": [70, 70, 70],
          "pitchPID": [50, 50, 27], "rollPID": [46, 45, 25], "pidsum_limit": 500}
REAL = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "betaflight"
needs_real = pytest.mark.skipif(not (REAL / "LOG00016.BFL").exists(),
                                reason="real Betaflight logs not found at ../shared/data")


def _meta(**controller) -> dict:
    return {"controller": {**HEADER, **controller}, "firmware": "Betaflight 3.4.0 (x) F4",
            "motor_output": [TRUE.rotor_min_eRPM, TRUE.rotor_max_eRPM]}


@pytest.fixture(scope="module")
def flips() -> FlightLog:
    """Four full-stick flips of the neutral drone, with a Betaflight header's rate settings."""
    syn = fly_manoeuvres(TRUE, 3, ManoeuvreConfig(n=4, settle_s=1.0))
    return FlightLog(t=syn.t, q=np.radians(syn.q_deg_s[:, 0]), w=syn.w[:, 0],
                     cmd=syn.cmd[:, 0], stick=syn.stick[:, 0], source="flips", meta=_meta())


def test_rate_curve_closed_form():
    full = RateCurve(100, 0, 70).setpoint(1.0)
    assert math.degrees(full) == pytest.approx(200 / (1 - 0.7), rel=1e-12)
    # rc_rate 1.5, expo 0.3, super 0.5 at half stick, by hand: the expo'd stick is
    # 0.5 * 0.125 * 0.3 + 0.5 * 0.7 = 0.36875, the super factor 1 / (1 - 0.25)
    half = RateCurve(150, 30, 50).setpoint(np.array([-0.5, 0.5]))
    assert np.degrees(half) == pytest.approx([-147.5, 147.5], rel=1e-12)
    # above an RC rate of 2 each step counts 14.54 more: 200 (2.5 + 14.54 * 0.5) = 1954
    assert math.degrees(RateCurve(250, 0, 0).setpoint(1.0)) == pytest.approx(1954.0)
    assert math.degrees(RateCurve(255, 0, 0).setpoint(1.0)) == pytest.approx(1998.0)


@needs_real
def test_the_real_gyro_follows_the_rate_curve():
    """LOG00016's pitch rate tracks its header's rate curve: gain 1 within 5 % and a
    correlation above 0.97, 10 ms after the stick."""
    from sysid.logs import read_log

    log = read_log(REAL / "LOG00016.BFL")
    sp = np.degrees(rate_curve(log).setpoint(log.stick))
    q = np.degrees(log.q)
    lag = int(round(0.010 / np.median(np.diff(log.t))))
    x, y = sp[:-lag], q[lag:]
    big = np.abs(x) > 50
    assert np.sum(x[big] * y[big]) / np.sum(x[big] ** 2) == pytest.approx(1.0, abs=0.05)
    assert np.corrcoef(x, y)[0, 1] > 0.97


def test_header_gaps_are_refused(flips):
    cases = [({}, "no rate settings"),
             (_meta(), None),
             ({**_meta(), "firmware": "Betaflight 4.3.1 (x) F7"}, "lacks rates_type"),
             (_meta(rates_type=3), "not supported"),
             ({"controller": {"rc_rates": [100] * 3, "rates": [70] * 3}}, "lacks rc_expo")]
    for meta, msg in cases:
        log = replace(flips, meta=meta)
        if msg is None:
            assert rate_curve(log).full_stick_deg_s == pytest.approx(666.667, rel=1e-5)
        else:
            with pytest.raises(LogError, match=msg):
                rate_curve(log)


def test_malformed_headers_are_one_line_errors(flips):
    for controller, msg in (({"pitchPID": 50}, "pitchPID"), ({"pitchPID": [50, 50]}, "pitchPID"),
                            ({"pitchPID": [50, "x", 27]}, "pitchPID"),
                            ({"pidsum_limit": 400}, "pidsum_limit 400 < 500")):
        with pytest.raises(LogError, match=msg):
            rate_pid(replace(flips, meta=_meta(**controller)), 1900.0)
    for controller, msg in (({"rates_type": "x"}, "rates_type"), ({"rc_rates": [100]}, "rc_rates"),
                            ({"rc_expo": [0, "a", 0]}, "rc_expo")):
        with pytest.raises(LogError, match=msg):
            rate_curve(replace(flips, meta=_meta(**controller)))


def test_pid_gains_from_the_header(flips):
    pid = rate_pid(flips, 1900.0)
    # Betaflight: P = 0.032029 Kp e [e in deg/s], a PID sum x moves each motor x / 1000 of
    # the motor range, and U sums four motors
    per_rad = 4 * 1900.0 / 1000 * 180 / math.pi
    assert pid.kp == pytest.approx(0.032029 * 50 * per_rad, rel=1e-12)
    assert pid.ki == pytest.approx(0.244381 * 50 * per_rad, rel=1e-12)
    assert pid.kd == pytest.approx(0.000529 * 27 * per_rad, rel=1e-12)
    assert pid.limit == pytest.approx(4 * 1900.0 * 0.5)
    fallback = rate_pid(replace(flips, meta={"controller": {}}), 1900.0,
                        fallback=(500.0, 1000.0, 10.0))
    assert fallback.kp == 500.0 and "synthetic loop" in fallback.source


def test_the_filter_is_transparent_inside_the_envelope(flips):
    """With a window no flip reaches, the protected drone flies bit for bit as the
    unprotected one: zero rate-tracking difference."""
    rep = replay_log(flips, TRUE, ReplayConfig(T_back=2.0, n_traj=100))
    un, pr = rep.runs["nominal"]["unprotected"], rep.runs["nominal"]["protected"]
    assert not pr["intervened"].any()
    for k in ("theta", "q", "a", "sp", "t_star"):
        assert np.array_equal(un[k], pr[k])
    assert rep.summary["protected"]["rms_setpoint_change_deg_s"] == 0.0
    assert rep.summary["transparency"]["max_tracking_error_difference_deg_s"] == 0.0


def test_a_degraded_rotor_needs_the_filter(flips):
    """Motor 2 cut to 60 % from 0.5 s: the unprotected flips go beyond BRS(0.25 s), the
    protected ones never do, and the two agree exactly until the first intervention."""
    cfg = ReplayConfig(T_back=0.25, degrade=Degrade(2, 0.6, 0.5), n_traj=100)
    rep = replay_log(flips, TRUE, cfg, nominal_too=True)
    s = rep.summary
    assert set(s["scenarios"]) == {"nominal", "degraded"} and s["scenario"] == "nominal"
    deg = s["scenarios"]["degraded"]
    assert deg["unprotected"]["max_return_time_s"] > 0.25
    assert deg["unprotected"]["time_outside_brs_s"] > 0
    assert deg["protected"]["max_return_time_s"] <= 0.25 + 1e-9
    assert deg["protected"]["time_outside_brs_s"] == 0.0
    assert 0 < deg["protected"]["intervention_fraction"] < 0.2
    assert deg["transparency"]["max_rate_difference_deg_s"] == 0.0
    # the authority the cut motor leaves, by the moment of the clipped bang corner
    hi = TRUE.bang_commands(1.0)
    hi[1] = min(hi[1], 0.6 * TRUE.rotor_max_eRPM)
    assert deg["degrade"]["u_hi"] == pytest.approx(float(TRUE.moment(hi)) / TRUE.inertia)


def test_bad_replay_input(flips):
    for bad in ("5:0.6@3", "2:1.5@3", "2:0.6@-1", "2:0.6", "2:x@3"):
        with pytest.raises(InputError):
            parse_degrade(bad)
    assert parse_degrade(" 3 : 0.5 @ 12.5 ") == Degrade(3, 0.5, 12.5)
    with pytest.raises(InputError, match="rotor lags"):
        replay_log(flips, TRUE.with_actuator("none"), ReplayConfig(n_traj=100))
    with pytest.raises(InputError, match="T_back"):
        ReplayConfig(T_back=0.0)
    for guard, hand_back in ((1.0, 0.0), (-0.1, 0.2), (0.5, 0.6)):
        with pytest.raises(InputError, match="guard"):
            ReplayConfig(guard=guard, hand_back=hand_back)
    with pytest.raises(InputError, match="window"):
        replay_log(flips, TRUE, ReplayConfig(start_s=100.0))
    with pytest.raises(InputError, match="never act"):        # a fault after the replay's end
        replay_log(flips, TRUE, ReplayConfig(degrade=Degrade(2, 0.6, 100.0), n_traj=100))


def test_cli_refuses_a_log_without_rate_settings(tmp_path, capsys):
    from verification.cli import main

    log = write_synth(tmp_path / "flips.csv", TRUE, 2, ManoeuvreConfig(n=1, settle_s=0.5))
    assert main(["protect", str(log), "--model", "neutral"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no rate settings" in err[0]


def test_cli_protect_on_a_blackbox_log(tmp_path, capsys):
    from verification.cli import main

    syn = fly_manoeuvres(TRUE, 3, ManoeuvreConfig(n=2, settle_s=1.0))
    headers = {"rc_rates": "100,100,100", "rc_expo": "0,0,0", "rates": "70,70,70",
               "rates_type": "0", "pitchPID": "50,50,27", "pidsum_limit": "500"}
    log = tmp_path / "flips.bfl"
    log.write_bytes(syn.blackbox_bytes(headers=headers))
    out = tmp_path / "rep"
    assert main(["protect", str(log), "--model", "neutral", "--T-back", "0.25", "--degrade",
                 "2:0.6@0.5", "--json", "--out", str(out)]) == 0
    s = json.loads(capsys.readouterr().out)
    for run in ("unprotected", "protected"):
        assert {"max_return_time_s", "time_outside_s", "intervention_fraction"} <= set(s[run])
    assert s["protected"]["max_return_time_s"] <= 0.25 < s["unprotected"]["max_return_time_s"]
    assert s["scenario"] == "degraded" and s["pid"]["source"].startswith("the log's pitchPID")
    assert (out / "replay_degraded.png").exists() and (out / "replay.csv").exists()
    assert main(["protect", str(log), "--model", "neutral", "--nominal-too"]) == 2
    assert "--nominal-too needs --degrade" in capsys.readouterr().err
    # without rates_type, a header of unknown firmware does not say which rate curve it is
    del headers["rates_type"]
    log.write_bytes(syn.blackbox_bytes(headers=headers))
    assert main(["protect", str(log), "--model", "neutral"]) == 2
    assert "rates_type" in capsys.readouterr().err
