"""Compiled (numba) kernels of the level-set solver's hot path, one slab at a time.

:func:`slab_stage` evaluates a whole TVD-RK stage on a slab of whole rows in one compiled
call: the padded values per axis, WENO5 ``D- + D+`` and ``D+ - D-``, the Lax-Friedrichs
Hamiltonian of a control-affine system with a constant input matrix, the tube freeze, the
stage update and the extremes of the new values' differences (the next WENO epsilon).
:func:`weno5_sum_difference` and :func:`lax_friedrichs_stage` are the two halves for the
slabs that are not whole rows (active box, periodic axes). (The implicit function of
:class:`reach.levelset.sets.ConvexHullSet` is :mod:`reach.levelset.hull_kernels`.)

Every kernel performs the numpy path's floating-point operations in the same order (numba
compiles without fast-math, so nothing is reassociated or contracted to a fused
multiply-add): the results equal the numpy path's bit for bit, which the tests check. The
gain is memory traffic and interpreter overhead: a few vectorized loops over a slab in cache
instead of about sixty numpy passes.

Arrays are worked on flat as in :func:`reach.levelset.derivatives.sum_and_difference`: a
shift of ``k`` nodes along an axis is a shift of ``k * inner`` in memory. Loop indices are
unsigned, since numba guards signed indices against wrap-around and LLVM then does not
vectorize. Constants are passed in arrays of the working dtype, so float32 runs compute in
float32 as numpy does.

numba is imported with this module; the solver imports it only when the compiled path runs.
"""

from __future__ import annotations

import numba
import numpy as np

#: scratch lines of :func:`weno5_sum_difference` per flat node
WENO5_SCRATCH = 8
#: numba options of every kernel (cached compilation, no GIL, numpy error semantics)
JIT_OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy"}
_JIT = JIT_OPTIONS


@numba.njit(**_JIT)
def _weno5(u, outer, big, inner, c, w, p_sum, p_diff):  # pragma: no cover - compiled
    """WENO5 ``D- + D+`` and ``D+ - D-`` of the flat padded array ``u`` (``outer`` blocks of
    ``big = n + 6`` lines of ``inner`` nodes); ``c`` the constants, ``w`` the scratch.

    Indices are unsigned (``outer``, ``big``, ``inner`` are uint64): with signed ones numba
    guards every access against negative (wrap-around) indices and LLVM cannot vectorize."""
    k2, k3, k4, k5, k6 = (np.uint64(2), np.uint64(3), np.uint64(4), np.uint64(5),
                          np.uint64(6))
    n = big - k6
    four_eps, c25_12, inv12h, inv3h, inv6h = c[0], c[1], c[2], c[3], c[4]
    four, six, one, three, eight = c[5], c[6], c[7], c[8], c[9]
    d1, dl, ra, rb, rc, s1, f3, f12 = w[0], w[1], w[2], w[3], w[4], w[5], w[6], w[7]
    i1, i2, i3 = inner, k2 * inner, k3 * inner
    for o in range(outer):
        b0 = o * big * inner
        for m in range(b0, b0 + (n + k5) * inner):       # D1 (undivided)
            d1[m] = u[m + i1] - u[m]
        for m in range(b0, b0 + (n + k3) * inner):       # pairs (e_k, e_k+1)
            e0 = d1[m + i1] - d1[m]
            e1 = d1[m + i2] - d1[m + i1]
            dlm = e0 - e1
            pp = e0 + e1
            m4 = dlm * four
            a4 = m4 * dlm
            b4 = m4 * pp
            q = a4 * c25_12
            q = q + pp * pp
            q = q + four_eps
            x = q - b4
            y = q + b4
            z = q - a4
            dl[m] = dlm
            rc[m] = six / (z * z)
            x = one / (x * x)
            y = one / (y * y)
            ra[m] = x
            rb[m] = y
        for m in range(b0, b0 + (n + k4) * inner):
            s1[m] = d1[m] + d1[m + i1]
        for m in range(b0, b0 + (n + k2) * inner):
            f = dl[m] - dl[m + i1]
            f12[m] = f * inv12h
            f3[m] = f * inv3h
        ob = o * n * inner
        for m in range(b0, b0 + n * inner):
            cen = s1[m + i2] * eight
            cen = cen - (s1[m + i1] + s1[m + i3])
            cen = cen * inv6h
            r0, r1, r23 = ra[m], rc[m + i1], rb[m + i2] * three
            den = r0 + r1
            num = r23 - den
            den = den + r23
            num = num * f12[m + i1]
            num = num + r0 * f3[m]
            phi_m = num / den
            r0, r1, r23 = rb[m + i3], rc[m + i2], ra[m + i1] * three
            den = r0 + r1
            num = r23 - den
            den = den + r23
            num = num * f12[m + i1]
            num = num + r0 * f3[m + i2]
            phi_p = num / den
            p_sum[ob + m - b0] = cen + (phi_p - phi_m)
            p_diff[ob + m - b0] = phi_p + phi_m


