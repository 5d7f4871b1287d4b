"""Betaflight debug modes: which debug fields of a blackbox log carry the rotor speeds.

Betaflight's debug mode numbers shift between firmware versions (modes were removed and
inserted), so a header's ``debug_mode`` number is named through :func:`debug_mode_name` for the
log's firmware before its ``debug[0..3]`` fields are trusted as rotor speeds (:func:`debug_rpm`).
"""

from __future__ import annotations

import re

__all__ = ["firmware_version", "debug_mode_name", "debug_rpm", "field_block", "RPM_DEBUG_MODES"]

#: Betaflight's debug mode names, all versions together (as ``debugModeNames`` in
#: ``build/debug.c`` grew); :func:`debug_mode_name` removes and renames entries by version
_DEBUG_NAMES: tuple[str, ...] = (
    "NONE", "CYCLETIME", "BATTERY", "GYRO", "ACCELEROMETER", "MIXER", "AIRMODE", "PIDLOOP",
    "NOTCH", "RC_INTERPOLATION", "VELOCITY", "DTERM_FILTER", "ANGLERATE", "ESC_SENSOR",
    "SCHEDULER", "STACK", "ESC_SENSOR_RPM", "ESC_SENSOR_TMP", "ALTITUDE", "FFT", "FFT_TIME",
    "FFT_FREQ", "RX_FRSKY_SPI", "GYRO_RAW", "DUAL_GYRO", "DUAL_GYRO_RAW", "DUAL_GYRO_COMBINED",
    "DUAL_GYRO_DIFF", "MAX7456_SIGNAL", "MAX7456_SPICLOCK", "SBUS", "FPORT", "RANGEFINDER",
    "RANGEFINDER_QUALITY", "LIDAR_TF", "ADC_INTERNAL", "RUNAWAY_TAKEOFF", "SDIO",
    "CURRENT_SENSOR", "USB", "SMARTAUDIO", "RTH", "ITERM_RELAX", "ACRO_TRAINER", "RC_SMOOTHING",
    "RX_SIGNAL_LOSS", "RC_SMOOTHING_RATE", "ANTI_GRAVITY", "DYN_LPF", "RX_SPECTRUM_SPI",
    "DSHOT_RPM_TELEMETRY", "RPM_FILTER", "D_MIN", "AC_CORRECTION", "AC_ERROR",
    "DUAL_GYRO_SCALED", "DSHOT_RPM_ERRORS", "CRSF_LINK_STATISTICS_UPLINK",
    "CRSF_LINK_STATISTICS_PWR", "CRSF_LINK_STATISTICS_DOWN", "BARO", "GPS_RESCUE_THROTTLE_PID",
    "DYN_IDLE", "FF_LIMIT", "FF_INTERPOLATED", "BLACKBOX_OUTPUT", "GYRO_SAMPLE", "RX_TIMING",
    "D_LPF", "VTX_TRAMP", "GHST", "GHST_MSP", "SCHEDULER_DETERMINISM", "TIMING_ACCURACY",
    "RX_EXPRESSLRS_SPI", "RX_EXPRESSLRS_PHASELOCK", "RX_STATE_TIME", "GPS_RESCUE_VELOCITY",
    "GPS_RESCUE_HEADING", "GPS_RESCUE_TRACKING", "GPS_CONNECTION", "ATTITUDE", "VTX_MSP",
    "GPS_DOP", "FAILSAFE", "GYRO_CALIBRATION", "ANGLE_MODE", "ANGLE_TARGET", "CURRENT_ANGLE",
    "DSHOT_TELEMETRY_COUNTS", "RPM_LIMIT", "RC_STATS", "MAG_CALIB", "MAG_TASK_RATE",
    "EZLANDING",
)
#: (first version, edit) of the name list: ("-", name) removes it, (old, new) renames it,
#: ("+", name, before) inserts name before another ("" appends it)
_DEBUG_EDITS: tuple[tuple[tuple[int, ...], tuple[str, ...]], ...] = (
    ((3, 3), ("-", "MIXER")), ((3, 3), ("-", "AIRMODE")), ((3, 3), ("-", "VELOCITY")),
    ((3, 3), ("-", "DTERM_FILTER")), ((3, 4), ("GYRO", "GYRO_FILTERED")),
    ((3, 4), ("NOTCH", "GYRO_SCALED")), ((4, 0), ("+", "RX_SFHSS_SPI", "GYRO_RAW")),
    ((4, 1), ("-", "DUAL_GYRO")), ((4, 1), ("-", "DUAL_GYRO_COMBINED")),
    ((4, 3), ("FF_INTERPOLATED", "FEEDFORWARD")), ((4, 3), ("FF_LIMIT", "FEEDFORWARD_LIMIT")),
    ((2025, 12), ("D_MIN", "D_MAX")), ((2025, 12), ("-", "GYRO_SCALED")),
    ((2025, 12), ("+", "OPTICALFLOW", "LIDAR_TF")),
    ((2025, 12), ("GPS_RESCUE_THROTTLE_PID", "AUTOPILOT_ALTITUDE")),
    *(((2025, 12), ("+", n, "")) for n in ("TPA", "S_TERM", "SPA", "TASK", "GIMBAL",
                                            "WING_SETPOINT", "AUTOPILOT_POSITION", "CHIRP",
                                            "FLASH_TEST_PRBS", "MAVLINK_TELEMETRY")),
)
#: (version, last name): firmware older than version knows no mode after that name (3.x ends
#: at RC_SMOOTHING_RATE; the RPM modes came with bidirectional DShot in 4.1)
_DEBUG_LAST: tuple[tuple[tuple[int, ...], str], ...] = (((4, 0), "RC_SMOOTHING_RATE"),
                                                       ((4, 1), "RX_SPECTRUM_SPI"))
