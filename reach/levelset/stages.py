"""One TVD Runge-Kutta stage of the level-set solver, evaluated slab by slab.

:class:`Slabs` splits the integrated region along axis 0 into slabs of about
``SolverSettings.chunk_size`` nodes (cache blocking), each with its node coordinates and
Lax-Friedrichs coefficients, and groups them into one band per worker. :class:`Stages`
evaluates a stage (:class:`Job`) on a band: per slab the padded values, the one-sided
derivative sums and differences, ``-dt Hhat``, the tube freeze and the stage update, and the
extremes of the new values' differences for the next stage's WENO epsilon.
"""

from __future__ import annotations

import threading
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from reach.levelset.derivatives import GHOST, pad, sum_and_difference
from reach.levelset.dynamics import ControlAffineDynamics, Dynamics
from reach.levelset.grid import Grid
from reach.levelset.hamiltonian import dissipation_coefficients, lax_friedrichs
from reach.levelset.integration import stage_update
from reach.levelset.settings import SolverSettings

#: smallest number of rows of a slab (where the region has them)
MIN_ROWS = 8

Extremes = list[tuple[float, float]]


def axis_coords(coords: Sequence[np.ndarray], region: tuple[slice, ...]):
    """The broadcastable coordinates ``coords`` restricted to ``region``."""
    out = []
    for k, c in enumerate(coords):
        s = [slice(None)] * len(coords)
        s[k] = region[k]
        out.append(c[tuple(s)])
    return tuple(out)


def chunks(region: tuple[slice, ...], size: int, parts: int = 1) -> list[tuple[slice, ...]]:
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


class Slabs:
    """The integrated region split into slabs, each with its node coordinates and dissipation
    coefficients (full-size copies: broadcasting a row across a slab runs as many short
    loops), and the slabs grouped into one band per worker.

    With ``fused`` (the compiled Lax-Friedrichs stage) each slab also carries its drift
    ``a(x)`` and dissipation coefficients stacked as flat ``(d, nodes)`` arrays."""

    def __init__(self, grid: Grid, dynamics: Dynamics, settings: SolverSettings,
                 n_workers: int, region: tuple[slice, ...], fused: bool = False):
        self.region = region
        dtype = np.dtype(settings.dtype)
        alpha_global = (dissipation_coefficients(dynamics, grid.coords, "global")
                        if settings.dissipation == "global" else None)
        self.slabs = []
        self.fused = []
        for chunk in chunks(region, settings.chunk_size, n_workers):
            rc = axis_coords(grid.coords, chunk)
            alpha = (alpha_global if alpha_global is not None
                     else dissipation_coefficients(dynamics, rc, "local"))
            shape = tuple(c.stop - c.start for c in chunk)
            # in the working dtype (a float64 scalar would promote a float32 product)
            rc, alpha = (tuple(dtype.type(v) if np.ndim(v) == 0
                               else np.ascontiguousarray(np.broadcast_to(v, shape), dtype)
                               for v in vs) for vs in (rc, alpha))
            if fused:                         # the drift of the numpy path's coordinates
                self.fused.append(tuple(
                    np.stack([np.broadcast_to(np.asarray(v, dtype), shape).reshape(-1)
                              for v in vs]) for vs in (dynamics.drift(rc), alpha)))
            self.slabs.append((chunk, rc, alpha))
        edges = np.linspace(0, len(self.slabs), n_workers + 1).round().astype(int)
        self.bands = [list(range(a, b)) for a, b in zip(edges[:-1], edges[1:])]