def weno5_sum_difference(up: np.ndarray, axis: int, h: float, eps: float, work: dict,
                         p_sum: np.ndarray, p_diff: np.ndarray) -> None:
    """WENO5 ``D- + D+`` and ``D+ - D-`` along ``axis`` into ``p_sum``, ``p_diff``.

    Parameters
    ----------
    up : array
        C-contiguous values with 3 ghost nodes on both ends of ``axis``.
    axis : int
    h : float
        Node spacing along ``axis`` (state units).
    eps : float
        WENO epsilon of the undivided differences (:func:`~reach.levelset.derivatives.
        weno_epsilon`), whole-grid.
    work : dict
        Scratch buffers reused between calls (one dict per thread or process).
    p_sum, p_diff : arrays, ``up``'s shape with ``n = up.shape[axis] - 6`` along ``axis``
        C-contiguous outputs.
    """
    shape, dtype = up.shape, up.dtype
    big = shape[axis]
    inner = int(np.prod(shape[axis + 1:], dtype=np.int64))
    outer = up.size // (big * inner)
    key = ("weno5-numba", dtype)
    scratch = work.get(key)
    if scratch is None or scratch.shape[1] < up.size:
        scratch = work[key] = np.empty((WENO5_SCRATCH, up.size), dtype)
    c = np.array([4.0 * eps, 25.0 / 12.0, 1.0 / (12.0 * h), 1.0 / (3.0 * h), 1.0 / (6.0 * h),
                  4.0, 6.0, 1.0, 3.0, 8.0], dtype)
    _weno5(up.reshape(-1), np.uint64(outer), np.uint64(big), np.uint64(inner), c, scratch,
           p_sum.reshape(-1), p_diff.reshape(-1))


@numba.njit(**_JIT)
def _lf_stage(p_sum, p_diff, drift, alpha, b_mat, mid, rad, dis_sign, scale, tube, a, b, ab,
              y0, y_prev, out, h, cj):  # pragma: no cover - compiled
    """Per node: ``dl = scale (H(x, p_sum) + dis_sign sum_k alpha_k p_diff_k)``, the tube
    freeze and ``out = a y0 + b (y_prev + dl)`` (operations in the numpy path's order;
    ``h``, ``cj`` scratch). One short loop per term, unsigned indices (vectorized)."""
    d, n_in = b_mat.shape
    size = np.uint64(out.size)
    zero = scale - scale
    for m in range(size):
        h[m] = zero
    for k in range(d):                                   # drift . p
        dk, pk = drift[k], p_sum[k]
        for m in range(size):
            h[m] = h[m] + dk[m] * pk[m]
    for j in range(n_in):                                # mid_j c_j -+ rad_j |c_j|
        for m in range(size):
            cj[m] = zero
        for k in range(d):
            bkj, pk = b_mat[k, j], p_sum[k]
            for m in range(size):
                cj[m] = cj[m] + bkj * pk[m]
        mj, rj = mid[j], rad[j]             # float64, as numpy's float64 scalars promote
        for m in range(size):
            h[m] = h[m] + mj * cj[m]          # rounded to the working dtype after each term
        for m in range(size):
            h[m] = h[m] + rj * abs(cj[m])
    for k in range(d):                                   # dissipation
        ak, qk = alpha[k], p_diff[k]
        for m in range(size):
            h[m] = h[m] + dis_sign * (ak[m] * qk[m])
    if a == 0.0 and b == 1.0:
        for m in range(size):
            dl = h[m] * scale
            if tube:
                dl = min(dl, zero)
            out[m] = y_prev[m] + dl
    else:
        for m in range(size):
            dl = h[m] * scale
            if tube:
                dl = min(dl, zero)
            out[m] = (y0[m] * ab + (dl + y_prev[m])) * b


