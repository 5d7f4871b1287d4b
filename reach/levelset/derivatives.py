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
``1e-6 * max(D1^2) + 1e-99`` over the axis sweep (scale invariant; Osher & Fedkiw use the
pointwise max of the stencil's five ``D1^2``).

Boundary handling is by padding: :func:`pad` adds ghost nodes by periodic wrap or by linear
extrapolation (a signed distance keeps its slope, so the zero level is not disturbed).
"""

from __future__ import annotations

import numpy as np

SCHEMES: tuple[str, ...] = ("first", "eno2", "weno3", "weno5")
GHOST: dict[str, int] = {"first": 1, "eno2": 2, "weno3": 2, "weno5": 3}


def _sl(ndim: int, axis: int, start: int, stop: int | None) -> tuple[slice, ...]:
    s = [slice(None)] * ndim
    s[axis] = slice(start, stop)
    return tuple(s)


def pad(u: np.ndarray, axis: int, lo: int, hi: int, periodic: bool) -> np.ndarray:
    """Add ``lo`` ghost nodes before and ``hi`` after along ``axis``.

    Periodic axes wrap; others extrapolate linearly from the two outermost nodes.
    """
    if lo == 0 and hi == 0:
        return u
    nd, n = u.ndim, u.shape[axis]
    shape = list(u.shape)
    shape[axis] = n + lo + hi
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
        slope = u0 - u1
        for k in range(1, lo + 1):
            out[_sl(nd, axis, lo - k, lo - k + 1)] = u0 + k * slope
    if hi:
        u0, u1 = u[_sl(nd, axis, n - 1, n)], u[_sl(nd, axis, n - 2, n - 1)]
        slope = u0 - u1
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


def one_sided(up: np.ndarray, axis: int, h: float, scheme: str = "weno5",
              work: dict | None = None) -> tuple[np.ndarray, np.ndarray]:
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
    work : dict, optional
        Scratch buffers reused between calls (one dict per thread; WENO5 only). The returned
        arrays are then views into it, valid until the next call with the same ``work`` and
        ``axis``. Without it every call allocates; the values are the same either way.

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
    if scheme not in GHOST:
        raise ValueError(f"scheme = {scheme!r} is unknown: choose one of {', '.join(SCHEMES)}")
    nd = up.ndim
    g = GHOST[scheme]
    n = up.shape[axis] - 2 * g
    if n < 1:
        raise ValueError("one_sided: array shorter than its ghost layers")

    def s(a, b):
        return _sl(nd, axis, a, b)

    buf = _allocator(work, axis, up.dtype)
    d1 = buf("d1", up[s(1, None)].shape)
    np.subtract(up[s(1, None)], up[s(0, -1)], out=d1)
    d1 *= 1.0 / h                                   # D1[k] = (u[k+1] - u[k]) / h, n + 2g - 1
    if scheme == "first":
        return d1[s(0, n)], d1[s(1, n + 1)]
    if scheme == "eno2":
        dd = np.diff(d1, axis=axis)                 # n + 2: h * second difference at k + 1
        a, b = dd[s(0, n + 1)], dd[s(1, n + 2)]
        m = np.where(np.abs(a) <= np.abs(b), a, b)  # n + 1
        m *= 0.5
        return d1[s(1, n + 1)] + m[s(0, n)], d1[s(2, n + 2)] - m[s(1, n + 1)]
    sq = buf("sq", d1.shape)
    np.multiply(d1, d1, out=sq)
    eps = 1e-6 * float(np.max(sq)) + 1e-99
    del sq
    if scheme == "weno3":
        e = np.diff(d1, axis=axis)                  # e[k] = D1[k+1] - D1[k], n + 2
        b = e * e
        b += eps
        np.square(b, out=b)
        np.reciprocal(b, out=b)                     # 1 / (beta + eps)^2
        avg = d1[s(0, n + 2)] + d1[s(1, n + 3)]
        avg *= 0.5                                  # (D1[k] + D1[k+1]) / 2, n + 2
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
    # --- WENO5 --------------------------------------------------------------------------
    return _weno5(d1, axis, n, eps, buf)


def _weno5(d1: np.ndarray, axis: int, n: int, eps: float, buf) -> tuple[np.ndarray, np.ndarray]:
    """WENO5 ``D-``, ``D+`` from the first differences ``d1`` (length ``n + 5`` along ``axis``).

    Every intermediate goes into a buffer from ``buf(key, shape)`` with ``out=`` (no
    temporaries); the arithmetic (operands, order) is the textbook sequence, so the result
    does not depend on whether the buffers are reused.
    """
    nd = d1.ndim
    mul, sub, add, div = np.multiply, np.subtract, np.add, np.divide

    def s(a, b):
        return _sl(nd, axis, a, b)

    # triples centred at k = 1 .. n + 2g - 3 of D1 (D1[k-1], D1[k], D1[k+1]); index j = k - 1
    lft, mid, rgt = d1[s(0, n + 3)], d1[s(1, n + 4)], d1[s(2, n + 5)]
    shape = lft.shape
    t1, t2 = buf("t1", shape), buf("t2", shape)
    l2, r2, m5, m7 = buf("l2", shape), buf("r2", shape), buf("m5", shape), buf("m7", shape)
    mul(lft, 2.0, out=l2)
    mul(rgt, 2.0, out=r2)
    mul(mid, 5.0, out=m5)
    mul(mid, 7.0, out=m7)
    a13 = buf("a13", shape)
    mul(mid, 2.0, out=t1)
    sub(lft, t1, out=a13)
    add(a13, rgt, out=a13)                           # dd = lft - 2 mid + rgt
    mul(a13, a13, out=a13)
    mul(a13, 13.0 / 12.0, out=a13)
    sl_, sr_, sc_ = buf("sl", shape), buf("sr", shape), buf("sc", shape)
    mul(mid, 4.0, out=t1)
    sub(lft, t1, out=t2)
    mul(rgt, 3.0, out=sl_)
    add(t2, sl_, out=t2)                             # lft - 4 mid + 3 rgt
    mul(t2, t2, out=sl_)
    mul(sl_, 0.25, out=sl_)
    add(sl_, a13, out=sl_)                           # S of pattern (v1 - 4 v2 + 3 v3)
    mul(lft, 3.0, out=t2)
    sub(t2, t1, out=t2)
    add(t2, rgt, out=t2)                             # 3 lft - 4 mid + rgt
    mul(t2, t2, out=sr_)
    mul(sr_, 0.25, out=sr_)
    add(sr_, a13, out=sr_)                           # S of pattern (3 v3 - 4 v4 + v5)
    sub(lft, rgt, out=t2)
    mul(t2, t2, out=sc_)
    mul(sc_, 0.25, out=sc_)
    add(sc_, a13, out=sc_)                           # S of pattern (v2 - v4)
    for arr in (sl_, sr_, sc_):
        add(arr, eps, out=arr)
        mul(arr, arr, out=arr)
        div(1.0, arr, out=arr)                       # alpha / d = 1 / (S + eps)^2
    # candidate stencils per triple (x 6)
    pl, pc, pr, px = a13, buf("pc", shape), buf("pr", shape), t2
    sub(l2, m7, out=pl)
    mul(rgt, 11.0, out=t1)
    add(pl, t1, out=pl)                              # D- phi1: 2 lft - 7 mid + 11 rgt
    sub(m5, lft, out=pc)
    add(pc, r2, out=pc)                              # D- phi2 and D+ phi3: 5 mid - lft + 2 rgt
    add(l2, m5, out=pr)
    sub(pr, rgt, out=pr)                             # D- phi3 and D+ phi2: 2 lft + 5 mid - rgt
    mul(lft, 11.0, out=t1)
    sub(t1, m7, out=px)
    add(px, r2, out=px)                              # D+ phi1: 11 lft - 7 mid + 2 rgt
    # D- at i: (0.1 aL, pl)[i+1-1], (0.6 aC, pc)[i+2-1], (0.3 aR, pr)[i+3-1]   (j = k - 1)
    # D+ at i: (0.1 aR, px)[i+4-1], (0.6 aC, pr)[i+3-1], (0.3 aL, pc)[i+2-1]
    oshape = sl_[s(0, n)].shape
    w1, w2, w3, tmp = (buf(k, oshape) for k in ("w1", "w2", "w3", "tmp"))
    outs = []
    for key, (a1, a2, a3), (q1, q2, q3) in (
            ("dm", (sl_[s(0, n)], sc_[s(1, n + 1)], sr_[s(2, n + 2)]),
             (pl[s(0, n)], pc[s(1, n + 1)], pr[s(2, n + 2)])),
            ("dp", (sr_[s(3, n + 3)], sc_[s(2, n + 2)], sl_[s(1, n + 1)]),
             (px[s(3, n + 3)], pr[s(2, n + 2)], pc[s(1, n + 1)]))):
        mul(a1, 0.1, out=w1)
        mul(a2, 0.6, out=w2)
        mul(a3, 0.3, out=w3)
        num = buf(key, oshape)
        mul(w1, q1, out=num)
        mul(w2, q2, out=tmp)
        add(num, tmp, out=num)
        mul(w3, q3, out=tmp)
        add(num, tmp, out=num)
        add(w1, w2, out=w1)
        add(w1, w3, out=w1)
        mul(w1, 6.0, out=w1)
        div(num, w1, out=num)
        outs.append(num)
    return outs[0], outs[1]


def gradients(u: np.ndarray, spacing: tuple[float, ...], periodic: tuple[bool, ...],
              scheme: str = "weno5") -> tuple[list[np.ndarray], list[np.ndarray]]:
    """``D-`` and ``D+`` along every axis of an unpadded grid function ``u``."""
    g = GHOST[scheme]
    dms, dps = [], []
    for ax in range(u.ndim):
        dm, dp = one_sided(pad(u, ax, g, g, periodic[ax]), ax, spacing[ax], scheme)
        dms.append(dm)
        dps.append(dp)
    return dms, dps
