"""Log readers, bad logs (status 2, no output) and the real Betaflight log."""

from pathlib import Path

import numpy as np
import pytest

from reach.synthetic_log import SynthConfig, write_synth
from sysid.logs import LogError, read_blackbox, read_csv, read_log
from sysid.models import load_model
from sysid.preprocess import gyro_bias, hold_means, resample
from verification.cli import main

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data"
REAL = DATA / "betaflight" / "LOG00010.BFL"
needs_real = pytest.mark.skipif(not REAL.exists(),
                                reason=f"real Betaflight log not found at {REAL} "
                                "(../shared/data beside the repository)")


@pytest.fixture(scope="module")
def good_csv(tmp_path_factory):
    p = tmp_path_factory.mktemp("logs") / "good.csv"
    write_synth(p, load_model("neutral", "default"), 1, SynthConfig(duration_s=8.0))
    return p


def test_csv_reader_units(good_csv):
    log = read_csv(good_csv)
    raw = np.loadtxt(good_csv, delimiter=",", comments="#", skiprows=3)
    assert log.throttle == pytest.approx(raw[:, 10]) and log.acc is None   # on a stand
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
    # a staircase held from sample to sample: the mean over [0.25, 0.5) of 1 (until 0.3) and
    # then 3 is (0.05 * 1 + 0.2 * 3) / 0.25, by hand
    m = hold_means(np.array([0.0, 0.3, 1.0]), np.array([[1.0], [3.0], [9.0]]),
                   np.array([0.0, 0.25, 0.5]))
    assert m[:, 0] == pytest.approx([1.0, (0.05 + 0.6) / 0.25, 9.0])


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
def test_ground_run_up_is_refused(tmp_path, capsys):
    """LOG00010 is a ground run-up: status 2, one line saying there was no flight, no files."""
    model_file, rep = tmp_path / "real.toml", tmp_path / "rep"
    assert main(["sysid", "fit", str(REAL), "--model-out", str(model_file), "--report",
                 str(rep)]) == 2
    err = capsys.readouterr().err
    assert "no flight" in err and len(err.strip().splitlines()) == 1, err
    assert not model_file.exists() and not rep.exists()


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


def test_debug_rpm_blackbox_fit_states_rotor_source(tmp_path, capsys):
    """A synthetic flight written as a Betaflight 4.3 blackbox with the rotor speeds only in
    debug[0..3] (DSHOT_RPM_TELEMETRY): the fit uses them (M1 as simulated) and the summary and
    report say where the rotor speeds came from; in a non-RPM debug mode the same fields are
    ignored, the motor commands proxy the speeds, and the summary says why."""
    import json

    from reach.synthetic_log import synthesize
    from sysid.blackbox_writer import encode_blackbox
    from sysid.identify import fit_log
    from sysid.report import report_markdown

    model = load_model("neutral", "default")
    syn = synthesize(model, 2, SynthConfig(duration_s=12.0))
    n = syn.t.shape[0]
    fields = {"loopIteration": np.arange(n), "time": np.round(syn.t * 1e6).astype(int),
              "gyroADC[0]": np.zeros(n, int), "gyroADC[1]": np.round(-syn.q_deg_s[:, 0]),
              "gyroADC[2]": np.zeros(n, int)}
    for i in range(4):
        fields[f"motor[{i}]"] = np.round(syn.cmd[:, 0, i])
    for i in range(4):
        fields[f"debug[{i}]"] = np.round(syn.w[:, 0, i])

    def write(mode):
        head = {"Firmware revision": "Betaflight 4.3.1 (8d4f005e9) STM32F7X2",
                "debug_mode": str(mode), "motorOutput": "200,2100"}
        p = tmp_path / f"mode{mode}.bfl"
        p.write_bytes(encode_blackbox(fields, {"flightModeFlags": np.ones(n, int)}, head))
        return p

    _, rep = fit_log(write(45), I_yy=model.I_yy)
    s = rep.summary
    assert s["input"] == "rpm" and "DSHOT_RPM_TELEMETRY" in s["log"]["rotor_source"]
    # the simulated rotor speeds, rounded to integers as logged: M1 within 5%
    assert s["coefficients"]["M1"] == pytest.approx(model.M1, rel=0.05)
    assert "Rotor speeds: debug[0..3] fields, debug mode 45 (DSHOT_RPM_TELEMETRY)" in \
        report_markdown(rep)
    assert main(["sysid", "fit", str(write(3)), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["input"] == "motor" and out["log"]["rotor_source"].startswith("none")
    assert "debug mode 3 (GYRO_FILTERED), not rotor speeds" in out["log"]["notes"][0]


@needs_real
def test_a_log_cut_mid_flight_is_read_up_to_the_cut_and_says_so(tmp_path):
    """Decoding stops at the cut frame: the frames before it are used, a warning and
    ``meta['frames']['stopped_at']`` say so, and the kept time span ends before the full
    log's (a cut at 60 % of the bytes)."""
    from sysid.logs import TruncatedLogWarning

    data = REAL.read_bytes()
    p = tmp_path / "cut.bfl"
    p.write_bytes(data[: int(0.6 * len(data))])
    full = read_blackbox(REAL)
    with pytest.warns(TruncatedLogWarning, match="decoding stopped after"):
        cut = read_blackbox(p)
    assert "stopped_at" in cut.meta["frames"] and "stopped_at" not in full.meta["frames"]
    n = cut.t.size
    assert 0.3 * full.t.size < n < 0.7 * full.t.size
    assert np.array_equal(cut.q[: n - 1], full.q[: n - 1])       # the same frames, in order


def test_cli_prints_held_warnings_as_one_line_each_only_after_success(tmp_path, capsys):
    """A model whose hover leaves a moment warns (UntrimmedHoverWarning): one line after a
    successful command; a refused command prints only its error line."""
    text = (Path(__file__).parents[1] / "sysid/data/configs/neutral.toml").read_text()
    bad = tmp_path / "untrimmed.toml"
    bad.write_text(text.replace("M0 = 0.001716", "M0 = 0.0171", 1))
    assert main(["simulate", "--model", str(bad), "--input", "up", "--T", "0.02"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "warning:" in err[0] and "equilibrium" in err[0], err
    assert main(["simulate", "--model", str(bad), "--input", "up", "--T", "-1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error:" in err[0], err
