"""One-sided spatial derivatives ``D-`` and ``D+`` of grid functions along one axis.

Schemes (Osher & Fedkiw, *Level Set Methods*, ch. 3; Jiang & Peng 2000 for WENO5):

``"first"``  upwind first order, 1 ghost node;
``"eno2"``   second-order ENO (the smaller second difference is chosen), 2 ghost nodes;
``"weno3"``  third-order WENO (two 2-point stencils, ideal weights 1/3, 2/3), 2 ghost nodes;
``"weno5"``  fifth-order WENO of Jiang & Peng (ideal weights 0.1, 0.6, 0.3), 3 ghost nodes.

All schemes work on first divided differences ``D1[k] = (u[k+1] - u[k]) / h`` of the padded
array. The WENO smoothness indicators, weights and candidate stencils of ``D-`` at node ``i``
and ``D+`` at node ``i - 1`` share their 3-point difference triples; each triple quantity is
computed once per axis and used by both sides. The WENO ``epsilon`` is
``1e-6 * max(D1^2) + 1e-99`` with the maximum over the whole grid along the axis, the
Level-Set Toolbox's choice (``maxOverGrid`` in ``upwindFirstWENO5a``; Osher & Fedkiw's
eq. 3.38 takes it over the stencil's five ``D1`` instead).

Boundary handling is by padding: :func:`pad` adds ghost nodes by periodic wrap or by linear
extrapolation away from the zero level (a signed distance keeps its slope, so the zero level
is not disturbed; a value falling towards the boundary is not continued below zero, which
at inflow boundaries grew into spurious sets).

:func:`one_sided` returns ``D-`` and ``D+``; :func:`sum_and_difference` returns ``D- + D+`` and
``D+ - D-``, all the Lax-Friedrichs Hamiltonian needs, which WENO5 forms directly, in scratch
buffers reused between calls (the solver's hot path).
"""

from __future__ import annotations

import numpy as np

from sysid.errors import InputError

FD_SCHEMES: tuple[str, ...] = ("first", "eno2", "weno3", "weno5")
"""The finite-difference schemes of :func:`one_sided`, lowest order first."""
GHOST: dict[str, int] = {"first": 1, "eno2": 2, "weno3": 2, "weno5": 3}


def _sl(ndim: int, axis: int, start: int, stop: int | None) -> tuple[slice, ...]:
    s = [slice(None)] * ndim
    s[axis] = slice(start, stop)
    return tuple(s)


def pad(u: np.ndarray, axis: int, lo: int, hi: int, periodic: bool,
        out: np.ndarray | None = None) -> np.ndarray:
    """Add ``lo`` ghost nodes before and ``hi`` after along ``axis``.

    Periodic axes wrap; others extrapolate linearly from the two outermost nodes, away from
    the zero level: ghost ``k`` is ``u0 + k sign(u0) |u0 - u1|`` (the Level-Set Toolbox's and
    hj_reachability's default), so the ghost nodes never imply a set beyond the boundary.
    ``out`` (optional) receives the result. Without ghost nodes ``u`` itself is returned.
    """
    if lo == 0 and hi == 0:
        return u
    nd, n = u.ndim, u.shape[axis]
    shape = list(u.shape)
    shape[axis] = n + lo + hi
    if out is None:
        out = np.empty(shape, u.dtype)
    out[_sl(nd, axis, lo, lo + n)] = u
    if periodic:
        if lo:
            out[_sl(nd, axis, 0, lo)] = u[_sl(nd, axis, n - lo, n)]
        if hi:
            out[_sl(nd, axis, lo + n, None)] = u[_sl(nd, axis, 0, hi)]
        return out
    if lo:
        u0, u1 = u[_sl(nd, axis, 0, 1)], u[_sl(nd, axis, 1, 2)]
        slope = np.sign(u0) * np.abs(u0 - u1)
        for k in range(1, lo + 1):
            out[_sl(nd, axis, lo - k, lo - k + 1)] = u0 + k * slope
    if hi:
        u0, u1 = u[_sl(nd, axis, n - 1, n)], u[_sl(nd, axis, n - 2, n - 1)]
        slope = np.sign(u0) * np.abs(u0 - u1)
        for k in range(1, hi + 1):
            out[_sl(nd, axis, lo + n - 1 + k, lo + n + k)] = u0 + k * slope
    return out


