"""Identification from whole flights: phases, corrupt frames, lag without speed channels, and
the real logs."""

import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from reach.synthetic_log import SynthConfig, synthesize
from sysid.identify import fit_log
from sysid.models import load_model
from verification.cli import main

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "betaflight"
needs_real = pytest.mark.skipif(not (DATA / "LOG00016.BFL").exists(), reason=f"real Betaflight "
                                f"logs not found in {DATA} (../shared/data beside the repository)")
MODEL = load_model("neutral", "default")


def _bfl(tmp_path, name, model, cfg, **kw):
    p = tmp_path / name
    p.write_bytes(synthesize(model, 5, cfg).blackbox_bytes(0, **kw))
    return p


def test_phases_and_corrupt_frames_do_not_move_the_fit(tmp_path):
    """The same flight with a ground phase, a take-off ramp, a landing impact and 1% corrupt
    frames gives the clean log's coefficients within 3 (Newey-West) std."""
    clean = _bfl(tmp_path, "clean.bfl", MODEL, SynthConfig(duration_s=20.0, dt=0.002))
    dirty = _bfl(tmp_path, "dirty.bfl", MODEL,
                 SynthConfig(duration_s=20.0, dt=0.002, ground="idle", ground_s=3.0,
                             landing_s=1.0), corrupt_frac=0.01)
    _, rc = fit_log(clean, MODEL.I_yy)
    _, rd = fit_log(dirty, MODEL.I_yy)
    frames = rd.summary["log"]["frames"]
    assert sum(frames["dropped"].values()) == frames["decoded"] - frames["kept"] > 0
    assert rd.summary["samples"]["by_label"]["ground"] > 0
    assert rd.summary["samples"]["by_label"]["landing"] > 0
    for k in ("M0", "M1", "M2"):
        d = rd.summary["coefficients"][k] - rc.summary["coefficients"][k]
        sd = np.hypot(rd.summary["std_hac"][k], rc.summary["std_hac"][k])
        assert abs(d) < 3 * sd, (k, d, sd)


def test_landing_is_excluded_not_fitted(tmp_path):
    """Every sample the fit uses lies in the simulated flight, none on the ground or in the
    landing (the truth is known for the synthetic log)."""
    # 17 s: the flight holds a block of throttle pulses (12-16 s), the accelerometer's evidence
    # of flight
    cfg = SynthConfig(duration_s=17.0, dt=0.002, ground="idle", ground_s=2.0, landing_s=1.0)
    syn = synthesize(MODEL, 7, cfg)
    p = tmp_path / "l.bfl"
    p.write_bytes(syn.blackbox_bytes(0))
    _, rep = fit_log(p, MODEL.I_yy)
    used = np.zeros(rep.prep.t.size, bool)
    for a, b in rep.prep.segments:
        used[a:b] = True
    air = np.interp(rep.prep.t, syn.t, syn.airborne.astype(float)) == 1.0
    assert used.sum() > 2000 and not (used & ~air).any()


def test_lag_without_speed_channels_inside_interval(tmp_path):
    """A synthetic log with rotor lag 0.03 s and only motor commands: tau from the gyro, with
    0.03 s inside its 95% profile-likelihood interval."""
    model = replace(MODEL, tau_s=(0.03,) * 4, actuator="custom")
    # logged at 1 kHz and fitted at 500 Hz: the commands' hold between log samples matters
    p = _bfl(tmp_path, "lag.bfl", model, SynthConfig(duration_s=20.0, ground="idle",
                                                     landing_s=1.0), speeds=False)
    # the synthetic truth is linear in the commands (the default for motor commands is the
    # rotor-thrust structure, which real motors follow)
    m, rep = fit_log(p, MODEL.I_yy, structure="linear")
    lo, hi = rep.lag.interval_s
    assert rep.log.input == "motor" and lo < 0.03 < hi and hi - lo < 0.01
    assert m.tau_s == pytest.approx((rep.lag.tau_s,) * 4)
    assert rep.summary["coefficients"]["M1"] == pytest.approx(MODEL.M1, rel=0.03)


def test_per_unit_model_gives_the_same_sets(tmp_path, capsys):
    """Reachable sets depend on M / I_yy only: the per-unit model's FRS equals the FRS of the
    model fitted with the inertia."""
    p = _bfl(tmp_path, "u.bfl", MODEL, SynthConfig(duration_s=10.0, dt=0.002))
    areas = []
    for tag, inertia in (("unit", []), ("given", ["--inertia", "0.000916"])):
        f = tmp_path / f"{tag}.toml"
        assert main(["sysid", "fit", str(p), "--model-out", str(f), *inertia, "--json"]) == 0
        capsys.readouterr()
        assert main(["frs", "--model", str(f), "--n-traj", "200", "--json"]) == 0
        areas.append(json.loads(capsys.readouterr().out)["area_rad2_s"])
    assert areas[0] == pytest.approx(areas[1], rel=1e-9)
    # and the two files differ as they must: the moments scale with the inertia given
    unit, given = load_model(tmp_path / "unit.toml"), load_model(tmp_path / "given.toml")
    assert (unit.I_yy, given.I_yy) == (1.0, 0.000916)
    for k in ("M0", "M1", "M2"):
        assert getattr(given, k) == pytest.approx(0.000916 * getattr(unit, k), rel=1e-9)


@needs_real
@pytest.mark.slow
def test_real_freestyle_flight(tmp_path, capsys):
    """LOG00016: >= 10,000 samples at 500 Hz, spread over the airborne flight, an identified lag
    with a closed interval, and a model file that runs in sfe frs."""
    model_file, rep = tmp_path / "m.toml", tmp_path / "rep"
    assert main(["sysid", "fit", str(DATA / "LOG00016.BFL"), "--model-out", str(model_file),
                 "--report", str(rep), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["samples"]["used"] >= 10_000 and d["samples"]["rate_hz"] == 500
    (a, b), = d["flights_s"]
    starts = np.array([s for s, _ in d["segment_times_s"]])
    # used samples in every fifth of the flight, not bunched at one end
    assert all(((starts >= a + i * (b - a) / 5) & (starts < a + (i + 1) * (b - a) / 5)).any()
               for i in range(5))
    assert not d["lag"]["open_low"] and not d["lag"]["open_high"]
    assert (rep / "timeline.png").exists()
    assert main(["frs", "--model", str(model_file), "--T", "0.1", "--json"]) == 0
    capsys.readouterr()
    # judged by the flight: the model's sets contain every flown full-stick manoeuvre from its
    # measured initial state
    assert main(["validate", str(DATA / "LOG00016.BFL"), "--model", str(model_file),
                 "--json"]) == 0
    v = json.loads(capsys.readouterr().out)
    assert v["n_manoeuvres"] == 10 and v["predictions"]["initial"]["containment"] == 1.0
