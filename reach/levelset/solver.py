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

``active_box`` (off by default) integrates only the bounding box of ``{W <= 0}`` grown by
``box_margin`` nodes and rebuilds it before the front can reach its edge; nodes outside keep
their values. It changes ``W`` away from the front and, through the scheme's stencils, the
zero level by an amount of the order of the discretization error (measured: double integrator,
disk r = 0.01, N = 801, T = 2.5: 2.84 % area error instead of 4.44 %); it is an approximation, not
a bit-identical speed-up.
"""

from __future__ import annotations

import mmap
import multiprocessing
import os
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace

import numpy as np

from reach.levelset.derivatives import GHOST, SCHEMES, pad, sum_and_difference, weno_epsilon
from reach.levelset.dynamics import Dynamics
from reach.levelset.grid import Grid
from reach.levelset.hamiltonian import DISSIPATIONS, dissipation_coefficients, lax_friedrichs
from reach.levelset.integration import ORDERS, TVD_STAGES, cfl_step, stage_update
from reach.levelset.sets import Target

MODES: tuple[str, ...] = ("brs", "frs")
MIN_ROWS = 8


@dataclass(frozen=True)
class SolverSettings:
    """Numerics of :func:`solve`.

    Parameters
    ----------
    scheme : {"first", "eno2", "weno3", "weno5"}
        Spatial derivative scheme.
    time_order : {1, 2, 3}
        TVD Runge-Kutta order.
    cfl : float
        CFL number in (0, 1].
    dissipation : {"global", "local"}
        Lax-Friedrichs dissipation coefficient (see :mod:`reach.levelset.hamiltonian`).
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

    Examples
    --------
    >>> SolverSettings.preset("very_high")
    SolverSettings(scheme='weno5', time_order=3, cfl=0.75, dissipation='global', \
active_box=False, box_margin=24, chunk_size=16000, threads=0, dtype='float64', \
workers='process')
    """

    scheme: str = "weno5"
    time_order: int = 3
    cfl: float = 0.75
    dissipation: str = "global"
    active_box: bool = False
    box_margin: int = 24
    chunk_size: int = 16_000
    threads: int = 0
    dtype: str = "float64"
    workers: str = "process"

    def __post_init__(self) -> None:
        if self.scheme not in SCHEMES:
            raise ValueError(f"scheme = {self.scheme!r} is unknown: choose one of "
                             f"{', '.join(SCHEMES)}")
        if self.time_order not in ORDERS:
            raise ValueError(f"time_order = {self.time_order!r} is invalid: choose 1, 2 or 3")
        if not 0 < self.cfl <= 1:
            raise ValueError(f"cfl = {self.cfl!r} is invalid: must lie in (0, 1]")
        if self.dissipation not in DISSIPATIONS:
            raise ValueError(f"dissipation = {self.dissipation!r} is unknown: choose "
                             f"{' or '.join(DISSIPATIONS)}")
        if self.dtype not in ("float64", "float32"):
            raise ValueError(f"dtype = {self.dtype!r} is invalid: choose float64 or float32")
        if self.workers not in ("process", "thread"):
            raise ValueError(f"workers = {self.workers!r} is invalid: choose process or thread")
        if self.chunk_size < 1 or self.threads < 0:
            raise ValueError("chunk_size must be >= 1 and threads >= 0")
        if self.box_margin < 4 * GHOST[self.scheme]:
            raise ValueError(f"box_margin = {self.box_margin} is too small for {self.scheme}: "
                             f"need >= {4 * GHOST[self.scheme]}")

    @classmethod
    def preset(cls, name: str, **overrides) -> SolverSettings:
        """Named accuracy levels after the Level-Set Toolbox (ENO3 there, WENO3 here):

        ``low`` first order + RK1, ``medium`` ENO2 + RK2, ``high`` WENO3 + RK3,
        ``very_high`` WENO5 + RK3; all with global Lax-Friedrichs dissipation.
        """
        table = {"low": ("first", 1), "medium": ("eno2", 2), "high": ("weno3", 3),
                 "very_high": ("weno5", 3)}
        if name not in table:
            raise ValueError(f"preset = {name!r} is unknown: choose one of {', '.join(table)}")
        scheme, order = table[name]
        return replace(cls(scheme=scheme, time_order=order), **overrides)


PRESETS: tuple[str, ...] = ("low", "medium", "high", "very_high")


@dataclass
class LevelSetResult:
    """Output of :func:`solve`.

    Attributes
    ----------
    grid : Grid
    values : array, grid shape
        ``W(., T)``; the set is ``{values <= 0}``.
    snapshots : dict float -> array
        ``W`` at each requested time [s] (including ``T``).
    n_steps : int
        Time steps taken.
    dt : float
        CFL step bound [s] (actual steps are equal within each save interval, <= dt).
    wall_s : float
        Wall time [s].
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
                   ) -> list[tuple[float, float]]:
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


