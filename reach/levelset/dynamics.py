"""Dynamics for the Hamilton-Jacobi solvers.

:class:`Dynamics` is what the solvers need: the Hamiltonian ``max_u p . f(x, u)`` or
``min_u p . f(x, u)``, a bound on ``|df/dp|`` for the Lax-Friedrichs dissipation and the CFL
step, and the flow of a fixed control for the semi-Lagrangian minimum-time solver.

:class:`ControlAffineDynamics` (``f = a(x) + B(x) u``, ``u`` in a box) derives all of these from
``a`` and ``B``; the optimal control comes from the value gradient: it maximizes or minimizes
``(B^T p)_j u_j`` per input, i.e. ``u_j`` is a bound chosen by the sign of ``(B^T p)_j``.

States are tuples of broadcastable arrays (``grid.coords`` or point arrays), never full meshes.
"""

from __future__ import annotations

import itertools
from abc import ABC, abstractmethod
from collections.abc import Sequence

import numpy as np

from ocp.lumped import flow, model_flow
from sysid.errors import InputError
from sysid.models import DoubleIntegrator, LumpedModel, PitchModel, as_lumped

ArrayTuple = tuple[np.ndarray | float, ...]


def _is_zero(v) -> bool:
    return np.isscalar(v) and v == 0


class Dynamics(ABC):
    """Minimal interface of the solvers (any Hamiltonian, not only control-affine)."""

    n_states: int

    @abstractmethod
    def hamiltonian(self, x: Sequence[np.ndarray], p: Sequence[np.ndarray],
                    maximize: bool, out: np.ndarray | None = None) -> np.ndarray:
        """``max_u p . f(x, u)`` (``maximize``) or ``min_u p . f(x, u)``.

        Either is positively homogeneous of degree 1 in ``p`` (a max or min of linear
        functions), which the Lax-Friedrichs Hamiltonian uses.

        Parameters
        ----------
        x : tuple of d arrays
            States (broadcastable).
        p : tuple of d arrays
            Costate / value gradient (units of value per state unit).
        out : array, optional
            Where to write the result (shape of the broadcast ``x`` and ``p``); returned.
        """

    @abstractmethod
    def partial_max(self, x: Sequence[np.ndarray]) -> ArrayTuple:
        """Per dimension ``k``, a bound of ``|f_k(x, u)|`` over all inputs (state units / s).

        This bounds ``|dH/dp_k|``: it is the local Lax-Friedrichs coefficient and sets the CFL
        step.
        """

    def control_vertices(self) -> np.ndarray:
        """Candidate inputs of the minimum-time solver, shape ``(n_candidates, m)``."""
        raise NotImplementedError(f"{type(self).__name__} has no finite input candidates")

    def flow(self, x: Sequence[np.ndarray], u: np.ndarray, dt: float | np.ndarray,
             substeps: int = 4) -> tuple[np.ndarray, ...]:
        """State after ``dt`` seconds (may be negative) under the constant input ``u``.

        The default is classical RK4 with ``substeps`` steps; subclasses with a closed form
        override it.
        """
        x = tuple(np.asarray(v, float) for v in x)
        h = np.asarray(dt, float) / substeps
        for _ in range(substeps):
            k1 = self.f(x, u)
            k2 = self.f(tuple(a + 0.5 * h * b for a, b in zip(x, k1)), u)
            k3 = self.f(tuple(a + 0.5 * h * b for a, b in zip(x, k2)), u)
            k4 = self.f(tuple(a + h * b for a, b in zip(x, k3)), u)
            x = tuple(a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
                      for a, b1, b2, b3, b4 in zip(x, k1, k2, k3, k4))
        return x

    def f(self, x: Sequence[np.ndarray], u: np.ndarray) -> tuple[np.ndarray, ...]:
        """Vector field ``f(x, u)``, a tuple of d arrays."""
        raise NotImplementedError