def extended(y: np.ndarray, chunk: tuple[slice, ...], ax: int, g: int, periodic: bool,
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


def diff_extremes(y: np.ndarray, chunk: tuple[slice, ...], rows: slice, work: dict | None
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


def merge_extremes(*extremes: Extremes) -> Extremes:
    """Combine per-axis ``(min, max)`` lists."""
    return [(min(e[0] for e in col), max(e[1] for e in col)) for col in zip(*extremes)]


@dataclass(frozen=True)
class Job:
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


class Stages:
    """Evaluates TVD-RK stages slab by slab on the shared buffers (the right-hand side
    ``-dt Hhat`` and the stage update right after it, while the slab is in cache).

    With ``settings.backend == "numba"`` the WENO5 derivatives and, for a control-affine
    system with a constant input matrix, the Lax-Friedrichs stage run as compiled kernels
    (:mod:`reach.levelset.kernels`; the same operations in the same order as numpy)."""

    def __init__(self, grid: Grid, dynamics: Dynamics, settings: SolverSettings, tube: bool,
                 mode: str, bufs: list[np.ndarray], n_workers: int):
        self.grid, self.dynamics, self.settings, self.tube = grid, dynamics, settings, tube
        self.maximize, self.sign = (True, 1.0) if mode == "frs" else (False, -1.0)
        self.bufs = bufs
        self.n_workers = n_workers
        self.ghost = GHOST[settings.scheme]
        self.local = threading.local()        # per-thread scratch buffers
        self.slabs: Slabs | None = None
        compiled = settings.backend == "numba"
        self.kernels = None
        if compiled:
            from reach.levelset import kernels
            self.kernels = kernels
        self.compiled_weno5 = compiled and settings.scheme == "weno5"
        b_mat = (dynamics.constant_input_matrix()
                 if compiled and isinstance(dynamics, ControlAffineDynamics) else None)
        self.b_mat = b_mat
        # slabs of whole rows (no periodic axis): one compiled call per slab
        self.whole_slabs = (self.compiled_weno5 and b_mat is not None
                            and not any(grid.periodic))
        if compiled:
            kernels.warm_up(settings.dtype, grid.ndim, self.compiled_weno5,
                            None if b_mat is None else b_mat.shape[1])

    def set_region(self, region: tuple[slice, ...]) -> None:
        """Integrate ``region`` from now on (rebuilds the slabs and bands)."""
        self.slabs = Slabs(self.grid, self.dynamics, self.settings, self.n_workers, region,
                           fused=self.b_mat is not None)

    def _derivatives(self, y: np.ndarray, chunk: tuple[slice, ...], job: Job, work: dict):
        """``D- + D+`` and ``D+ - D-`` per axis on ``chunk``: lists of arrays, or with the
        compiled kernels ``(d, nodes)`` arrays."""
        grid, h = self.grid, self.grid.spacing
        shape = tuple(c.stop - c.start for c in chunk)
        size = int(np.prod(shape))
        if self.compiled_weno5:
            key = ("pairs", size, y.dtype)
            pair = work.get(key)
            if pair is None:
                pair = work[key] = (np.empty((grid.ndim, size), y.dtype),
                                    np.empty((grid.ndim, size), y.dtype))
        else:
            pair = ([], [])
        for ax in range(grid.ndim):
            up = extended(y, chunk, ax, self.ghost, grid.periodic[ax], work)
            if self.compiled_weno5:
                self.kernels.weno5_sum_difference(np.ascontiguousarray(up), ax, h[ax],
                                                  job.eps[ax], work, pair[0][ax], pair[1][ax])
                continue
            p_sum, p_diff = sum_and_difference(up, ax, h[ax], self.settings.scheme, work,
                                               job.eps[ax])
            pair[0].append(p_sum)
            pair[1].append(p_diff)
        if self.compiled_weno5 and self.b_mat is None:
            return ([p.reshape(shape) for p in pair[0]], [p.reshape(shape) for p in pair[1]])
        if not self.compiled_weno5 and self.b_mat is not None:
            return tuple(np.stack([p.reshape(-1) for p in ps]) for ps in pair)
        return pair

    def run_band(self, j: int, job: Job) -> Extremes:
        """``job`` on the slabs of band ``j``. Returns per axis the extremes of the new values'
        first differences inside the band (for the next stage's epsilon; the pairs across band
        edges are left out)."""
        grid = self.grid
        work = getattr(self.local, "work", None)
        if work is None:
            work = self.local.work = {}
        y, new, y0 = self.bufs[job.src], self.bufs[job.dst], self.bufs[job.y0]
        ext: Extremes = [(np.inf, -np.inf)] * grid.ndim
        whole = self.whole_slabs and all(
            r.start == 0 and r.stop == n for r, n in zip(self.slabs.region[1:], grid.n[1:]))
        for c, s in enumerate(self.slabs.bands[j]):
            chunk, rc, alpha = self.slabs.slabs[s]
            if whole:                         # the whole stage in one compiled call
                drift, alpha_k = self.slabs.fused[s]
                ext = merge_extremes(ext, self.kernels.slab_stage(
                    y, y0, new, chunk[0], c == 0, grid.spacing, job.eps, drift, alpha_k,
                    self.b_mat, self.dynamics.u_lo, self.dynamics.u_hi, self.maximize,
                    self.sign, job.dt, self.tube, job.a, job.b, work))
                continue
            sums, diffs = self._derivatives(y, chunk, job, work)
            if self.b_mat is not None:
                self._fused_stage(s, sums, diffs, job, y0[chunk], y[chunk], new[chunk], work)
            else:
                dl = lax_friedrichs(self.dynamics, rc, sums, diffs, alpha, self.maximize,
                                    self.sign, work, scale=-job.dt)     # -dt Hhat
                if self.tube:
                    np.minimum(dl, 0.0, out=dl)    # W_t = min(-Hhat, 0)
                stage_update(new[chunk], y0[chunk], y[chunk], dl, job.a, job.b)
            rows = slice(chunk[0].start - (1 if c else 0), chunk[0].stop)  # + previous slab
            ext = merge_extremes(ext, diff_extremes(new, chunk, rows, work))
        return ext

    def _fused_stage(self, s: int, sums: np.ndarray, diffs: np.ndarray, job: Job,
                     y0: np.ndarray, y_prev: np.ndarray, out: np.ndarray, work: dict) -> None:
        """The compiled Lax-Friedrichs stage on slab ``s`` (views of the buffers)."""
        drift, alpha = self.slabs.fused[s]
        dyn = self.dynamics
        flat_out = out.reshape(-1) if out.flags.c_contiguous else np.empty(out.size, out.dtype)
        self.kernels.lax_friedrichs_stage(
            sums, diffs, drift, alpha, self.b_mat, dyn.u_lo, dyn.u_hi, self.maximize,
            self.sign, job.dt, self.tube, job.a, job.b, np.ascontiguousarray(y0).reshape(-1),
            np.ascontiguousarray(y_prev).reshape(-1), flat_out, work)
        if not out.flags.c_contiguous:
            out[...] = flat_out.reshape(out.shape)

    def band_edge_extremes(self, y: np.ndarray, ext: Extremes) -> Extremes:
        """``ext`` with the difference pairs across band edges of ``y`` added."""
        region = self.slabs.region
        for band in self.slabs.bands[1:]:
            r = self.slabs.slabs[band[0]][0][0].start if band else region[0].start
            if r > region[0].start:
                chunk = (slice(r, r + 1), *region[1:])
                ext = merge_extremes(ext, diff_extremes(y, chunk, slice(r - 1, r + 1), None))
        return ext
