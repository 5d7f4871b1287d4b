"""Grid-based backward reachable sets: return-time maps over a state grid (science §3.4).

``BRS(T) = {x : t(x) <= T}`` for a return-time map ``t``. Maps come from

* the exact solver, simulated event-based: the optimal arcs are integrated with the exact
  flow and their switch times (not rounded to a step), and a state counts as returned only if
  the integrated end state is at its target (residual below ``tol``);
* a sampled feedback law in closed loop (:func:`reach.recovery.return_times`).

Arrays follow one convention: axis 0 is ``x1`` (theta), axis 1 is ``x2`` (q), as
``numpy.meshgrid(x1, x2, indexing="ij")``. Each node stands for the part of the grid's domain
nearer to it than to any other node (half a cell at an edge, a quarter at a corner), so a
saturated map's area is the domain's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ocp.lumped import min_time, model_flow
from ocp.target import DEFAULT_WRAPS
from reach.recovery import (
    DEFAULT_T_MAX,
    MIN_TIME_BYTES,
    min_time_work,
    recovery_work,
    return_times,
)
from reach.simulate import DEFAULT_DT
from sysid.aliases import renamed_keywords
from sysid.errors import InputError
from sysid.models import DoubleIntegrator, LumpedModel, PitchModel, as_lumped
from sysid.units import warn_if_not_si

__all__ = ["ReturnTimeMap", "exact_map", "grid_axes", "law_map", "map_work"]


def _node_weights(x: np.ndarray) -> np.ndarray:
    """Length [units of x] of the domain ``[x[0], x[-1]]`` each node stands for."""
    edges = np.concatenate([[x[0]], 0.5 * (x[1:] + x[:-1]), [x[-1]]])
    return np.diff(edges)


@dataclass(frozen=True)
class ReturnTimeMap:
    """Return times on a 2-D grid.

    Attributes
    ----------
    x1, x2 : (n1,), (n2,) grid axes, increasing (theta [rad] and q [rad/s], or the DI states)
    time : (n1, n2) return time [s], NaN where not returned; axis 0 is x1 (theta)
    a : acceleration of the slice [rad/s^2]
    method : how the map was made
    target_k : (n1, n2) each node's target angle is ``2 pi k`` [rad] (NaN where not returned)
    wraps : angle wraps the solver searched (None for a closed-loop law map)
    """

    x1: np.ndarray
    x2: np.ndarray
    time: np.ndarray
    a: float
    method: str
    target_k: np.ndarray | None = None
    wraps: int | None = None

    def brs(self, T: float) -> np.ndarray:
        """Mask (n1, n2) of ``t <= T`` (``T`` [s], a finite number >= 0, else InputError)."""
        if isinstance(T, bool) or not isinstance(T, (int, float, np.number)) or not (
                math.isfinite(T) and T >= 0):
            raise InputError(f"T = {T!r} is invalid: a window must be a finite number >= 0 s")
        return np.nan_to_num(self.time, nan=np.inf) <= T

    def brs_area(self, T: float) -> float:
        """Area of ``BRS(T)`` within the grid's domain [units of x1 * x2].

        Each node in the set counts with the area it stands for (see the module docstring);
        if the set reaches the domain's edge (:meth:`reaches_edge`) this is a lower bound.
        """
        w = _node_weights(self.x1)[:, None] * _node_weights(self.x2)[None, :]
        return float(np.sum(w, where=self.brs(T)))

    def reaches_edge(self, T: float) -> bool:
        """Whether ``BRS(T)`` touches the grid's boundary (the set may extend beyond it)."""
        m = self.brs(T)
        return bool(m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any())

    @property
    def domain_area(self) -> float:
        """Area of the grid's domain [units of x1 * x2]."""
        return float((self.x1[-1] - self.x1[0]) * (self.x2[-1] - self.x2[0]))


def _check_axes(x1, x2) -> tuple[np.ndarray, np.ndarray]:
    axes = []
    for name, x in (("x1", x1), ("x2", x2)):
        x = np.asarray(x, dtype=float)
        if x.ndim != 1 or x.size < 2 or not np.all(np.isfinite(x)) or np.any(np.diff(x) <= 0):
            raise InputError(f"{name} must be a finite, increasing axis of at least 2 nodes")
        axes.append(x)
    return axes[0], axes[1]


def grid_axes(lo: tuple[float, float], hi: tuple[float, float], spacing: float | tuple
              ) -> tuple[np.ndarray, np.ndarray]:
    """Axes from ``lo`` to ``hi`` (inclusive) at ``spacing`` per dimension [state units]."""
    sp = np.broadcast_to(np.asarray(spacing, float), (2,))
    if not np.all(np.isfinite(sp) & (sp > 0)):
        raise InputError(f"spacing = {spacing!r} is invalid: must be finite and > 0")
    axes = []
    for a, b, h in zip(lo, hi, sp):
        if not (math.isfinite(a) and math.isfinite(b) and b > a):
            raise InputError(f"grid range [{a}, {b}] is invalid: need finite lo < hi")
        nodes = (b - a) / h + 1
        if not nodes <= 1e8:
            raise InputError(f"grid range [{a}, {b}] at spacing {h:g} has {nodes:.3g} nodes "
                             "per axis: too many")
        axes.append(a + h * np.arange(int(np.floor(nodes - 1 + 1e-9)) + 1))
    return axes[0], axes[1]


