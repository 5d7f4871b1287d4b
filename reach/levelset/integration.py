"""TVD (strong-stability-preserving) Runge-Kutta time stepping, orders 1-3, and the CFL step.

Shu & Osher's schemes for ``y' = L(y)``:

order 1  ``y1 = y + dt L(y)`` (forward Euler)
order 2  ``y1 = y + dt L(y)``, ``y_new = (y + y1 + dt L(y1)) / 2`` (Heun)
order 3  ``y1 = y + dt L(y)``, ``y2 = 3/4 y + 1/4 (y1 + dt L(y1))``,
         ``y_new = 1/3 y + 2/3 (y2 + dt L(y2))``

Each is a convex combination of forward-Euler steps, so it is TVD under the Euler CFL limit.
The stage values are written into one work array in place; ``L`` may update only a part of it
(a box), the rest stays as it is.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

ORDERS: tuple[int, ...] = (1, 2, 3)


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
        raise ValueError(f"cfl = {cfl!r} is invalid: must lie in (0, 1]")
    rate = 0.0
    for b, h in zip(bounds, spacing):
        rate = rate + np.asarray(b, float) / h
    rmax = float(np.max(rate))
    if not rmax > 0:
        raise ValueError("dynamics are identically zero: nothing to integrate")
    return cfl / rmax


def tvd_rk_step(y: np.ndarray, region: tuple[slice, ...], dt: float,
                rhs: Callable[[np.ndarray], np.ndarray], order: int = 3) -> None:
    """Advance ``y[region]`` by one step of ``y' = rhs(y)`` in place.

    Parameters
    ----------
    y : array
        Full work array; only ``y[region]`` changes.
    region : tuple of slices
        Part of ``y`` that is integrated; ``rhs(y)`` returns the time derivative there.
    dt : float
        Step [s].
    rhs : callable
        ``rhs(y) -> array`` of shape ``y[region].shape``.
    order : {1, 2, 3}
    """
    if order not in ORDERS:
        raise ValueError(f"time order = {order!r} is invalid: choose 1, 2 or 3")
    y0 = y[region].copy()
    k = rhs(y)
    k *= dt
    k += y0
    y[region] = k                          # y1
    if order == 1:
        return
    k = rhs(y)
    k *= dt
    k += y[region]
    if order == 2:
        k += y0
        k *= 0.5
        y[region] = k
        return
    k *= 0.25
    k += 0.75 * y0
    y[region] = k                          # y2
    k = rhs(y)
    k *= dt
    k += y[region]
    k *= 2.0 / 3.0
    y0 *= 1.0 / 3.0
    k += y0
    y[region] = k
