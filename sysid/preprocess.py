"""Preprocessing of flight logs for identification (SPEC §7), one function per step.

Thesis order: :func:`resample` to a uniform rate, :func:`gyro_bias` on a stationary window,
:func:`lowpass` (Butterworth, forward-backward), :func:`derivative`, :func:`pitch_moment`,
:func:`excitation_segments` around the peaks of ``|M_y|`` and :func:`train_validation_split`.
:func:`prepare` chains them with the parameters of :class:`PrepConfig`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.signal import butter, find_peaks, sosfiltfilt

from sysid.logs import FlightLog, LogError
from sysid.models import UQ_SIGNS


def resample(t: np.ndarray, x: np.ndarray, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Linear interpolation onto a uniform time grid.

    Parameters
    ----------
    t : array, shape (N,)
        Strictly increasing sample times [s].
    x : array, shape (N,) or (N, m)
        Signals sampled at ``t``.
    rate_hz : float
        New sample rate [Hz], > 0.

    Returns
    -------
    tu : array, shape (K,)
        ``t[0] + k / rate_hz`` for all ``k`` with ``tu <= t[-1]``.
    xu : array, shape (K,) or (K, m)

    Examples
    --------
    >>> tu, xu = resample(np.array([0.0, 1.0]), np.array([0.0, 2.0]), 4.0)
    >>> xu.tolist()
    [0.0, 0.5, 1.0, 1.5, 2.0]
    """
    if not rate_hz > 0:
        raise ValueError(f"rate_hz = {rate_hz!r} is invalid: must be > 0 Hz")
    k = int(np.floor((t[-1] - t[0]) * rate_hz + 1e-9)) + 1
    tu = t[0] + np.arange(k) / rate_hz
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        return tu, np.interp(tu, t, x)
    return tu, np.stack([np.interp(tu, t, x[:, j]) for j in range(x.shape[1])], axis=1)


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


def lowpass(x: np.ndarray, rate_hz: float, cutoff_hz: float = 100.0, order: int = 4
            ) -> np.ndarray:
    """Zero-phase Butterworth low-pass (``butter`` + ``sosfiltfilt``) along axis 0.

    Parameters
    ----------
    x : array, shape (N,) or (N, m)
    rate_hz : float
        Sample rate [Hz].
    cutoff_hz : float
        -3 dB frequency of the single pass [Hz], below the Nyquist frequency.
    order : int
        Filter order of the single pass (the forward-backward pass doubles the attenuation).
    """
    if not 0 < cutoff_hz < 0.5 * rate_hz:
        raise ValueError(f"cutoff_hz = {cutoff_hz!r} is invalid: must lie in (0, "
                         f"{0.5 * rate_hz:g}) Hz (the Nyquist frequency)")
    sos = butter(order, cutoff_hz, btype="low", fs=rate_hz, output="sos")
    padlen = min(3 * (2 * len(sos) + 1), x.shape[0] - 1)
    return sosfiltfilt(sos, x, axis=0, padlen=padlen)


def derivative(x: np.ndarray, dt: float) -> np.ndarray:
    """Time derivative by central finite differences (one-sided at the ends).

    Parameters
    ----------
    x : array, shape (N,) or (N, m)
    dt : float
        Uniform sample step [s].
    """
    return np.gradient(x, dt, axis=0)


def pitch_moment(qdot: np.ndarray, I_yy: float, p: np.ndarray | None = None,
                 r: np.ndarray | None = None, ixx_minus_izz: float = 0.0) -> np.ndarray:
    """Pitching moment from Euler's equation ``M_y = I_yy q' + (I_xx - I_zz) p r`` [N m].

    Parameters
    ----------
    qdot : array, shape (N,)
        Pitch acceleration [rad/s^2].
    I_yy : float
        Pitch inertia [kg m^2].
    p, r : array, shape (N,), optional
        Roll and yaw rates [rad/s]; the gyroscopic term is used only when both are given.
    ixx_minus_izz : float
        ``I_xx - I_zz`` [kg m^2]; 0 (default) drops the term.
    """
    m = I_yy * np.asarray(qdot, dtype=float)
    if p is not None and r is not None and ixx_minus_izz != 0.0:
        m = m + ixx_minus_izz * p * r
    return m


