"""Time-dependent Hamilton-Jacobi reachability solver (SPEC §5).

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

The pieces, one job each: :func:`_check_problem` validates the call, :class:`_Slabs` splits the
integrated region into slabs and worker bands, :class:`_Stages` evaluates one TVD-RK stage on a
band of slabs, :class:`_Workers` runs a stage on all bands (forked processes or threads),
:func:`_epsilons` forms the whole-region WENO epsilon, :func:`_active_region` the active box,
and :func:`solve` steps through the save intervals.

``active_box`` (off by default) integrates only the bounding box of ``{W <= 0}`` grown by
``box_margin`` nodes and rebuilds it before the front can reach its edge; nodes outside keep
their values. It changes ``W`` away from the front and, through the scheme's stencils, the
zero level by an amount of the order of the discretization error (measured: double integrator,
disk r = 0.01, N = 801, T = 2.5: 2.84 % area error instead of 4.44 %); it is an approximation, not
a bit-identical speed-up.
"""

from __future__ import annotations

import math
import mmap
import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np

from reach.levelset.derivatives import (
    FD_SCHEMES,
    GHOST,
    pad,
    sum_and_difference,
    weno_epsilon,
)
from reach.levelset.dynamics import Dynamics
from reach.levelset.grid import Grid
from reach.levelset.hamiltonian import DISSIPATIONS, dissipation_coefficients, lax_friedrichs
from reach.levelset.integration import ORDERS, TVD_STAGES, cfl_step, stage_update
from reach.levelset.sets import Target
from sysid.errors import InputError

MODES: tuple[str, ...] = ("brs", "frs")
"""Backward (``"brs"``) or forward (``"frs"``) reachable set."""
DTYPES: tuple[str, ...] = ("float64", "float32")
"""Working precisions of :class:`SolverSettings`."""
MIN_ROWS = 8
#: scratch arrays per slab node and axis (WENO5 buffers, padded copies, LF terms), an upper
#: bound used by :func:`estimate_work`
_SCRATCH_PER_SLAB_NODE = 40

Extremes = list[tuple[float, float]]


