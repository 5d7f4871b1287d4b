"""The roll axis of a model file (issue 29, item 1): a ``[roll]`` table read as a model with the
pitch model's interface, its sign convention checked against a hand computation, and a frame
that is symmetric in pitch and roll giving the same sets on both axes."""

from pathlib import Path

import numpy as np
import pytest

from reach.frs import sample
from sysid import ModelError, load_model
from sysid.axes import POSITIVE, SIGNS

PITCH = """name = "quad"
I_yy = 0.0009
M0 = 0.0
M1 = 1.0e-4
M2 = 1.1e-4
hover_eRPM = [1150.0, 1150.0, 1150.0, 1150.0]
rotor_min_eRPM = 200.0
rotor_max_eRPM = 2100.0
tau_s = [0.03, 0.03, 0.03, 0.03]
"""


def _file(tmp_path, roll: str, name: str = "q.toml"):
    p = tmp_path / name
    p.write_text(PITCH + roll)
    return p


def test_the_roll_table_is_a_model_with_the_pitch_interface(tmp_path):
    p = _file(tmp_path, "\n[roll]\nI_xx = 0.0006\nL0 = 0.001\nL1 = 8.0e-5\nL2 = 9.0e-5\n")
    roll = load_model(p, axis="roll")
    assert roll.axis == "roll" and roll.inertia == 0.0006 and roll.name == "quad (roll)"
    assert roll.tau_s == (0.03,) * 4 and roll.actuator == "file"      # the file's own lags
    # +1: the left rotors (3, 4) at the maximum, the right ones (1, 2) at the minimum, so
    # Up = w3 + w4 - w1 - w2 = 2 (2100 - 200) and L = L0 + L1 Up
    np.testing.assert_array_equal(roll.bang_commands(1.0), [200.0, 200.0, 2100.0, 2100.0])
    assert roll.u_hi == pytest.approx((0.001 + 8.0e-5 * 3800.0) / 0.0006, rel=1e-12)
    assert roll.u_lo == pytest.approx((0.001 - 9.0e-5 * 3800.0) / 0.0006, rel=1e-12)
    pitch = load_model(p)
    assert pitch.axis == "pitch" and pitch.inertia == 0.0009
    np.testing.assert_array_equal(pitch.bang_commands(1.0), [200.0, 2100.0, 200.0, 2100.0])


def test_the_axes_sign_conventions():
    # Betaflight motors: 1 rear-right, 2 front-right, 3 rear-left, 4 front-left
    front, left = np.array([0, 1, 0, 1], bool), np.array([0, 0, 1, 1], bool)
    np.testing.assert_array_equal(POSITIVE["pitch"], front)
    np.testing.assert_array_equal(POSITIVE["roll"], left)
    w = np.array([1.0, 2.0, 3.0, 4.0])
    assert w @ SIGNS["pitch"] == (2 + 4) - (1 + 3) and w @ SIGNS["roll"] == (3 + 4) - (1 + 2)