def excitation_segments(t: np.ndarray, moment: np.ndarray, height_frac: float = 0.25,
                        margin_before_s: float = 0.3, margin_after_s: float = 0.3,
                        min_length_s: float = 0.1) -> list[tuple[int, int]]:
    """Index ranges around the peaks of ``|M_y - median(M_y)|`` (the excitation manoeuvres).

    Every peak above ``height_frac`` times the largest one opens a window from
    ``margin_before_s`` before to ``margin_after_s`` after it; overlapping windows merge.

    Parameters
    ----------
    t : array, shape (N,)
        Uniform times [s].
    moment : array, shape (N,)
        Moment [N m].
    height_frac : float
        Peak threshold relative to the largest peak, in (0, 1].
    margin_before_s, margin_after_s : float
        Window margins [s].
    min_length_s : float
        Shorter merged windows are dropped [s].

    Returns
    -------
    list of (start, stop)
        Half-open index ranges, sorted, disjoint.
    """
    if not 0 < height_frac <= 1:
        raise ValueError(f"height_frac = {height_frac!r} is invalid: must lie in (0, 1]")
    dt = float(np.median(np.diff(t)))
    a = np.abs(moment - np.median(moment))
    if not np.any(a > 0):
        return []
    peaks, _ = find_peaks(a, height=height_frac * a.max(), distance=max(1, int(0.02 / dt)))
    if peaks.size == 0:
        peaks = np.array([int(np.argmax(a))])
    nb, na = int(round(margin_before_s / dt)), int(round(margin_after_s / dt))
    out: list[list[int]] = []
    for pk in peaks:
        lo, hi = max(0, pk - nb), min(len(t), pk + na + 1)
        if out and lo <= out[-1][1]:
            out[-1][1] = max(out[-1][1], hi)
        else:
            out.append([lo, hi])
    min_n = int(round(min_length_s / dt))
    return [(lo, hi) for lo, hi in out if hi - lo >= max(min_n, 2)]


def train_validation_split(segments: list[tuple[int, int]], validation_fraction: float = 0.3
                           ) -> tuple[list[tuple[int, int]], list[tuple[int, int]]]:
    """Split segments in time: the last ``validation_fraction`` of the samples validate.

    The cut falls on a segment boundary when there are several segments (the one closest to the
    requested fraction, keeping at least one segment on each side); a single segment is cut in
    two.

    Parameters
    ----------
    segments : list of (start, stop)
    validation_fraction : float
        In [0, 1); 0 gives no validation set.

    Returns
    -------
    train, validation : lists of (start, stop)
    """
    if not 0 <= validation_fraction < 1:
        raise ValueError(f"validation_fraction = {validation_fraction!r} is invalid: must lie in "
                         "[0, 1)")
    if validation_fraction == 0 or not segments:
        return list(segments), []
    sizes = np.array([hi - lo for lo, hi in segments], dtype=float)
    total = sizes.sum()
    if len(segments) == 1:
        lo, hi = segments[0]
        cut = lo + int(round((1 - validation_fraction) * (hi - lo)))
        return [(lo, cut)], [(cut, hi)]
    before = np.cumsum(sizes)[:-1] / total          # train fraction for a cut after seg i
    i = int(np.argmin(np.abs(before - (1 - validation_fraction))))
    return list(segments[: i + 1]), list(segments[i + 1:])


def concat(segments: list[tuple[int, int]], *arrays: np.ndarray) -> list[np.ndarray]:
    """Concatenate the samples of ``segments`` of each array (axis 0)."""
    idx = (np.concatenate([np.arange(lo, hi) for lo, hi in segments]) if segments
           else np.zeros(0, dtype=np.intp))
    return [a[idx] for a in arrays]


@dataclass(frozen=True)
class PrepConfig:
    """Parameters of :func:`prepare` (SPEC §7 defaults).

    Attributes
    ----------
    rate_hz : uniform sample rate [Hz]
    bias_window_s : stationary window for the gyro bias [s] after the log start, or None
    cutoff_hz, order : Butterworth low-pass (forward-backward) of q and the rotor signals
    I_yy : pitch inertia [kg m^2]
    ixx_minus_izz : ``I_xx - I_zz`` for the gyroscopic term [kg m^2] (0 = off)
    height_frac, margin_before_s, margin_after_s, min_length_s : :func:`excitation_segments`
    validation_fraction : :func:`train_validation_split`
    """

    rate_hz: float = 500.0
    bias_window_s: tuple[float, float] | None = (0.0, 0.25)
    cutoff_hz: float = 100.0
    order: int = 4
    I_yy: float = 0.000916
    ixx_minus_izz: float = 0.0
    height_frac: float = 0.25
    margin_before_s: float = 0.3
    margin_after_s: float = 0.3
    min_length_s: float = 0.1
    validation_fraction: float = 0.3