@dataclass(frozen=True)
class SolverSettings:
    """Numerics of :func:`solve`. The defaults are those of ``sfe levelset``.

    Parameters
    ----------
    scheme : {"first", "eno2", "weno3", "weno5"}
        Spatial derivative scheme (:data:`~reach.levelset.derivatives.FD_SCHEMES`).
    time_order : {1, 2, 3}
        TVD Runge-Kutta order.
    cfl : float
        CFL number in (0, 1].
    dissipation : {"local", "global"}
        Lax-Friedrichs dissipation coefficient (see :mod:`reach.levelset.hamiltonian`).
        ``"local"`` is the default: ``"global"`` (the Level-Set Toolbox's) smears a grid-scale
        target almost away (99.5 % area error for the double integrator's r = 0.01 disk at
        N = 201, T = 1; docs/levelset.md).
    active_box : bool
        Integrate only a box around the set (see the module docstring).
    box_margin : int
        Nodes between the set's bounding box and the integrated box.
    chunk_size : int
        Nodes per slab of the right-hand side evaluation (cache blocking; results do not
        depend on it).
    threads : int
        Workers over slabs; 0 = one per core (at most 8).
    workers : {"process", "thread"}
        ``"process"``: the calling process and ``threads - 1`` forked processes share the
        grid arrays (anonymous shared memory) and each evaluates a fixed band of slabs (no
        GIL: threads overlap poorly on many short ufuncs); falls back to threads where
        ``fork`` is unavailable. ``"thread"``: a thread pool. Results are identical.
    dtype : {"float64", "float32"}
        Working precision. float32 halves memory traffic; its round-off (~1e-7 relative)
        is far below the discretization error on any practical grid.

    Raises
    ------
    InputError
        For a setting outside the values above.

    Examples
    --------
    >>> SolverSettings.preset("very_high")
    SolverSettings(scheme='weno5', time_order=3, cfl=0.75, dissipation='local', \
active_box=False, box_margin=24, chunk_size=16000, threads=0, dtype='float64', \
workers='process')
    """

    scheme: str = "weno5"
    time_order: int = 3
    cfl: float = 0.75
    dissipation: str = "local"
    active_box: bool = False
    box_margin: int = 24
    chunk_size: int = 16_000
    threads: int = 0
    dtype: str = "float64"
    workers: str = "process"

    def __post_init__(self) -> None:
        if self.scheme not in FD_SCHEMES:
            raise InputError(f"scheme = {self.scheme!r} is unknown: choose one of "
                             f"{', '.join(FD_SCHEMES)}")
        if self.time_order not in ORDERS:
            raise InputError(f"time_order = {self.time_order!r} is invalid: choose 1, 2 or 3")
        if not 0 < self.cfl <= 1:
            raise InputError(f"cfl = {self.cfl!r} is invalid: must lie in (0, 1]")
        if self.dissipation not in DISSIPATIONS:
            raise InputError(f"dissipation = {self.dissipation!r} is unknown: choose "
                             f"{' or '.join(DISSIPATIONS)}")
        if self.dtype not in DTYPES:
            raise InputError(f"dtype = {self.dtype!r} is invalid: choose float64 or float32")
        if self.workers not in ("process", "thread"):
            raise InputError(f"workers = {self.workers!r} is invalid: choose process or thread")
        if self.chunk_size < 1 or self.threads < 0:
            raise InputError(f"chunk_size = {self.chunk_size!r}, threads = {self.threads!r} "
                             "are invalid: need chunk_size >= 1 and threads >= 0")
        if self.box_margin < 4 * GHOST[self.scheme]:
            raise InputError(f"box_margin = {self.box_margin} is too small for {self.scheme}: "
                             f"need >= {4 * GHOST[self.scheme]}")

    @classmethod
    def preset(cls, name: str, **overrides) -> SolverSettings:
        """Named accuracy levels after the Level-Set Toolbox (ENO3 there, WENO3 here).

        ``low`` first order + RK1, ``medium`` ENO2 + RK2, ``high`` WENO3 + RK3,
        ``very_high`` WENO5 + RK3; all with the default (local) Lax-Friedrichs dissipation
        unless ``dissipation="global"`` is passed among ``overrides``.

        Raises
        ------
        InputError
            For an unknown name.
        """
        table = {"low": ("first", 1), "medium": ("eno2", 2), "high": ("weno3", 3),
                 "very_high": ("weno5", 3)}
        if name not in table:
            raise InputError(f"preset = {name!r} is unknown: choose one of {', '.join(table)}")
        scheme, order = table[name]
        return replace(cls(scheme=scheme, time_order=order), **overrides)


PRESETS: tuple[str, ...] = ("low", "medium", "high", "very_high")
"""Names accepted by :meth:`SolverSettings.preset`."""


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
        n = max(1, int(np.ceil((t - t0) / dt_max - 1e-9)))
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
    per_node = item * (n_bufs + 2 * grid.ndim) + 8 * (len(times) + 4)
    n_workers = settings.threads or min(os.cpu_count() or 1, 8)
    scratch = _SCRATCH_PER_SLAB_NODE * grid.ndim * item * settings.chunk_size * n_workers
    return nodes * per_node + scratch, n_steps * max(nodes, float(settings.chunk_size))


# --- slabs and bands ------------------------------------------------------------------
def _axis_coords(coords: Sequence[np.ndarray], region: tuple[slice, ...]):
    out = []
    for k, c in enumerate(coords):
        s = [slice(None)] * len(coords)
        s[k] = region[k]
        out.append(c[tuple(s)])
    return tuple(out)


