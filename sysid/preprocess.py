"""Preprocessing of flight logs for identification (science §7), one function per step.

:func:`prepare` chains them with the parameters of :class:`PrepConfig`:
:func:`sysid.signals.resample` to a uniform rate (after checking the span and rate, so an
absurd log is refused before anything is allocated), :func:`gyro_bias` on a stationary window,
:func:`sysid.signals.lowpass` (Butterworth, forward-backward), :func:`sysid.signals.derivative`,
:func:`pitch_moment`, and the flight phases and excitation segments of
:func:`sysid.phases.detect_phases`.

Inertia: with ``PrepConfig(I_yy=None)`` the moment is identified *per unit inertia*
(``M_y / I_yy = q'``, so ``I_yy = 1`` by convention and the coefficients are angular
accelerations, rad/s^2 per rotor unit); :attr:`Prepared.inertia_convention` says which.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from sysid.errors import InputError, LogError, WorkSizeError
from sysid.flight_log import FlightLog
from sysid.models import UQ_SIGNS
from sysid.phases import PhaseConfig, Phases, detect_phases, runs
from sysid.signals import (
    MAX_SAMPLES,
    concat,
    derivative,
    first_order_lag,
    gap_mask,
    hold_means,
    lowpass,
    resample,
    resample_size,
)

__all__ = ["PrepConfig", "Prepared", "prepare", "resample_size", "sample_accounting", "concat",
           "derivative", "first_order_lag", "gap_mask", "hold_means", "lowpass", "resample"]


def gyro_bias(t: np.ndarray, q: np.ndarray, window_s: tuple[float, float] = (0.0, 0.25)
              ) -> float:
    """Constant gyro bias: the mean rate over a stationary window before take-off.

    Parameters
    ----------
    t : array, shape (N,)
        Times [s] (the window is relative to ``t[0]``).
    q : array, shape (N,)
        Rate [rad/s].
    window_s : (start, end)
        Window [s] after the start of the log; must hold at least 5 samples. The caller is
        responsible for choosing a window in which the vehicle is at rest.

    Returns
    -------
    float
        Bias [rad/s] to subtract from ``q``.
    """
    a, b = window_s
    sel = (t - t[0] >= a) & (t - t[0] <= b)
    if sel.sum() < 5:
        raise LogError(f"bias window {a:g}..{b:g} s holds {int(sel.sum())} samples (need >= 5)")
    return float(np.mean(q[sel]))


#: largest rate std [rad/s] and |mean| [rad/s] of a window that counts as stationary
STATIONARY_STD = math.radians(2.0)
STATIONARY_MEAN = math.radians(10.0)


def stationary_bias(t: np.ndarray, q: np.ndarray, window_s: tuple[float, float] | None
                    ) -> tuple[float, str]:
    """Gyro bias from ``window_s`` (:func:`gyro_bias`), or from another stationary window
    when that one holds fewer than 5 samples (a log that starts with a gap).

    The other window is the first of the same length, anywhere in the log, with at least 5
    samples, a rate std below 2 deg/s and a mean below 10 deg/s. Without one, no bias is
    removed. The note says which it was.

    Returns
    -------
    bias : float
        [rad/s]
    note : str
    """
    if window_s is None:
        return 0.0, "no gyro bias removed (no bias window)"
    a, b = window_s
    sel = (t - t[0] >= a) & (t - t[0] <= b)
    if sel.sum() >= 5:
        return gyro_bias(t, q, window_s), f"gyro bias from {a:g}..{b:g} s"
    span = b - a
    edges = np.searchsorted(t, t + span, side="right")
    for i in range(0, t.size, max(1, t.size // 2000)):
        w = q[i:edges[i]]
        if w.size >= 5 and w.std() < STATIONARY_STD and abs(w.mean()) < STATIONARY_MEAN:
            t0 = float(t[i] - t[0])
            return float(w.mean()), (f"bias window {a:g}..{b:g} s holds {int(sel.sum())} "
                                     f"samples: gyro bias from the stationary window "
                                     f"{t0:.3g}..{t0 + span:.3g} s instead")
    return 0.0, (f"bias window {a:g}..{b:g} s holds {int(sel.sum())} samples and the log has "
                 "no other stationary window: no gyro bias removed")


def pitch_moment(qdot: np.ndarray, I_yy: float, p: np.ndarray | None = None,
                 r: np.ndarray | None = None, ixx_minus_izz: float = 0.0) -> np.ndarray:
    """Pitching moment from Euler's equation ``M_y = I_yy q' + (I_xx - I_zz) p r`` [N m].

    Parameters
    ----------
    qdot : array, shape (N,)
        Pitch acceleration [rad/s^2].
    I_yy : float
        Pitch inertia [kg m^2] (1 for per-unit inertia: the result is then ``M_y / I_yy``).
    p, r : array, shape (N,), optional
        Roll and yaw rates [rad/s]; the gyroscopic term is used only when both are given.
    ixx_minus_izz : float
        ``I_xx - I_zz`` [kg m^2] (in units of ``I_yy`` for per-unit inertia); 0 drops the term.
    """
    m = I_yy * np.asarray(qdot, dtype=float)
    if p is not None and r is not None and ixx_minus_izz != 0.0:
        m = m + ixx_minus_izz * p * r
    return m


@dataclass(frozen=True)
class PrepConfig:
    """Parameters of :func:`prepare` (science §7 defaults).

    Attributes
    ----------
    I_yy : pitch inertia [kg m^2], or None (the default) to identify per unit inertia
        (``I_yy = 1`` by convention, labelled ``"per-unit"``); never a guessed inertia
    rate_hz : uniform sample rate [Hz]
    bias_window_s : stationary window for the gyro bias [s] after the log start, or None
    cutoff_hz, order : Butterworth low-pass (forward-backward) of the rates and rotor signals
    ixx_minus_izz : ``I_xx - I_zz`` for the gyroscopic term [kg m^2] (0 = off; needs ``I_yy``)
    phases : :class:`sysid.phases.PhaseConfig` (flight phases, excitation, validation split)
    max_samples : most uniform samples to allocate (a larger log or rate is refused)
    holdout_s : time spans ``(start, end)`` [s, log time] kept out of training and validation
        (labelled ``held out``), e.g. the manoeuvres a validation compares the model with

    Examples
    --------
    >>> PrepConfig().inertia_convention, PrepConfig(I_yy=0.001).inertia_convention
    ('per-unit', 'given')
    """

    I_yy: float | None = None
    rate_hz: float = 500.0
    bias_window_s: tuple[float, float] | None = (0.0, 0.25)
    cutoff_hz: float = 100.0
    order: int = 4
    ixx_minus_izz: float = 0.0
    phases: PhaseConfig = field(default_factory=PhaseConfig)
    max_samples: float = MAX_SAMPLES
    holdout_s: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        spans = tuple((float(a), float(b)) for a, b in self.holdout_s)
        if not all(math.isfinite(a) and math.isfinite(b) and a <= b for a, b in spans):
            raise InputError(f"holdout_s = {self.holdout_s!r} is invalid: every span must be a "
                             "finite (start, end) with start <= end [s]")
        object.__setattr__(self, "holdout_s", spans)
        if self.I_yy is not None and not (math.isfinite(self.I_yy) and self.I_yy > 0):
            raise InputError(f"I_yy = {self.I_yy!r} is invalid: must be a finite number > 0 "
                             "kg m^2, or None for per-unit inertia")
        if not math.isfinite(self.ixx_minus_izz):
            raise InputError(f"ixx_minus_izz = {self.ixx_minus_izz!r} is invalid: must be "
                             "finite")
        if self.ixx_minus_izz != 0 and self.I_yy is None:
            raise InputError("ixx_minus_izz needs the pitch inertia I_yy (it is in kg m^2)")
        if not (math.isfinite(self.rate_hz) and 0 < self.rate_hz <= 1e5):
            raise InputError(f"rate_hz = {self.rate_hz!r} is invalid: must lie in (0, 1e5] Hz")

    @property
    def inertia_convention(self) -> str:
        """``"given"`` (moments in N m) or ``"per-unit"`` (``I_yy = 1``, moments in rad/s^2)."""
        return "per-unit" if self.I_yy is None else "given"

    @property
    def inertia(self) -> float:
        """The ``I_yy`` the moments are computed with [kg m^2] (1 for per-unit inertia)."""
        return 1.0 if self.I_yy is None else float(self.I_yy)


@dataclass(frozen=True)
class Prepared:
    """Result of :func:`prepare`: uniform, filtered signals, the phases and the segments.

    Attributes
    ----------
    t : (K,) [s]; q : (K,) filtered, bias-free rate [rad/s]; qdot : (K,) [rad/s^2]
    w : (K, 4) filtered rotor signals (with ``tau_s`` applied, see :meth:`with_lag`)
    cmd : (K, 4) or None, filtered commands; uq : (K,) ``w2 + w4 - w1 - w3``
    moment : (K,) measured ``M_y`` [N m], or ``M_y / I_yy`` [rad/s^2] per unit inertia
    bias : gyro bias removed [rad/s]; phases : :class:`sysid.phases.Phases`
    train, validation : index ranges of the fit and validation samples; segments : both
    tau_s : lag applied to the rotor signals (None: as logged)
    bias_note : where the gyro bias came from (:func:`stationary_bias`)
    stick : (K,) or None, pitch stick in [-1, 1] (resampled, not filtered): the instrument of
    the closed-loop estimators (:mod:`sysid.closed_loop`)
    w_logged : (K, 4) filtered rotor signals as logged; w_hold : (K, 4) or None, motor commands
    as step means for :meth:`with_lag` (motor-command logs only)
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    w: np.ndarray
    cmd: np.ndarray | None
    uq: np.ndarray
    moment: np.ndarray
    bias: float
    phases: Phases
    train: list[tuple[int, int]]
    validation: list[tuple[int, int]]
    config: PrepConfig = field(compare=False)
    w_logged: np.ndarray | None = field(default=None, repr=False, compare=False)
    w_hold: np.ndarray | None = field(default=None, repr=False, compare=False)
    tau_s: tuple[float, ...] | None = None
    stick: np.ndarray | None = field(default=None, repr=False, compare=False)
    bias_note: str = field(default="", compare=False)

    @property
    def segments(self) -> list[tuple[int, int]]:
        """Training and validation ranges, sorted."""
        return sorted(self.train + self.validation)

    @property
    def inertia_convention(self) -> str:
        """``"given"`` or ``"per-unit"`` (:attr:`PrepConfig.inertia_convention`)."""
        return self.config.inertia_convention

    def segment_times(self, segs: list[tuple[int, int]] | None = None) -> list[list[float]]:
        """Start and end time [s] of each segment."""
        segs = self.segments if segs is None else segs
        return [[float(self.t[lo]), float(self.t[hi - 1])] for lo, hi in segs]

    def with_lag(self, tau_s: tuple[float, ...] | float | None) -> Prepared:
        """A copy whose rotor signals are the logged motor commands through first-order lags.

        Each logged command holds until the next logged sample (as the flight controller
        applies it), so the lag is driven by the mean of that staircase over each step of the
        grid (exact for a hold, up to the weighting of the step by the lag itself, a shift of
        ``dt^2 / (12 tau)``), and the result is low-passed like the gyro.

        Parameters
        ----------
        tau_s : float, 4 floats, or None
            One time constant for all motors, one per motor [s], or None for the signals as
            logged.

        Raises
        ------
        InputError
            When the rotor signals are measured speeds (nothing to lag).
        """
        base = self.w if self.w_logged is None else self.w_logged
        if tau_s is None:
            return replace(self, w=base, uq=base @ UQ_SIGNS, w_logged=base, tau_s=None)
        if self.w_hold is None:
            raise InputError("a rotor lag applies to motor-command logs only (these rotor "
                             "signals are measured speeds)")
        taus = (float(tau_s),) * 4 if np.ndim(tau_s) == 0 else tuple(map(float, tau_s))
        c = self.config
        dt = 1.0 / c.rate_hz
        y = np.column_stack([first_order_lag(self.w_hold[:, i], taus[i], dt,
                                             self.w_hold[0, i]) for i in range(4)])
        w = lowpass(y, c.rate_hz, c.cutoff_hz, c.order)
        return replace(self, w=w, uq=w @ UQ_SIGNS, w_logged=base, tau_s=taus)



