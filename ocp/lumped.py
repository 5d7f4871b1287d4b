"""Exact time-optimal recovery of the lumped lag model (science §1.3, 3.3).

Model ``theta' = q, q' = a, a' = (u - a) / tau``, ``u in [u_lo, u_hi]``, target the origin.

Structure used here. With ``p = q + tau a`` and ``y = theta + tau q``::

    y' = p,  p' = u,  a' = (u - a) / tau

so ``(y, p)`` is a double integrator driven by ``u`` itself, and ``a`` is a first-order filter of
``u``. The eigenvalues {0, 0, -1/tau} are real, so the optimal control is bang-bang with at most
two switches: arcs ``uA, uB, uA`` with durations ``t1, t2, t3 >= 0``. For a given final time
``T`` the conditions ``p(T) = 0`` and ``a(T) = 0`` fix ``t2`` and ``t3`` in closed form, and
``y(T) = 0`` leaves one scalar equation ``F(T) = 0``. The minimum time is the smallest root with
non-negative arcs over both patterns ``uA in {u_lo, u_hi}``; ``T`` is bounded below by the
double-integrator time of ``(y, p)``. Roots are bracketed on a grid of ``T`` and refined by
the Illinois method: vectorized over states (:mod:`ocp.lumped_numpy`) or compiled, state by
state (:mod:`ocp.lumped_kernel`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ocp.lumped_flow import arc_flow, extremal_states, flow, follow_arcs, model_flow
from ocp.lumped_numpy import ARC_TOL, kernel_settings, solve_wraps
from ocp.solution import check_times, merge_arcs, solution_summary, switch_times_of
from ocp.target import DEFAULT_WRAPS
from sysid import checks
from sysid.errors import InputError
from sysid.models import DoubleIntegrator, LumpedModel, PitchModel, as_lumped
from sysid.units import warn_if_not_si

__all__ = ["ExactRecovery", "MinTimeSolution", "arc_flow", "extremal_states", "flow",
           "follow_arcs", "min_time", "model_flow"]

#: the solver backends of :func:`min_time`
BACKENDS = ("auto", "numba", "numpy")
#: the batch size from which ``backend="auto"`` loads the compiled kernel [states]
COMPILED_FROM = 2000


@dataclass(frozen=True)
class ExactRecovery:
    """The exact minimum-time recovery of one state (a :class:`ocp.RecoverySolution`).

    Attributes
    ----------
    model : LumpedModel or DoubleIntegrator
        The model solved.
    x0 : tuple of float
        Start state ``(theta [rad], q [rad/s], a [rad/s^2])``.
    time : float
        Minimum time [s]; NaN if no solution was found.
    arc_u, arc_t : arrays (3,)
        Arc commands [rad/s^2] and durations [s] (zeros allowed).
    target_theta : float
        Attitude reached, ``2 pi k`` [rad].
    """

    model: LumpedModel | DoubleIntegrator
    x0: tuple[float, float, float]
    time: float
    arc_u: np.ndarray
    arc_t: np.ndarray
    target_theta: float

    @property
    def success(self) -> bool:
        """A finite minimum time was found."""
        return bool(np.isfinite(self.time))

    @property
    def status(self) -> str:
        """``"exact"``, or ``"no solution"`` when the solver found none."""
        return "exact" if self.success else "no solution"

    @property
    def arcs(self) -> tuple[tuple[float, float], ...]:
        """Bang arcs ``(u [rad/s^2], duration [s])``, merged; arcs up to
        :data:`ocp.lumped_numpy.ARC_TOL` are dropped."""
        return merge_arcs(self.arc_u, self.arc_t, ARC_TOL) if self.success else ()

    @property
    def switch_times(self) -> tuple[float, ...]:
        """Times [s] at which the command really changes."""
        return switch_times_of(self.arcs)

    @property
    def state_names(self) -> tuple[str, ...]:
        """``("theta", "q", "a")``, or ``("theta", "q")`` without a lag."""
        return ("theta", "q") if isinstance(self.model, DoubleIntegrator) else ("theta", "q", "a")

    def trajectory(self, t=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The optimal trajectory by the exact flow of the arcs.

        Parameters
        ----------
        t : array (m,), optional
            Times from the start [s] within ``[0, time]``; default 201 uniform times.

        Returns
        -------
        times : (m,) [s]
        states : (m, nx) in the order of :attr:`state_names` [rad, rad/s, rad/s^2]
        inputs : (m, 1) commanded acceleration held from each time on [rad/s^2]

        Examples
        --------
        >>> from sysid import load_model
        >>> sol = min_time(load_model("neutral"), np.radians(30.0), np.radians(500.0))[0]
        >>> t, x, u = sol.trajectory()
        >>> x.shape, bool(np.allclose(x[-1], [sol.target_theta, 0.0, 0.0], atol=1e-6))
        ((201, 3), True)
        """
        if not self.success:
            raise InputError("no trajectory: the exact solver found no solution for this state")
        t = np.linspace(0.0, self.time, 201) if t is None else check_times(t, self.time)
        th, q, a, u = arc_flow(self.model, *self.x0, self.arc_u, self.arc_t, t)
        states = np.column_stack([th, q] if len(self.state_names) == 2 else [th, q, a])
        return t, states, u[:, None]

    def summary(self) -> dict:
        """JSON-ready fields shared with :meth:`ocp.shooting.OcpSolution.summary`."""
        return solution_summary(self)


