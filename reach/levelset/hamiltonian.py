"""Lax-Friedrichs numerical Hamiltonian with global or local dissipation.

For ``V_t + H(x, grad V) = 0`` and one-sided gradients ``p-``, ``p+`` (one pair per axis)::

    H_LF = H(x, (p- + p+) / 2) - sum_k alpha_k (p+_k - p-_k) / 2

with ``alpha_k >= max |dH/dp_k|`` (Crandall & Lions; Osher & Shu). For ``H = max_u p . f`` the
bound is ``max_u |f_k(x, u)|`` (:meth:`Dynamics.partial_max`):

``"global"``  the maximum of that bound over the whole grid (one number per axis): the most
              dissipative and most robust choice, as the Level-Set Toolbox's default;
``"local"``   the state-local bound at each node, maximized over all inputs (less smearing
              where the dynamics are slow, e.g. near ``x2 = 0`` for the double integrator).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from reach.levelset.dynamics import Dynamics
from sysid.errors import InputError

DISSIPATIONS: tuple[str, ...] = ("global", "local")


def dissipation_coefficients(dynamics: Dynamics, coords: Sequence[np.ndarray],
                             kind: str) -> tuple[np.ndarray | float, ...]:
    """``alpha_k`` per axis: a float (``"global"``) or a broadcastable array (``"local"``)."""
    if kind not in DISSIPATIONS:
        raise InputError(f"dissipation = {kind!r} is unknown: choose global or local")
    bounds = dynamics.partial_max(coords)
    if kind == "global":
        return tuple(float(np.max(b)) for b in bounds)
    return tuple(np.asarray(b, float) for b in bounds)


def lax_friedrichs(dynamics: Dynamics, coords: Sequence[np.ndarray],
                   p_sum: Sequence[np.ndarray], p_diff: Sequence[np.ndarray],
                   alpha: Sequence[np.ndarray | float], maximize: bool,
                   sign: float = 1.0, work: dict | None = None, scale: float = 1.0
                   ) -> np.ndarray:
    """``scale * (sign * H(x, p_avg) - sum_k alpha_k (p+_k - p-_k) / 2)``, ``H`` max or min
    over u.

    Parameters
    ----------
    coords : tuple of d broadcastable arrays
        Node states.
    p_sum, p_diff : tuples of d arrays, grid shape
        ``p- + p+`` and ``p+ - p-`` of the one-sided gradients
        (:func:`reach.levelset.derivatives.sum_and_difference`).
    alpha : tuple of d floats or arrays
        Dissipation coefficients (:func:`dissipation_coefficients`).
    maximize : bool
        Take ``max_u`` (else ``min_u``) of ``p . f``.
    sign : {1.0, -1.0}
        The time-reversed Hamiltonian ``-min_u p . f`` of the BRS has ``sign = -1,
        maximize = False`` and the same ``alpha``.
    work : dict, optional
        Scratch buffers reused between calls (one dict per thread); the result is then a view
        into it, valid until the next call with the same ``work``. Same values either way.
    scale : float
        Factor applied in the final scaling (the solver passes ``-dt``).
    """
    if sign not in (1.0, -1.0):
        raise ValueError(f"sign = {sign!r} is invalid: must be 1 or -1")
    dtype, shape = p_sum[0].dtype, p_sum[0].shape

    def buf(key):
        if work is None:
            return np.empty(shape, dtype)
        k = ("lf", key, shape, dtype)
        a = work.get(k)
        if a is None:
            a = work[k] = np.empty(shape, dtype)
        return a

    # H(x, p_avg) = H(x, p- + p+) / 2 (degree-1 homogeneity): the halving joins the
    # dissipation's in one final scaling, out = sign/2 (H(x, p- + p+) -+ sum alpha (p+ - p-))
    out = dynamics.hamiltonian(coords, p_sum, maximize, out=buf("h"))
    d = buf("d")
    acc = np.add if sign < 0 else np.subtract
    for a, pd in zip(alpha, p_diff):
        if np.ndim(a) == 0 and a == 1.0:
            acc(out, pd, out=out)
        else:
            acc(out, np.multiply(pd, a, out=d), out=out)
    out *= 0.5 * sign * scale
    return out
