"""Stationary minimum-time solver: ``t(x)`` for all horizons in one solve.

The minimum time to reach the target (BRS) or to be reached from it (FRS) is the viscosity
solution of the stationary HJ equation ``max_u (-grad t . f(x, u)) = 1`` (BRS; ``+f`` for the
FRS), ``t = 0`` on the target; ``BRS(T) = {t <= T}`` for every ``T`` at once.

We solve it with a semi-Lagrangian dynamic-programming iteration (Bardi & Capuzzo-Dolcetta,
ch. VI; Falcone's scheme), vectorized over the whole grid::

    t_{k+1}(x) = min_{u in vertices}  [ dt_u(x) + I[t_k](Phi_u(x, dt_u(x))) ]

* ``Phi_u`` is the dynamics' flow under the constant input ``u`` (exact for the double
  integrator and the lumped model), forward for the BRS and backward for the FRS. For
  control-affine dynamics with box inputs the Hamiltonian is linear in ``u``, so its minimum is
  at a vertex of the box: only ``2^m`` candidate inputs.
* ``dt_u(x)`` is chosen per node so that the foot moves ``cells_per_step`` grid cells (in the
  max norm of ``f_k / h_k``), which balances the interpolation error ``O(h^2 / dt)`` against the
  time-step error ``O(dt)``.
* ``I`` is multilinear interpolation; its stencils and weights are fixed, so they are computed
  once and each iteration is a handful of gathers and multiply-adds over the grid.
* Exact arrival times: for every node and candidate input the first time the constant-input
  flow enters the target is found by sphere tracing along the exact flow (steps of the signed
  distance over a speed bound, at least a quarter cell; the crossing is located by linear
  interpolation of the signed distance, and a chord shallower than that may be missed). These
  nodes get that time directly, and a step that would pass the target is not used. This is
  what makes grid-scale targets work: the states that reach a target of radius ``r`` with one
  constant input (for the double integrator the switching curve, a band ``2 r`` wide) get
  their exact time instead of one interpolated, step after step, from neighbours across the
  band whose times are larger by ``~ sqrt(h)`` (r = 0.01 on [-3, 3]^2, T = 2.5: 46 / 40 / 19 %
  area error at N = 201 / 401 / 801 without, 1.7 / 0.7 / 0.4 % with). With
  ``exact_hits=False`` only the step itself is checked, at ``hit_substeps`` points.
* The iteration starts from the clip value ``horizon * (1 + margin)`` off the target and clips
  to it (nodes at the clip are "unreached"); it is a Jacobi value iteration, monotone from
  above, stopped when no value changes by more than ``tol``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from reach.levelset.arrivals import first_hit, hit_within
from reach.levelset.dynamics import Dynamics
from reach.levelset.grid import Grid
from reach.levelset.sets import Target
from sysid.aliases import renamed_keywords
from sysid.errors import InputError


@dataclass(frozen=True)
class MinTimeSettings:
    """Numerics of :func:`solve_min_time`.

    Parameters
    ----------
    cells_per_step : float
        Foot displacement per step in grid cells (max norm), > 0.
    hit_substeps : int
        Points per step at which the target's signed distance is checked (only with
        ``exact_hits=False``).
    tol : float
        Convergence tolerance on the change of ``t`` [s].
    max_iter : int
        Iteration limit.
    margin : float
        Relative extra horizon computed beyond ``horizon``. Nodes beyond it hold the clip
        value, a lower bound of their time, so values whose stencils reach them are biased
        low, and ``{t <= T}`` grows for ``T`` within about one cell's time of the clip:
        double integrator, N = 401, T = horizon = 2.5 s: area error 0.663 % with 0.1,
        0.585 % with 1.0 (twice the iterations); on the thin 3-D sets of the lumped model
        the extra nodes at the horizon fall from 17 % to 3 % (N = 41). Raise it when the sets
        at the horizon matter.
    exact_hits : bool
        Exact first arrival time of every node's constant-input flow in the target, up to the
        horizon (sphere tracing); ``False``: only within one step.
    """

    cells_per_step: float = 1.0
    hit_substeps: int = 4
    tol: float = 1e-9
    max_iter: int = 100_000
    margin: float = 0.1
    exact_hits: bool = True

    def __post_init__(self) -> None:
        if not self.cells_per_step > 0:
            raise InputError(f"cells_per_step = {self.cells_per_step!r} is invalid: must be > 0")
        if self.hit_substeps < 1 or self.max_iter < 1 or not self.tol > 0 or self.margin < 0:
            raise InputError(f"hit_substeps = {self.hit_substeps!r}, max_iter = "
                             f"{self.max_iter!r}, tol = {self.tol!r}, margin = {self.margin!r}: "
                             "need hit_substeps, max_iter >= 1, tol > 0, margin >= 0")


@dataclass
class MinTimeResult:
    """Output of :func:`solve_min_time`.

    Attributes
    ----------
    grid : Grid
    times : array, shape grid.shape (axis 0 = theta / x1, axis 1 = q / x2)
        Minimum time [s]; ``inf`` where above the computed horizon (or unreachable in the
        domain).
    n_iter : int
        Value iterations run.
    converged : bool
        Whether the last iteration changed no value by more than ``tol``.
    wall_s : float
        Wall time [s].
    mode : {"brs", "frs"}
    horizon : float
        Largest time computed [s].
    """

    grid: Grid
    times: np.ndarray
    n_iter: int
    converged: bool
    wall_s: float
    mode: str
    horizon: float

    def value(self, T: float) -> np.ndarray:
        """Implicit function of ``{t <= T}``: ``t - T`` with unreached nodes finite (> 0).

        Returns an array of shape ``grid.shape`` (axis 0 = theta / x1).

        Raises
        ------
        InputError
            If ``T`` is beyond the computed horizon.
        """
        if T > self.horizon:
            raise InputError(f"T = {T} is beyond the computed horizon {self.horizon}")
        finite_cap = self.horizon * 2.0 + 1.0
        return np.where(np.isfinite(self.times), self.times, finite_cap) - T


def _check_problem(grid: Grid, dynamics: Dynamics, horizon: float, mode: str) -> None:
    if mode not in ("brs", "frs"):
        raise InputError(f"mode = {mode!r} is unknown: choose brs or frs")
    if not (np.isfinite(horizon) and horizon > 0):
        raise InputError(f"horizon = {horizon!r} is invalid: must be > 0 s")
    if dynamics.n_states != grid.ndim:
        raise InputError(f"dynamics have {dynamics.n_states} states, grid {grid.ndim} dims")


def estimate_min_time_work(grid: Grid, dynamics: Dynamics, horizon: float,
                           settings: MinTimeSettings | None = None) -> tuple[float, float]:
    """Memory and node updates of :func:`solve_min_time`, before running it.

    Nothing of grid size is allocated here, so it is safe to call for any grid.

    Parameters
    ----------
    grid, dynamics, horizon, settings
        As for :func:`solve_min_time`.

    Returns
    -------
    memory_bytes : float
        Peak memory of its arrays [bytes]: per input vertex the step, the interpolation
        corners (``2^d`` indices and weights) and the arrival times; the iterates; the
        temporaries of the arrival-time search.
    node_steps : float
        ``grid.size`` times the iterations: the steps of an optimal path crossing the
        computed horizon at the fastest rate of cells per second (``horizon (1 + margin)
        max_x max_k |f_k| / h_k / cells_per_step``), at most ``max_iter``; the value
        iteration usually stops earlier, when values stop changing.

    Examples
    --------
    >>> from reach.levelset import DoubleIntegratorDynamics
    >>> g = Grid.from_bounds(-3.0, 3.0, 801, ndim=2)
    >>> mem, steps = estimate_min_time_work(g, DoubleIntegratorDynamics(), 2.5)
    >>> round(steps / g.size)       # 2.75 s at 400 cells/s (|x2| <= 3 over h = 0.0075)
    1100
    """
    settings = settings or MinTimeSettings()
    _check_problem(grid, dynamics, horizon, "brs")
    rate = 0.0                                              # cells per second, max norm
    for b, h in zip(dynamics.partial_max(grid.coords), grid.spacing):
        rate = np.maximum(rate, np.max(np.asarray(b, float)) / h)
    cells = horizon * (1.0 + settings.margin) * float(np.max(rate))
    iters = min(float(settings.max_iter), max(1.0, cells / settings.cells_per_step))
    d = grid.ndim
    n_vert = len(dynamics.control_vertices())
    corners = 2 ** d * (4 if grid.size < 2**31 else 8)
    per_vertex = 8 + corners + 8 * 2 ** d + 1 + 8          # dt, corners, weights, valid, hits
    # + one vertex's stencil (with its foot and fractional indices) before it is packed,
    # the search, the iterates
    unpacked = corners + 8 * 2 ** d + 16 * d
    per_node = n_vert * per_vertex + unpacked + 8 * (d + 1) + 8 * (4 * d + 20)
    return float(grid.size) * per_node, float(grid.size) * iters


def _stencil(grid: Grid, foot: tuple[np.ndarray, ...]):
    """Flat corner indices, weights and validity of multilinear interpolation at ``foot``."""
    fidx = grid.fractional_index(foot)
    n = grid.shape
    strides = np.cumprod((1,) + n[::-1])[:-1][::-1]
    valid = np.ones(fidx[0].shape, bool)
    base, frac = [], []
    for k, f in enumerate(fidx):
        if grid.periodic[k]:
            b = np.floor(f)
        else:
            valid &= (f >= -1e-9) & (f <= n[k] - 1 + 1e-9)
            b = np.clip(np.floor(f), 0, n[k] - 2)
        base.append(b.astype(np.int64))
        frac.append(np.clip(f - b, 0.0, 1.0))
    idx_t = np.int32 if grid.size < 2**31 else np.int64
    corners, weights = [], []
    for bits in range(2 ** grid.ndim):
        flat = 0
        w = 1.0
        for k in range(grid.ndim):
            on = (bits >> k) & 1
            ik = base[k] + on
            if grid.periodic[k]:
                ik = ik % n[k]
            flat = flat + ik * int(strides[k])
            w = w * (frac[k] if on else 1.0 - frac[k])
        corners.append(np.where(valid, flat, 0).astype(idx_t))
        weights.append(np.where(valid, w, 0.0))
    return corners, weights, valid


@renamed_keywords(horizon="T")
def solve_min_time(grid: Grid, dynamics: Dynamics, target: Target, T: float,
                   mode: str = "brs", settings: MinTimeSettings | None = None,
                   progress: Callable[[Iterable[int]], Iterable[int]] | None = None
                   ) -> MinTimeResult:
    """Minimum time to reach ``target`` (BRS) or from ``target`` (FRS) on every grid node.

    Parameters
    ----------
    grid : Grid
    dynamics : Dynamics
        Needs :meth:`~Dynamics.flow`, :meth:`~Dynamics.control_vertices` and ``f``.
    target : Target
    T : float
        Largest time of interest [s], > 0; the solver clips at ``T (1 + margin)``
        (``horizon=`` is its deprecated name).
    mode : {"brs", "frs"}
    settings : MinTimeSettings, optional
    progress : callable, optional
        Wraps the iterable of iteration indices.

    Returns
    -------
    MinTimeResult
        ``times`` of shape ``grid.shape``, axis 0 = theta / ``x1``.

    Raises
    ------
    InputError
        For a bad mode or horizon, or a target without a grid node inside.

    Examples
    --------
    >>> from reach.levelset import Ball, DoubleIntegratorDynamics
    >>> g = Grid.from_bounds(-1.0, 1.0, 81, ndim=2)
    >>> r = solve_min_time(g, DoubleIntegratorDynamics(), Ball((0.0, 0.0), 0.05), 2.0)
    >>> i = 40 + 20        # node (0.5, 0): exact time to the disk 1.3269 (origin: 2 sqrt(0.5))
    >>> bool(abs(r.times[i, 40] - 1.3269) < 0.005)
    True
    """
    settings = settings or MinTimeSettings()
    _check_problem(grid, dynamics, T, mode)
    t_start = time.perf_counter()
    l0 = target.on_grid(grid).ravel()
    inside = l0 <= 0
    x = tuple(np.broadcast_to(c, grid.shape).ravel() for c in grid.coords)
    direction = 1.0 if mode == "brs" else -1.0
    cap = T * (1.0 + settings.margin)

    steps, hit_best = _candidates(grid, dynamics, target, x, l0, direction, cap, settings)
    # start from the clip value (an over-estimate below which every value is finite)
    t = np.minimum(np.where(inside, 0.0, cap), hit_best)
    t, n_iter, converged = _iterate(t, steps, cap, settings, progress)
    times = np.where(t >= cap, np.inf, t).reshape(grid.shape)
    return MinTimeResult(grid=grid, times=times, n_iter=n_iter, converged=converged,
                         wall_s=time.perf_counter() - t_start, mode=mode, horizon=float(T))


class _Steps(NamedTuple):
    """The semi-Lagrangian steps of every candidate input ``v`` (``V`` of them) at every node
    (``n``), with the ``K = 2^d`` corners of each foot's interpolation."""

    corners: np.ndarray         # (n, V, K) flat node indices, unsigned
    weights: np.ndarray         # (n, V, K)
    dt: np.ndarray              # (n, V) [s]
    valid: np.ndarray           # (n, V) bool


