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
bisection, vectorized over states.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass

import numpy as np

from ocp.double_integrator import time_to_origin
from ocp.lumped_flow import arc_flow, extremal_states, flow, follow_arcs, model_flow
from ocp.solution import check_times, merge_arcs, solution_summary, switch_times_of
from ocp.target import DEFAULT_WRAPS
from sysid import checks
from sysid.errors import InputError
from sysid.models import DoubleIntegrator, LumpedModel, PitchModel, as_lumped
from sysid.units import warn_if_not_si

__all__ = ["ExactRecovery", "MinTimeSolution", "arc_flow", "extremal_states", "flow",
           "follow_arcs", "min_time", "model_flow"]

#: tolerance on arc durations [s] when deciding feasibility of a root
ARC_TOL = 1e-9
#: iteration cap and relative tolerance [-] of the Illinois root refinement
ILLINOIS_ITERS, ILLINOIS_XTOL = 40, 1e-13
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
        """Bang arcs ``(u [rad/s^2], duration [s])``, arcs <= :data:`ARC_TOL` dropped, merged."""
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


def _grid(n_grid: int) -> np.ndarray:
    """Relative points (n_grid,) of the ``T`` bracketing grid of one window. The first lies
    just below the lower bound: where the bound is the root (a first or last arc of length
    zero, e.g. states on a switching surface) it is then bracketed."""
    return np.concatenate([[-1e-8], np.geomspace(1e-6, 1.0, n_grid - 1)])


def kernel_settings(n_grid: int = 16) -> tuple[np.ndarray, np.ndarray]:
    """The compiled kernel's ``T`` grid (n_grid,) and tolerances (arc [s], Illinois
    iterations, Illinois relative tolerance), as :func:`min_time` passes them."""
    return _grid(n_grid), np.array([ARC_TOL, ILLINOIS_ITERS, ILLINOIS_XTOL])


def _pattern_terms(T, y0, p0, a0, uA, uB, tau):
    """F(T) and arcs t1, t2, t3 for final time T under pattern (uA, uB, uA); NaN if undefined."""
    delta = uA - uB
    t2 = (p0 + uA * T) / delta
    num = uA + (a0 - uA) * np.exp(-T / tau)
    den = delta * -np.expm1(-t2 / tau)
    with np.errstate(divide="ignore", invalid="ignore"):
        x = num / den
        r3 = np.where(x > 0, -tau * np.log(np.where(x > 0, x, 1.0)), np.nan)
    r2 = r3 + t2
    f = y0 + p0 * T + 0.5 * uA * T**2 - 0.5 * delta * (r2**2 - r3**2)
    return f, T - r2, t2, r3


def _illinois(fun, lo, hi, flo, fhi, iters: int = ILLINOIS_ITERS, xtol: float = ILLINOIS_XTOL):
    """Vectorized Illinois (modified regula falsi) on brackets with ``flo * fhi <= 0``.

    Each bracket stops on its own once ``|hi - lo| <= xtol max(1, |hi|)``, so a bracket's
    result does not depend on the others (the compiled kernel iterates one bracket at a time).
    """
    side = np.zeros(lo.shape, np.int8)
    done = np.zeros(lo.shape, bool)
    for _ in range(iters):
        with np.errstate(divide="ignore", invalid="ignore"):
            x = hi - fhi * (hi - lo) / (fhi - flo)
        bad = ~np.isfinite(x) | (x <= np.minimum(lo, hi)) | (x >= np.maximum(lo, hi))
        x = np.where(bad, 0.5 * (lo + hi), x)
        fx = fun(x)
        fx = np.where(np.isfinite(fx), fx, flo)          # undefined: treat as the low side
        same_lo = (np.sign(fx) == np.sign(flo)) & ~done
        new_hi = ~same_lo & ~done
        # replace the end with the same sign; halve the kept end's value if it is kept twice
        lo, flo = np.where(same_lo, x, lo), np.where(same_lo, fx, flo)
        hi, fhi = np.where(new_hi, x, hi), np.where(new_hi, fx, fhi)
        fhi = np.where(same_lo & (side == 1), 0.5 * fhi, fhi)
        flo = np.where(new_hi & (side == -1), 0.5 * flo, flo)
        side = np.where(same_lo, 1, np.where(new_hi, -1, side)).astype(np.int8)
        done |= np.abs(hi - lo) <= xtol * np.maximum(1.0, np.abs(hi))
        if done.all():
            break
    return np.where(np.abs(fhi) < np.abs(flo), hi, lo)


def _solve_pattern(y0, p0, a0, uA, uB, tau, t_lo, span, n_grid):
    """Smallest feasible root T of one pattern per state (NaN if none within the span)."""
    n = y0.shape[0]
    g = _grid(n_grid)
    T = t_lo[:, None] + span[:, None] * g[None, :]                      # (n, m)
    args = (y0[:, None], p0[:, None], a0[:, None], uA, uB, tau)
    f = _pattern_terms(T, *args)[0]
    ok = np.isfinite(f[:, :-1]) & np.isfinite(f[:, 1:])
    brk = ok & (np.sign(f[:, :-1]) != np.sign(f[:, 1:]))
    rows, cols = np.nonzero(brk)
    # grid points where F vanishes to rounding are roots too: where the root is a tangency
    # (one arc spans the whole time) F stays at rounding level around it and need not
    # change sign
    scale = np.abs(y0)[:, None] + np.abs(p0)[:, None] * T + 0.5 * abs(uA) * T**2
    zr, zc = np.nonzero(np.abs(f) <= 1e-12 * scale)
    best = np.full(n, np.nan)
    arcs = np.zeros((n, 3))
    if rows.size + zr.size == 0:
        return best, arcs
    lo, hi = T[rows, cols], T[rows, cols + 1]
    flo, fhi = f[rows, cols], f[rows, cols + 1]
    sub = (y0[rows], p0[rows], a0[rows], uA, uB, tau)
    root = _illinois(lambda t: _pattern_terms(t, *sub)[0], lo, hi, flo, fhi)
    rows, root = np.concatenate([rows, zr]), np.concatenate([root, T[zr, zc]])
    root = np.maximum(root, t_lo[rows])                    # never below the lower bound
    sub = (y0[rows], p0[rows], a0[rows], uA, uB, tau)
    _, t1, t2, t3 = _pattern_terms(root, *sub)
    feas = (t1 >= -ARC_TOL) & (t2 >= -ARC_TOL) & (t3 >= -ARC_TOL)
    cand = np.where(feas, root, np.inf)
    order = np.lexsort((cand, rows))                                     # per row, smallest
    rows_o, cand_o = rows[order], cand[order]
    first = np.ones(rows_o.size, bool)
    first[1:] = rows_o[1:] != rows_o[:-1]
    sel = order[first & np.isfinite(cand_o)]
    best[rows[sel]] = root[sel]
    arcs[rows[sel]] = np.maximum(np.column_stack([t1[sel], t2[sel], t3[sel]]), 0.0)
    return best, arcs


