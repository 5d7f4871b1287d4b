"""Flight phases and excitation: which samples of a log identify the pitch axis, and why not.

Every sample of the uniform grid gets one label of :data:`LABELS`:

``gap``
    interpolated across a gap in the log (dropped frames, a pause in logging);
``ground``
    outside every detected flight: disarmed, or the throttle (or, without a throttle channel,
    the mean motor signal) at idle, or a powered stretch without any sign of leaving the ground;
``take-off``, ``landing``
    the first ``takeoff_s`` and last ``landing_s`` of a flight (ground contact, ground effect);
``impact``
    within ``impact_margin_s`` of an angular-acceleration spike far above the flight's own
    robust level (a crash or a hard touchdown: the ground, not the rotors, moves the frame);
``held out``
    airborne, but inside a span the caller keeps out of the fit (the manoeuvres a validation
    compares with, so the model is not fitted on the data it is judged on);
``not excited``
    airborne and usable, but the pitch axis is quiet there (below the excitation threshold);
``train``, ``validation``
    the excited airborne samples the fit uses, split in time blocks.

A *flight* is a powered stretch (throttle above ``idle_throttle``) lasting at least
``min_flight_s``; powered stretches separated by less than ``max_unpowered_s`` (a throttle cut
for a flip) are one flight. When an accelerometer is logged, a flight must also show that the
vehicle left the ground: the low-passed specific force must differ from its ground value by more
than ``airborne_g`` for ``airborne_evidence_s`` in total (sitting on the ground, even with the
rotors spinning, it reads 1 g). The excitation threshold is the ``excitation_percentile`` of the
rolling RMS of the pitch input ``Uq`` (about its median) over all usable airborne samples -- a
robust statistic of the whole flight, not a fraction of its largest peak.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import partial

import numpy as np

from sysid.errors import InputError, LogError

__all__ = ["LABELS", "PhaseConfig", "Phases", "detect_phases"]

LABELS: tuple[str, ...] = ("gap", "ground", "take-off", "landing", "impact", "held out",
                           "not excited", "train", "validation")
GAP, GROUND, TAKEOFF, LANDING, IMPACT, HELD, QUIET, TRAIN, VALID = range(len(LABELS))


@dataclass(frozen=True)
class PhaseConfig:
    """Parameters of :func:`detect_phases` (times in s, accelerations in g).

    Attributes
    ----------
    idle_throttle : throttle fraction (0-1) above which the vehicle is powered
    idle_motor_frac : without a throttle channel: mean motor signal above idle by this fraction
        of its range
    min_flight_s : shortest flight
    max_unpowered_s : longest throttle cut inside one flight
    airborne_g, airborne_evidence_s : accelerometer evidence of leaving the ground
    takeoff_s, landing_s : excluded at the start and end of each flight
    impact_factor : an impact is an angular acceleration above this many times its 99th
        percentile over the flights
    impact_margin_s : excluded around an impact
    excitation_percentile : threshold of the excitation measure, in [0, 100)
    excitation_window_s : window of the rolling RMS of the pitch input
    min_segment_s : shorter excited stretches are dropped
    min_samples : fewer excited airborne samples is an error (too little excitation)
    validation_fraction : share of the excited samples kept for validation, in [0, 1)
    block_s : length of the time blocks assigned to training or validation
    """

    idle_throttle: float = 0.05
    idle_motor_frac: float = 0.10
    min_flight_s: float = 3.0
    max_unpowered_s: float = 5.0
    airborne_g: float = 0.15
    airborne_evidence_s: float = 0.3
    takeoff_s: float = 1.0
    landing_s: float = 1.5
    impact_factor: float = 8.0
    impact_margin_s: float = 0.5
    excitation_percentile: float = 50.0
    excitation_window_s: float = 0.2
    min_segment_s: float = 0.1
    min_samples: int = 1000
    validation_fraction: float = 0.3
    block_s: float = 10.0

    def __post_init__(self) -> None:
        if not 0 <= self.excitation_percentile < 100:
            raise InputError(f"excitation_percentile = {self.excitation_percentile!r} is "
                             "invalid: must lie in [0, 100)")
        if not 0 <= self.validation_fraction < 1:
            raise InputError(f"validation_fraction = {self.validation_fraction!r} is invalid: "
                             "must lie in [0, 1)")
        for k in ("min_flight_s", "max_unpowered_s", "takeoff_s", "landing_s",
                  "impact_margin_s", "excitation_window_s", "min_segment_s", "block_s"):
            v = getattr(self, k)
            if not (np.isfinite(v) and v >= 0):
                raise InputError(f"{k} = {v!r} is invalid: must be a finite number >= 0 s")


@dataclass(frozen=True)
class Phases:
    """Labels of the samples of a uniform grid (:data:`LABELS`) and the flights found.

    Attributes
    ----------
    label : (K,) int8, index into :data:`LABELS`
    flights : list of (start, stop) index ranges of the detected flights
    threshold : excitation threshold (rolling RMS of ``Uq`` about its median, rotor units)
    evidence : how the flights were found (``"throttle"``, ``"motors"`` or ``"none"``: no phase
        channel, the whole log counts as one flight) and whether the accelerometer confirmed it
    """

    label: np.ndarray
    flights: list[tuple[int, int]]
    threshold: float
    evidence: dict

    def mask(self, *names: str) -> np.ndarray:
        """Boolean mask (K,) of the samples with any of the labels ``names``."""
        codes = [LABELS.index(n) for n in names]
        return np.isin(self.label, codes)

    def segments(self, name: str) -> list[tuple[int, int]]:
        """Half-open index ranges of the runs of one label."""
        return runs(self.mask(name))

    def counts(self) -> dict[str, int]:
        """Samples per label."""
        c = np.bincount(self.label, minlength=len(LABELS))
        return {n: int(v) for n, v in zip(LABELS, c)}

    def spans(self, t: np.ndarray) -> list[dict]:
        """Runs of equal label as ``{"label", "start_s", "end_s"}`` (for the timeline)."""
        edges = np.flatnonzero(np.diff(self.label)) + 1
        starts = np.concatenate([[0], edges])
        stops = np.concatenate([edges, [self.label.size]])
        return [{"label": LABELS[self.label[a]], "start_s": float(t[a]),
                 "end_s": float(t[b - 1])} for a, b in zip(starts, stops)]


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Half-open index ranges ``(start, stop)`` of the True runs of a boolean array.

    >>> runs(np.array([0, 1, 1, 0, 1], bool))
    [(1, 3), (4, 5)]
    """
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.flatnonzero(np.diff(m.astype(np.int8)))
    return [(int(a), int(b)) for a, b in zip(d[::2], d[1::2])]