def prepare(log: FlightLog, config: PrepConfig | None = None) -> Prepared:
    """Run the science §7 chain on a log: resample, de-bias, filter, differentiate, moment, phases.

    Parameters
    ----------
    log : FlightLog
    config : PrepConfig, optional
        Default: per-unit inertia and the defaults of :class:`PrepConfig`.

    Raises
    ------
    WorkSizeError
        The uniform grid would exceed ``config.max_samples`` (checked before allocating).
    LogError
        The log is too short, has no flight, or too little airborne excitation.
    """
    c = config or PrepConfig()
    size = resample_size(log.t[0], log.t[-1], c.rate_hz)
    if size > c.max_samples:
        raise WorkSizeError(f"{log.source}: resampling {log.duration_s:.4g} s at {c.rate_hz:g} Hz "
                            f"needs {size:.3g} samples, above the limit {c.max_samples:.3g}")
    if size < 50:
        raise LogError(f"{log.source}: log is too short ({log.duration_s:.3f} s) for "
                       f"identification at {c.rate_hz:g} Hz")
    cols = {"q": log.q[:, None], "w": log.w}
    for name in ("cmd", "p", "r", "throttle", "acc", "armed", "stick"):
        v = getattr(log, name)
        if v is not None:
            cols[name] = np.asarray(v, float).reshape(log.n, -1)
    widths = {k: v.shape[1] for k, v in cols.items()}
    t, x = resample(log.t, np.concatenate(list(cols.values()), axis=1), c.rate_hz)
    sig, k = {}, 0
    for name, wdt in widths.items():
        sig[name] = x[:, k:k + wdt] if wdt > 1 else x[:, k]
        k += wdt
    bias, bias_note = stationary_bias(t, sig["q"], c.bias_window_s)
    filt = [n for n in ("q", "w", "cmd", "p", "r") if n in sig]
    xf = lowpass(np.column_stack([sig[n] for n in filt]), c.rate_hz, c.cutoff_hz, c.order)
    f, k = {}, 0
    for name in filt:
        wdt = widths[name]
        f[name] = xf[:, k:k + wdt] if wdt > 1 else xf[:, k]
        k += wdt
    q = f["q"] - bias
    dt = 1.0 / c.rate_hz
    qdot = derivative(q, dt)
    rates = np.column_stack([f[n] for n in ("q", "p", "r") if n in f])
    angacc = np.abs(derivative(rates, dt)).max(axis=1)
    moment = pitch_moment(qdot, c.inertia, f.get("p"), f.get("r"), c.ixx_minus_izz)
    motor = sig["cmd"] if "cmd" in sig else sig["w"]
    held = np.zeros(t.size, bool)
    for a, b in c.holdout_s:
        held |= (t >= a) & (t <= b)
    mo = log.meta.get("motor_output")
    w = f["w"]
    phases = detect_phases(
        c.rate_hz, angacc, w @ UQ_SIGNS,
        throttle=sig.get("throttle"),
        motor=motor.mean(axis=1),
        motor_limits=(float(mo[0]), float(mo[1])) if isinstance(mo, list) else None,
        acc_norm=np.linalg.norm(sig["acc"], axis=1) if "acc" in sig else None,
        armed=sig["armed"] > 0.5 if "armed" in sig else None,
        gap=gap_mask(log.t, t), held=held, config=c.phases, source=log.source or "log")
    return Prepared(t=t, q=q, qdot=qdot, w=w, cmd=f.get("cmd"), uq=w @ UQ_SIGNS,
                    moment=moment, bias=bias, phases=phases,
                    train=runs(phases.mask("train")), validation=runs(phases.mask("validation")),
                    config=c, w_logged=w,
                    w_hold=hold_means(log.t, log.w, t) if log.input == "motor" else None,
                    stick=sig.get("stick"), bias_note=bias_note)


def sample_accounting(prep: Prepared) -> dict:
    """How many samples of the log and of its flights were used, and why the rest were not.

    Returns
    -------
    dict
        ``{"rate_hz", "total", "airborne", "used", "train", "validation", "by_label"}``, sample
        counts on the uniform grid; ``airborne`` counts every sample inside a flight.
    """
    counts = prep.phases.counts()
    airborne = sum(b - a for a, b in prep.phases.flights)
    return {"rate_hz": prep.config.rate_hz, "total": int(prep.t.size), "airborne": airborne,
            "used": counts["train"] + counts["validation"], "train": counts["train"],
            "validation": counts["validation"], "by_label": counts}