def map_work(n1: int, n2: int, *, exact: bool = True, wraps: int = DEFAULT_WRAPS, law=None,
             plant=None, dt: float = DEFAULT_DT, t_max: float = DEFAULT_T_MAX
             ) -> tuple[float, float]:
    """Size of a map: ``(memory [bytes], steps)`` of :func:`exact_map` (``exact=True``) or of
    :func:`law_map` with ``law``, ``plant``, ``dt`` and ``t_max`` [s]; floats (no overflow)."""
    nodes = float(n1) * float(n2)
    if exact:
        return nodes * MIN_TIME_BYTES, min_time_work(nodes, wraps)
    mem, steps = recovery_work(nodes, dt, t_max, law, plant)
    return mem + 8.0 * nodes, steps


def exact_map(model: PitchModel | LumpedModel | DoubleIntegrator, x1: np.ndarray,
              x2: np.ndarray, a: float = 0.0, wraps: int = DEFAULT_WRAPS, tol: float = 1e-6
              ) -> ReturnTimeMap:
    """Return times of the exact law, event-based (see the module docstring).

    Parameters
    ----------
    model : PitchModel, LumpedModel or DoubleIntegrator
        A pitch model is taken as its lumped model (:func:`sysid.models.as_lumped`).
    x1, x2 : arrays (n1,), (n2,)
        Increasing grid axes: angle [rad] and rate [rad/s].
    a : float
        Acceleration of the slice [rad/s^2] (ignored by the double integrator).
    wraps : int
        Angle targets ``2 pi k`` searched, ``|k - k0| <= wraps`` (:data:`ocp.target.DEFAULT_WRAPS`);
        0 for a double integrator whose ``x1`` is not an angle.
    tol : float
        Largest end-state residual, relative to ``max(1, t)``, that counts as returned.

    Returns
    -------
    ReturnTimeMap
        ``time`` (n1, n2), axis 0 = x1, with each node's target angle.

    Examples
    --------
    >>> m = exact_map(DoubleIntegrator(), np.linspace(-1, 1, 5), np.linspace(-1, 1, 3), wraps=0)
    >>> m.time.shape, round(float(m.time[4, 1]), 6)     # x1 = 1, x2 = 0: t = 2 sqrt(1)
    ((5, 3), 2.0)
    """
    model = as_lumped(model)
    if isinstance(wraps, bool) or int(wraps) != wraps or wraps < 0:
        raise InputError(f"wraps = {wraps!r} is invalid: need an integer >= 0")
    if not math.isfinite(a):
        raise InputError(f"a = {a!r} is invalid: must be finite")
    x1, x2 = _check_axes(x1, x2)
    warn_if_not_si("exact_map", theta=x1, q=x2, a=a)
    X1, X2 = np.meshgrid(x1, x2, indexing="ij")
    sol = min_time(model, X1.ravel(), X2.ravel(), a, wraps=int(wraps))
    th, q, a_ = X1.ravel() - 2 * np.pi * sol.wrap, X2.ravel(), np.full(X1.size, float(a))
    for k in range(3):
        th, q, a_ = model_flow(model, th, q, a_, sol.arc_u[:, k], sol.arc_t[:, k])
    end = (th, q) if isinstance(model, DoubleIntegrator) else (th, q, a_)
    resid = np.max(np.abs(np.stack(end)), axis=0)
    ok = resid < tol * np.maximum(1.0, np.abs(sol.time))
    time = np.where(ok, sol.time, np.nan)
    return ReturnTimeMap(x1, x2, time.reshape(X1.shape), float(a),
                         "exact solver, event-based exact flow",
                         np.where(ok, sol.wrap, np.nan).reshape(X1.shape), int(wraps))


@renamed_keywords(wrap="wraps")
def law_map(plant, law, x1: np.ndarray, x2: np.ndarray, *, dt: float, t_max: float,
            box: tuple[float, float], wraps: int | None = None, a: float = 0.0,
            method: str = "",
            progress=lambda it: it) -> ReturnTimeMap:
    """Return times of a sampled feedback law in closed loop from every grid state.

    Parameters
    ----------
    plant, law
        As in :func:`reach.recovery.return_times` (a PitchModel, LumpedModel or
        DoubleIntegrator plant; TypeError otherwise). Rotors start at hover trim for a
        pitch-model plant, the acceleration at ``a`` [rad/s^2] for a lumped plant.
    x1, x2 : arrays (n1,), (n2,)
        Increasing grid axes: angle [rad] and rate [rad/s].
    dt, t_max : float
        Step and time limit [s].
    box : (float, float)
        Target box half-widths [rad, rad/s].
    wraps : int or None
        Box targets ``2 pi k`` (:func:`reach.recovery.return_times`): all (None), or within
        ``wraps`` of the multiple nearest each start (0 for a double integrator).
    method : str
        Description for the result (default: law, step and plant).
    progress : callable
        Wraps the step iterator (a progress bar).

    Returns
    -------
    ReturnTimeMap
        ``time`` (n1, n2), axis 0 = x1, with the angle each node returned to.
    """
    x1, x2 = _check_axes(x1, x2)
    X1, X2 = np.meshgrid(x1, x2, indexing="ij")
    rec = return_times(plant, law, X1.ravel(), X2.ravel(), a0=a, dt=dt, t_max=t_max, box=box,
                       wraps=wraps, progress=progress)
    return ReturnTimeMap(x1, x2, rec.time.reshape(X1.shape), float(a),
                         method or f"{rec.law} law, closed loop, dt={dt:g} s, {rec.plant}",
                         rec.target_k.reshape(X1.shape))