def lax_friedrichs_stage(p_sum: np.ndarray, p_diff: np.ndarray, drift: np.ndarray,
                         alpha: np.ndarray, b_mat: np.ndarray, u_lo: np.ndarray,
                         u_hi: np.ndarray, maximize: bool, sign: float, dt: float, tube: bool,
                         a: float, b: float, y0: np.ndarray, y_prev: np.ndarray,
                         out: np.ndarray, work: dict) -> None:
    """Fused Lax-Friedrichs right-hand side ``-dt Hhat`` and TVD-RK stage on flat arrays.

    Parameters
    ----------
    p_sum, p_diff : arrays, shape (d, L)
        ``D- + D+`` and ``D+ - D-`` per axis.
    drift, alpha : arrays, shape (d, L)
        Drift ``a(x)`` and dissipation coefficients per axis at the ``L`` nodes.
    b_mat : array, shape (d, m)
        Constant input matrix ``B``.
    u_lo, u_hi : arrays, shape (m,)
        Input bounds.
    maximize : bool
        ``max_u`` (FRS) or ``min_u`` (BRS) of ``p . f``.
    sign : {1.0, -1.0}
        As in :func:`~reach.levelset.hamiltonian.lax_friedrichs`.
    dt : float
        Step [s].
    tube : bool
        Apply ``W_t = min(-Hhat, 0)``.
    a, b : float
        Stage coefficients of :func:`~reach.levelset.integration.stage_update`.
    y0, y_prev, out : arrays, shape (L,)
        Step-start values, stage input and output (``out`` may be ``y0`` or ``y_prev``).
    work : dict
        Scratch buffers reused between calls (one dict per thread or process).
    """
    dtype = out.dtype
    key = ("lf-numba", dtype)
    scratch = work.get(key)
    if scratch is None or scratch.shape[1] < out.size:
        scratch = work[key] = np.empty((2, out.size), dtype)
    mid = 0.5 * (u_lo + u_hi)
    half = 0.5 * (u_hi - u_lo)
    rad = half if maximize else -half
    t = dtype.type
    _lf_stage(p_sum, p_diff, drift, alpha, b_mat.astype(dtype), mid, rad, t(-sign),
              t(0.5 * sign * -dt), tube, float(a), t(b), t(a / b), y0, y_prev, out, scratch[0],
              scratch[1])


def warm_up(dtype: np.dtype, ndim: int, weno5: bool, n_inputs: int | None) -> None:
    """Compile (or load from numba's cache) the kernels the solver will call for ``dtype``
    (WENO5 if ``weno5``, the Lax-Friedrichs stage if ``n_inputs`` is given) on tiny arrays,
    so that processes forked afterwards do not compile them again."""
    dtype = np.dtype(dtype)
    if weno5:
        up = np.zeros((7,) * min(ndim, 2), dtype)
        n = up.size // 7
        weno5_sum_difference(up, 0, 1.0, 1e-6, {}, np.empty(n, dtype), np.empty(n, dtype))
    if n_inputs is None:
        return
    z = np.zeros((ndim, 1), dtype)
    one = np.zeros(1, dtype)
    lax_friedrichs_stage(z, z, z, z, np.zeros((ndim, n_inputs)), np.zeros(n_inputs),
                         np.ones(n_inputs), False, -1.0, 0.1, True, 0.75, 0.25, one, one,
                         np.zeros(1, dtype), {})
    if weno5:
        y = np.zeros((8,) * ndim, dtype)
        z = np.zeros((ndim, y.size), dtype)
        slab_stage(y, y, y, slice(0, 8), True, (1.0,) * ndim, (1e-6,) * ndim, z, z,
                   np.zeros((ndim, n_inputs)), np.zeros(n_inputs), np.ones(n_inputs), False,
                   -1.0, 0.1, True, 0.75, 0.25, {})


