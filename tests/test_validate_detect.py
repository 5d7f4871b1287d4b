"""Synthetic full-stick manoeuvre logs (rate-mode PID loop) and manoeuvre detection."""

from __future__ import annotations

import math

import numpy as np
import pytest

from reach.synthetic_log import ManoeuvreConfig, fly_manoeuvres, write_synth
from sysid import FlightLog, load_model, read_log
from sysid.manoeuvres import DetectConfig, detect_manoeuvres
from verification.cli import main

CFG = ManoeuvreConfig(n=2)


@pytest.fixture(scope="module")
def syn():
    return fly_manoeuvres(load_model("neutral"), 0, CFG)


def _log(syn, **kw) -> FlightLog:
    return FlightLog(t=syn.t, q=np.radians(syn.q_deg_s[:, 0]), w=syn.w[:, 0],
                     cmd=syn.cmd[:, 0], stick=syn.stick[:, 0], **kw)


def test_rate_loop_commands_the_bang_input_at_full_stick(syn):
    # a 2000 deg/s setpoint against a level vehicle saturates the loop: front rotors at the
    # maximum and aft at the minimum (pitch up), the reverse for pitch down
    m = syn.model
    assert syn.t.shape[0] == CFG.n_samples
    k0 = int(round((CFG.ground_s + CFG.settle_s) / CFG.dt))
    np.testing.assert_array_equal(syn.cmd[k0, 0], m.bang_commands(1))
    k1 = k0 + int(round((CFG.settle_s + CFG.hold_s) / CFG.dt))
    np.testing.assert_array_equal(syn.cmd[k1, 0], m.bang_commands(-1))
    assert syn.stick[k0 - 1, 0] != 1.0 and syn.stick[k0, 0] == 1.0


def test_csv_and_blackbox_carry_stick_and_attitude(tmp_path, syn):
    m = load_model("neutral")
    csv = read_log(write_synth(tmp_path / "m.csv", m, 0, CFG))
    np.testing.assert_allclose(csv.stick, syn.stick[:, 0], atol=5e-5)      # 4 decimals
    wrapped = (np.degrees(syn.theta[:, 0]) + 180.0) % 360.0 - 180.0
    np.testing.assert_allclose(np.degrees(csv.theta), wrapped, atol=5e-5)
    bb = read_log(write_synth(tmp_path / "m.bfl", m, 0, CFG, fmt="blackbox"))
    # rcCommand[1] is positive nose down, in steps of 1/500 of the range
    np.testing.assert_allclose(bb.stick, syn.stick[:, 0], atol=1e-3 + 1e-12)
    assert bb.theta is None


def test_every_manoeuvre_detected_at_the_planned_start(syn):
    det = detect_manoeuvres(_log(syn, theta=syn.theta[:, 0]))
    assert det.reason is None and det.rejected == []
    assert [m.direction for m in det.manoeuvres] == [1, -1]
    starts = [CFG.ground_s + CFG.settle_s + i * (CFG.settle_s + CFG.hold_s) for i in range(2)]
    np.testing.assert_allclose([m.t_start for m in det.manoeuvres], starts, atol=1e-9)
    for m in det.manoeuvres:
        assert m.theta0_source == "attitude"
        assert m.hold_s == pytest.approx(CFG.hold_s, abs=1.5 * CFG.dt)
        # theta = theta0 + int q: against the simulator's own angle; the gyro noise (0.3
        # deg/s white) integrates to ~0.005 deg, the bias estimate is good to ~0.03 deg/s
        k = int(round(m.t_start / CFG.dt))
        truth = syn.theta[k:k + m.t.size, 0] - 2 * math.pi * round(syn.theta[k, 0] / 2 / math.pi)
        assert np.max(np.abs(np.degrees(m.theta - truth))) < 0.05
        # the rate stops growing before the window ends but after the loop desaturates
        assert m.t_saturated < m.t_steady <= 0.2
        assert 0.06 < m.t_saturated < 0.15


def test_without_attitude_theta0_is_zero_and_stated(syn):
    det = detect_manoeuvres(_log(syn))
    assert {m.theta0_source for m in det.manoeuvres} == {"assumed 0"}
    assert all(m.theta[0] == 0.0 for m in det.manoeuvres)


def test_no_manoeuvres_says_why(syn):
    no_stick = FlightLog(t=syn.t, q=np.radians(syn.q_deg_s[:, 0]), w=syn.w[:, 0])
    d = detect_manoeuvres(no_stick)
    assert d.manoeuvres == [] and "no pitch stick channel" in d.reason
    weak = _log(syn)
    weak = FlightLog(t=weak.t, q=weak.q, w=weak.w, stick=0.8 * weak.stick)
    d = detect_manoeuvres(weak)
    assert d.manoeuvres == [] and "never reached 90 %" in d.reason
    d = detect_manoeuvres(_log(syn), DetectConfig(max_start_rate_deg_s=1e-3))
    assert d.manoeuvres == [] and len(d.rejected) == 2
    assert "rejected" in d.reason and "above 0.001 deg/s" in d.reason


def test_synth_manoeuvres_cli(tmp_path, capsys):
    out = tmp_path / "m.csv"
    assert main(["sysid", "synth", "--model", "neutral", "--manoeuvres", "1", "--out",
                 str(out), "--json"]) == 0
    assert read_log(out).stick is not None
    capsys.readouterr()
    assert main(["sysid", "synth", "--model", "neutral", "--manoeuvres", "1", "--duration", "5",
                 "--out", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--manoeuvres" in err


def test_start_is_where_the_stick_begins_its_move():
    # a 20 ms stick ramp (steps of 5 %): the start is the first sample beyond start_frac = 5 %,
    # i.e. the ramp's second sample, 19 samples before full deflection (>= 90 % at 18/20)
    cfg = ManoeuvreConfig(n=1, settle_s=0.5, ramp_s=0.02)
    syn = fly_manoeuvres(load_model("neutral"), 0, cfg)
    (m,) = detect_manoeuvres(_log(syn)).manoeuvres
    planned = cfg.ground_s + cfg.settle_s
    assert m.t_start == pytest.approx(planned + cfg.dt, abs=1e-9)
    assert m.t_full == pytest.approx(planned + 17 * cfg.dt, abs=1e-9)