def _lowpass(x: np.ndarray, rate_hz: float, hz: float) -> np.ndarray:
    from scipy.signal import butter, sosfiltfilt  # here: scipy.signal takes 0.4 s to import

    sos = butter(2, hz, fs=rate_hz, output="sos")
    return sosfiltfilt(sos, x, axis=0, padlen=min(3 * 5, x.shape[0] - 1))


def detect_phases(rate_hz: float, angacc: np.ndarray, excitation: np.ndarray,
                  throttle: np.ndarray | None = None, motor: np.ndarray | None = None,
                  motor_limits: tuple[float, float] | None = None,
                  acc_norm: np.ndarray | None = None, armed: np.ndarray | None = None,
                  gap: np.ndarray | None = None, held: np.ndarray | None = None,
                  config: PhaseConfig | None = None, source: str = "log") -> Phases:
    """Label the samples of a uniform grid (module docstring).

    Parameters
    ----------
    rate_hz : float
        Sample rate of the grid [Hz].
    angacc : array, shape (K,)
        Largest angular acceleration over the logged axes [rad/s^2] (impact detection).
    excitation : array, shape (K,)
        The pitch input ``Uq`` (rotor units); its rolling RMS about the airborne median
        measures the excitation. It is a regressor of the fit: selecting samples on the
        measured ``q'`` instead would select on the noise and bias the fit.
    throttle : array (K,) in [0, 1], optional
    motor : array (K,), optional
        Mean motor signal (used when there is no throttle channel).
    motor_limits : (lo, hi), optional
        Range of ``motor`` (default: its 0.5th and 99.5th percentiles).
    acc_norm : array (K,) [g], optional
        Magnitude of the specific force.
    armed : bool array (K,), optional
    gap : bool array (K,), optional
        Samples interpolated across a gap.
    held : bool array (K,), optional
        Samples kept out of the fit by the caller (labelled ``held out`` where airborne).
    config : PhaseConfig, optional
    source : str
        Log name for the messages.

    Raises
    ------
    LogError
        No flight found (a ground run, or the vehicle never left the ground), or too little
        airborne excitation.
    """
    c = config or PhaseConfig()
    K = excitation.shape[0]
    evidence: dict = {}
    powered = _powered(rate_hz, K, throttle, motor, motor_limits, c, evidence)
    powered &= np.ones(K, bool) if armed is None else armed
    flights = _flights(rate_hz, powered, acc_norm, c, evidence, source)
    label = _flight_labels(rate_hz, K, flights, angacc, c, evidence)
    if held is not None:
        label[held & (label == QUIET)] = HELD
    if gap is not None:
        label[gap] = GAP
    excited, thr = _excited(rate_hz, excitation, label == QUIET, c, source)
    label[excited] = TRAIN
    if c.validation_fraction > 0:
        label[excited & validation_blocks(K, rate_hz, flights, c)] = VALID
    return Phases(label, flights, thr, evidence)


