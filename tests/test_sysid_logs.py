"""Log readers, bad logs (status 2, no output) and the real Betaflight log."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

from sysid.logs import LogError, read_blackbox, read_csv, read_log
from sysid.models import load_model
from sysid.preprocess import excitation_segments, gyro_bias, resample, train_validation_split
from verification.cli import main
from verification.synthlog import SynthConfig, write_synth_csv

DATA = Path(__file__).resolve().parents[2] / "shared" / "data"
REAL = DATA / "betaflight" / "LOG00010.BFL"
needs_real = pytest.mark.skipif(not REAL.exists(),
                                reason=f"real Betaflight log not found at {REAL} "
                                "(../shared/data beside the repository)")


@pytest.fixture(scope="module")
def good_csv(tmp_path_factory):
    p = tmp_path_factory.mktemp("logs") / "good.csv"
    write_synth_csv(p, load_model("neutral", "default"), 1, SynthConfig(duration_s=8.0))
    return p


def test_csv_reader_units(good_csv):
    log = read_csv(good_csv)
    raw = np.loadtxt(good_csv, delimiter=",", comments="#", skiprows=3)
    assert log.n == raw.shape[0] and log.cmd is not None and log.input == "rpm"
    assert log.q == pytest.approx(np.radians(raw[:, 1]))
    assert log.w[:, 3] == pytest.approx(raw[:, 5])
    assert log.rate_hz == pytest.approx(1000.0)


def _variants(good: Path, tmp: Path) -> dict[str, tuple[Path, str]]:
    lines = good.read_text().splitlines()
    head, body = lines[:3], lines[3:]
    out = {}
    p = tmp / "truncated.csv"
    p.write_text("\n".join(head + body[:2000]) + "\n" + body[2000][:15])
    out["truncated"] = (p, "truncated")
    p = tmp / "nogyro.csv"
    cols = head[2].split(",")
    keep = [i for i, c in enumerate(cols) if c != "q"]
    p.write_text("\n".join(head[:2] + [",".join(np.array(ln.split(","))[keep])
                                       for ln in [head[2], *body]]) + "\n")
    out["missing gyro"] = (p, "missing column(s) q")
    p = tmp / "backwards.csv"
    b = list(body)
    b[3000], b[3001] = b[3001], b[3000]
    p.write_text("\n".join(head + b) + "\n")
    out["time backwards"] = (p, "not strictly increasing")
    p = tmp / "nan.csv"
    b = list(body)
    f = b[4000].split(",")
    f[1] = "nan"
    b[4000] = ",".join(f)
    p.write_text("\n".join(head + b) + "\n")
    out["nan"] = (p, "NaN")
    return out


@pytest.mark.parametrize("case", ["truncated", "missing gyro", "time backwards", "nan"])
def test_bad_csv_status2_no_output(case, good_csv, tmp_path, capsys):
    path, needle = _variants(good_csv, tmp_path)[case]
    model_out, rep = tmp_path / "out" / "m.toml", tmp_path / "out" / "rep"
    code = main(["sysid", "fit", str(path), "--model-out", str(model_out), "--report", str(rep)])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and len(err.strip().splitlines()) == 1, err
    assert not model_out.exists() and not rep.exists()
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())
    with pytest.raises(LogError):
        read_log(path)


@pytest.mark.parametrize("sub", ["actuator", "stepwise"])
def test_bad_log_other_commands(sub, good_csv, tmp_path, capsys):
    path, _ = _variants(good_csv, tmp_path)["nan"]
    assert main(["sysid", sub, str(path)]) == 2
    assert "NaN" in capsys.readouterr().err


def test_bad_arguments(good_csv, tmp_path, capsys):
    assert main(["sysid", "fit", str(tmp_path / "missing.csv")]) == 2
    assert "does not exist" in capsys.readouterr().err
    odd = tmp_path / "log.dat"
    odd.write_text("x")
    assert main(["sysid", "fit", str(odd)]) == 2
    assert "--format" in capsys.readouterr().err
    garbage = tmp_path / "garbage.bfl"
    garbage.write_bytes(bytes(range(256)) * 4)
    assert main(["sysid", "fit", str(garbage)]) == 2
    assert len(capsys.readouterr().err.strip().splitlines()) == 1


def test_preprocess_helpers():
    tu, xu = resample(np.array([0.0, 0.3, 1.0]), np.array([0.0, 3.0, 10.0]), 10.0)
    assert tu.shape == (11,) and xu == pytest.approx(10 * tu)
    t = np.arange(1000) * 0.002
    assert gyro_bias(t, np.full(1000, 0.1), (0, 0.25)) == pytest.approx(0.1)
    m = np.zeros(1000)
    m[200], m[700] = 1.0, -0.8
    segs = excitation_segments(t, m, 0.5, 0.1, 0.1)
    assert segs == [(150, 251), (650, 751)]
    tr, va = train_validation_split(segs, 0.3)
    assert tr == [(150, 251)] and va == [(650, 751)]


@needs_real
def test_real_log_parses():
    log = read_blackbox(REAL)
    assert log.input == "motor" and log.cmd is None      # no eRPM telemetry in this log
    assert log.n == 5431 and 5.5 < log.duration_s < 5.7
    assert 950 < log.rate_hz < 1010
    assert "Betaflight 3.4.0" in log.meta["firmware"]
    with pytest.raises(LogError, match="eRPM"):
        read_blackbox(REAL, input="rpm")
    with pytest.raises(LogError, match="out of range"):
        read_blackbox(REAL, log_index=2)


@needs_real
def test_real_log_fit_end_to_end(tmp_path, capsys):
    model_file = tmp_path / "real.toml"
    rep = tmp_path / "rep"
    assert main(["sysid", "fit", str(REAL), "--model-out", str(model_file), "--report",
                 str(rep), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["input"] == "motor" and "motor-command" in d["units"]["M1"]
    assert d["segments"] >= 1 and d["n_samples"] > 50
    for k in ("r2", "r2_adj", "nrmse"):
        assert math.isfinite(d[k]) and d[k] <= 1
    m = load_model(model_file, None)
    assert m.M1 == d["coefficients"]["M1"] and m.covariance is not None
    capsys.readouterr()
    for cmd in (["frs", "--n-traj", "200"], ["brs", "--n-traj", "50"],
                ["recover", "--theta", "10", "--q", "0"]):
        assert main([cmd[0], "--model", str(model_file), *cmd[1:], "--json"]) == 0
        assert json.loads(capsys.readouterr().out)
    assert (rep / "report.md").exists()


@needs_real
def test_truncated_blackbox(tmp_path, capsys):
    data = REAL.read_bytes()
    for n, name in ((1500, "header.bfl"), (len(data) // 3 + 7, "half.bfl")):
        p = tmp_path / name
        p.write_bytes(data[:n])
        code = main(["sysid", "fit", str(p), "--model-out", str(tmp_path / f"{name}.toml")])
        err = capsys.readouterr().err
        # orangebox fails on the frame cut in the middle: reported, nothing written
        assert code == 2 and "truncated" in err and len(err.strip().splitlines()) == 1, err
        assert not (tmp_path / f"{name}.toml").exists()
