"""TVD (strong-stability-preserving) Runge-Kutta time stepping, orders 1-3, and the CFL step.

Shu & Osher's schemes for ``y' = L(y)``:

order 1  ``y1 = y + dt L(y)`` (forward Euler)
order 2  ``y1 = y + dt L(y)``, ``y_new = (y + y1 + dt L(y1)) / 2`` (Heun)
order 3  ``y1 = y + dt L(y)``, ``y2 = 3/4 y + 1/4 (y1 + dt L(y1))``,
         ``y_new = 1/3 y + 2/3 (y2 + dt L(y2))``

Each is a convex combination of forward-Euler steps, so it is TVD under the Euler CFL limit.
:data:`TVD_STAGES` holds the stage coefficients and :func:`stage_update` applies one stage, so a
caller can evaluate ``L`` and update the stage block by block (the solver does so per slab).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from sysid.errors import InputError


def cfl_step(cfl: float, bounds: Sequence[np.ndarray | float], spacing: Sequence[float]
             ) -> float:
    """Largest stable step [s]: ``cfl / max_x sum_k bound_k(x) / h_k``.

    Parameters
    ----------
    cfl : float
        CFL number in (0, 1].
    bounds : tuple of d floats or arrays
        ``max_u |f_k|`` per axis (state units / s).
    spacing : tuple of d floats
        Grid spacing per axis.
    """
    if not 0 < cfl <= 1.0:
        raise InputError(f"cfl = {cfl!r} is invalid: must lie in (0, 1]")
    rate = 0.0
    for b, h in zip(bounds, spacing):
        rate = rate + np.asarray(b, float) / h
    rmax = float(np.max(rate))
    if not rmax > 0:
        raise InputError("dynamics are identically zero: nothing to integrate")
    return cfl / rmax


TVD_STAGES: dict[int, tuple[tuple[float, float], ...]] = {
    1: ((0.0, 1.0),),
    2: ((0.0, 1.0), (0.5, 0.5)),
    3: ((0.0, 1.0), (0.75, 0.25), (1.0 / 3.0, 2.0 / 3.0)),
}
"""Per order, the stages ``(a, b)`` of ``y_s = a y_0 + b (y_{s-1} + dt L(y_{s-1}))``."""
ORDERS: tuple[int, ...] = tuple(TVD_STAGES)


def stage_update(out: np.ndarray, y0: np.ndarray, y_prev: np.ndarray, dl: np.ndarray,
                 a: float, b: float) -> np.ndarray:
    """One TVD Runge-Kutta stage: ``out = a y0 + b (y_prev + dl)`` with ``dl = dt L(y_prev)``.

    ``dl`` is overwritten; ``out`` may be the same array as ``y0`` or ``y_prev``.

    Examples
    --------
    >>> y, dt = np.array([1.0]), 0.1          # y' = -y, one RK3 step
    >>> y0, s = y.copy(), y.copy()
    >>> for a, b in TVD_STAGES[3]:
    ...     s = stage_update(s, y0, s, -dt * s, a, b)
    >>> bool(abs(s[0] - np.exp(-dt)) < dt ** 4)
    True
    """
    if a == 0.0 and b == 1.0:
        return np.add(y_prev, dl, out=out)
    dl += y_prev
    np.multiply(y0, a / b, out=out)          # b > 0 in every stage
    out += dl
    out *= b
    return out