class ControlAffineDynamics(Dynamics):
    """``x' = a(x) + B(x) u`` with ``u_lo <= u <= u_hi`` componentwise.

    Parameters
    ----------
    u_lo, u_hi : array, shape (m,)
        Input bounds.
    """

    def __init__(self, u_lo: Sequence[float], u_hi: Sequence[float]):
        self.u_lo = np.atleast_1d(np.asarray(u_lo, float))
        self.u_hi = np.atleast_1d(np.asarray(u_hi, float))
        if self.u_lo.shape != self.u_hi.shape or not np.all(self.u_lo <= self.u_hi):
            raise InputError(f"input bounds [{u_lo}, {u_hi}] are invalid: need lo <= hi")

    @property
    def n_inputs(self) -> int:
        return self.u_lo.size

    @abstractmethod
    def drift(self, x: Sequence[np.ndarray]) -> ArrayTuple:
        """``a(x)``: d entries (arrays or the scalar 0)."""

    @abstractmethod
    def control_matrix(self, x: Sequence[np.ndarray]) -> tuple[ArrayTuple, ...]:
        """``B(x)``: d rows of m entries (arrays or scalars; the scalar 0 is skipped)."""

    # --- derived ---------------------------------------------------------------------
    def f(self, x, u):
        u = np.asarray(u, float).reshape(-1)
        a, b = self.drift(x), self.control_matrix(x)
        out = []
        for k in range(self.n_states):
            v = a[k]
            for j in range(self.n_inputs):
                if not _is_zero(b[k][j]):
                    v = v + b[k][j] * u[j]
            out.append(np.asarray(v, float) + 0.0 * np.asarray(x[k]))
        return tuple(out)

    def _switching(self, x, p) -> list:
        """``c_j = (B^T p)_j`` per input."""
        b = self.control_matrix(x)
        c = []
        for j in range(self.n_inputs):
            cj = 0.0
            for k in range(self.n_states):
                if _is_zero(b[k][j]):
                    continue
                term = p[k] if np.isscalar(b[k][j]) and b[k][j] == 1.0 else b[k][j] * p[k]
                cj = term if _is_zero(cj) else cj + term
            c.append(cj)
        return c

    def optimal_control(self, x, p, maximize: bool) -> tuple[np.ndarray, ...]:
        """Input attaining the Hamiltonian's max / min: ``u_j = hi`` or ``lo`` by ``sign(c_j)``.

        Returns a tuple of m arrays (ties ``c_j = 0`` give the upper bound).
        """
        c = self._switching(x, p)
        out = []
        for j, cj in enumerate(c):
            take_hi = (np.asarray(cj) >= 0) if maximize else (np.asarray(cj) < 0)
            out.append(np.where(take_hi, self.u_hi[j], self.u_lo[j]))
        return tuple(out)

    def hamiltonian(self, x, p, maximize, out=None):
        # max_u / min_u of c_j u_j over [lo, hi] is c_j mid_j +- |c_j| rad_j
        terms = [(a_k, p_k) for a_k, p_k in zip(self.drift(x), p) if not _is_zero(a_k)]
        for j, c in enumerate(self._switching(x, p)):
            if _is_zero(c):
                continue
            mid, rad = 0.5 * (self.u_lo[j] + self.u_hi[j]), 0.5 * (self.u_hi[j] - self.u_lo[j])
            if mid != 0:
                terms.append((mid, c))
            if rad != 0:
                terms.append((rad if maximize else -rad, np.abs(c)))
        h = out if out is not None else np.zeros(
            np.broadcast_shapes(*(np.shape(v) for v in (*x, *p))))
        if not terms:
            h[...] = 0.0
            return h
        for i, (w, v) in enumerate(terms):
            if i == 0:
                np.multiply(w, v, out=h)
            elif np.isscalar(w) and w in (1.0, -1.0):
                (np.add if w > 0 else np.subtract)(h, v, out=h)
            else:
                h += np.multiply(w, v)
        return h

    def partial_max(self, x):
        a, b = self.drift(x), self.control_matrix(x)
        out = []
        for k in range(self.n_states):
            hi = a[k]
            lo = a[k]
            for j in range(self.n_inputs):
                if _is_zero(b[k][j]):
                    continue
                e1, e2 = b[k][j] * self.u_lo[j], b[k][j] * self.u_hi[j]
                hi = hi + np.maximum(e1, e2)
                lo = lo + np.minimum(e1, e2)
            out.append(np.maximum(np.abs(hi), np.abs(lo)))
        return tuple(out)

    def constant_input_matrix(self) -> np.ndarray | None:
        """``B`` as a ``(d, m)`` array when no entry depends on the state, else None (the
        compiled Lax-Friedrichs stage of the solver needs a constant ``B``)."""
        probe = tuple(np.zeros(2) + k for k in range(self.n_states))   # arrays, not scalars
        rows = self.control_matrix(probe)
        if any(np.ndim(v) != 0 for row in rows for v in row):
            return None
        return np.array(rows, float).reshape(self.n_states, self.n_inputs)

    def control_vertices(self) -> np.ndarray:
        """The box's corners, shape ``(2^m, m)`` (optimal inputs are bang-bang)."""
        return np.array(list(itertools.product(*zip(self.u_lo, self.u_hi))), float)


