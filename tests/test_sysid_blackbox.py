"""Blackbox reader against logs with known content: eRPM fields, the 32-bit throttle wrap,
corrupt frames, multi-log files, special files, and a fuzz pass over the real logs."""

import logging
import os
from pathlib import Path

import numpy as np
import pytest

from sysid.blackbox_writer import encode_blackbox
from sysid.errors import LogError
from sysid.logs import read_blackbox, read_log

DATA = Path(__file__).resolve().parents[1] / ".." / "shared" / "data" / "betaflight"
REAL = [DATA / "LOG00010.BFL", DATA / "LOG00016.BFL"]
needs_real = pytest.mark.skipif(not REAL[0].exists(), reason=f"real Betaflight logs not found "
                                f"in {DATA} (../shared/data beside the repository)")
N = 300


def _fields(n=N, rng=None):
    rng = rng or np.random.default_rng(0)
    k = np.arange(n)
    f = {"loopIteration": k, "time": 1_000_000 + 1000 * k,
         "gyroADC[0]": rng.integers(-500, 500, n), "gyroADC[1]": rng.integers(-900, 900, n),
         "gyroADC[2]": rng.integers(-300, 300, n),
         "rcCommand[3]": rng.integers(1070, 2000, n)}     # at or above minthrottle
    for i in range(4):
        f[f"motor[{i}]"] = rng.integers(140, 2047, n)
    for i in range(4):
        f[f"eRPM[{i}]"] = rng.integers(0, 40000, n)
    for i in range(3):
        f[f"accSmooth[{i}]"] = rng.integers(-8000, 8000, n)
    return f


HEAD = {"motorOutput": "138,2047", "acc_1G": "2048", "Firmware revision": "test"}


def _write(path, fields, slow=None):
    path.write_bytes(encode_blackbox(fields, slow or {"flightModeFlags": (np.arange(N) > 99)
                                                      .astype(int)}, HEAD))
    return path


def test_erpm_fields_read_as_rotor_speeds(tmp_path):
    f = _fields()
    log = read_blackbox(_write(tmp_path / "erpm.bfl", f))
    assert log.input == "rpm"      # chosen because the eRPM fields exist
    assert log.w == pytest.approx(np.column_stack([f[f"eRPM[{i}]"] for i in range(4)]))
    assert log.cmd == pytest.approx(np.column_stack([f[f"motor[{i}]"] for i in range(4)]))
    assert log.t == pytest.approx((f["time"] - f["time"][0]) * 1e-6)
    assert log.q == pytest.approx(-np.radians(f["gyroADC[1]"]))
    assert log.throttle == pytest.approx((f["rcCommand[3]"] - 1000) / 1000)
    assert log.acc == pytest.approx(np.column_stack([f[f"accSmooth[{i}]"] for i in range(3)])
                                    / 2048)
    assert log.armed.tolist() == (np.arange(N) > 99).tolist()
    motor = read_blackbox(tmp_path / "erpm.bfl", input="motor")
    assert motor.input == "motor" and motor.cmd is None and motor.w == pytest.approx(log.cmd)


def test_betaflight_4_field_set(tmp_path):
    """A 4.x field set (setpoint, axisF, debug beside the usual fields, no accelerometer, no
    throttle) reads the same gyro and rotor fields; absent channels are None."""
    rng = np.random.default_rng(3)
    f = _fields(rng=rng)
    for k in ("rcCommand[3]", "accSmooth[0]", "accSmooth[1]", "accSmooth[2]"):
        del f[k]
    for i in range(4):
        f[f"setpoint[{i}]"] = rng.integers(-500, 500, N)
        f[f"debug[{i}]"] = rng.integers(-2000, 2000, N)
    for i in range(3):
        f[f"axisF[{i}]"] = rng.integers(-100, 100, N)
    log = read_blackbox(_write(tmp_path / "bf4.bfl", f))
    assert log.input == "rpm" and log.throttle is None and log.acc is None
    assert log.w[:, 3] == pytest.approx(f["eRPM[3]"])
    assert log.r == pytest.approx(-np.radians(f["gyroADC[2]"]))


