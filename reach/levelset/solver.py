"""Time-dependent Hamilton-Jacobi reachability solver (science §5).

The solver integrates, forward in a time variable ``t`` from 0 to ``T`` (for the BRS ``t`` is
the time-to-go ``T_final - t_physical``)::

    W_t + Hhat(x, grad W) = 0,   W(x, 0) = l(x)   (signed distance of the target / initial set)

    FRS (controller maximizes, forward):    Hhat = max_u grad W . f(x, u)
    BRS (controller minimizes, backward):   Hhat = -min_u grad W . f(x, u)

which is the backward PDE ``V_t + min_u grad V . f = 0`` of the BRS with ``W(x, s) =
V(x, T - s)``. The set at horizon ``T`` is ``{W(., T) <= 0}``. With ``tube=True`` the update is
restricted to ``W_t <= 0`` (the ``min(V, 0)`` freeze of the Level-Set Toolbox): the set never
shrinks and ``{W <= 0}`` is the reachable *tube* (reach / be reached at some time ``<= T``).

Space: one-sided derivatives (:mod:`reach.levelset.derivatives`) in a Lax-Friedrichs numerical
Hamiltonian (:mod:`reach.levelset.hamiltonian`); time: TVD Runge-Kutta with the CFL step
(:mod:`reach.levelset.integration`).

The pieces, one job each: :func:`_check_problem` validates the call,
:class:`~reach.levelset.stages.Slabs` splits the integrated region into slabs and worker bands,
:class:`~reach.levelset.stages.Stages` evaluates one TVD-RK stage on a band of slabs,
:class:`~reach.levelset.workers.Workers` runs a stage on all bands (forked processes or
threads), :func:`_epsilons` forms the whole-region WENO epsilon, :func:`_active_region` the
active box, and :func:`solve` steps through the save intervals.

``active_box`` (off by default) integrates only the bounding box of ``{W <= 0}`` grown by
``box_margin`` nodes and rebuilds it before the front can reach its edge; nodes outside keep
their values. It changes ``W`` away from the front and, through the scheme's stencils, the
zero level by an amount of the order of the discretization error (measured: double integrator,
disk r = 0.01, N = 801, T = 2.5: 2.84 % area error instead of 4.44 %); it is an approximation, not
a bit-identical speed-up.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from reach.levelset.derivatives import weno_epsilon
from reach.levelset.dynamics import Dynamics
from reach.levelset.grid import Grid
from reach.levelset.integration import TVD_STAGES, cfl_step
from reach.levelset.sets import Target
from reach.levelset.settings import SolverSettings
from reach.levelset.stages import Extremes, Job, Stages, chunks, diff_extremes
from reach.levelset.workers import Workers, shared_copy
from sysid.errors import InputError

MODES: tuple[str, ...] = ("brs", "frs")
"""Backward (``"brs"``) or forward (``"frs"``) reachable set."""
#: scratch arrays per slab node and axis (WENO5 buffers shared by the axes, padded copies, LF
#: terms) for :func:`estimate_work`: 17 measured with tracemalloc (N = 401, slabs of 2k-64k
#: nodes), 24 for a margin
_SCRATCH_PER_SLAB_NODE = 24


@dataclass
class LevelSetResult:
    """Output of :func:`solve`.

    Arrays on the grid are indexed ``[i0, i1, ...]`` with axis ``k`` along state ``k``: for the
    pitch axis axis 0 = theta (or ``x1``), axis 1 = q (or ``x2``).

    Attributes
    ----------
    grid : Grid
    values : array, shape grid.shape (axis 0 = theta / x1)
        ``W(., T)``; the set is ``{values <= 0}``.
    snapshots : dict float -> array of shape grid.shape
        ``W`` at each requested time [s] (including ``T``).
    n_steps : int
        Time steps taken.
    dt : float
        CFL step bound [s] (actual steps are equal within each save interval, <= dt).
    wall_s : float
        Wall time [s].
    mode : {"brs", "frs"}
    tube : bool
        Reachable tube (``min(V, 0)`` freeze) or exact-time set.
    settings : SolverSettings
    """

    grid: Grid
    values: np.ndarray
    snapshots: dict[float, np.ndarray]
    n_steps: int
    dt: float
    wall_s: float
    mode: str
    tube: bool
    settings: SolverSettings = field(default_factory=SolverSettings)


# --- problem set-up ---------------------------------------------------------------------
def _check_problem(grid: Grid, dynamics: Dynamics, T: float, mode: str,
                   save_times: Sequence[float] | None) -> list[float]:
    """Validate the call; the sorted save times including ``T``."""
    if mode not in MODES:
        raise InputError(f"mode = {mode!r} is unknown: choose brs or frs")
    if not (np.isfinite(T) and T > 0):
        raise InputError(f"T = {T!r} is invalid: the horizon must be > 0 s")
    if dynamics.n_states != grid.ndim:
        raise InputError(f"dynamics have {dynamics.n_states} states, grid {grid.ndim} dims")
    times = sorted({float(T), *(float(t) for t in (save_times or ()))})
    if times[0] <= 0 or times[-1] > T:
        raise InputError(f"save_times must lie in (0, T = {T}]")
    return times


def _initial_values(grid: Grid, target: Target | np.ndarray, dtype: np.dtype) -> np.ndarray:
    """``W(., 0)`` on the grid from a target or an array of grid shape."""
    if isinstance(target, Target):
        return target.on_grid(grid).astype(dtype)
    w = np.array(target, dtype=dtype)
    if w.shape != grid.shape:
        raise InputError(f"initial values have shape {w.shape}, grid {grid.shape}")
    if not np.any(w <= 0):
        raise InputError("initial set is empty on the grid (no value <= 0)")
    return w


def _schedule(times: Sequence[float], dt_max: float) -> list[tuple[float, int, float]]:
    """``(dt, n, t_end)`` per save interval: equal steps no longer than ``dt_max``."""
    out, t0 = [], 0.0
    for t in times:
        ratio = (t - t0) / dt_max
        if not math.isfinite(ratio):
            raise InputError(f"the interval {t0:g} .. {t:g} s needs more CFL steps of "
                             f"{dt_max:.3g} s than can be counted")
        n = max(1, int(np.ceil(ratio - 1e-9)))
        out.append(((t - t0) / n, n, t))
        t0 = t
    return out


def estimate_work(grid: Grid, dynamics: Dynamics, T: float,
                  settings: SolverSettings | None = None,
                  save_times: Sequence[float] | None = None) -> tuple[float, float]:
    """Memory and node updates of :func:`solve` with these arguments, before running it.

    Nothing of grid size is allocated here, so it is safe to call for any grid.

    Parameters
    ----------
    grid, dynamics, T, settings, save_times
        As for :func:`solve`.

    Returns
    -------
    memory_bytes : float
        Peak memory of the arrays the solver allocates [bytes]: the stage buffers, the
        per-slab coordinates and dissipation, the initial values, the snapshots and the
        workers' scratch.
    node_steps : float
        Time steps times ``max(grid.size, settings.chunk_size)`` nodes (a step costs at least
        one slab's overhead on a small grid); a float, so a huge ``T`` never overflows.

    Examples
    --------
    >>> from reach.levelset import DoubleIntegratorDynamics
    >>> mem, steps = estimate_work(Grid.from_bounds(-3.0, 3.0, 801, ndim=2),
    ...                            DoubleIntegratorDynamics(), 2.5)
    >>> round(steps / 801**2)                 # time steps of sfe levelset --grid 801 --T 2.5
    1778
    """
    settings = settings or SolverSettings()
    times = _check_problem(grid, dynamics, T, "brs", save_times)
    dt_max = cfl_step(settings.cfl, dynamics.partial_max(grid.coords), grid.spacing)
    n_steps, t0 = 0.0, 0.0
    for t in times:                           # _schedule's count, in floating point
        n_steps += max(1.0, math.ceil((t - t0) / dt_max - 1e-9)) if math.isfinite(
            (t - t0) / dt_max) else math.inf
        t0 = t
    nodes = float(grid.size)
    item = np.dtype(settings.dtype).itemsize
    n_bufs = max(2, len(TVD_STAGES[settings.time_order])) + 1   # + the initial array
    # the stage buffers, the slabs' coordinates and dissipation (and with the compiled
    # kernels their drift and dissipation again, stacked), the snapshots
    per_node = (item * (n_bufs + (4 if settings.backend == "numba" else 2) * grid.ndim)
                + 8 * (len(times) + 4))
    n_workers = settings.threads or min(os.cpu_count() or 1, 8)
    full = tuple(slice(0, n) for n in grid.shape)
    slab = max(math.prod(c.stop - c.start for c in chunk)         # >= MIN_ROWS rows each
               for chunk in chunks(full, settings.chunk_size, n_workers))
    scratch = _SCRATCH_PER_SLAB_NODE * grid.ndim * item * slab * n_workers
    return nodes * per_node + scratch, n_steps * max(nodes, float(settings.chunk_size))


# --- WENO epsilon and active box ------------------------------------------------------
def _epsilons(grid: Grid, region: tuple[slice, ...], y: np.ndarray, ext: Extremes
              ) -> tuple[float, ...]:
    """Per axis WENO epsilon of ``y`` on ``region`` from the extremes ``ext`` found inside
    it, adding the wrap-around pairs of periodic axes."""
    for ax in range(grid.ndim):
        if grid.periodic[ax]:
            last = list(region)
            first = list(region)
            last[ax], first[ax] = slice(grid.n[ax] - 1, grid.n[ax]), slice(0, 1)
            d = y[tuple(first)] - y[tuple(last)]
            ext[ax] = (min(ext[ax][0], float(d.min())), max(ext[ax][1], float(d.max())))
    return tuple(weno_epsilon(lo, hi) for lo, hi in ext)


def _region_epsilons(grid: Grid, region: tuple[slice, ...], y: np.ndarray
                     ) -> tuple[float, ...]:
    """WENO epsilon per axis of ``y`` on ``region``, from scratch."""
    return _epsilons(grid, region, y, diff_extremes(y, region, region[0], None))


def _active_region(y: np.ndarray, grid: Grid, margin: int) -> tuple[slice, ...]:
    """Bounding box of ``{y <= 0}`` grown by ``margin`` nodes (whole periodic axes; the whole
    grid when the set is empty)."""
    inside = y <= 0
    if not inside.any():
        return tuple(slice(0, n) for n in grid.shape)
    region = []
    for ax in range(grid.ndim):
        if grid.periodic[ax]:
            region.append(slice(0, grid.n[ax]))
            continue
        other = tuple(k for k in range(grid.ndim) if k != ax)
        idx = np.flatnonzero(inside.any(axis=other) if other else inside)
        region.append(slice(max(int(idx[0]) - margin, 0),
                            min(int(idx[-1]) + 1 + margin, grid.n[ax])))
    return tuple(region)


def _stage_buffers(cur: int, n_stages: int, n_bufs: int) -> list[tuple[int, int]]:
    """``(src, dst)`` buffer indices of each stage of a step starting from buffer ``cur``: a
    stage never writes the buffer it reads or the step-start values, except the last stage,
    which writes back into ``cur`` when it can."""
    out, src = [], cur
    for s in range(n_stages):
        last = s == n_stages - 1
        dst = (cur if last and src != cur
               else next(i for i in range(n_bufs) if i not in (cur, src)))
        out.append((src, dst))
        src = dst
    return out


# --- the solver -----------------------------------------------------------------------
def solve(grid: Grid, dynamics: Dynamics, target: Target | np.ndarray, T: float,
          mode: str = "brs", tube: bool = True, settings: SolverSettings | None = None,
          save_times: Sequence[float] | None = None,
          progress: Callable[[Iterable[int]], Iterable[int]] | None = None) -> LevelSetResult:
    """Solve the reachability PDE on ``grid`` up to horizon ``T``.

    Parameters
    ----------
    grid : Grid
        States in SI units (for the pitch axis: theta [rad] along axis 0, q [rad/s] along
        axis 1).
    dynamics : Dynamics
    target : Target or array of shape grid.shape
        Target (BRS) or initial (FRS) set, or its implicit function on the grid.
    T : float
        Horizon [s], > 0.
    mode : {"brs", "frs"}
    tube : bool
        Reachable tube (``min(V, 0)`` freeze) if True, exact-time set if False.
    settings : SolverSettings, optional
        Default ``SolverSettings()`` (WENO5, TVD-RK3, local Lax-Friedrichs, CFL 0.75: the
        defaults of ``sfe levelset``).
    save_times : sequence of float, optional
        Times in ``(0, T]`` [s] at which to keep ``W``; ``T`` is always kept.
    progress : callable, optional
        Wraps the iterable of step indices (e.g. a tqdm bar).

    Returns
    -------
    LevelSetResult
        Arrays of shape ``grid.shape``, axis 0 = theta / ``x1``.

    Raises
    ------
    InputError
        For a bad mode, horizon, save times, initial array or a target without a grid node
        inside.

    Examples
    --------
    >>> from reach.levelset import Ball, DoubleIntegratorDynamics
    >>> g = Grid.from_bounds(-1.0, 1.0, 41, ndim=2)
    >>> r = solve(g, DoubleIntegratorDynamics(), Ball((0.0, 0.0), 0.2), 0.2)
    >>> bool((r.values <= 0).sum() > (Ball((0.0, 0.0), 0.2).on_grid(g) <= 0).sum())
    True
    """
    settings = settings or SolverSettings()
    times = _check_problem(grid, dynamics, T, mode, save_times)
    w = _initial_values(grid, target, np.dtype(settings.dtype))

    t_start = time.perf_counter()
    dt_max = cfl_step(settings.cfl, dynamics.partial_max(grid.coords), grid.spacing)
    schedule = _schedule(times, dt_max)
    n_total = sum(n for _, n, _ in schedule)
    steps: Iterable[int] = range(n_total)
    if progress is not None:
        steps = progress(steps)
    stages, workers, bufs = _engine(grid, dynamics, settings, tube, mode, w)
    try:
        snapshots = _march(grid, settings, stages, workers, bufs, schedule, iter(steps))
    finally:
        workers.close()
    return LevelSetResult(grid=grid, values=snapshots[times[-1]], snapshots=snapshots,
                          n_steps=n_total, dt=dt_max, wall_s=time.perf_counter() - t_start,
                          mode=mode, tube=tube, settings=settings)


def _engine(grid: Grid, dynamics: Dynamics, settings: SolverSettings, tube: bool, mode: str,
            w: np.ndarray) -> tuple[Stages, Workers, list[np.ndarray]]:
    """The stage evaluator, its workers (threads, or forked processes) and the value buffers
    (the first holds the initial values ``w``)."""
    n_workers = settings.threads or min(os.cpu_count() or 1, 8)
    use_procs = (settings.workers == "process" and n_workers > 1
                 and "fork" in multiprocessing.get_all_start_methods())
    # Step-start and stage values: a stage reads one buffer and writes another, so each slab
    # is updated as soon as its right-hand side is known while its neighbours are still read.
    # Nodes outside the integrated region agree in all buffers.
    bufs = [w] + [w.copy() for _ in range(max(2, len(TVD_STAGES[settings.time_order])) - 1)]
    if use_procs:                             # visible to the forked workers
        bufs = [shared_copy(b) for b in bufs]
    stages = Stages(grid, dynamics, settings, tube, mode, bufs, n_workers)
    stages.set_region(tuple(slice(0, n) for n in grid.shape))   # before forking: inherited
    return stages, Workers(stages, n_workers, use_procs), bufs


def _march(grid: Grid, settings: SolverSettings, stages: Stages, workers: Workers,
           bufs: list[np.ndarray], schedule: list, it) -> dict[float, np.ndarray]:
    """Integrate over the ``schedule`` of ``(dt, steps, t_end)``, advancing the progress
    iterator ``it`` once a step; the values at each ``t_end`` [s], as float64."""
    stage_coefs = TVD_STAGES[settings.time_order]
    rebuild = max(1, int((settings.box_margin - 3 * stages.ghost) / settings.cfl))
    eps = _region_epsilons(grid, stages.slabs.region, bufs[0])
    snapshots: dict[float, np.ndarray] = {}
    k, cur = 0, 0                             # cur: buffer with the step-start values
    for dt, n, t_end in schedule:
        for _ in range(n):
            next(it, None)
            if settings.active_box and k % rebuild == 0:
                region = _active_region(bufs[cur], grid, settings.box_margin)
                if region != stages.slabs.region:
                    stages.set_region(region)
                    eps = _region_epsilons(grid, region, bufs[cur])
                    for i, other in enumerate(bufs):
                        if i != cur:
                            other[...] = bufs[cur]
            plan = _stage_buffers(cur, len(stage_coefs), len(bufs))
            for (src, dst), (a, b) in zip(plan, stage_coefs):
                ext = workers.run(Job(src, dst, cur, a, b, dt, eps))
                eps = _epsilons(grid, stages.slabs.region, bufs[dst], ext)
            cur = plan[-1][1]
            k += 1
        snapshots[t_end] = bufs[cur].astype(float)
    for _ in it:  # drain a progress bar
        pass
    return snapshots