@numba.njit(**_JIT)
def _pad(src, outer, n, inner, lo, hi, dst, kf):  # pragma: no cover - compiled
    """``src`` as ``outer`` blocks of ``n`` lines of ``inner`` nodes into ``dst`` with ``lo``
    and ``hi`` ghost lines per block, extrapolated linearly from the two outermost lines away
    from zero (:func:`~reach.levelset.derivatives.pad`: ``u0 + k sign(u0) |u0 - u1|``,
    ``k = kf[k]`` in the working dtype: an integer ``k`` would promote float32 to float64)."""
    big = n + lo + hi
    for o in range(outer):
        s0, d0 = o * n * inner, o * big * inner
        for m in range(n * inner):
            dst[d0 + lo * inner + m] = src[s0 + m]
        for r in range(inner):
            u0, u1 = src[s0 + r], src[s0 + inner + r]
            slope = np.sign(u0) * abs(u0 - u1)
            for k in range(1, lo + 1):
                dst[d0 + (lo - k) * inner + r] = u0 + kf[k] * slope
            u0, u1 = src[s0 + (n - 1) * inner + r], src[s0 + (n - 2) * inner + r]
            slope = np.sign(u0) * abs(u0 - u1)
            for k in range(1, hi + 1):
                dst[d0 + (lo + n - 1 + k) * inner + r] = u0 + kf[k] * slope


@numba.njit(**_JIT)
def _diff_range(v, outer, big, inner):  # pragma: no cover - compiled
    """``(min, max)`` of the first differences of ``outer`` blocks of ``big`` lines."""
    lo, hi = np.inf, -np.inf
    for o in range(np.uint64(outer)):
        b0 = o * np.uint64(big) * np.uint64(inner)
        for m in range(b0, b0 + (np.uint64(big) - np.uint64(1)) * np.uint64(inner)):
            d = v[m + np.uint64(inner)] - v[m]
            if d < lo:
                lo = d
            if d > hi:
                hi = d
    return lo, hi


@numba.njit(**_JIT)
def _slab(y, y0, out, dims, r0, r1, first, consts, w, padbuf, p_sum, p_diff, drift, alpha,
          b_mat, mid, rad, dis_sign, scale, tube, a, b, ab, h, cj, ext
          ):  # pragma: no cover - compiled
    """One TVD-RK stage on the rows ``r0 .. r1`` of axis 0 (all of the other axes) of the
    flat grid arrays ``y`` (stage input), ``y0`` (step start) and ``out``: the padded values
    per axis, WENO5, the Lax-Friedrichs stage, and in ``ext[k]`` the extremes of the new
    values' differences along axis ``k`` (along axis 0 from row ``r0 - 1`` unless
    ``first``)."""
    d = dims.size
    kf = np.arange(4).astype(y.dtype)
    rest = 1
    for k in range(1, d):
        rest *= dims[k]
    rows = r1 - r0
    size = rows * rest
    for ax in range(d):
        inner = 1
        for k in range(ax + 1, d):
            inner *= dims[k]
        n = rows if ax == 0 else dims[ax]
        outer = size // (n * inner)
        if ax == 0:
            e0, e1 = max(r0 - 3, 0), min(r1 + 3, dims[0])
            if e0 == r0 - 3 and e1 == r1 + 3:           # interior slab: no copy
                up = y[e0 * rest:e1 * rest]
            else:
                _pad(y[e0 * rest:e1 * rest], 1, e1 - e0, rest, 3 - (r0 - e0),
                     3 - (e1 - r1), padbuf, kf)
                up = padbuf[:(rows + 6) * rest]
        else:
            _pad(y[r0 * rest:r1 * rest], outer, n, inner, 3, 3, padbuf, kf)
            up = padbuf[:outer * (n + 6) * inner]
        _weno5(up, np.uint64(outer), np.uint64(n + 6), np.uint64(inner), consts[ax], w,
               p_sum[ax], p_diff[ax])
    _lf_stage(p_sum, p_diff, drift, alpha, b_mat, mid, rad, dis_sign, scale, tube, a, b, ab,
              y0[r0 * rest:r1 * rest], y[r0 * rest:r1 * rest], out[r0 * rest:r1 * rest], h, cj)
    for ax in range(d):
        inner = 1
        for k in range(ax + 1, d):
            inner *= dims[k]
        if ax == 0:
            s0 = r0 if first else r0 - 1
            lo, hi = _diff_range(out[s0 * rest:r1 * rest], 1, r1 - s0, rest)
        else:
            lo, hi = _diff_range(out[r0 * rest:r1 * rest], size // (dims[ax] * inner),
                                 dims[ax], inner)
        ext[ax, 0] = lo
        ext[ax, 1] = hi


