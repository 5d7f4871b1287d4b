"""Bang-equivalent arcs and switch times of a piecewise-constant control (numpy only)."""

from __future__ import annotations

import numpy as np

from ocp.solution import merge_arcs, switch_times_of

__all__ = ["bang_arcs", "switch_times"]


def bang_arcs(signal: np.ndarray, h: float | np.ndarray, lo: float, hi: float,
              tol: float = 1e-3) -> tuple[tuple[float, float], ...]:
    """Bang-equivalent arcs ``(bound, duration [s])`` of a piecewise-constant control.

    Every interval is replaced by bang pieces with the same integral: an interval at a bound
    (within ``tol`` of the range) is one piece; a run of intermediate intervals becomes the
    previous bound for its share of the run, then the other bound (split around the other bound
    when the run is followed by the previous bound again). Pieces of one bound are merged.

    Parameters
    ----------
    signal : array, shape (N,)
        Control values on the intervals (units of ``lo``, ``hi``).
    h : float or array, shape (N,)
        Interval length(s) [s] (an array for a non-uniform grid).
    lo, hi : float
        Bounds of the control.
    tol : float
        Relative distance to a bound that counts as "at the bound".

    Returns
    -------
    tuple of (float, float)
        ``(lo or hi, duration [s])`` per arc, in time order.
    """
    s = np.clip((np.asarray(signal, float) - lo) / (hi - lo), 0.0, 1.0)
    hs = np.broadcast_to(np.asarray(h, float), s.shape)
    n = s.size
    label = np.where(s >= 1 - tol, 1, np.where(s <= tol, 0, -1))
    pieces: list[tuple[int, float]] = []
    k = 0
    while k < n:
        if label[k] >= 0:
            pieces.append((int(label[k]), float(hs[k])))
            k += 1
            continue
        j = k
        while j < n and label[j] < 0:
            j += 1
        t_hi = float(np.sum(hs[k:j] * s[k:j]))
        t_lo = float(np.sum(hs[k:j] * (1 - s[k:j])))
        nxt = int(label[j]) if j < n else None
        if pieces:
            prev = pieces[-1][0]
        elif nxt is not None:
            prev = 1 - nxt
        else:
            prev = 1 if t_hi >= t_lo else 0
        t_prev, t_other = (t_hi, t_lo) if prev == 1 else (t_lo, t_hi)
        if nxt is not None and nxt == prev:
            pieces += [(prev, 0.5 * t_prev), (1 - prev, t_other), (prev, 0.5 * t_prev)]
        else:
            pieces += [(prev, t_prev), (1 - prev, t_other)]
        k = j
    bounds = (float(lo), float(hi))
    return merge_arcs([bounds[b] for b, _ in pieces], [d for _, d in pieces],
                      1e-12 * float(np.min(hs, initial=1.0)))


def switch_times(signal: np.ndarray, h: float, lo: float, hi: float,
                 tol: float = 1e-3) -> list[float]:
    """Bang-equivalent switch times [s] from the start of a piecewise-constant control.

    The inner ends of :func:`bang_arcs` (same parameters).

    Examples
    --------
    >>> [round(t, 6) for t in switch_times([1.0, 1.0, -0.3, -1.0], 0.1, -1.0, 1.0)]
    [0.235]
    """
    return list(switch_times_of(bang_arcs(signal, h, lo, hi, tol)))