class DoubleIntegratorDynamics(ControlAffineDynamics):
    """``x1' = x2, x2' = u``, ``u in [u_lo, u_hi]`` (science §1.1; the no-lag quadcopter).

    Parameters
    ----------
    model : DoubleIntegrator
        Bounds (``x2`` units per second; rad/s^2 for the quadcopter).

    Examples
    --------
    >>> dyn = DoubleIntegratorDynamics(DoubleIntegrator(-1.0, 2.0))
    >>> float(dyn.hamiltonian((0.0, 0.0), (0.0, 1.0), maximize=True))
    2.0
    """

    n_states = 2

    def __init__(self, model: DoubleIntegrator | PitchModel | None = None):
        model = as_lumped(model) if model is not None else DoubleIntegrator()
        if not isinstance(model, DoubleIntegrator):
            raise TypeError("DoubleIntegratorDynamics takes a model without lag (a "
                            "DoubleIntegrator, or a PitchModel without tau_s); for a lagged "
                            "model use LumpedLagDynamics")
        super().__init__([model.u_lo], [model.u_hi])
        self.model = model

    def drift(self, x):
        return (x[1], 0.0)

    def control_matrix(self, x):
        return ((0.0,), (1.0,))

    def flow(self, x, u, dt, substeps: int = 1):
        """Exact flow: ``x1 + x2 dt + u dt^2 / 2``, ``x2 + u dt``."""
        u = float(np.asarray(u).reshape(-1)[0])
        x1, x2, _ = model_flow(self.model, np.asarray(x[0], float), np.asarray(x[1], float),
                               0.0, u, np.asarray(dt, float))
        return x1, x2


class LumpedLagDynamics(ControlAffineDynamics):
    """``theta' = q, q' = a, a' = (u - a) / tau`` (science §1.3), states (theta, q, a).

    Parameters
    ----------
    model : LumpedModel or PitchModel
        Bounds ``u_lo, u_hi`` [rad/s^2] and lag ``tau`` [s]; a pitch model is converted to
        its lumped model (:func:`sysid.models.as_lumped`). TypeError for anything else, or for
        a model without lag.
    """

    n_states = 3

    def __init__(self, model: LumpedModel | PitchModel):
        model = as_lumped(model)
        if not isinstance(model, LumpedModel):
            raise TypeError("LumpedLagDynamics takes a lagged model (a LumpedModel, or a "
                            "PitchModel with tau_s); for a model without lag use "
                            "DoubleIntegratorDynamics")
        super().__init__([model.u_lo], [model.u_hi])
        self.model = model
        self.tau = float(model.tau)

    def drift(self, x):
        return (x[1], x[2], -x[2] / self.tau)

    def control_matrix(self, x):
        return ((0.0,), (0.0,), (1.0 / self.tau,))

    def flow(self, x, u, dt, substeps: int = 1):
        """Exact flow of science §3.2 phase 1 (:func:`ocp.lumped.flow`)."""
        u = float(np.asarray(u).reshape(-1)[0])
        th, q, a = (np.asarray(v, float) for v in x)
        return flow(th, q, a, u, np.asarray(dt, float), self.tau)


