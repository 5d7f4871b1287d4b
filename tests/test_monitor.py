"""`sfe monitor` (verification.monitor): a synthetic flight with its attitude logged, against
the model that flew it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from reach.synthetic_log import ManoeuvreConfig, fly_manoeuvres, write_synth
from sysid.logs import FlightLog
from sysid.models import load_model
from verification.monitor import MonitorConfig, attitude, monitor_log

TRUE = load_model("neutral")


@pytest.fixture(scope="module")
def monitored():
    syn = fly_manoeuvres(TRUE, 2, ManoeuvreConfig(n=2, settle_s=1.5))
    log = FlightLog(t=syn.t, q=np.radians(syn.q_deg_s[:, 0]), w=syn.w[:, 0], cmd=syn.cmd[:, 0],
                    stick=syn.stick[:, 0], theta=syn.theta[:, 0], source="syn")
    return log, monitor_log(log, TRUE, MonitorConfig(n_traj=200))


def test_the_flight_leaves_the_envelope_in_its_flips_and_nowhere_else(monitored):
    log, mon = monitored
    s = mon.summary
    assert s["attitude"] == "logged attitude" and s["n_manoeuvres"] == 2
    # on the stand and in the settled flight the state is at hover: inside, t* near 0
    calm = log.t < 0.9
    assert mon.in_sfe[calm].all() and mon.t_star[calm].max() < 0.02
    # each full-stick flip leaves FRS(0.1 s) from hover, and the excursions add up
    assert s["n_excursions"] >= 2 and s["outside_frs_s"] > 0
    total = sum(e["duration_s"] for e in s["excursions"])
    assert total == pytest.approx(s["time_outside_s"], abs=2e-3 * s["n_excursions"])
    for e in s["excursions"]:
        assert any(t0 - 0.05 <= e["start_s"] <= t0 + 1.5 for t0 in mon.manoeuvres)


def test_integrated_attitude_resets_to_level_and_reports_its_drift():
    t = np.arange(2001) * 0.001
    q = np.full(t.size, np.radians(10.0))               # 10 deg/s of uncorrected rate
    log = FlightLog(t=t, q=q, w=np.full((t.size, 4), 1000.0))
    theta, source, drift = attitude(log, np.array([1.0]), bias=0.0)
    assert "integrated gyro" in source
    assert np.degrees(theta[999]) == pytest.approx(10.0 * 0.999, rel=1e-6)
    assert theta[1000] == 0.0 and np.degrees(drift[0]) == pytest.approx(10.0 * 0.999, rel=1e-6)


def test_cli_monitor(tmp_path, capsys):
    from verification.cli import main

    log = write_synth(tmp_path / "flips.csv", TRUE, 2, ManoeuvreConfig(n=2, settle_s=1.5))
    assert main(["monitor", str(log), "--model", "neutral", "--n-traj", "100", "--json",
                 "--out", str(tmp_path / "mon")]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["T_back_s"] == 0.3 and (tmp_path / "mon" / "timeline.png").exists()
    for bad in (["--T-back", "-1"], ["--T-forward", "0"]):
        assert main(["monitor", str(log), "--model", "neutral", *bad]) == 2
        assert len(capsys.readouterr().err.strip().splitlines()) == 1
