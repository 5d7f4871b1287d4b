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


def one_sided(up: np.ndarray, axis: int, h: float, scheme: str = "weno5"
              ) -> tuple[np.ndarray, np.ndarray]:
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

    d1 = np.diff(up, axis=axis)
    d1 *= 1.0 / h                                   # D1[k] = (u[k+1] - u[k]) / h, n + 2g - 1
    if scheme == "first":
        return d1[s(0, n)], d1[s(1, n + 1)]
    if scheme == "eno2":
        dd = np.diff(d1, axis=axis)                 # n + 2: h * second difference at k + 1
        a, b = dd[s(0, n + 1)], dd[s(1, n + 2)]
        m = np.where(np.abs(a) <= np.abs(b), a, b)  # n + 1
        m *= 0.5
        return d1[s(1, n + 1)] + m[s(0, n)], d1[s(2, n + 2)] - m[s(1, n + 1)]
    eps = 1e-6 * float(np.max(d1 * d1)) + 1e-99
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
    # triples centred at k = 1 .. n + 2g - 3 of D1 (D1[k-1], D1[k], D1[k+1]); index j = k - 1
    lft, mid, rgt = d1[s(0, n + 3)], d1[s(1, n + 4)], d1[s(2, n + 5)]
    dd = lft - 2.0 * mid
    dd += rgt
    a13 = dd * dd
    a13 *= 13.0 / 12.0
    t = lft - 4.0 * mid
    t += 3.0 * rgt
    sl_ = t * t
    sl_ *= 0.25
    sl_ += a13                                       # S of pattern (v1 - 4 v2 + 3 v3)
    t = 3.0 * lft - 4.0 * mid
    t += rgt
    sr_ = t * t
    sr_ *= 0.25
    sr_ += a13                                       # S of pattern (3 v3 - 4 v4 + v5)
    t = lft - rgt
    sc_ = t * t
    sc_ *= 0.25
    sc_ += a13                                       # S of pattern (v2 - v4)
    del a13, t, dd
    for arr in (sl_, sr_, sc_):
        arr += eps
        np.square(arr, out=arr)
        np.reciprocal(arr, out=arr)                  # alpha / d = 1 / (S + eps)^2
    # candidate stencils per triple (x 6)
    pl = 2.0 * lft - 7.0 * mid
    pl += 11.0 * rgt                                 # D- phi1
    pc = 5.0 * mid - lft
    pc += 2.0 * rgt                                  # D- phi2 and D+ phi3
    pr = 2.0 * lft + 5.0 * mid
    pr -= rgt                                        # D- phi3 and D+ phi2
    px = 11.0 * lft - 7.0 * mid
    px += 2.0 * rgt                                  # D+ phi1
    # D- at i: (0.1 aL, pl)[i+1-1], (0.6 aC, pc)[i+2-1], (0.3 aR, pr)[i+3-1]   (j = k - 1)
    # D+ at i: (0.1 aR, px)[i+4-1], (0.6 aC, pr)[i+3-1], (0.3 aL, pc)[i+2-1]
    aL0, aC1, aR2 = sl_[s(0, n)], sc_[s(1, n + 1)], sr_[s(2, n + 2)]
    w1, w2, w3 = 0.1 * aL0, 0.6 * aC1, 0.3 * aR2
    num = w1 * pl[s(0, n)]
    num += w2 * pc[s(1, n + 1)]
    num += w3 * pr[s(2, n + 2)]
    den = w1
    den += w2
    den += w3
    den *= 6.0
    dm = num / den
    w1 = 0.1 * sr_[s(3, n + 3)]
    w2 = 0.6 * sc_[s(2, n + 2)]
    w3 = 0.3 * sl_[s(1, n + 1)]
    num = w1 * px[s(3, n + 3)]
    num += w2 * pr[s(2, n + 2)]
    num += w3 * pc[s(1, n + 1)]
    den = w1
    den += w2
    den += w3
    den *= 6.0
    dp = num / den
    return dm, dp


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
