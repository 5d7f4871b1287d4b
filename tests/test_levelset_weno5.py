"""The WENO5 kernel against a textbook WENO5 written here from the formulas.

Jiang & Peng (2000) / Osher & Fedkiw, *Level Set Methods*, eq. 3.28-3.39: at node i, with
divided differences ``v1 .. v5`` taken leftward for ``D-`` and rightward for ``D+``, the three
ENO candidates, the smoothness indicators ``S1 .. S3``, the ideal weights 0.1, 0.6, 0.3 and
``alpha_k = d_k / (S_k + eps)^2``. ``eps = 1e-6 max(D1^2) + 1e-99`` over the whole padded line
set (the Level-Set Toolbox's ``maxOverGrid``, documented in reach.levelset.derivatives).
"""

import numpy as np
import pytest

from reach.levelset import one_sided, pad

#: the two forms are algebraically equal: ~60 float64 operations of 1.1e-16 relative round-off
#: each (7e-15), amplified at most tenfold by the weight ratios
REL_TOL = 1e-13


def textbook_weno5(u: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """``D-`` and ``D+`` along axis 0 of ``u`` padded with 3 ghost nodes at both ends."""
    d1 = np.diff(u, axis=0) / h                   # d1[k] = (u[k+1] - u[k]) / h
    eps = 1e-6 * float(np.max(d1 * d1)) + 1e-99
    n = u.shape[0] - 6

    def weno(v1, v2, v3, v4, v5):
        p1 = v1 / 3 - 7 * v2 / 6 + 11 * v3 / 6
        p2 = -v2 / 6 + 5 * v3 / 6 + v4 / 3
        p3 = v3 / 3 + 5 * v4 / 6 - v5 / 6
        s1 = 13 / 12 * (v1 - 2 * v2 + v3) ** 2 + 1 / 4 * (v1 - 4 * v2 + 3 * v3) ** 2
        s2 = 13 / 12 * (v2 - 2 * v3 + v4) ** 2 + 1 / 4 * (v2 - v4) ** 2
        s3 = 13 / 12 * (v3 - 2 * v4 + v5) ** 2 + 1 / 4 * (3 * v3 - 4 * v4 + v5) ** 2
        a1, a2, a3 = 0.1 / (s1 + eps) ** 2, 0.6 / (s2 + eps) ** 2, 0.3 / (s3 + eps) ** 2
        return (a1 * p1 + a2 * p2 + a3 * p3) / (a1 + a2 + a3)

    # interior node i of u is index g = i + 3 of the padded array; d1[g - 1] = (u_g - u_{g-1})/h
    g = np.arange(3, 3 + n)
    minus = weno(d1[g - 3], d1[g - 2], d1[g - 1], d1[g], d1[g + 1])
    plus = weno(d1[g + 2], d1[g + 1], d1[g], d1[g - 1], d1[g - 2])
    return minus, plus


def _cases():
    rng = np.random.default_rng(7)
    x = np.linspace(-1.0, 1.0, 64)
    yield "random", rng.standard_normal((64, 5)), x[1] - x[0]
    kink = np.abs(x - 0.1234)[:, None] + 0.3 * np.maximum(x - 0.5, 0.0)[:, None] ** 2
    yield "kinked", kink * np.array([1.0, -2.0, 0.5]), x[1] - x[0]
    yield "smooth+kink", (np.sin(4 * x) + np.abs(np.sin(3 * x)))[:, None], x[1] - x[0]


@pytest.mark.parametrize("name,u,h", list(_cases()), ids=lambda v: v if isinstance(v, str)
                         else "")
def test_weno5_kernel_matches_textbook(name, u, h):
    up = pad(u, 0, 3, 3, False)
    dm, dp = one_sided(up, 0, h, "weno5")
    tm, tp = textbook_weno5(up, h)
    scale = max(np.abs(tm).max(), np.abs(tp).max())
    assert np.abs(dm - tm).max() <= REL_TOL * scale, name
    assert np.abs(dp - tp).max() <= REL_TOL * scale, name


def test_weno5_kernel_matches_textbook_along_axis_1():
    """The kernel's flat-buffer shifts along a non-leading axis give the same derivatives."""
    rng = np.random.default_rng(11)
    u = rng.standard_normal((7, 40)).cumsum(axis=1)
    up = pad(u, 1, 3, 3, False)
    dm, dp = one_sided(up, 1, 0.05, "weno5")
    tm, tp = textbook_weno5(up.T, 0.05)
    scale = max(np.abs(tm).max(), np.abs(tp).max())
    assert np.abs(dm - tm.T).max() <= REL_TOL * scale
    assert np.abs(dp - tp.T).max() <= REL_TOL * scale