def _allocator(work: dict | None, axis: int, dtype):
    """``buf(key, shape)``: a fresh array, or one cached in ``work`` per (axis, key, shape)."""
    if work is None:
        return lambda key, shape: np.empty(shape, dtype)

    def buf(key, shape):
        k = (axis, key, shape, dtype)
        a = work.get(k)
        if a is None:
            a = work[k] = np.empty(shape, dtype)
        return a
    return buf


def weno_epsilon(lo: float, hi: float) -> float:
    """WENO ``epsilon = 1e-6 max(D1^2) + 1e-99`` from the extremes ``lo <= D1 <= hi``."""
    big = max(-lo, hi)
    return 1e-6 * (big * big) + 1e-99


def _lines(up: np.ndarray, axis: int, scheme: str) -> int:
    """Validate ``scheme`` and the padding; the number of interior nodes along ``axis``."""
    if scheme not in GHOST:
        raise InputError(f"scheme = {scheme!r} is unknown: choose one of "
                         f"{', '.join(FD_SCHEMES)}")
    n = up.shape[axis] - 2 * GHOST[scheme]
    if n < 1:
        raise InputError(f"one_sided: array of {up.shape[axis]} nodes along axis {axis} is "
                         f"shorter than its {2 * GHOST[scheme]} ghost nodes plus one")
    return n