def test_throttle_wrap_is_corrected_not_dropped(tmp_path):
    """A throttle below minthrottle is stored as a negative difference in an unsigned field;
    orangebox decodes it as 2^32 + x. The reader gives x back and keeps the frame."""
    from orangebox import Parser

    f = _fields()
    f["rcCommand[3]"][::4] = 999                   # below minthrottle 1070
    p = _write(tmp_path / "wrap.bfl", f)
    logging.getLogger("orangebox").setLevel(logging.CRITICAL)
    raw = Parser.load(str(p))
    j = raw.field_names.index("rcCommand[3]")
    decoded = [fr.data[j] for fr in raw.frames()]
    assert decoded[0] == 2 ** 32 + 999             # the decoder's wrap, independently seen
    log = read_blackbox(p)
    assert log.n == N and log.meta["frames"]["wrap_corrected"] == {"rcCommand[3]": N // 4}
    assert log.throttle[::4] == pytest.approx(0.0)   # 999 is below 1000: idle


def test_corrupt_frames_dropped_and_counted(tmp_path):
    f = _fields()
    f["gyroADC[1]"][[10, 20]] = 30000              # beyond any gyro range
    f["motor[2]"][30] = 60000
    f["time"][40] = f["time"][39] - 5000           # time going backwards
    log = read_blackbox(_write(tmp_path / "bad.bfl", f))
    d = log.meta["frames"]["dropped"]
    assert d == {"gyroADC[1] out of [-4000, 4000]": 2, "motor[2] out of [0, 2100]": 1,
                 "time not increasing": 1}
    assert log.n == N - 4 and log.meta["frames"]["kept"] == N - 4
    keep = np.setdiff1d(np.arange(N), [10, 20, 30, 40])
    assert log.w[:, 0] == pytest.approx(f["eRPM[0]"][keep])


def test_multi_log_file(tmp_path):
    a, b = _fields(rng=np.random.default_rng(1)), _fields(rng=np.random.default_rng(2))
    slow = {"flightModeFlags": np.ones(N, int)}
    p = tmp_path / "two.bfl"
    p.write_bytes(encode_blackbox(a, slow, HEAD) + encode_blackbox(b, slow, HEAD))
    second = read_blackbox(p, log_index=2)
    assert second.meta["log_count"] == 2
    assert second.w[:, 1] == pytest.approx(b["eRPM[1]"])
    with pytest.raises(LogError, match="out of range"):
        read_blackbox(p, log_index=3)


def test_fifo_and_device_refused_without_hanging(tmp_path):
    fifo = tmp_path / "log.bfl"
    os.mkfifo(fifo)
    with pytest.raises(LogError, match="not a regular file"):
        read_log(fifo)
    with pytest.raises(LogError, match="not a regular file"):
        read_log("/dev/null", fmt="csv")


@needs_real
@pytest.mark.parametrize("seed", range(20))
def test_fuzz_real_logs_only_log_errors(seed, tmp_path):
    """Truncated or byte-flipped real logs: a LogError or a log, never any other exception."""
    rng = np.random.default_rng(seed)
    src = REAL[seed % 2] if REAL[1].exists() else REAL[0]
    data = bytearray(src.read_bytes()[:150_000])   # the header and about 10 s of frames
    if seed % 3 == 0:
        data = data[: int(rng.integers(200, len(data)))]
    else:
        pos = rng.integers(0, len(data), int(rng.integers(1, 60)))
        for p in pos:
            data[p] = int(rng.integers(0, 256))
    path = tmp_path / "fuzz.bfl"
    path.write_bytes(bytes(data))
    try:
        log = read_blackbox(path)
    except LogError:
        return
    assert np.all(np.diff(log.t) > 0) and np.all(np.isfinite(log.w))


def _debug_log(path, mode, firmware, poles=None, erpm=True, rng=None):
    """A Betaflight 4.x field set with debug[0..3] and the debug_mode header (no eRPM unless
    asked); returns the path and the fields."""
    f = _fields(rng=rng or np.random.default_rng(9))
    if not erpm:
        for i in range(4):
            del f[f"eRPM[{i}]"]
    for i in range(4):
        f[f"debug[{i}]"] = (np.random.default_rng(10 + i).integers(150, 2000, N))
    head = {**HEAD, "Firmware revision": firmware, "debug_mode": str(mode)}
    if poles is not None:
        head["motor_poles"] = str(poles)
    path.write_bytes(encode_blackbox(f, {"flightModeFlags": np.ones(N, int)}, head))
    return path, f


def test_debug_dshot_rpm_telemetry_read_as_rotor_speeds(tmp_path):
    """Betaflight 4.3, debug mode 45 = DSHOT_RPM_TELEMETRY: debug[0..3] are the bidirectional
    DShot speeds in the unit of the eRPM[] fields (100 eRPM per count), read as they are."""
    p, f = _debug_log(tmp_path / "dshot.bfl", 45, "Betaflight 4.3.1 (8d4f005e9) STM32F7X2",
                      erpm=False)
    log = read_blackbox(p)
    assert log.input == "rpm"
    assert log.w == pytest.approx(np.column_stack([f[f"debug[{i}]"] for i in range(4)]))
    assert log.cmd == pytest.approx(np.column_stack([f[f"motor[{i}]"] for i in range(4)]))
    assert "debug[0..3]" in log.meta["rotor_source"]
    assert "DSHOT_RPM_TELEMETRY" in log.meta["rotor_source"] and log.meta["debug_mode"] == 45
    assert log.meta["notes"] == []


def test_debug_rpm_filter_frequency_scaled_to_erpm(tmp_path):
    """Betaflight 4.1, mode 46 = RPM_FILTER: debug[] is the motor's rotation frequency in Hz.
    By hand: 1000 Hz on a 14-pole motor (7 pole pairs) is 1000 * 60 * 7 = 420,000 electrical
    rpm, i.e. 4200 in the logged unit of 100 eRPM."""
    p, f = _debug_log(tmp_path / "rpmf.bfl", 46, "Betaflight 4.1.0 (a1b2c3) STM32F405", poles=14,
                      erpm=False)
    log = read_blackbox(p)
    raw = np.column_stack([f[f"debug[{i}]"] for i in range(4)])
    assert log.w == pytest.approx(raw * 4.2, rel=1e-12)
    k = int(np.argmax(raw[:, 0] == raw[:, 0].max()))
    assert log.w[k, 0] == pytest.approx(raw[k, 0] * 1000 * 60 * 7 / 1000 / 100)
    assert "RPM_FILTER" in log.meta["rotor_source"]
    # without the pole count the frequency cannot be converted: the commands proxy instead
    p2, _ = _debug_log(tmp_path / "nopoles.bfl", 46, "Betaflight 4.1.0", erpm=False)
    nopoles = read_blackbox(p2)
    assert nopoles.input == "motor" and "motor_poles" in nopoles.meta["notes"][0]


def test_debug_mode_numbers_depend_on_version(tmp_path):
    """12 is ESC_SENSOR_RPM in 3.4 but DSHOT_RPM_TELEMETRY is 45 in 4.x (modes were removed and
    inserted between versions); 12 in 3.4 is serial ESC telemetry, polled one motor at a time,
    so it is ignored and the log says why."""
    p, f = _debug_log(tmp_path / "bf34.bfl", 12, "Betaflight 3.4.0 (a5ba01666) OMNIBUSF4SD",
                      poles=14, erpm=False)
    log = read_blackbox(p)
    assert log.input == "motor" and log.cmd is None
    assert log.w == pytest.approx(np.column_stack([f[f"motor[{i}]"] for i in range(4)]))
    assert log.meta["rotor_source"].startswith("none: the motor commands")
    (note,) = log.meta["notes"]
    assert "ESC_SENSOR_RPM" in note and "not rotor speeds" in note
    with pytest.raises(LogError, match="ESC_SENSOR_RPM"):
        read_blackbox(p, input="rpm")


def test_non_rpm_debug_mode_ignored_beside_erpm(tmp_path):
    """GYRO_FILTERED (3) debug fields next to eRPM: the eRPM fields are the rotor speeds, the
    debug values (any numbers) are not used, and the note says why."""
    p, f = _debug_log(tmp_path / "gyro.bfl", 3, "Betaflight 4.2.0", poles=14)
    log = read_blackbox(p)
    assert log.w == pytest.approx(np.column_stack([f[f"eRPM[{i}]"] for i in range(4)]))
    assert log.meta["rotor_source"].startswith("eRPM[0..3]")
    assert "GYRO_FILTERED" in log.meta["notes"][0]


def test_debug_mode_names_against_betaflight_tables():
    """Spot checks against the published name tables: 3.4 (ESC_SENSOR_RPM = 12, GYRO_FILTERED
    = 3), 4.2 (DSHOT_RPM_TELEMETRY = 45, RPM_FILTER = 46, D_MIN = 47), 3.2 (before the 3.3
    clean-up, ESC_SENSOR_RPM = 16), and 2025.12 (GYRO_SCALED removed, OPTICALFLOW inserted)."""
    from sysid.logs import debug_mode_name

    assert debug_mode_name(12, (3, 4, 0)) == "ESC_SENSOR_RPM"
    assert debug_mode_name(3, (3, 4, 0)) == "GYRO_FILTERED"
    assert debug_mode_name(3, (3, 3, 0)) == "GYRO"
    assert [debug_mode_name(m, (4, 2, 0)) for m in (45, 46, 47)] == [
        "DSHOT_RPM_TELEMETRY", "RPM_FILTER", "D_MIN"]
    assert debug_mode_name(16, (3, 2, 0)) == "ESC_SENSOR_RPM"
    assert debug_mode_name(45, (2025, 12, 0)) == "DSHOT_RPM_TELEMETRY"
    assert debug_mode_name(6, (2025, 12, 0)) == "RC_INTERPOLATION"
    assert debug_mode_name(500, (4, 2, 0)) is None
    assert debug_mode_name(42, (3, 5, 0)) == "RC_SMOOTHING_RATE"   # the last mode of 3.x
    assert debug_mode_name(46, (3, 5, 0)) is None