def _candidates(grid: Grid, dynamics: Dynamics, target: Target, x: tuple, l0: np.ndarray,
                direction: float, cap: float, settings: MinTimeSettings
                ) -> tuple[_Steps, np.ndarray]:
    """Per control vertex the semi-Lagrangian step (stencil corners, weights, dt, valid), and
    the earliest direct hit of the target over the vertices [s] (inf inside it)."""
    inside = l0 <= 0
    h = grid.spacing
    verts = dynamics.control_vertices()
    steps, hits = None, []
    for v, u in enumerate(verts):
        f = dynamics.f(x, u)
        rate = np.zeros(grid.size)
        for fk, hk in zip(f, h):
            rate = np.maximum(rate, np.abs(np.broadcast_to(fk, rate.shape)) / hk)
        dt1 = settings.cells_per_step / np.maximum(rate, 1e-300)
        if settings.exact_hits:
            hit_u = first_hit(grid, dynamics, target, x, u, direction, cap, l0)
        else:
            hit_u = hit_within(grid, dynamics, target, x, u, direction, l0,
                                np.minimum(dt1, cap), settings.hit_substeps)
        hit_u[inside] = np.inf
        hits.append(hit_u)
        dt = np.minimum(dt1, cap)
        foot = dynamics.flow(x, u, direction * dt)
        corners, weights, valid = _stencil(grid, foot)
        if steps is None:
            shape = (grid.size, len(verts), len(corners))
            index = np.uint32 if corners[0].dtype == np.int32 else np.uint64
            steps = _Steps(np.empty(shape, index), np.empty(shape), np.empty(shape[:2]),
                           np.empty(shape[:2], bool))
        for j, (c, w) in enumerate(zip(corners, weights)):
            steps.corners[:, v, j], steps.weights[:, v, j] = c, w
        steps.dt[:, v] = dt
        steps.valid[:, v] = valid & (hit_u > dt) & ~inside
    return steps, np.minimum.reduce(hits)


def _iterate(t: np.ndarray, steps: _Steps, cap: float, settings: MinTimeSettings,
             progress) -> tuple[np.ndarray, int, bool]:
    """Value iteration from ``t`` until the largest change is below the tolerance: the times,
    the iterations run and whether it converged."""
    from reach.levelset.mintime_kernel import sweep

    iters: Iterable[int] = range(settings.max_iter)
    if progress is not None:
        iters = progress(iters)
    converged, n_iter = False, 0
    for n_iter in iters:  # noqa: B007 - n_iter is reported
        t, change = sweep(t, *steps, cap)          # monotone: the change is a decrease
        if change < settings.tol:
            converged = True
            break
    n_iter += 1
    if hasattr(iters, "close"):
        iters.close()
    return t, n_iter, converged