def _chunks(region: tuple[slice, ...], size: int, parts: int = 1) -> list[tuple[slice, ...]]:
    """Split ``region`` along axis 0 into slabs of about ``size`` nodes (cache blocking), their
    number a multiple of ``parts`` where the rows allow (equal bands for ``parts`` workers).

    A slab has at least ``MIN_ROWS`` rows where the region does: the axis-0 derivatives of a
    slab also run over its ghost rows, which thin slabs would multiply."""
    n0 = region[0].stop - region[0].start
    per_row = int(np.prod([r.stop - r.start for r in region[1:]])) if len(region) > 1 else 1
    rows = max(min(MIN_ROWS, size), min(n0, size // max(per_row, 1)))
    rows = min(rows, n0)
    k = min(n0, parts * int(np.ceil(n0 / rows / parts)))
    edges = np.linspace(region[0].start, region[0].stop, k + 1).round().astype(int)
    return [(slice(int(a), int(b)), *region[1:]) for a, b in zip(edges[:-1], edges[1:]) if b > a]


class _Slabs:
    """The integrated region split into slabs, each with its node coordinates and dissipation
    coefficients (full-size copies: broadcasting a row across a slab runs as many short
    loops), and the slabs grouped into one band per worker."""

    def __init__(self, grid: Grid, dynamics: Dynamics, settings: SolverSettings,
                 n_workers: int, region: tuple[slice, ...]):
        self.region = region
        dtype = np.dtype(settings.dtype)
        alpha_global = (dissipation_coefficients(dynamics, grid.coords, "global")
                        if settings.dissipation == "global" else None)
        self.slabs = []
        for chunk in _chunks(region, settings.chunk_size, n_workers):
            rc = _axis_coords(grid.coords, chunk)
            alpha = (alpha_global if alpha_global is not None
                     else dissipation_coefficients(dynamics, rc, "local"))
            shape = tuple(c.stop - c.start for c in chunk)
            rc, alpha = (tuple(v if np.ndim(v) == 0
                               else np.ascontiguousarray(np.broadcast_to(v, shape), dtype)
                               for v in vs) for vs in (rc, alpha))
            self.slabs.append((chunk, rc, alpha))
        edges = np.linspace(0, len(self.slabs), n_workers + 1).round().astype(int)
        self.bands = [self.slabs[a:b] for a, b in zip(edges[:-1], edges[1:])]


# --- one stage on a band of slabs -----------------------------------------------------
def _extended(y: np.ndarray, chunk: tuple[slice, ...], ax: int, g: int, periodic: bool,
              work: dict | None = None) -> np.ndarray:
    """``y`` on ``chunk`` with ``g`` ghost nodes along ``ax``: neighbours from ``y`` where they
    exist, else the boundary condition (periodic wrap or linear extrapolation). The result is
    a view of ``y`` when no ghost node is needed, else a buffer from ``work``."""
    n = y.shape[ax]
    a0, a1 = chunk[ax].start, chunk[ax].stop
    shape = tuple(c.stop - c.start if k != ax else a1 - a0 + 2 * g
                  for k, c in enumerate(chunk))
    key = ("extended", ax, shape, y.dtype)
    out = None if work is None else work.get(key)
    if out is None and work is not None:
        out = work[key] = np.empty(shape, y.dtype)
    ext = list(chunk)
    if periodic:
        ext[ax] = slice(None)
        return np.take(y[tuple(ext)], np.arange(a0 - g, a1 + g) % n, axis=ax, out=out)
    e0, e1 = max(a0 - g, 0), min(a1 + g, n)
    ext[ax] = slice(e0, e1)
    return pad(y[tuple(ext)], ax, g - (a0 - e0), g - (e1 - a1), False, out)


def _diff_extremes(y: np.ndarray, chunk: tuple[slice, ...], rows: slice, work: dict | None
                   ) -> Extremes:
    """Per axis ``(min, max)`` of the first differences of ``y`` on ``chunk``; along axis 0
    over ``rows`` (which may start one row before the chunk, to join its neighbour)."""
    out = []
    for ax in range(y.ndim):
        v = y[(rows, *chunk[1:])] if ax == 0 else y[chunk]
        if v.shape[ax] < 2:
            out.append((np.inf, -np.inf))
            continue
        hi = [slice(None)] * y.ndim
        lo = [slice(None)] * y.ndim
        hi[ax], lo[ax] = slice(1, None), slice(0, -1)
        a, b = v[tuple(hi)], v[tuple(lo)]
        key = ("diff", ax, a.shape)
        d = None if work is None else work.get(key)
        if d is None:
            d = np.empty(a.shape, y.dtype)
            if work is not None:
                work[key] = d
        np.subtract(a, b, out=d)
        out.append((float(d.min()), float(d.max())))
    return out


def _merge(*extremes: Extremes) -> Extremes:
    """Combine per-axis ``(min, max)`` lists."""
    return [(min(e[0] for e in col), max(e[1] for e in col)) for col in zip(*extremes)]


@dataclass(frozen=True)
class _Job:
    """One TVD-RK stage: read buffer ``src``, write buffer ``dst``, step-start values in
    ``y0``; stage coefficients ``a, b`` of :func:`stage_update`; step ``dt`` [s]; WENO
    epsilon per axis."""

    src: int
    dst: int
    y0: int
    a: float
    b: float
    dt: float
    eps: tuple[float, ...]


class _Stages:
    """Evaluates TVD-RK stages slab by slab on the shared buffers (the right-hand side
    ``-dt Hhat`` and the stage update right after it, while the slab is in cache)."""

    def __init__(self, grid: Grid, dynamics: Dynamics, settings: SolverSettings, tube: bool,
                 mode: str, bufs: list[np.ndarray], n_workers: int):
        self.grid, self.dynamics, self.settings, self.tube = grid, dynamics, settings, tube
        self.maximize, self.sign = (True, 1.0) if mode == "frs" else (False, -1.0)
        self.bufs = bufs
        self.n_workers = n_workers
        self.ghost = GHOST[settings.scheme]
        self.local = threading.local()        # per-thread scratch buffers
        self.slabs: _Slabs | None = None

    def set_region(self, region: tuple[slice, ...]) -> None:
        """Integrate ``region`` from now on (rebuilds the slabs and bands)."""
        self.slabs = _Slabs(self.grid, self.dynamics, self.settings, self.n_workers, region)

    def run_band(self, j: int, job: _Job) -> Extremes:
        """``job`` on the slabs of band ``j``. Returns per axis the extremes of the new values'
        first differences inside the band (for the next stage's epsilon; the pairs across band
        edges are left out)."""
        grid, h = self.grid, self.grid.spacing
        work = getattr(self.local, "work", None)
        if work is None:
            work = self.local.work = {}
        y, new = self.bufs[job.src], self.bufs[job.dst]
        ext: Extremes = [(np.inf, -np.inf)] * grid.ndim
        for c, (chunk, rc, alpha) in enumerate(self.slabs.bands[j]):
            sums, diffs = [], []
            for ax in range(grid.ndim):
                up = _extended(y, chunk, ax, self.ghost, grid.periodic[ax], work)
                p_sum, p_diff = sum_and_difference(up, ax, h[ax], self.settings.scheme, work,
                                                   job.eps[ax])
                sums.append(p_sum)
                diffs.append(p_diff)
            dl = lax_friedrichs(self.dynamics, rc, sums, diffs, alpha, self.maximize,
                                self.sign, work, scale=-job.dt)     # -dt Hhat
            if self.tube:
                np.minimum(dl, 0.0, out=dl)    # W_t = min(-Hhat, 0)
            stage_update(new[chunk], self.bufs[job.y0][chunk], y[chunk], dl, job.a, job.b)
            rows = slice(chunk[0].start - (1 if c else 0), chunk[0].stop)  # + previous slab
            ext = _merge(ext, _diff_extremes(new, chunk, rows, work))
        return ext

    def band_edge_extremes(self, y: np.ndarray, ext: Extremes) -> Extremes:
        """``ext`` with the difference pairs across band edges of ``y`` added."""
        region = self.slabs.region
        for band in self.slabs.bands[1:]:
            r = band[0][0][0].start if band else region[0].start
            if r > region[0].start:
                chunk = (slice(r, r + 1), *region[1:])
                ext = _merge(ext, _diff_extremes(y, chunk, slice(r - 1, r + 1), None))
        return ext


# --- workers --------------------------------------------------------------------------
def _shared_copy(a: np.ndarray) -> np.ndarray:
    """``a`` copied into anonymous shared memory (visible to processes forked afterwards)."""
    buf = mmap.mmap(-1, max(a.nbytes, 1))
    out = np.frombuffer(buf, a.dtype, a.size).reshape(a.shape)
    out[...] = a
    return out


def _serve(conn, stages: _Stages, j: int) -> None:
    """Forked worker: band ``j`` of every stage it is sent, until sent ``None``."""
    while True:
        msg = conn.recv()
        if msg is None:
            return
        region, job = msg
        try:
            if stages.slabs.region != region:
                stages.set_region(region)
            conn.send(stages.run_band(j, job))
        except BaseException as exc:  # report, keep serving until told to stop
            conn.send(repr(exc))


class _Workers:
    """Runs a stage on every band: band 0 in the calling process, the others in forked
    processes (``use_procs``, bands are fixed per process), in a thread pool, or serially."""

    def __init__(self, stages: _Stages, n_workers: int, use_procs: bool):
        self.stages = stages
        self.pool = ThreadPoolExecutor(n_workers) if n_workers > 1 and not use_procs else None
        self.procs = []
        if use_procs:
            ctx = multiprocessing.get_context("fork")
            for j in range(1, n_workers):
                parent, child = ctx.Pipe()
                proc = ctx.Process(target=_serve, args=(child, stages, j), daemon=True)
                proc.start()
                self.procs.append((proc, parent))

    def run(self, job: _Job) -> Extremes:
        """``job`` on all bands; the extremes of the written values' differences."""
        stages = self.stages
        bands = range(len(stages.slabs.bands))
        if self.procs:
            for _, conn in self.procs:
                conn.send((stages.slabs.region, job))
            results = [stages.run_band(0, job)] + [conn.recv() for _, conn in self.procs]
            errors = [r for r in results if isinstance(r, str)]
            if errors:
                raise RuntimeError(f"level-set worker failed: {errors}")
        elif self.pool is None:
            results = [stages.run_band(j, job) for j in bands]
        else:
            results = list(self.pool.map(lambda j: stages.run_band(j, job), bands))
        return stages.band_edge_extremes(stages.bufs[job.dst], _merge(*results))

    def close(self) -> None:
        """Stop the pool and the worker processes."""
        if self.pool is not None:
            self.pool.shutdown()
        for proc, conn in self.procs:
            conn.send(None)
            proc.join(5.0)
            if proc.is_alive():
                proc.terminate()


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
    return _epsilons(grid, region, y, _diff_extremes(y, region, region[0], None))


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
    full = tuple(slice(0, n) for n in grid.shape)
    dt_max = cfl_step(settings.cfl, dynamics.partial_max(grid.coords), grid.spacing)
    stage_coefs = TVD_STAGES[settings.time_order]
    n_workers = settings.threads or min(os.cpu_count() or 1, 8)
    use_procs = (settings.workers == "process" and n_workers > 1
                 and "fork" in multiprocessing.get_all_start_methods())
    # Step-start and stage values: a stage reads one buffer and writes another, so each slab
    # is updated as soon as its right-hand side is known while its neighbours are still read.
    # Nodes outside the integrated region agree in all buffers.
    bufs = [w] + [w.copy() for _ in range(max(2, len(stage_coefs)) - 1)]
    if use_procs:                             # visible to the forked workers
        bufs = [_shared_copy(b) for b in bufs]
    stages = _Stages(grid, dynamics, settings, tube, mode, bufs, n_workers)
    stages.set_region(full)                   # before forking: the workers inherit it
    workers = _Workers(stages, n_workers, use_procs)

    rebuild = max(1, int((settings.box_margin - 3 * stages.ghost) / settings.cfl))
    schedule = _schedule(times, dt_max)
    n_total = sum(n for _, n, _ in schedule)
    steps: Iterable[int] = range(n_total)
    if progress is not None:
        steps = progress(steps)
    it = iter(steps)
    eps = _region_epsilons(grid, full, bufs[0])
    snapshots: dict[float, np.ndarray] = {}
    k, cur = 0, 0                             # cur: buffer with the step-start values
    try:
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
                    ext = workers.run(_Job(src, dst, cur, a, b, dt, eps))
                    eps = _epsilons(grid, stages.slabs.region, bufs[dst], ext)
                cur = plan[-1][1]
                k += 1
            snapshots[t_end] = bufs[cur].astype(float)
        for _ in it:  # drain a progress bar
            pass
    finally:
        workers.close()
    return LevelSetResult(grid=grid, values=snapshots[times[-1]], snapshots=snapshots,
                          n_steps=n_total, dt=dt_max, wall_s=time.perf_counter() - t_start,
                          mode=mode, tube=tube, settings=settings)