def _merge(*extremes: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Combine per-axis ``(min, max)`` lists."""
    return [(min(e[0] for e in col), max(e[1] for e in col)) for col in zip(*extremes)]


def _shared_copy(a: np.ndarray) -> np.ndarray:
    """``a`` copied into anonymous shared memory (visible to processes forked afterwards)."""
    buf = mmap.mmap(-1, max(a.nbytes, 1))
    out = np.frombuffer(buf, a.dtype, a.size).reshape(a.shape)
    out[...] = a
    return out


def _schedule(times: Sequence[float], dt_max: float) -> list[tuple[float, int, float]]:
    """``(dt, n, t_end)`` per save interval: equal steps no longer than ``dt_max``."""
    out, t0 = [], 0.0
    for t in times:
        n = max(1, int(np.ceil((t - t0) / dt_max - 1e-9)))
        out.append(((t - t0) / n, n, t))
        t0 = t
    return out


def solve(grid: Grid, dynamics: Dynamics, target: Target | np.ndarray, T: float,
          mode: str = "brs", tube: bool = True, settings: SolverSettings | None = None,
          save_times: Sequence[float] | None = None,
          progress: Callable[[Iterable[int]], Iterable[int]] | None = None) -> LevelSetResult:
    """Solve the reachability PDE on ``grid`` up to horizon ``T``.

    Parameters
    ----------
    grid : Grid
    dynamics : Dynamics
    target : Target or array of grid shape
        Target (BRS) or initial (FRS) set, or its implicit function on the grid.
    T : float
        Horizon [s], > 0.
    mode : {"brs", "frs"}
    tube : bool
        Reachable tube (``min(V, 0)`` freeze) if True, exact-time set if False.
    settings : SolverSettings, optional
        Default ``SolverSettings.preset("very_high")``.
    save_times : sequence of float, optional
        Times in ``(0, T]`` [s] at which to keep ``W``; ``T`` is always kept.
    progress : callable, optional
        Wraps the iterable of step indices (e.g. a tqdm bar).

    Returns
    -------
    LevelSetResult

    Examples
    --------
    >>> from reach.levelset import Ball, DoubleIntegratorDynamics
    >>> g = Grid.from_bounds(-1.0, 1.0, 41, ndim=2)
    >>> r = solve(g, DoubleIntegratorDynamics(), Ball((0.0, 0.0), 0.2), 0.2)
    >>> bool((r.values <= 0).sum() > (Ball((0.0, 0.0), 0.2).on_grid(g) <= 0).sum())
    True
    """
    settings = settings or SolverSettings.preset("very_high")
    if mode not in MODES:
        raise ValueError(f"mode = {mode!r} is unknown: choose brs or frs")
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"T = {T!r} is invalid: the horizon must be > 0 s")
    if dynamics.n_states != grid.ndim:
        raise ValueError(f"dynamics have {dynamics.n_states} states, grid {grid.ndim} dims")
    times = sorted({float(T), *(float(t) for t in (save_times or ()))})
    if times[0] <= 0 or times[-1] > T:
        raise ValueError(f"save_times must lie in (0, T = {T}]")
    dtype = np.dtype(settings.dtype)
    if isinstance(target, Target):
        w = target.on_grid(grid).astype(dtype)
    else:
        w = np.array(target, dtype=dtype)
        if w.shape != grid.shape:
            raise ValueError(f"initial values have shape {w.shape}, grid {grid.shape}")
        if not np.any(w <= 0):
            raise ValueError("initial set is empty on the grid (no value <= 0)")

    t_start = time.perf_counter()
    coords = grid.coords
    h = grid.spacing
    g = GHOST[settings.scheme]
    maximize, sign = (True, 1.0) if mode == "frs" else (False, -1.0)
    full = tuple(slice(0, n) for n in grid.shape)
    dt_max = cfl_step(settings.cfl, dynamics.partial_max(coords), h)
    alpha_global = (dissipation_coefficients(dynamics, coords, "global")
                    if settings.dissipation == "global" else None)
    stages = TVD_STAGES[settings.time_order]
    state: dict = {}
    n_threads = settings.threads or min(os.cpu_count() or 1, 8)
    use_procs = (settings.workers == "process" and n_threads > 1
                 and "fork" in multiprocessing.get_all_start_methods())
    pool = ThreadPoolExecutor(n_threads) if n_threads > 1 and not use_procs else None
    local = threading.local()                 # per-thread scratch buffers
    # Step-start and stage values: a stage reads one buffer and writes another, so each slab
    # is updated as soon as its right-hand side is known while its neighbours are still read.
    # Nodes outside the integrated region agree in all buffers.
    bufs = [w] + [w.copy() for _ in range(max(2, len(stages)) - 1)]
    if use_procs:                             # visible to the forked workers
        bufs = [_shared_copy(b) for b in bufs]

    def set_region(region):
        state["region"] = region
        chunks = []
        for chunk in _chunks(region, settings.chunk_size, n_threads):
            rc = _axis_coords(coords, chunk)
            alpha = (alpha_global if alpha_global is not None
                     else dissipation_coefficients(dynamics, rc, "local"))
            # full-size copies: broadcasting a row across a slab runs as many short loops
            shape = tuple(c.stop - c.start for c in chunk)
            rc, alpha = (tuple(v if np.ndim(v) == 0
                               else np.ascontiguousarray(np.broadcast_to(v, shape), dtype)
                               for v in vs) for vs in (rc, alpha))
            chunks.append((chunk, rc, alpha))
        state["chunks"] = chunks
        edges = np.linspace(0, len(chunks), n_threads + 1).round().astype(int)
        state["bands"] = [chunks[a:b] for a, b in zip(edges[:-1], edges[1:])]

    def run_band(j: int, job) -> list[tuple[float, float]]:
        """One TVD-RK stage on the slabs of band ``j``: ``job = (src, dst, y0, a, b, dt,
        eps)`` (buffer indices, stage coefficients of :func:`stage_update`, WENO epsilon per
        axis). Returns per axis the extremes of the new values' first differences inside the
        band (for the next stage's epsilon; the pairs across band edges are left out)."""
        src, dst, y0, a, b, dt, eps = job
        work = getattr(local, "work", None)
        if work is None:
            work = local.work = {}
        y, new = bufs[src], bufs[dst]
        ext = [(np.inf, -np.inf)] * grid.ndim
        band = state["bands"][j]
        for c, (chunk, rc, alpha) in enumerate(band):
            sums, diffs = [], []
            for ax in range(grid.ndim):
                up = _extended(y, chunk, ax, g, grid.periodic[ax], work)
                p_sum, p_diff = sum_and_difference(up, ax, h[ax], settings.scheme, work, eps[ax])
                sums.append(p_sum)
                diffs.append(p_diff)
            dl = lax_friedrichs(dynamics, rc, sums, diffs, alpha, maximize, sign, work,
                                scale=-dt)     # -dt Hhat
            if tube:
                np.minimum(dl, 0.0, out=dl)    # W_t = min(-Hhat, 0)
            stage_update(new[chunk], bufs[y0][chunk], y[chunk], dl, a, b)
            rows = slice(chunk[0].start - (1 if c else 0), chunk[0].stop)  # + previous slab
            ext = _merge(ext, _diff_extremes(new, chunk, rows, work))
        return ext

    def serve(conn, j):                       # forked worker: band j of every stage
        while True:
            msg = conn.recv()
            if msg is None:
                return
            region, job = msg
            try:
                if state.get("region") != region:
                    set_region(region)
                conn.send(run_band(j, job))
            except BaseException as exc:  # report, keep serving until told to stop
                conn.send(repr(exc))

    procs = []
    if use_procs:
        ctx = multiprocessing.get_context("fork")
        set_region(full)
        for j in range(1, n_threads):
            parent, child = ctx.Pipe()
            proc = ctx.Process(target=serve, args=(child, j), daemon=True)
            proc.start()
            procs.append((proc, parent))

    def run_stage(job) -> list[float]:
        """Run a stage on all bands; the WENO epsilon per axis of the values it wrote."""
        bands = range(len(state["bands"]))
        if procs:
            for _, conn in procs:
                conn.send((state["region"], job))
            results = [run_band(0, job)] + [conn.recv() for _, conn in procs]
            errors = [r for r in results if isinstance(r, str)]
            if errors:
                raise RuntimeError(f"level-set worker failed: {errors}")
        elif pool is None:
            results = [run_band(j, job) for j in bands]
        else:
            results = list(pool.map(lambda j: run_band(j, job), bands))
        ext = _merge(*results)
        new = bufs[job[1]]
        for band in state["bands"][1:]:       # pairs across band edges
            r = band[0][0][0].start if band else state["region"][0].start
            if r > state["region"][0].start:
                chunk = (slice(r, r + 1), *state["region"][1:])
                ext = _merge(ext, _diff_extremes(new, chunk, slice(r - 1, r + 1), None))
        return epsilons(new, ext)

    def epsilons(y: np.ndarray, ext) -> list[float]:
        """Per axis WENO epsilon of ``y`` on the region from the extremes ``ext`` found
        inside it, adding the wrap-around pairs of periodic axes."""
        region = state["region"]
        for ax in range(grid.ndim):
            if grid.periodic[ax]:
                last = list(region)
                first = list(region)
                last[ax], first[ax] = slice(grid.n[ax] - 1, grid.n[ax]), slice(0, 1)
                d = y[tuple(first)] - y[tuple(last)]
                ext[ax] = (min(ext[ax][0], float(d.min())), max(ext[ax][1], float(d.max())))
        return [weno_epsilon(lo, hi) for lo, hi in ext]

    def grid_epsilons(y: np.ndarray) -> list[float]:
        region = state["region"]
        return epsilons(y, _diff_extremes(y, region, region[0], None))

    def box(y: np.ndarray) -> tuple[slice, ...]:
        inside = y <= 0
        if not inside.any():
            return full
        region = []
        for ax in range(grid.ndim):
            if grid.periodic[ax]:
                region.append(slice(0, grid.n[ax]))
                continue
            other = tuple(k for k in range(grid.ndim) if k != ax)
            idx = np.flatnonzero(inside.any(axis=other) if other else inside)
            region.append(slice(max(int(idx[0]) - settings.box_margin, 0),
                                min(int(idx[-1]) + 1 + settings.box_margin, grid.n[ax])))
        return tuple(region)

    rebuild = max(1, int((settings.box_margin - 3 * g) / settings.cfl))
    schedule = _schedule(times, dt_max)
    n_total = sum(n for _, n, _ in schedule)
    steps: Iterable[int] = range(n_total)
    if progress is not None:
        steps = progress(steps)
    it = iter(steps)
    set_region(full)
    eps = grid_epsilons(bufs[0])
    snapshots: dict[float, np.ndarray] = {}
    k, cur = 0, 0                             # cur: buffer with the step-start values
    try:
        for dt, n, t_end in schedule:
            for _ in range(n):
                next(it, None)
                if settings.active_box and k % rebuild == 0:
                    region = box(bufs[cur])
                    if region != state["region"]:
                        set_region(region)
                        eps = grid_epsilons(bufs[cur])
                        for i, other in enumerate(bufs):
                            if i != cur:
                                other[...] = bufs[cur]
                src = cur
                for s, (a, b) in enumerate(stages):
                    last = s == len(stages) - 1
                    dst = (cur if last and src != cur
                           else next(i for i in range(len(bufs)) if i not in (cur, src)))
                    eps = run_stage((src, dst, cur, a, b, dt, eps))
                    src = dst
                cur = src
                k += 1
            snapshots[t_end] = bufs[cur].astype(float)
        for _ in it:  # drain a progress bar
            pass
    finally:
        if pool is not None:
            pool.shutdown()
        for proc, conn in procs:
            conn.send(None)
            proc.join(5.0)
            if proc.is_alive():
                proc.terminate()
    return LevelSetResult(grid=grid, values=snapshots[times[-1]], snapshots=snapshots,
                          n_steps=n_total, dt=dt_max, wall_s=time.perf_counter() - t_start,
                          mode=mode, tube=tube, settings=settings)