def test_a_frame_symmetric_in_pitch_and_roll_has_the_same_sets(tmp_path):
    p = _file(tmp_path, "\n[roll]\nI_xx = 0.0009\nL0 = 0.0\nL1 = 1.0e-4\nL2 = 1.1e-4\n")
    pitch, roll = load_model(p), load_model(p, axis="roll")
    a, b = (sample(m, 0.1, 300, seed=4) for m in (pitch, roll))
    np.testing.assert_allclose(b.theta, a.theta, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(b.q, a.q, rtol=1e-12, atol=1e-12)
    lr, lp = roll.lumped(), pitch.lumped()
    assert (lr.u_lo, lr.u_hi, lr.tau) == (lp.u_lo, lp.u_hi, lp.tau)


def test_the_roll_table_may_have_its_own_lags_and_round_trips(tmp_path):
    p = _file(tmp_path, "\n[roll]\nI_xx = 0.0006\nL0 = 0.0\nL1 = 8.0e-5\nL2 = 8.0e-5\n"
              "tau_s = [0.02, 0.02, 0.025, 0.025]\n")
    roll = load_model(p, axis="roll")
    assert roll.tau_s == (0.02, 0.02, 0.025, 0.025)
    back = tmp_path / "roll.toml"
    back.write_text(roll.to_toml())
    again = load_model(back)
    assert again == roll and again.axis == "roll"


@pytest.mark.parametrize("roll,needle", [
    ("", "no [roll] table"),
    ("\n[roll]\nI_xx = 0.0006\nL0 = 0.0\nL1 = 8e-5\n", "[roll] is missing L2"),
    ("\n[roll]\nI_xx = 0.0006\nL0 = 0.0\nL1 = 8e-5\nL2 = 8e-5\nM3 = 1\n", "unknown key(s) 'M3'"),
    ("\n[roll]\nI_xx = -1.0\nL0 = 0.0\nL1 = 8e-5\nL2 = 8e-5\n", "I_yy"),
])
def test_a_bad_roll_axis_is_refused(tmp_path, roll, needle):
    p = _file(tmp_path, roll)
    with pytest.raises(ModelError, match=needle.replace("[", r"\[").replace("(", r"\(")
                       .replace(")", r"\)")):
        load_model(p, axis="roll")


def test_a_malformed_roll_table_is_refused_with_the_pitch_model(tmp_path):
    p = _file(tmp_path, "\n[roll]\nI_xx = 0.0006\nL0 = 0.0\n")
    with pytest.raises(ModelError, match="missing L1, L2"):
        load_model(p)


def test_the_thesis_configurations_have_no_roll_axis():
    with pytest.raises(ModelError, match="built-in thesis configurations have no roll data"):
        load_model("neutral", axis="roll")
    with pytest.raises(ModelError, match="axis = 'yaw' is invalid"):
        load_model("neutral", axis="yaw")


DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "betaflight"


@pytest.mark.skipif(not (DATA / "LOG00016.BFL").exists(),
                    reason=f"real Betaflight logs not found in {DATA}")
def test_the_roll_sign_on_the_real_flight():
    # the roll acceleration of the logged p = gyroADC[0] follows Up = w3 + w4 - w1 - w2 (left
    # minus right) as the pitch acceleration of q = -gyroADC[1] follows Uq: both correlations
    # positive and alike (measured 0.105 and 0.104; the raw derivative is noisy). A wrong sign
    # or motor order would make the roll one negative or near zero.
    from scipy.signal import savgol_filter

    from sysid.logs import read_log

    log = read_log(DATA / "LOG00016.BFL")
    dt = float(np.median(np.diff(log.t)))

    def corr(rate, axis):
        acc = savgol_filter(rate, 21, 2, deriv=1, delta=dt)
        return float(np.corrcoef(acc, log.w @ SIGNS[axis])[0, 1])

    roll, pitch = corr(log.p, "roll"), corr(log.q, "pitch")
    assert roll > 0.05 and pitch > 0.05 and 0.5 < roll / pitch < 2.0


def test_the_commands_take_the_roll_axis(tmp_path, capsys):
    # a constant roll-up input without lags: phi = u_hi T^2 / 2 exactly (exact scheme)
    import json

    from verification.cli import main

    p = _file(tmp_path, "\n[roll]\nI_xx = 0.0006\nL0 = 0.0\nL1 = 8.0e-5\nL2 = 9.0e-5\n")
    base = ["simulate", "--model", str(p), "--actuator", "none", "--input", "up", "--T", "0.1",
            "--json"]
    assert main(base + ["--axis", "roll"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["theta_deg"] == pytest.approx(np.degrees(0.5 * 8.0e-5 * 3800.0 / 0.0006 * 0.01),
                                             rel=1e-9)
    assert main(base) == 0                       # the pitch axis of the same file differs
    assert json.loads(capsys.readouterr().out)["theta_deg"] != pytest.approx(out["theta_deg"])
    for argv in (["frs", "--model", "neutral", "--axis", "roll"],
                 ["frs", "--model", str(_file(tmp_path, "", "p.toml")), "--axis", "roll"]):
        assert main(argv) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and ("no roll data" in err[0] or "no [roll] table" in err[0])


@pytest.mark.skipif(not (DATA / "LOG00016.BFL").exists(),
                    reason=f"real Betaflight logs not found in {DATA}")
def test_the_roll_stick_is_read_with_the_sign_of_p():
    # rcCommand[0] / 500: full deflection is +-1, and the roll rate follows it (measured 0.927,
    # as the pitch rate follows the pitch stick with 0.925)
    from sysid.logs import read_log

    log = read_log(DATA / "LOG00016.BFL")
    assert log.roll_stick.min() >= -1.0 and log.roll_stick.max() <= 1.0
    assert np.corrcoef(log.p, log.roll_stick)[0, 1] > 0.8
    assert np.corrcoef(log.q, log.stick)[0, 1] > 0.8


def test_a_csv_log_may_hold_the_roll_stick(tmp_path):
    from sysid.logs import read_log

    t = np.arange(50) * 0.002
    rows = ["time,q,p,w1,w2,w3,w4,roll_stick"]
    rows += [f"{x:.3f},0,{10 * np.sin(x):.4f},1000,1000,1000,1000,{np.sin(x):.4f}" for x in t]
    path = tmp_path / "roll.csv"
    path.write_text("\n".join(rows) + "\n")
    log = read_log(path)
    np.testing.assert_allclose(log.roll_stick, np.round(np.sin(t), 4))
    assert log.stick is None
