"""Compiled (numba) sweep of the minimum-time solver (:mod:`reach.levelset.mintime`): one Jacobi
value-iteration step over all nodes, the candidate inputs' interpolated values taken in the
order and with the operations of the array code it replaces, so its values are the same."""

from __future__ import annotations

import numba
import numpy as np

from reach.levelset.kernels import JIT_OPTIONS as _JIT

__all__ = ["sweep"]


@numba.njit(**_JIT)
def _sweep(t, corners, weights, dt, valid, cap, new):  # pragma: no cover - compiled
    change = -np.inf
    for i in range(t.shape[0]):
        best = t[i]
        for v in range(corners.shape[1]):
            acc = weights[i, v, 0] * t[corners[i, v, 0]]
            for j in range(1, corners.shape[2]):
                acc += weights[i, v, j] * t[corners[i, v, j]]
            acc += dt[i, v]
            val = acc if valid[i, v] else cap
            if val < best or val != val:            # np.minimum: a NaN wins
                best = val
        if best > cap:
            best = cap
        new[i] = best
        d = t[i] - best
        if d > change or d != d:                    # np.max: a NaN wins
            change = d
    return change


def sweep(t: np.ndarray, corners: np.ndarray, weights: np.ndarray, dt: np.ndarray,
          valid: np.ndarray, cap: float) -> tuple[np.ndarray, float]:
    """``new = min(cap, t, min_v where(valid_v, dt_v + sum_j w_vj t[c_vj], cap))`` per node,
    and the largest decrease ``max(t - new)``.

    Parameters
    ----------
    t : array (n,)
        Times of the nodes [s].
    corners : unsigned int array (n, V, K)
        Flat node indices of the ``K`` interpolation corners of each node's foot per
        candidate input ``v`` (node-major: one node's data is contiguous, 3-10x faster than
        input-major; unsigned, so that numba does not guard against negative indices).
    weights : array (n, V, K)
        Their multilinear weights (0 where the foot is invalid).
    dt : array (n, V)
        Step of each node and input [s].
    valid : bool array (n, V)
        Whether the step may be used.
    cap : float
        The clip value [s].
    """
    new = np.empty_like(t)
    change = _sweep(t, corners, weights, dt, valid, float(cap), new)
    return new, float(change)
