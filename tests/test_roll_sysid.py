"""Roll identification and validation: a roll flight is the pitch flight mirrored onto the roll
axis by hand (roll rate in ``p``, roll stick, left and right motors in place of front and aft),
so the roll fit must give the pitch fit's coefficients and the pitch validation's numbers."""

from __future__ import annotations

import numpy as np
import pytest

from reach.synthetic_log import ManoeuvreConfig, fly_manoeuvres
from sysid.axes import SIGNS
from sysid.errors import LogError
from sysid.export import with_roll_table
from sysid.identify import fit_log
from sysid.logs import FlightLog
from sysid.models import load_model
from verification.validation import ValidationConfig, validate_log

TRUE = load_model("neutral")


@pytest.fixture(scope="module")
def flights():
    syn = fly_manoeuvres(TRUE, 3, ManoeuvreConfig(n=4, settle_s=1.5, free_s=10.0))
    q, w, cmd = np.radians(syn.q_deg_s[:, 0]), syn.w[:, 0], syn.cmd[:, 0]
    pitch = FlightLog(t=syn.t, q=q, w=w, cmd=cmd, stick=syn.stick[:, 0], source="pitch")
    # motors 1 rear-right, 2 front-right, 3 rear-left, 4 front-left: the front rotors of the
    # pitch flight become the left ones; the pitch rate and stick of the roll flight are quiet
    left = [0, 2, 1, 3]
    roll = FlightLog(t=syn.t, q=0.01 * np.sin(syn.t), p=q, w=w[:, left], cmd=cmd[:, left],
                     roll_stick=syn.stick[:, 0], source="roll")
    assert np.allclose(roll.w @ SIGNS["roll"], pitch.uq)
    return pitch, roll


@pytest.fixture(scope="module")
def fits(flights):
    pitch, roll = flights
    kw = {"I_yy": TRUE.I_yy, "structure": "linear"}
    return fit_log(pitch, **kw), fit_log(roll, axis="roll", **kw)


def test_roll_fit_is_the_mirrored_pitch_fit(flights, fits):
    (mp, rp), (mr, rr) = fits
    assert mr.axis == "roll" and rr.summary["axis"] == "roll"
    for k, v in rp.summary["coefficients"].items():
        assert rr.summary["coefficients"][k] == pytest.approx(v, rel=1e-9)
    # the model in the physical motor order: the same moment of the same rotor state
    assert np.allclose(mr.moment(flights[1].w), mp.moment(flights[0].w), rtol=1e-9)
    assert mr.hover_eRPM == tuple(mp.hover_eRPM[i] for i in (0, 2, 1, 3))
    assert mr.u_hi == pytest.approx(mp.u_hi) and mr.u_lo == pytest.approx(mp.u_lo)
    # and it is the model that flew (the rate loop's bias is small on this quiet flight)
    assert mr.M1 == pytest.approx(TRUE.M1, rel=0.1)


def test_roll_validation_is_the_mirrored_pitch_validation(flights, fits):
    (mp, _), (mr, _) = fits
    cfg = ValidationConfig(n_traj=200)
    dp, vp = validate_log(flights[0], mp, config=cfg)
    dr, vr = validate_log(flights[1], mr, config=cfg)
    assert len(dr.manoeuvres) == len(dp.manoeuvres) >= 3
    for name in ("hover", "initial"):
        assert vr.summary["predictions"][name]["containment"] == \
            vp.summary["predictions"][name]["containment"]
    assert vr.summary["predictions"]["initial"]["containment"] == 1.0


def test_roll_table_round_trips_through_the_pitch_file(tmp_path, fits):
    (mp, _), (mr, _) = fits
    path = tmp_path / "m.toml"
    path.write_text(with_roll_table(mp.to_toml(), mr))
    path.write_text(with_roll_table(path.read_text(), mr))         # replaced, not repeated
    assert path.read_text().count("[roll]") == 1
    back = load_model(path, axis="roll")
    assert back.M0 == mr.M0 and back.M1 == mr.M1 and back.tau_s == mr.tau_s
    assert back.hover_eRPM == mr.hover_eRPM and back.covariance == mr.covariance
    assert load_model(path).M1 == mp.M1


def test_a_log_without_a_roll_rate_has_no_roll_axis(flights):
    with pytest.raises(LogError, match="no roll rate"):
        fit_log(flights[0], axis="roll")


def test_cli_roll_errors_are_one_line(tmp_path, capsys):
    from verification.cli import main

    log = tmp_path / "pitch.csv"
    assert main(["sysid", "synth", "--model", "neutral", "--duration", "6", "--out", str(log),
                 "--quiet"]) == 0
    for args in (["--axis", "roll"], ["--axis", "yaw"],
                 ["--axis", "roll", "--model-out", str(tmp_path / "none.toml")]):
        capsys.readouterr()
        assert main(["sysid", "fit", str(log), *args]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and ("roll" in err[0] or "yaw" in err[0]), err