class ScaledDynamics(ControlAffineDynamics):
    """Control-affine dynamics in scaled states ``z = x / scale`` (``z' = f(scale z) / scale``).

    Solving on a grid of ``z`` makes the Euclidean norm of the targets' signed distances and
    of the minimum-time solver's sphere tracing a norm in which every axis counts alike (for
    the lumped model theta [rad], q [rad/s] and a [rad/s^2] differ by orders of magnitude).

    Parameters
    ----------
    base : ControlAffineDynamics
        Dynamics in state units.
    scale : sequence of float, shape (d,)
        State units per scaled unit, > 0 (e.g. the domain's half-widths).

    Examples
    --------
    >>> dyn = ScaledDynamics(DoubleIntegratorDynamics(), (2.0, 4.0))
    >>> tuple(float(v) for v in dyn.f((1.0, 1.0), [1.0]))    # x = (2, 4): x' = (4, 1)
    (2.0, 0.25)
    """

    def __init__(self, base: ControlAffineDynamics, scale: Sequence[float]):
        if not isinstance(base, ControlAffineDynamics):
            raise TypeError(f"ScaledDynamics needs control-affine dynamics, got "
                            f"{type(base).__name__}")
        super().__init__(base.u_lo, base.u_hi)
        self.base = base
        self.scale = tuple(float(s) for s in scale)
        self.n_states = base.n_states
        if len(self.scale) != self.n_states or not all(np.isfinite(s) and s > 0
                                                        for s in self.scale):
            raise InputError(f"scale {scale!r} is invalid: need {self.n_states} positive "
                             "entries")

    def to_state(self, z: Sequence[np.ndarray]) -> tuple[np.ndarray, ...]:
        """States ``x = scale z`` of scaled points ``z``."""
        return tuple(np.asarray(zk, float) * s for zk, s in zip(z, self.scale))

    def to_scaled(self, x: Sequence[np.ndarray]) -> tuple[np.ndarray, ...]:
        """Scaled points ``z = x / scale`` of states ``x``."""
        return tuple(np.asarray(xk, float) / s for xk, s in zip(x, self.scale))

    def drift(self, x):
        return tuple(0.0 if _is_zero(a) else a / s
                     for a, s in zip(self.base.drift(self.to_state(x)), self.scale))

    def control_matrix(self, x):
        return tuple(tuple(0.0 if _is_zero(b) else b / s for b in row)
                     for row, s in zip(self.base.control_matrix(self.to_state(x)), self.scale))

    def flow(self, x, u, dt, substeps: int | None = None):
        kw = {} if substeps is None else {"substeps": substeps}     # the base's default
        return self.to_scaled(self.base.flow(self.to_state(x), u, dt, **kw))


class IsotropicSpeed(Dynamics):
    """``x' = c u`` with ``|u|_2 <= 1`` in d dimensions: fronts move at speed ``c``.

    ``H = +- c |p|``. Not control-affine with a box, but a smooth-solution test case
    (``V = |x| - r0 - c t`` expands a ball at speed ``c``).
    """

    def __init__(self, speed: float, n_states: int = 2):
        if not speed > 0:
            raise InputError(f"speed = {speed!r} is invalid: must be > 0")
        self.c = float(speed)
        self.n_states = n_states

    def hamiltonian(self, x, p, maximize, out=None):
        norm = np.sqrt(sum(pk * pk for pk in p))
        return np.multiply(norm, self.c if maximize else -self.c, out=out)

    def partial_max(self, x):
        return (self.c,) * self.n_states

    def f(self, x, u):
        return tuple(self.c * uk + 0.0 * np.asarray(xk) for uk, xk in zip(u, x))


def dynamics_for_model(model: PitchModel | LumpedModel | DoubleIntegrator) -> ControlAffineDynamics:
    """Dynamics of a model: a pitch model without lag is the double integrator with its
    ``u_lo, u_hi`` (the no-lag quadcopter); with lag it is the 3-state lumped model with its
    mean lag (:func:`sysid.models.as_lumped`).

    Raises
    ------
    TypeError
        For anything but a PitchModel, LumpedModel or DoubleIntegrator.
    """
    model = as_lumped(model)
    if isinstance(model, DoubleIntegrator):
        return DoubleIntegratorDynamics(model)
    return LumpedLagDynamics(model)