def _samples(rate_hz: float, seconds: float) -> int:
    """Samples of a duration, at least one."""
    return max(1, int(round(seconds * rate_hz)))


def _powered(rate_hz: float, K: int, throttle: np.ndarray | None, motor: np.ndarray | None,
             motor_limits: tuple[float, float] | None, c: PhaseConfig, evidence: dict
             ) -> np.ndarray:
    """Samples with the motors powered above idle, shape (K,); ``evidence["power"]`` says how."""
    from scipy.ndimage import uniform_filter1d

    window = _samples(rate_hz, 0.2)
    if throttle is not None:
        evidence["power"] = "throttle"
        return uniform_filter1d(throttle, window) > c.idle_throttle
    if motor is not None:
        lo, hi = motor_limits or (float(np.percentile(motor, 0.5)),
                                  float(np.percentile(motor, 99.5)))
        evidence["power"] = "motors"
        return uniform_filter1d(motor, window) > lo + c.idle_motor_frac * (hi - lo)
    evidence["power"] = "none (no throttle or motor channel: the whole log is one flight)"
    return np.ones(K, bool)


def _flights(rate_hz: float, powered: np.ndarray, acc_norm: np.ndarray | None, c: PhaseConfig,
             evidence: dict, source: str) -> list[tuple[int, int]]:
    """Flights as ``[a, b)`` sample ranges: powered stretches merged across short throttle cuts,
    long enough, and (with an accelerometer) seen to leave the ground."""
    merged: list[list[int]] = []
    for a, b in runs(powered):
        if merged and a - merged[-1][1] < _samples(rate_hz, c.max_unpowered_s):
            merged[-1][1] = b
        else:
            merged.append([a, b])
    longest = max((b - a for a, b in merged), default=0) / rate_hz
    flights = [(a, b) for a, b in merged if (b - a) >= c.min_flight_s * rate_hz]
    if acc_norm is not None and flights:
        alp = _lowpass(acc_norm, rate_hz, 2.0)
        ground = ~powered
        g0 = (float(np.median(acc_norm[ground])) if ground.sum() > _samples(rate_hz, 0.2)
              else 1.0)
        dev = np.abs(alp - g0) > c.airborne_g
        kept = [(a, b) for a, b in flights if dev[a:b].sum() >= c.airborne_evidence_s * rate_hz]
        evidence["accelerometer"] = (f"{len(kept)} of {len(flights)} powered stretch(es) show "
                                     f"|specific force - {g0:.3f} g| > {c.airborne_g:g} g")
        if not kept:
            raise LogError(f"{source}: no flight: powered for {longest:.1f} s but the "
                           "accelerometer never leaves its ground value (a ground run-up?)")
        flights = kept
    if not flights:
        raise LogError(f"{source}: no flight: the throttle is above idle for {longest:.1f} s at "
                       f"most (a flight needs {c.min_flight_s:g} s airborne): no airborne "
                       "excitation to identify")
    return flights


