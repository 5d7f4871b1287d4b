"""Signal operations on logged channels (science §7): resampling to a uniform rate, gaps,
zero-phase low-pass, derivatives, the exact first-order lag, held-command means and segment
concatenation. Times in s, rates in Hz; arrays have time along axis 0.
"""

from __future__ import annotations

import math

import numpy as np

from sysid.errors import InputError

__all__ = ["resample_size", "resample", "gap_mask", "lowpass", "derivative", "first_order_lag",
           "concat", "hold_means", "MAX_SAMPLES", "GAP_STEPS"]

#: most uniform samples :func:`prepare` allocates (about 8 GB of filtered channels)
MAX_SAMPLES = 5e7
#: a sample interpolated between raw samples further apart than this many median steps
#: (and at least 10 ms) lies in a gap
GAP_STEPS = 5.0


def resample_size(t0: float, t1: float, rate_hz: float) -> float:
    """Number of samples of the uniform grid from ``t0`` to ``t1`` [s] at ``rate_hz`` [Hz]
    (a float, so that absurd sizes do not overflow)."""
    return math.floor((t1 - t0) * rate_hz + 1e-9) + 1.0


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
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise InputError(f"rate_hz = {rate_hz!r} is invalid: must be a finite number > 0 Hz")
    k = int(resample_size(t[0], t[-1], rate_hz))
    tu = t[0] + np.arange(k) / rate_hz
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        return tu, np.interp(tu, t, x)
    return tu, np.stack([np.interp(tu, t, x[:, j]) for j in range(x.shape[1])], axis=1)


def gap_mask(t: np.ndarray, tu: np.ndarray) -> np.ndarray:
    """Uniform samples ``tu`` (K,) that lie between raw samples ``t`` (N,) further apart than
    ``GAP_STEPS`` median steps and 10 ms: interpolated across a gap, not measured."""
    dt = np.diff(t)
    big = dt > max(GAP_STEPS * float(np.median(dt)), 0.01)
    if not big.any():
        return np.zeros(tu.shape, bool)
    i = np.clip(np.searchsorted(t, tu, side="right") - 1, 0, len(dt) - 1)
    return big[i] & (tu > t[i])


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
        raise InputError(f"cutoff_hz = {cutoff_hz!r} is invalid: must lie in (0, "
                         f"{0.5 * rate_hz:g}) Hz (the Nyquist frequency)")
    from scipy.signal import butter, sosfiltfilt  # here: scipy.signal takes 0.4 s to import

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


def first_order_lag(u: np.ndarray, tau: float, dt: float, y0: float | np.ndarray | None = None
                    ) -> np.ndarray:
    """Response of ``tau y' + y = u`` with ``u`` held over each step (exact ZOH).

    ``y[k+1] = a y[k] + (1 - a) u[k]``, ``a = exp(-dt / tau)``, ``y[0] = y0`` (default
    ``u[0]``); ``tau = 0`` returns ``u``. Works along axis 0 of ``u``, shape (N,) or (N, m).

    Examples
    --------
    >>> first_order_lag(np.array([0.0, 1.0, 1.0, 1.0]), 1.0, 1.0).round(4).tolist()
    [0.0, 0.0, 0.6321, 0.8647]
    """
    u = np.asarray(u, float)
    if tau == 0:
        return u.copy()
    a = math.exp(-dt / tau)
    y0 = u[0] if y0 is None else np.broadcast_to(np.asarray(y0, float), u.shape[1:])
    from scipy.signal import lfilter

    y, _ = lfilter([0.0, 1.0 - a], [1.0, -a], u, axis=0, zi=np.asarray(a * y0)[None])
    y[0] = y0
    return y


def concat(segments: list[tuple[int, int]], *arrays: np.ndarray) -> list[np.ndarray]:
    """Concatenate the samples of ``segments`` of each array (axis 0)."""
    idx = (np.concatenate([np.arange(lo, hi) for lo, hi in segments]) if segments
           else np.zeros(0, dtype=np.intp))
    return [a[idx] for a in arrays]


def hold_means(t: np.ndarray, u: np.ndarray, tu: np.ndarray) -> np.ndarray:
    """Mean over each grid step ``[tu[k], tu[k+1])`` of signals held from one raw sample to the
    next, shape (K, m) (the last row repeats the last raw value).

    Parameters
    ----------
    t : array, shape (N,)
        Raw sample times [s].
    u : array, shape (N, m)
        Raw values, each held until the next raw sample.
    tu : array, shape (K,)
        Uniform grid inside ``[t[0], t[-1]]`` [s].

    Examples
    --------
    >>> hold_means(np.array([0.0, 1.0, 2.0]), np.array([[0.0], [2.0], [5.0]]),
    ...            np.array([0.0, 1.5, 2.0]))[:, 0].tolist()
    [0.6666666666666666, 2.0, 5.0]
    """
    u = np.asarray(u, float)
    area = np.concatenate([np.zeros((1, u.shape[1])), np.cumsum(u[:-1] * np.diff(t)[:, None],
                                                                 axis=0)])
    a = np.column_stack([np.interp(tu, t, area[:, j]) for j in range(u.shape[1])])
    out = np.empty_like(a)
    out[:-1] = np.diff(a, axis=0) / np.diff(tu)[:, None]
    out[-1] = u[-1]
    return out