@dataclass(frozen=True)
class Prepared:
    """Result of :func:`prepare`: uniform, filtered signals and the excitation segments.

    Attributes
    ----------
    t : (K,) [s]; q : (K,) filtered, bias-free rate [rad/s]; qdot : (K,) [rad/s^2]
    w : (K, 4) filtered rotor signals; cmd : (K, 4) or None, filtered commands
    uq : (K,) ``w2 + w4 - w1 - w3``; moment : (K,) measured ``M_y`` [N m]
    bias : gyro bias removed [rad/s]; segments, train, validation : index ranges
    """

    t: np.ndarray
    q: np.ndarray
    qdot: np.ndarray
    w: np.ndarray
    cmd: np.ndarray | None
    uq: np.ndarray
    moment: np.ndarray
    bias: float
    segments: list[tuple[int, int]]
    train: list[tuple[int, int]]
    validation: list[tuple[int, int]]
    config: PrepConfig = field(compare=False)

    def segment_times(self, segs: list[tuple[int, int]] | None = None) -> list[list[float]]:
        """Start and end time [s] of each segment."""
        segs = self.segments if segs is None else segs
        return [[float(self.t[lo]), float(self.t[hi - 1])] for lo, hi in segs]


def prepare(log: FlightLog, config: PrepConfig | None = None) -> Prepared:
    """Run the SPEC §7 chain on a log: resample, de-bias, filter, differentiate, moment, segment.

    Raises
    ------
    LogError
        The log is too short for the filter or holds no excitation.
    """
    c = config or PrepConfig()
    if log.duration_s * c.rate_hz < 50:
        raise LogError(f"{log.source}: log is too short ({log.duration_s:.3f} s) for "
                       f"identification at {c.rate_hz:g} Hz")
    cols = [log.q[:, None], log.w]
    if log.cmd is not None:
        cols.append(log.cmd)
    if log.p is not None and log.r is not None:
        cols += [log.p[:, None], log.r[:, None]]
    t, x = resample(log.t, np.concatenate(cols, axis=1), c.rate_hz)
    q_raw = x[:, 0]
    bias = 0.0 if c.bias_window_s is None else gyro_bias(t, q_raw, c.bias_window_s)
    x[:, 0] = q_raw - bias
    xf = lowpass(x, c.rate_hz, c.cutoff_hz, c.order)
    q, w = xf[:, 0], xf[:, 1:5]
    k = 5
    cmd = None
    if log.cmd is not None:
        cmd, k = xf[:, 5:9], 9
    p = r = None
    if log.p is not None and log.r is not None:
        p, r = xf[:, k], xf[:, k + 1]
    qdot = derivative(q, 1.0 / c.rate_hz)
    moment = pitch_moment(qdot, c.I_yy, p, r, c.ixx_minus_izz)
    segs = excitation_segments(t, moment, c.height_frac, c.margin_before_s, c.margin_after_s,
                               c.min_length_s)
    if not segs:
        raise LogError(f"{log.source}: no excitation found (the moment is constant)")
    train, val = train_validation_split(segs, c.validation_fraction)
    return Prepared(t=t, q=q, qdot=qdot, w=w, cmd=cmd, uq=w @ UQ_SIGNS,
                    moment=moment, bias=bias, segments=segs, train=train, validation=val,
                    config=c)


def lag_proxy(log: FlightLog, tau_s: tuple[float, float, float, float]) -> FlightLog:
    """Rotor-speed proxy from motor commands through first-order lags ``tau_i w' + w = cmd``.

    Without eRPM telemetry the motor commands lead the rotor speeds by the rotor lag; passing
    them through the model's own actuator lags (SPEC 1.2) gives a proxy in command units that is
    in phase with the rotor thrust. The lags are an assumption, not identified from the log.

    Parameters
    ----------
    log : FlightLog
        With ``input == "motor"``.
    tau_s : 4 floats
        Time constants of motors 1-4 [s], > 0.

    Returns
    -------
    FlightLog
        Same log with ``w`` replaced by the lagged commands (exact ZOH response, started at the
        first command) and ``meta["proxy_tau_s"]`` set.
    """
    if log.input != "motor":
        raise LogError("a lag proxy applies to motor-command inputs only (--input motor)")
    w = np.empty_like(log.w)
    dt = np.diff(log.t)
    for i, tau in enumerate(tau_s):
        if not tau > 0:
            raise ValueError(f"tau_s[{i}] = {tau!r} is invalid: must be > 0 s")
        a = np.exp(-dt / tau)
        y = np.empty(log.n)
        y[0] = log.w[0, i]
        u = log.w[:, i]
        for k in range(log.n - 1):      # non-uniform steps: a scalar recursion per sample
            y[k + 1] = a[k] * y[k] + (1.0 - a[k]) * u[k]
        w[:, i] = y
    return FlightLog(t=log.t, q=log.q, w=w, cmd=log.cmd, p=log.p, r=log.r, input=log.input,
                     source=log.source, meta={**log.meta, "proxy_tau_s": list(tau_s)})