#: debug modes whose debug[0..3] are the speeds of motors 1-4, with the factor to the logged
#: eRPM unit (100 eRPM per count). DSHOT_RPM_TELEMETRY: the decoded bidirectional-DShot value,
#: already in that unit (dshot.c: 60e6 / 100 / period). RPM_FILTER: the rotation frequency of
#: each motor [Hz] after the RPM filter's PT1 low-pass, rounded to 1 Hz; eRPM = Hz * 60 *
#: poles / 2, so the factor is 60 * poles / 2 / 100 (needs the ``motor_poles`` header).
RPM_DEBUG_MODES: dict[str, str] = {
    "DSHOT_RPM_TELEMETRY": "decoded bidirectional-DShot telemetry, 100 eRPM per count",
    "RPM_FILTER": "motor rotation frequency [Hz] after the RPM filter's low-pass",
}



def field_block(names: list[str], base: str, count: int) -> list[str] | None:
    """The field names ``base[0..count-1]`` if all are in ``names``, else None."""
    want = [f"{base}[{i}]" for i in range(count)]
    return want if all(w in names for w in want) else None


def firmware_version(revision: str) -> tuple[int, ...] | None:
    """Betaflight version from the ``Firmware revision`` header, None for other firmware.

    >>> firmware_version("Betaflight 4.3.1 (8d4f005e9) STM32F7X2"), firmware_version("INAV 7.1")
    ((4, 3, 1), None)
    """
    m = re.match(r"\s*Betaflight\s+(\d+)\.(\d+)(?:\.(\d+))?", revision or "")
    return None if m is None else tuple(int(g or 0) for g in m.groups())


def debug_mode_name(mode: int, version: tuple[int, ...]) -> str | None:
    """Name of Betaflight debug mode number ``mode`` in firmware ``version`` (None if unknown).

    The numbers shift between versions (modes were removed and inserted), so the same number
    means different things: ESC_SENSOR_RPM is 16 before 3.3 and 12 from 3.3 on; RPM_FILTER is
    46 from 4.1 on and does not exist in 3.x.

    >>> debug_mode_name(45, (4, 3, 1)), debug_mode_name(46, (4, 1, 0)), debug_mode_name(12, (3, 4))
    ('DSHOT_RPM_TELEMETRY', 'RPM_FILTER', 'ESC_SENSOR_RPM')
    """
    names = list(_DEBUG_NAMES)
    for since, edit in _DEBUG_EDITS:
        if version < since:
            continue
        if edit[0] == "-":
            names.remove(edit[1])
        elif edit[0] == "+":
            names.insert(names.index(edit[2]) if edit[2] else len(names), edit[1])
        else:
            names[names.index(edit[0])] = edit[1]
    for before, last in _DEBUG_LAST:
        if version < before and last in names:
            del names[names.index(last) + 1:]
    return names[mode] if 0 <= mode < len(names) else None


def debug_rpm(headers: dict, names: list[str]) -> tuple[float | None, str]:
    """Whether ``debug[0..3]`` of a blackbox log carry the rotor speeds, and in what unit.

    Parameters
    ----------
    headers : dict
        Parsed ``H`` lines (``Firmware revision``, ``debug_mode``, ``motor_poles``).
    names : list of str
        Main-frame field names.

    Returns
    -------
    scale : float or None
        Factor from the debug value to the logged eRPM unit (100 eRPM per count,
        :data:`RPM_DEBUG_MODES`), or None when the debug fields are not rotor speeds.
    description : str
        The mode, its number and unit, or why the fields are not rotor speeds.

    Examples
    --------
    >>> hd = {"Firmware revision": "Betaflight 4.2.9", "debug_mode": 46, "motor_poles": 14}
    >>> scale, what = debug_rpm(hd, [f"debug[{i}]" for i in range(4)])
    >>> scale, what[:26]
    (4.2, 'debug mode 46 (RPM_FILTER)')
    """
    if field_block(names, "debug", 4) is None:
        return None, "no debug[0..3] fields"
    mode = headers.get("debug_mode")
    if not isinstance(mode, int):
        return None, "debug[0..3] logged, but no numeric debug_mode header"
    revision = str(headers.get("Firmware revision", ""))
    version = firmware_version(revision)
    if version is None:
        return None, (f"debug[0..3] logged in debug mode {mode} of firmware {revision!r}, which "
                      "is not Betaflight: the mode's meaning is unknown")
    name = debug_mode_name(mode, version)
    what = f"debug mode {mode} ({name or 'unknown in Betaflight ' + '.'.join(map(str, version))})"
    if name not in RPM_DEBUG_MODES:
        why = (" (serial ESC telemetry, polled one motor at a time by a 100 Hz task: too slow "
               "for the rotor dynamics)" if name == "ESC_SENSOR_RPM" else "")
        return None, f"debug[0..3] hold {what}, not rotor speeds{why}"
    if name == "DSHOT_RPM_TELEMETRY":
        return 1.0, f"{what}: {RPM_DEBUG_MODES[name]}"
    poles = headers.get("motor_poles")
    if not (isinstance(poles, int) and poles >= 2):
        return None, f"debug[0..3] hold {what}, but the motor_poles header is missing"
    scale = 60.0 * poles / 2.0 / 100.0
    return scale, (f"{what}: {RPM_DEBUG_MODES[name]}, x {scale:g} (60 s/min x {poles} poles / 2"
                   " / 100)")