def one_sided(up: np.ndarray, axis: int, h: float, scheme: str = "weno5",
              eps: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Left and right derivatives along ``axis`` of an array padded with ``GHOST[scheme]``.

    Parameters
    ----------
    up : array
        Values with ``g = GHOST[scheme]`` ghost nodes on both ends of ``axis``
        (length ``n + 2 g`` along it).
    axis : int
    h : float
        Node spacing along ``axis`` (state units).
    scheme : {"first", "eno2", "weno3", "weno5"}
    eps : float, optional
        WENO ``epsilon`` in units of the *undivided* differences ``u[k+1] - u[k]`` squared
        (:func:`weno_epsilon` of their extremes). Default: from ``up`` itself, i.e. ``up`` is
        the whole padded grid. A caller that passes pieces of a grid passes the whole grid's
        value so that the pieces agree with one whole-grid call.

    Returns
    -------
    d_minus, d_plus : arrays
        Derivatives at the ``n`` interior nodes (value units per state unit), ``D-`` biased to
        the left stencil, ``D+`` to the right.

    Examples
    --------
    >>> x = np.linspace(0.0, 1.0, 11)
    >>> dm, dp = one_sided(pad(x**2, 0, 3, 3, False), 0, 0.1, "weno5")
    >>> bool(np.allclose(dm[3:-3], 2 * x[3:-3]) and np.allclose(dp[3:-3], 2 * x[3:-3]))
    True
    """
    n = _lines(up, axis, scheme)
    buf = _allocator(None, axis, up.dtype)
    if scheme == "weno5":
        p_sum, p_diff = _weno5(up, axis, n, h, eps, buf, None)
        return 0.5 * (p_sum - p_diff), 0.5 * (p_sum + p_diff)
    return _low_order(up, axis, n, h, scheme, eps, buf)


def sum_and_difference(up: np.ndarray, axis: int, h: float, scheme: str = "weno5",
                       work: dict | None = None, eps: float | None = None
                       ) -> tuple[np.ndarray, np.ndarray]:
    """``D- + D+`` and ``D+ - D-`` of :func:`one_sided` (what the Lax-Friedrichs Hamiltonian
    takes); WENO5 forms them without ``D-`` and ``D+``.

    Parameters are those of :func:`one_sided`, plus

    work : dict, optional
        Scratch buffers reused between calls (one dict per thread or process); the results
        are then views into it, valid until the next call with the same ``work`` and
        ``axis``. Same values either way.
    """
    n = _lines(up, axis, scheme)
    buf = _allocator(work, axis, up.dtype)
    if scheme == "weno5":
        return _weno5(up, axis, n, h, eps, buf, work)
    dm, dp = _low_order(up, axis, n, h, scheme, eps, buf)
    return dm + dp, dp - dm


def _low_order(up: np.ndarray, axis: int, n: int, h: float, scheme: str, eps: float | None,
               buf) -> tuple[np.ndarray, np.ndarray]:
    """``D-``, ``D+`` of the first-order, ENO2 and WENO3 schemes."""
    nd = up.ndim

    def s(a, b):
        return _sl(nd, axis, a, b)

    d1 = buf("d1", up[s(1, None)].shape)
    np.subtract(up[s(1, None)], up[s(0, -1)], out=d1)
    if scheme == "weno3" and eps is None:
        eps = weno_epsilon(float(np.min(d1)), float(np.max(d1)))
    d1 *= 1.0 / h                                   # D1[k] = (u[k+1] - u[k]) / h, n + 2g - 1
    if scheme == "first":
        return d1[s(0, n)], d1[s(1, n + 1)]
    if scheme == "eno2":
        dd = np.diff(d1, axis=axis)                 # n + 2: h * second difference at k + 1
        a, b = dd[s(0, n + 1)], dd[s(1, n + 2)]
        m = np.where(np.abs(a) <= np.abs(b), a, b)  # n + 1
        m *= 0.5
        return d1[s(1, n + 1)] + m[s(0, n)], d1[s(2, n + 2)] - m[s(1, n + 1)]
    # --- WENO3 --------------------------------------------------------------------------
    eps = eps / (h * h)                             # of the divided differences
    e = np.diff(d1, axis=axis)                      # e[k] = D1[k+1] - D1[k], n + 2
    b = e * e
    b += eps
    np.square(b, out=b)
    np.reciprocal(b, out=b)                         # 1 / (beta + eps)^2
    avg = d1[s(0, n + 2)] + d1[s(1, n + 3)]
    avg *= 0.5                                      # (D1[k] + D1[k+1]) / 2, n + 2
    # D- at i: p0 = D1[i+1] + e[i]/2 (w 1/3 b[i]), p1 = avg[i+1] (w 2/3 b[i+1])
    # D+ at i: p0 = D1[i+2] - e[i+2]/2 (w 1/3 b[i+2]), p1 = avg[i+1] (w 2/3 b[i+1])
    w1 = (2.0 / 3.0) * b[s(1, n + 1)]
    p1w = w1 * avg[s(1, n + 1)]
    out = []
    for c0, c1, sign in ((0, 1, 0.5), (2, 2, -0.5)):
        w0 = (1.0 / 3.0) * b[s(c0, c0 + n)]
        p0 = d1[s(c1, c1 + n)] + sign * e[s(c0, c0 + n)]
        num = w0 * p0
        num += p1w
        num /= w0 + w1
        out.append(num)
    return out[0], out[1]


def _weno5(up: np.ndarray, axis: int, n: int, h: float, eps: float | None, buf,
           work: dict | None) -> tuple[np.ndarray, np.ndarray]:
    """WENO5 ``D- + D+`` and ``D+ - D-`` along ``axis`` of ``up`` (``n + 6`` nodes along it).

    Jiang & Peng's form (Osher & Fedkiw eq. 3.28-3.34): ``D-+ = C -+ Phi``, with ``C`` the
    fourth-order central difference (shared by both sides) and ``Phi`` built from the
    undivided second differences ``e`` of ``u`` (shared smoothness-indicator pairs), their
    differences ``delta`` and the fourth differences ``f = delta_k - delta_k+1``. The
    indicators are kept as ``IS / 3 = 4 S`` of the candidate-stencil form and ``eps`` is
    scaled alike (``4 eps``), so the weights are those of the textbook form up to round-off;
    ``1 / h`` enters only the linear terms ``C`` and ``f``.

    Every array is worked on flat: a shift by ``k`` nodes along ``axis`` is a shift by
    ``k * inner`` in memory (``inner`` = nodes per step along the axis), so each operation is
    one contiguous loop whatever the axis. Entries that straddle two lines of the axis are
    computed and never read. Intermediates go into flat buffers in ``work`` shared by all axes
    (a smaller working set); the results into per-axis buffers from ``buf(key, shape)``.
    """
    shape = up.shape
    key = ("weno5-plan", axis, shape, up.dtype, h)
    plan = None if work is None else work.get(key)
    if plan is None:
        plan = _weno5_plan(shape, axis, n, h, up.dtype, buf, work)
        if work is not None:
            work[key] = plan
    hi, lo, d1, d1_lines, q, head, tail, outs = plan
    u = up.reshape(-1)                               # a view when up is contiguous
    np.subtract(u[hi], u[lo], out=d1)                # D1[k] = u[k+1] - u[k] (undivided)
    if eps is None:
        eps = weno_epsilon(float(d1_lines.min()), float(d1_lines.max()))
    for f, x, y, o in head:
        f(x, y, out=o)
    np.add(q, 4.0 * eps, out=q)                      # base + 4 eps
    for f, x, y, o in tail:
        f(x, y, out=o)
    return outs


class _Layout:
    """Flat buffers along one axis of a padded array of ``shape`` (``n + 6`` nodes on the axis):
    a shift of ``k`` nodes is a shift of ``k * inner`` in memory."""

    def __init__(self, shape: tuple[int, ...], axis: int, dtype, work: dict | None):
        self.shape, self.axis, self.dtype, self.work = shape, axis, dtype, work
        self.big = shape[axis]                           # n + 6
        self.inner = int(np.prod(shape[axis + 1:], dtype=int))
        self.outer = int(np.prod(shape, dtype=int)) // (self.big * self.inner)
        self.total = self.outer * self.big * self.inner
        self.full: dict[str, np.ndarray] = {}

    def flat(self, length: int) -> int:
        """Flat size of a line length."""
        return self.total - (self.big - length) * self.inner

    def s(self, a: int, b: int) -> slice:
        """Nodes ``a .. b - 1`` along the axis."""
        return slice(a * self.inner, a * self.inner + self.flat(b - a))

    def whole(self, key: str) -> np.ndarray:
        """A full-size buffer, shared by the axes (kept in ``work`` across calls)."""
        if key not in self.full:
            k = ("weno5", key, self.dtype)
            a = None if self.work is None else self.work.get(k)
            if a is None or a.size < self.total:
                a = np.empty(self.total, self.dtype)
                if self.work is not None:
                    self.work[k] = a
            self.full[key] = a[:self.total]
        return self.full[key]

    def new(self, key: str, length: int) -> np.ndarray:
        """Buffer ``key`` used up to ``flat(length)``."""
        return self.whole(key)[:self.flat(length)]

    def lines(self, key: str, length: int) -> np.ndarray:
        """The first ``length`` nodes of every line of buffer ``key``, in the array's shape."""
        sh, ax = self.shape, self.axis
        return self.whole(key).reshape(self.outer, self.big, self.inner)[:, :length].reshape(
            sh[:ax] + (length,) + sh[ax + 1:])


_OPS = (np.multiply, np.subtract, np.add, np.divide)


def _weno5_plan(shape: tuple[int, ...], axis: int, n: int, h: float, dtype, buf,
                work: dict | None) -> tuple:
    """The buffers, views and operations of :func:`_weno5` for one input shape (built once
    per shape and reused: slicing costs as much as a short operation)."""
    L = _Layout(shape, axis, dtype, work)
    s, new = L.s, L.new
    mul, sub, add, _ = _OPS
    head = []
    d1 = new("d1", n + 5)
    # e[k] = D1[k+1] - D1[k], k = 0 .. n + 3; pairs (e[k], e[k+1]), k = 0 .. n + 2
    e = new("e", n + 4)
    head.append((sub, d1[s(1, n + 5)], d1[s(0, n + 4)], e))
    e0, e1 = e[s(0, n + 3)], e[s(1, n + 4)]
    # with M = e_k - e_k+1 and P = e_k + e_k+1 the three indicators (as IS / 3) are
    # 13/3 M^2 + (2M - P)^2, 13/3 M^2 + (2M + P)^2 and 13/3 M^2 + P^2, i.e.
    # base - 4MP, base + 4MP and base - 4M^2 with base = 25/3 M^2 + P^2
    dl, pp, m4 = new("dl", n + 3), new("pp", n + 3), new("m4", n + 3)
    a4, b4, t, q = new("a4", n + 3), new("b4", n + 3), new("t", n + 3), new("q", n + 3)
    head += [(sub, e0, e1, dl), (add, e0, e1, pp),   # M (delta, kept for f) and P
             (mul, dl, 4.0, m4), (mul, m4, dl, a4), (mul, m4, pp, b4),     # 4M^2, 4MP
             (mul, a4, 25.0 / 12.0, q), (mul, pp, pp, t), (add, q, t, q)]  # base
    tail, tmp = _weno5_tail(L, n, h, d1, q, a4, b4, dl)
    # D- + D+ = 2 C + Phi+ - Phi-, D+ - D- = Phi+ + Phi- into contiguous results
    out_shape = shape[:axis] + (n,) + shape[axis + 1:]
    p_sum, p_diff = buf("p_sum", out_shape), buf("p_diff", out_shape)
    tail += [(sub, new("phi_p", n), new("phi_m", n), tmp),
             (add, L.lines("cen", n), L.lines("tmp", n), p_sum),
             (add, L.lines("phi_p", n), L.lines("phi_m", n), p_diff)]
    return (s(1, n + 6), s(0, n + 5), d1, L.lines("d1", n + 5), q, head, tail, (p_sum, p_diff))


def _weno5_tail(L: _Layout, n: int, h: float, d1, q, a4, b4, dl) -> tuple[list, np.ndarray]:
    """The operations after the smoothness indicators' base ``q``: the nonlinear weights, the
    central part and the two corrections ``Phi-``, ``Phi+``; and the scratch buffer ``tmp``."""
    s, new = L.s, L.new
    mul, sub, add, div = _OPS
    tail = []
    ra, rb, rc = new("ra", n + 3), new("rb", n + 3), new("rc", n + 3)
    tail += [(sub, q, b4, ra), (add, q, b4, rb), (sub, q, a4, rc)]
    for r in (ra, rb, rc):
        tail.append((mul, r, r, r))                  # (IS / 3 + 4 eps)^2
    ra3, rb3 = new("ra3", n + 3), new("rb3", n + 3)
    tail += [(div, 6.0, rc, rc),                     # alpha1 (ideal 0.6 : 0.1 : 0.3)
             (div, 1.0, ra, ra), (mul, ra, 3.0, ra3),
             (div, 1.0, rb, rb), (mul, rb, 3.0, rb3)]
    # f[k] = e[k] - 2 e[k+1] + e[k+2], k = 0 .. n + 1, kept as f / 3h and f / 12h
    f3, f12 = new("f3", n + 2), new("f12", n + 2)
    tail += [(sub, dl[s(0, n + 2)], dl[s(1, n + 3)], f3),
             (mul, f3, 1.0 / (12.0 * h), f12), (mul, f3, 1.0 / (3.0 * h), f3)]
    # twice the central C_i = (8 s1[i+2] - s1[i+1] - s1[i+3]) / 12h, s1[k] = D1[k] + D1[k+1]
    s1 = new("s1", n + 4)
    cen, tmp, den = new("cen", n), new("tmp", n), new("den", n)
    tail += [(add, d1[s(0, n + 4)], d1[s(1, n + 5)], s1),
             (add, s1[s(1, n + 1)], s1[s(3, n + 3)], tmp),
             (mul, s1[s(2, n + 2)], 8.0, cen), (sub, cen, tmp, cen),
             (mul, cen, 1.0 / (6.0 * h), cen)]
    # D- at i: alpha0 = ra[i], alpha1 = rc[i+1], alpha2 = 3 rb[i+2]; f0 = f[i], f1 = f[i+1]
    # D+ at i: alpha0 = rb[i+3], alpha1 = rc[i+2], alpha2 = 3 ra[i+1]; f0 = f[i+2], f1 = f[i+1]
    # Phi = (alpha0 f0 / 3 + (alpha2 - alpha0 - alpha1) f1 / 12) / S, S = sum of the alphas
    for key, r0, r1, r23, f0 in (
            ("phi_m", ra[s(0, n)], rc[s(1, n + 1)], rb3[s(2, n + 2)], f3[s(0, n)]),
            ("phi_p", rb[s(3, n + 3)], rc[s(2, n + 2)], ra3[s(1, n + 1)], f3[s(2, n + 2)])):
        num = new(key, n)
        tail += [(add, r0, r1, den), (sub, r23, den, num), (add, den, r23, den),   # S
                 (mul, num, f12[s(1, n + 1)], num), (mul, r0, f0, tmp), (add, num, tmp, num),
                 (div, num, den, num)]                                          # Phi
    return tail, tmp