@dataclass(frozen=True)
class MinTimeSolution:
    """Minimum-time solutions for ``n`` states (flat); ``sol[i]`` is one :class:`ExactRecovery`.

    Attributes
    ----------
    time : (n,) minimum time [s]; NaN where no solution was found.
    arc_u : (n, 3) arc commands [rad/s^2] (``uA, uB, uA``; no-lag: ``u1, u2, u2``).
    arc_t : (n, 3) arc durations [s] (zeros allowed).
    wrap : (n,) integer-valued k (float) of the angle target ``2 pi k`` that gave the minimum.
    model : LumpedModel or DoubleIntegrator
        The model solved.
    x0 : (n, 3) start states ``(theta, q, a)`` [rad, rad/s, rad/s^2].
    """

    time: np.ndarray
    arc_u: np.ndarray
    arc_t: np.ndarray
    wrap: np.ndarray
    model: LumpedModel | DoubleIntegrator
    x0: np.ndarray

    @property
    def target_theta(self) -> np.ndarray:
        """Attitude reached by each state, ``2 pi k`` [rad] (same shape as :attr:`time`)."""
        return 2 * np.pi * self.wrap

    def __len__(self) -> int:
        return int(np.size(self.time))

    def __getitem__(self, i: int) -> ExactRecovery:
        """The solution of state ``i`` (flat index) as an :class:`ExactRecovery`."""
        n = len(self)
        if not -n <= int(i) < n:
            raise IndexError(f"state {i} out of range for {n} states")
        i = int(i) % n
        return ExactRecovery(self.model, tuple(float(v) for v in self.x0[i]),
                             float(np.ravel(self.time)[i]), self.arc_u.reshape(-1, 3)[i],
                             self.arc_t.reshape(-1, 3)[i], float(np.ravel(self.target_theta)[i]))

    def trajectory(self, t=None, i: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Trajectory of state ``i``: see :meth:`ExactRecovery.trajectory`."""
        return self[i].trajectory(t)

    def switches(self, i: int = 0, min_arc: float = ARC_TOL) -> list[float]:
        """Times [s] at which state ``i``'s command really changes.

        Arcs no longer than ``min_arc`` [s] are dropped and neighbours with the same command
        merged, so a zero-length first arc (a state on the switching surface) is no switch.
        """
        arcs = merge_arcs(self.arc_u.reshape(-1, 3)[i], self.arc_t.reshape(-1, 3)[i], min_arc)
        return list(switch_times_of(arcs))

    @property
    def first_u(self) -> np.ndarray:
        """Command of the first arc of positive length (n,) [rad/s^2]."""
        pos = self.arc_t > ARC_TOL
        idx = np.where(pos.any(axis=-1), np.argmax(pos, axis=-1), 0)
        return np.take_along_axis(self.arc_u, idx[..., None], axis=-1)[..., 0]


def _min_time_inputs(theta, q, a, wraps, target):
    """Checked flat states, their shape, the wrap count and the base wrap ``k0`` of each
    state: with wraps, the search covers ``2 pi (k0 + k)``, ``|k| <= wraps``, around the
    multiple nearest the attitude; with a target, ``2 pi k0`` is the target."""
    if target is not None and wraps is not None:
        raise InputError("give either wraps or target, not both")
    wraps = 0 if target is not None else checks.integer(
        "wraps", DEFAULT_WRAPS if wraps is None else wraps, lo=0)
    theta, q, a = (np.atleast_1d(v) for v in np.broadcast_arrays(
        checks.reals("theta", theta), checks.reals("q", q), checks.reals("a", a)))
    shape = theta.shape
    theta, q, a = theta.ravel(), q.ravel(), a.ravel()
    if target is not None:
        k0 = np.full(theta.shape, checks.real("target", target) / (2 * np.pi))
    else:
        k0 = np.round(theta / (2 * np.pi)) if wraps > 0 else np.zeros(theta.shape)
    return theta, q, a, shape, wraps, k0


def min_time(model: LumpedModel | DoubleIntegrator | PitchModel, theta: np.ndarray,
             q: np.ndarray, a: np.ndarray | float = 0.0, wraps: int | None = None,
             n_grid: int = 16, target: float | None = None,
             backend: str = "auto") -> MinTimeSolution:
    """Exact minimum time to hover for many states (SI units throughout).

    Parameters
    ----------
    model : LumpedModel, DoubleIntegrator or PitchModel
        Lagged model, or the no-lag double integrator (``a`` is then ignored). A
        :class:`~sysid.models.PitchModel` is solved as its lumped model with its mean lag
        (:func:`sysid.models.as_lumped`); anything else raises TypeError.
    theta, q, a : arrays (n,) or scalars
        Pitch angle [rad], rate [rad/s], angular acceleration [rad/s^2] (broadcast).
    wraps : int, optional
        Angle wraps searched (default :data:`ocp.target.DEFAULT_WRAPS`): the target attitude
        is the fastest of ``2 pi (k0 + k)``, ``|k| <= wraps``, with ``2 pi k0`` the multiple
        nearest to ``theta``; 0 targets ``theta = 0`` itself.
    n_grid : int
        Points of the root-bracketing grid in ``T`` per widening step.
    target : float, optional
        A chosen target attitude [rad] (e.g. ``2 pi``, the end of a flip) instead of the wrap
        search; not together with ``wraps``. ``wrap`` is then ``target / (2 pi)``.
    backend : {"auto", "numba", "numpy"}
        ``"numba"`` solves the lagged model state by state in a compiled kernel
        (:mod:`ocp.lumped_kernel`); ``"numpy"`` vectorizes over states (the reference). They
        solve the same problem and agree to about 1e-13 s, not to the bit. ``"auto"``
        (default) takes numba for :data:`COMPILED_FROM` states or more: loading it costs
        about 0.6 s, more than numpy needs for a few hundred states. The choice depends on
        the batch size only, so the same call gives the same bits in any process.

    Returns
    -------
    MinTimeSolution
        ``time`` [s], arcs, the wrap ``k`` of each target; ``sol[i]`` is state ``i``'s
        :class:`ExactRecovery` with its ``trajectory()``.

    Raises
    ------
    InputError
        If a state is not a finite number, ``wraps`` is not an integer >= 0, both
        ``wraps`` and ``target`` are given, or ``backend`` is unknown.

    Examples
    --------
    >>> from sysid import load_model
    >>> sol = min_time(load_model("neutral"), np.radians(30.0), np.radians(500.0), wraps=0)
    >>> round(float(sol.time[0]), 3)                 # with the mean rotor lag
    0.193
    >>> flip = min_time(load_model("neutral"), np.radians(300.0), np.radians(500.0),
    ...                 target=2 * np.pi)
    >>> float(flip.target_theta[0]) == 2 * np.pi
    True
    """
    model = as_lumped(model)
    theta, q, a, shape, wraps, k0 = _min_time_inputs(theta, q, a, wraps, target)
    lag = isinstance(model, LumpedModel)
    warn_if_not_si("min_time", theta=theta, q=q, a=a if lag else None)
    tau = model.tau if lag else 0.0
    base = theta - 2 * np.pi * k0
    if backend not in BACKENDS:
        raise InputError(f"backend = {backend!r} is invalid: choose auto, numba or numpy")
    if backend == "auto":
        backend = "numba" if theta.size >= COMPILED_FROM else "numpy"
    if backend == "numba" and lag:
        from ocp.lumped_kernel import solve_lag_states  # numba loads in 0.5 s: only on use

        t, au, at, kk = solve_lag_states(base, q, a, k0, wraps, model.u_lo, model.u_hi, tau,
                                         *kernel_settings(n_grid))
    else:
        t, au, at, kk = solve_wraps(base, q, a, k0, wraps, model, n_grid)
    # a state already at hover has no arcs (the bracketing needs a positive time)
    home = (base == 0) & (q == 0) & ((a == 0) if lag else True)
    t[home], au[home], at[home], kk[home] = 0.0, 0.0, 0.0, k0[home]
    x0 = np.column_stack([theta, q, a if lag else np.zeros_like(a)])
    return MinTimeSolution(t.reshape(shape), au.reshape(shape + (3,)),
                           at.reshape(shape + (3,)), kk.reshape(shape), model, x0)