def _flight_labels(rate_hz: float, K: int, flights: list[tuple[int, int]], angacc: np.ndarray,
                   c: PhaseConfig, evidence: dict) -> np.ndarray:
    """Labels ground, take-off, landing, impact and quiet flight, shape (K,) int8."""
    from scipy.ndimage import binary_dilation

    sec = partial(_samples, rate_hz)
    label = np.full(K, GROUND, dtype=np.int8)
    inside = np.zeros(K, bool)
    for a, b in flights:
        inside[a:b] = True
        label[a:b] = QUIET
        label[a:min(b, a + sec(c.takeoff_s))] = TAKEOFF
        label[max(a, b - sec(c.landing_s)):b] = LANDING
    aa = angacc[inside]
    level = float(np.percentile(aa, 99)) if aa.size else np.inf
    spikes = (angacc > c.impact_factor * level) & inside
    hit = binary_dilation(spikes, iterations=sec(c.impact_margin_s)) & inside
    label[hit & (label == QUIET)] = IMPACT
    evidence["impacts"] = len(runs(spikes))
    return label


def _excited(rate_hz: float, excitation: np.ndarray, usable: np.ndarray, c: PhaseConfig,
             source: str) -> tuple[np.ndarray, float]:
    """Excited samples among the ``usable`` ones, and the RMS threshold that selects them."""
    if usable.sum() < c.min_samples:
        raise LogError(f"{source}: too little airborne data: {int(usable.sum())} usable airborne "
                       f"samples (need {c.min_samples})")
    from scipy.ndimage import uniform_filter1d

    # selecting on the regressor, not on the measured q' (that would bias the fit)
    dev = excitation - np.median(excitation[usable])
    # the running mean of squares can round below 0 by a few ulps
    window = _samples(rate_hz, c.excitation_window_s)
    rms = np.sqrt(np.maximum(uniform_filter1d(dev ** 2, window), 0.0))
    thr = float(np.percentile(rms[usable], c.excitation_percentile))
    excited = usable & (rms > thr)
    min_n = _samples(rate_hz, c.min_segment_s)
    for a, b in runs(excited):
        if b - a < min_n:
            excited[a:b] = False
    n_exc = int(excited.sum())
    if n_exc < c.min_samples:
        raise LogError(f"{source}: too little airborne excitation: {n_exc} excited samples "
                       f"(need {c.min_samples})")
    return excited, thr


def fold_count(c: PhaseConfig) -> int:
    """Number of block folds: ``round(1 / validation_fraction)``, at least 2 (2 without a
    validation fraction)."""
    return max(2, int(round(1.0 / c.validation_fraction))) if c.validation_fraction > 0 else 2


def block_folds(K: int, rate_hz: float, flights: list[tuple[int, int]], c: PhaseConfig
                ) -> np.ndarray:
    """Fold of each sample (K,): the flights cut into ``block_s`` blocks, block ``b`` in fold
    ``b mod k`` (``k = round(1 / validation_fraction)``, at least 2); -1 outside the flights.
    With fewer than three blocks, the last ``validation_fraction`` of the flight time is fold
    ``k - 1`` and the rest fold 0."""
    out = np.full(K, -1, np.int64)
    k = fold_count(c)
    n_block = max(1, int(round(c.block_s * rate_hz)))
    total = sum(b - a for a, b in flights)
    if total < 3 * n_block:
        cut = int(round((1 - c.validation_fraction) * total))
        seen = 0
        for a, b in flights:
            out[a:b] = 0
            lo = a + max(0, cut - seen)
            if lo < b:
                out[lo:b] = k - 1
            seen += b - a
        return out
    pos = 0
    for a, b in flights:
        for s in range(a, b, n_block):
            out[s:min(b, s + n_block)] = (pos // n_block) % k
            pos += min(b, s + n_block) - s
    return out


def validation_blocks(K: int, rate_hz: float, flights: list[tuple[int, int]],
                      c: PhaseConfig) -> np.ndarray:
    """Every k-th time block of the flights (k = round(1 / fraction)) validates: the last fold
    of :func:`block_folds`.

    With fewer than three blocks, the last ``validation_fraction`` of the flight time does.
    """
    return block_folds(K, rate_hz, flights, c) == fold_count(c) - 1