def _solve_lag(theta, q, a, model: LumpedModel, n_grid: int):
    tau = model.tau
    y0, p0 = theta + tau * q, q + tau * a
    t_lo = time_to_origin(y0, p0, model.u_lo, model.u_hi)[0]
    time = np.full(theta.shape, np.nan)
    arc_u = np.zeros(theta.shape + (3,))
    arc_t = np.zeros(theta.shape + (3,))
    todo = np.arange(theta.size)
    span = np.full(theta.size, 4.0 * tau) + 0.5 * t_lo
    for _ in range(6):                                 # widen the window where nothing was found
        if todo.size == 0:
            break
        for uA, uB in ((model.u_hi, model.u_lo), (model.u_lo, model.u_hi)):
            t, arcs = _solve_pattern(y0[todo], p0[todo], a[todo], uA, uB, tau,
                                     t_lo[todo], span[todo], n_grid)
            better = np.isfinite(t) & ~(t >= time[todo])
            idx = todo[better]
            time[idx] = t[better]
            arc_t[idx] = arcs[better]
            arc_u[idx] = (uA, uB, uA)
        todo = todo[~np.isfinite(time[todo])]
        span[todo] *= 4.0
    return time, arc_u, arc_t


def _solve_nolag(theta, q, model: DoubleIntegrator):
    t, t1, u1 = time_to_origin(theta, q, model.u_lo, model.u_hi)
    u2 = np.where(u1 == model.u_lo, model.u_hi, model.u_lo)
    arc_u = np.stack([u1, u2, u2], axis=-1)
    arc_t = np.stack([t1, t - t1, np.zeros_like(t)], axis=-1)
    return t, arc_u, arc_t


def _solve_wraps(base, q, a, k0, wraps, model, n_grid):
    """The numpy path of :func:`min_time`: every wrap ``k0 + k``, ``|k| <= wraps``, kept
    where it is strictly faster."""
    lag = isinstance(model, LumpedModel)
    tau = model.tau if lag else 0.0
    with np.errstate(over="ignore", invalid="ignore"):
        t, au, at = (_solve_lag(base, q, a, model, n_grid) if lag
                     else _solve_nolag(base, q, model))
        kk = k0.copy()
        for k in [j for i in range(1, wraps + 1) for j in (i, -i)]:
            th = base - 2 * np.pi * k
            if not lag:              # the closed form is cheap and exact
                tk, auk, atk = _solve_nolag(th, q, model)
                idx = np.arange(th.size)
            else:
                # the (y, p) double-integrator time is a lower bound: solve where it can win
                bound = time_to_origin(th + tau * q, q + tau * a, model.u_lo, model.u_hi)[0]
                idx = np.nonzero(~(bound >= t))[0]
                if idx.size == 0:
                    continue
                tk, auk, atk = _solve_lag(th[idx], q[idx], a[idx], model, n_grid)
            better = tk < t[idx]
            sel = idx[better]
            t[sel], au[sel], at[sel], kk[sel] = tk[better], auk[better], atk[better], k0[sel] + k
    return t, au, at, kk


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
        (:mod:`ocp.lumped_kernel`); ``"numpy"`` vectorizes over states. They run the same
        algorithm and agree to rounding (numpy's SIMD ``exp`` and ``log`` may differ from the
        C library's in the last bit). ``"auto"`` (default) takes numba for
        :data:`COMPILED_FROM` states or more, or once numba is loaded: loading it costs
        about 0.7 s, more than numpy needs for a few hundred states.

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
        backend = ("numba" if theta.size >= COMPILED_FROM or "ocp.lumped_kernel" in sys.modules
                   else "numpy")
    if backend == "numba" and lag:
        from ocp.lumped_kernel import solve_lag_states  # numba loads in 0.5 s: only on use

        t, au, at, kk = solve_lag_states(base, q, a, k0, wraps, model.u_lo, model.u_hi, tau,
                                         *kernel_settings(n_grid))
    else:
        t, au, at, kk = _solve_wraps(base, q, a, k0, wraps, model, n_grid)
    # a state already at hover has no arcs (the bracketing needs a positive time)
    home = (base == 0) & (q == 0) & ((a == 0) if lag else True)
    t[home], au[home], at[home], kk[home] = 0.0, 0.0, 0.0, k0[home]
    x0 = np.column_stack([theta, q, a if lag else np.zeros_like(a)])
    return MinTimeSolution(t.reshape(shape), au.reshape(shape + (3,)),
                           at.reshape(shape + (3,)), kk.reshape(shape), model, x0)
