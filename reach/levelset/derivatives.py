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


def weno_epsilon(lo: float, hi: float) -> float:
    """WENO ``epsilon = 1e-6 max(D1^2) + 1e-99`` from the extremes ``lo <= D1 <= hi``."""
    big = max(-lo, hi)
    return 1e-6 * (big * big) + 1e-99


def one_sided(up: np.ndarray, axis: int, h: float, scheme: str = "weno5",
              work: dict | None = None, eps: float | None = None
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
    work : dict, optional
        Scratch buffers reused between calls (one dict per thread; WENO5 only). The returned
        arrays are then views into it, valid until the next call with the same ``work`` and
        ``axis``. Without it every call allocates; the values are the same either way.
    eps : float, optional
        WENO ``epsilon`` in units of the *undivided* differences ``u[k+1] - u[k]`` squared
        (:func:`weno_epsilon` of their extremes). Default: from ``up`` itself, i.e. ``up`` is
        the whole padded grid line set. A caller that passes pieces of a grid passes the
        whole grid's value so that the pieces agree with one whole-grid call.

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
    if scheme in ("weno3", "weno5") and eps is None:
        eps = weno_epsilon(float(np.min(d1)), float(np.max(d1)))
    if scheme == "weno5":                           # divided by h inside
        return _weno5(d1, axis, n, eps, 1.0 / h, buf)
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
    eps *= 1.0 / (h * h)                            # of the divided differences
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


def _weno5(d1: np.ndarray, axis: int, n: int, eps: float, inv_h: float, buf
           ) -> tuple[np.ndarray, np.ndarray]:
    """WENO5 ``D-``, ``D+`` from the undivided first differences ``d1`` (length ``n + 5`` along
    ``axis``; ``eps`` in the same units), divided by the spacing through ``inv_h = 1 / h``.

    Jiang & Peng's form (Osher & Fedkiw eq. 3.28-3.34): ``D-+ = C -+ Phi``, with ``C`` the
    fourth-order central difference (shared by both sides) and ``Phi`` built from the second
    differences ``e`` of ``u`` (shared smoothness-indicator pairs), their differences
    ``delta`` and the fourth differences ``f = delta_k - delta_k+1``. The indicators are kept
    as ``IS / 3 = 4 S`` of the candidate-stencil form and ``eps`` is scaled alike (``4 eps``),
    so the weights are those of the textbook form up to round-off. ``1 / h`` enters only the
    linear terms ``C`` and ``f``. Every intermediate goes into a buffer from
    ``buf(key, shape)`` (no temporaries).
    """
    nd = d1.ndim
    mul, sub, add, div = np.multiply, np.subtract, np.add, np.divide

    def s(a, b):
        return _sl(nd, axis, a, b)

    def sh(key, like):
        return buf(key, like.shape)

    # e[k] = D1[k+1] - D1[k], k = 0 .. n + 3; pairs (e[k], e[k+1]), k = 0 .. n + 2
    e = buf("e", d1[s(1, None)].shape)
    sub(d1[s(1, None)], d1[s(0, n + 4)], out=e)
    e0, e1 = e[s(0, n + 3)], e[s(1, n + 4)]
    dl = sh("dl", e0)
    sub(e0, e1, out=dl)                              # delta_k = e_k - e_k+1
    q = sh("q", e0)
    mul(dl, dl, out=q)
    mul(q, 13.0 / 3.0, out=q)
    add(q, 4.0 * eps, out=q)                         # 13/3 delta^2 + 4 eps
    e3 = sh("e3", e)
    mul(e, 3.0, out=e3)
    t = sh("t", e0)
    ra, rb, rc = sh("ra", e0), sh("rb", e0), sh("rc", e0)
    sub(e0, e3[s(1, n + 4)], out=t)                  # e_k - 3 e_k+1
    mul(t, t, out=ra)
    sub(e3[s(0, n + 3)], e1, out=t)                  # 3 e_k - e_k+1
    mul(t, t, out=rb)
    add(e0, e1, out=t)
    mul(t, t, out=rc)
    for r in (ra, rb, rc):
        add(r, q, out=r)                             # IS / 3 + 4 eps
        mul(r, r, out=r)
    div(6.0, rc, out=rc)                             # alpha1 (ideal 0.6 : 0.1 : 0.3)
    ra3, rb3 = sh("ra3", e0), sh("rb3", e0)
    for r, r3 in ((ra, ra3), (rb, rb3)):
        div(1.0, r, out=r)                           # 1 / (IS/3 + 4 eps)^2
        mul(r, 3.0, out=r3)
    # f[k] = e[k] - 2 e[k+1] + e[k+2], k = 0 .. n + 1, kept as f / 3h and f / 12h
    f3 = buf("f3", e[s(0, n + 2)].shape)
    f12 = sh("f12", f3)
    sub(dl[s(0, n + 2)], dl[s(1, n + 3)], out=f3)
    mul(f3, inv_h / 12.0, out=f12)
    mul(f3, inv_h / 3.0, out=f3)
    # central C_i = (8 s1[i+2] - s1[i+1] - s1[i+3]) / 12h, s1[k] = D1[k] + D1[k+1]
    s1 = buf("s1", d1[s(1, None)].shape)
    add(d1[s(0, n + 4)], d1[s(1, None)], out=s1)
    cen = buf("cen", d1[s(0, n)].shape)
    tmp, num, den = sh("tmp", cen), sh("num", cen), sh("den", cen)
    add(s1[s(1, n + 1)], s1[s(3, n + 3)], out=tmp)
    mul(s1[s(2, n + 2)], 8.0, out=cen)
    sub(cen, tmp, out=cen)
    mul(cen, inv_h / 12.0, out=cen)
    # D- at i: alpha0 = ra[i], alpha1 = rc[i+1], alpha2 = 3 rb[i+2]; f0 = f[i], f1 = f[i+1]
    # D+ at i: alpha0 = rb[i+3], alpha1 = rc[i+2], alpha2 = 3 ra[i+1]; f0 = f[i+2], f1 = f[i+1]
    # Phi = (alpha0 f0 / 3 + (alpha2 - alpha0 - alpha1) f1 / 12) / S, S = sum of the alphas
    outs = []
    for key, r0, r1, r23, f0, sgn in (
            ("dm", ra[s(0, n)], rc[s(1, n + 1)], rb3[s(2, n + 2)], f3[s(0, n)], sub),
            ("dp", rb[s(3, n + 3)], rc[s(2, n + 2)], ra3[s(1, n + 1)], f3[s(2, n + 2)], add)):
        add(r0, r1, out=den)
        sub(r23, den, out=num)
        add(den, r23, out=den)                       # S
        mul(num, f12[s(1, n + 1)], out=num)
        mul(r0, f0, out=tmp)
        add(num, tmp, out=num)
        div(num, den, out=num)                       # Phi
        d = buf(key, cen.shape)
        sgn(cen, num, out=d)
        outs.append(d)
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
