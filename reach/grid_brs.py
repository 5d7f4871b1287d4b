"""Grid-based backward reachable sets: return-time maps over a state grid (SPEC 3.4).

``BRS(T) = {x : t(x) <= T}`` for a return-time map ``t``. Maps come from

* the exact solver, simulated event-based: the optimal arcs are integrated with the exact
  flow and their switch times (not rounded to a step), and a state counts as returned only if
  the integrated end state is at the origin (residual below ``tol``);
* a sampled feedback law in closed loop (:func:`reach.recovery.return_times`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocp.lumped import min_time, model_flow
from sysid.models import DoubleIntegrator, LumpedModel


@dataclass(frozen=True)
class ReturnTimeMap:
    """Return times on a 2-D grid.

    Attributes
    ----------
    x1, x2 : (n1,), (n2,) grid axes (theta [rad] and q [rad/s], or the DI states)
    time : (n2, n1) return time [s], NaN where not returned
    a : acceleration of the slice [rad/s^2]
    method : how the map was made
    """

    x1: np.ndarray
    x2: np.ndarray
    time: np.ndarray
    a: float
    method: str

    def brs(self, T: float) -> np.ndarray:
        """Mask (n2, n1) of ``t <= T``."""
        return np.nan_to_num(self.time, nan=np.inf) <= T

    def brs_area(self, T: float) -> float:
        """Area of ``BRS(T)`` by cell counting [units of x1 * x2]."""
        cell = (self.x1[1] - self.x1[0]) * (self.x2[1] - self.x2[0])
        return float(np.sum(self.brs(T)) * cell)


def grid_axes(lo: tuple[float, float], hi: tuple[float, float], spacing: float | tuple
              ) -> tuple[np.ndarray, np.ndarray]:
    """Axes from ``lo`` to ``hi`` (inclusive) at ``spacing`` per dimension."""
    sp = np.broadcast_to(np.asarray(spacing, float), (2,))
    if np.any(sp <= 0):
        raise ValueError(f"spacing = {spacing!r} is invalid: must be > 0")
    axes = []
    for a, b, h in zip(lo, hi, sp):
        if not b > a:
            raise ValueError(f"grid range [{a}, {b}] is invalid: need lo < hi")
        axes.append(a + h * np.arange(int(np.floor((b - a) / h + 1e-9)) + 1))
    return axes[0], axes[1]


def exact_map(model: LumpedModel | DoubleIntegrator, x1: np.ndarray, x2: np.ndarray,
              a: float = 0.0, wraps: int = 0, tol: float = 1e-6) -> ReturnTimeMap:
    """Return times of the exact law, event-based (see module docstring)."""
    X1, X2 = np.meshgrid(x1, x2)
    sol = min_time(model, X1.ravel(), X2.ravel(), a, wraps=wraps)
    th, q, a_ = X1.ravel() - 2 * np.pi * sol.wrap, X2.ravel(), np.full(X1.size, float(a))
    for k in range(3):
        th, q, a_ = model_flow(model, th, q, a_, sol.arc_u[:, k], sol.arc_t[:, k])
    end = (th, q) if isinstance(model, DoubleIntegrator) else (th, q, a_)
    resid = np.max(np.abs(np.stack(end)), axis=0)
    time = np.where(resid < tol * np.maximum(1.0, np.abs(sol.time)), sol.time, np.nan)
    return ReturnTimeMap(np.asarray(x1), np.asarray(x2), time.reshape(X1.shape), float(a),
                         "exact solver, event-based exact flow")


def law_map(plant, law, x1: np.ndarray, x2: np.ndarray, *, dt: float, t_max: float,
            box: tuple[float, float], wrap: bool, a: float = 0.0, method: str = "",
            progress=lambda it: it) -> ReturnTimeMap:
    """Return times of a sampled feedback law in closed loop from every grid state.

    ``plant`` and ``law`` as in :func:`reach.recovery.return_times`; rotors start at hover
    trim for a pitch-model plant, ``a`` for a lumped plant.
    """
    from reach.recovery import return_times

    X1, X2 = np.meshgrid(x1, x2)
    rec = return_times(plant, law, X1.ravel(), X2.ravel(), a0=a, dt=dt, t_max=t_max, box=box,
                       wrap=wrap, progress=progress)
    return ReturnTimeMap(np.asarray(x1), np.asarray(x2), rec.time.reshape(X1.shape), float(a),
                         method or f"{rec.law} law, closed loop, dt={dt:g} s, {rec.plant}")