def weno5_constants(spacing, eps, dtype) -> np.ndarray:
    """Per axis the constants of :func:`_weno5`, shape ``(d, 10)``, in ``dtype``."""
    return np.array([[4.0 * e, 25.0 / 12.0, 1.0 / (12.0 * h), 1.0 / (3.0 * h),
                      1.0 / (6.0 * h), 4.0, 6.0, 1.0, 3.0, 8.0]
                     for h, e in zip(spacing, eps)], dtype)


def slab_stage(y: np.ndarray, y0: np.ndarray, out: np.ndarray, rows: slice, first: bool,
               spacing, eps, drift: np.ndarray, alpha: np.ndarray, b_mat: np.ndarray,
               u_lo: np.ndarray, u_hi: np.ndarray, maximize: bool, sign: float, dt: float,
               tube: bool, a: float, b: float, work: dict) -> list[tuple[float, float]]:
    """One WENO5 + Lax-Friedrichs TVD-RK stage on the rows ``rows`` of axis 0 (whole other
    axes, none periodic) of C-contiguous grid arrays, in one compiled call.

    Same values as the numpy path (:class:`~reach.levelset.stages.Stages`), bit for bit.

    Parameters
    ----------
    y, y0, out : arrays, grid shape
        Stage input, step-start values, output (``out`` may be ``y0``).
    rows : slice
        The slab's rows along axis 0.
    first : bool
        The slab is the first of its band (its axis-0 extremes start at its own first row).
    spacing, eps : sequences of float
        Node spacing and WENO epsilon per axis.
    drift, alpha : arrays, shape (d, nodes of the slab)
    b_mat, u_lo, u_hi, maximize, sign, dt, tube, a, b, work
        As for :func:`lax_friedrichs_stage`.

    Returns
    -------
    list of (min, max)
        Per axis the extremes of the new values' first differences.
    """
    dtype = y.dtype
    d = y.ndim
    size = drift.shape[1]
    rest = size // (rows.stop - rows.start)
    big = size + 6 * max(size // y.shape[k] for k in range(d)) if d > 1 else size + 6
    big = max(big, (rows.stop - rows.start + 6) * rest)
    key = ("slab-numba", dtype, size, big)
    bufs = work.get(key)
    if bufs is None:
        bufs = work[key] = (np.empty((WENO5_SCRATCH, big), dtype), np.empty(big, dtype),
                            np.empty((d, size), dtype), np.empty((d, size), dtype),
                            np.empty((2, size), dtype), np.empty((d, 2), dtype))
    w, padbuf, p_sum, p_diff, hc, ext = bufs
    mid = 0.5 * (u_lo + u_hi)                 # float64 (see _lf_stage)
    half = 0.5 * (u_hi - u_lo)
    rad = half if maximize else -half
    t = dtype.type
    _slab(y.reshape(-1), y0.reshape(-1), out.reshape(-1), np.array(y.shape, np.int64),
          rows.start, rows.stop, first, weno5_constants(spacing, eps, dtype), w, padbuf,
          p_sum, p_diff, drift, alpha, b_mat.astype(dtype), mid, rad, t(-sign),
          t(0.5 * sign * -dt), tube, float(a), t(b), t(a / b), hc[0], hc[1], ext)
    return [(float(lo), float(hi)) for lo, hi in ext]
