"""How well the envelope database interpolates (science §9; the thesis' closing question).

Three families of checks, each an interpolated set against a set computed directly for the
same parameters (:func:`reach.database.database_cell`, same seed rule):

``x_c`` leave-one-out
    Each inner configuration is left out and its sets interpolated (as support functions,
    linearly in ``x_c``) from its two neighbours. Compared with (a) the configuration itself
    (what a database without that node would answer) and (b) the model whose *parameters* are
    interpolated from the neighbours (:func:`reach.database.model_at` with the node left out):
    (b) isolates the error of interpolating sets from that of interpolating models.
``s`` and ``T_F`` mid-points
    Between neighbouring nodes of the database's axes, the interpolated set against the set
    computed at the mid-point.

Errors: area error ``|A_interp - A_direct| / A_direct`` [%] and the Hausdorff distance in the
database's scaled coordinates (``theta / THETA_REF``, ``q / Q_REF``).
"""

from __future__ import annotations

import numpy as np

from reach.database import (
    Q_REF,
    THETA_REF,
    DatabaseConfig,
    Envelope,
    blend_models,
    node_models,
    polygon_of,
    support_function,
)
from sysid.errors import InputError

__all__ = ["interpolation_study", "summarize_interpolation"]


def _direct(model, T: float, settings: DatabaseConfig, seed_params: tuple) -> np.ndarray:
    """Support function of the set computed directly, as a database cell computes it."""
    from reach.database import window_sample

    smp = window_sample(model, T, settings, *seed_params)
    return support_function(smp.theta, smp.q, settings.K)


def _compare(h_interp: np.ndarray, h_direct: np.ndarray) -> dict:
    from shapely import affinity

    from reach.geometry import hausdorff

    a, b = polygon_of(h_interp), polygon_of(h_direct)
    sa, sb = (affinity.scale(p, 1 / THETA_REF, 1 / Q_REF, origin=(0, 0)) for p in (a, b))
    return {"area_interp": a.area, "area_direct": b.area,
            "area_error_pct": 100 * abs(a.area - b.area) / b.area,
            "hausdorff_scaled": hausdorff(sa, sb, resolution=1e-4 * max(sb.length, 1e-12))}


def interpolation_study(env: Envelope, progress=lambda it: it) -> list[dict]:
    """Rows of the three checks (module docstring) over the database's own axes.

    Parameters
    ----------
    env : Envelope
        A built database (its settings give the sampler's).
    progress : callable
        Wraps the iteration over the checks.

    Returns
    -------
    list of dict
        ``check`` (``"x_c loo vs node"``, ``"x_c loo vs model interpolation"``,
        ``"s mid-point"``, ``"T_F mid-point"``), the parameters, the areas
        (``area_interp``, ``area_direct``), ``area_error_pct`` and ``hausdorff_scaled``.
    """
    from reach.database import model_at

    st = env.db_settings
    nodes = node_models()
    xs = [x for x in env.x_c if x in nodes]
    jobs = []
    for i in range(1, len(xs) - 1):
        for s in env.s:
            for k, T in enumerate(env.T_F):
                jobs.append(("x_c", (xs[i - 1], xs[i], xs[i + 1]), s, T, k))
    for a, b in zip(env.s, env.s[1:]):
        for x in env.x_c:
            for k, T in enumerate(env.T_F):
                jobs.append(("s", x, (a, b), T, k))
    for x in env.x_c:
        for s in env.s:
            for a, b in zip(env.T_F, env.T_F[1:]):
                jobs.append(("T_F", x, s, (a, b), None))
    if not jobs:
        raise InputError(f"{env.path}: too few nodes for an interpolation study (needs three "
                         "configurations on the x_c axis, or two values of s or T_F)")
    rows = []
    for kind, x, s, T, k in progress(jobs):
        if kind == "x_c":
            lo, mid, hi = x
            w = (mid - lo) / (hi - lo)
            i_lo, i_hi = (int(np.flatnonzero(env.x_c == v)[0]) for v in (lo, hi))
            j = int(np.flatnonzero(env.s == s)[0])
            h = (1 - w) * env.support[i_lo, j, k] + w * env.support[i_hi, j, k]
            i_mid = int(np.flatnonzero(env.x_c == mid)[0])
            base = {"x_c_cm": mid, "s": s, "T_F_s": T}
            rows.append({"check": "x_c loo vs node", **base,
                         **_compare(h, env.support[i_mid, j, k])})
            a, b = nodes[lo], nodes[hi]
            mixed = blend_models(a, b, w, s, f"x_c={mid:g}cm from its neighbours")
            rows.append({"check": "x_c loo vs model interpolation", **base,
                         **_compare(h, _direct(mixed, T, st, (float(mid), float(s), float(T),
                                                              "loo")))})
        elif kind == "s":
            a, b = s
            m = 0.5 * (a + b)
            rows.append({"check": "s mid-point", "x_c_cm": x, "s": m, "T_F_s": T,
                         **_compare(env.support_at(x, m, T),
                                    _direct(model_at(x, m), T, st, (float(x), float(m),
                                                                    float(T))))})
        else:
            a, b = T
            m = 0.5 * (a + b)
            rows.append({"check": "T_F mid-point", "x_c_cm": x, "s": s, "T_F_s": m,
                         **_compare(env.support_at(x, s, m),
                                    _direct(model_at(x, s), m, st, (float(x), float(s),
                                                                    float(m))))})
    return rows


def summarize_interpolation(rows: list[dict]) -> list[dict]:
    """Per check: rows, largest and median area error [%], largest Hausdorff distance, and
    the share of rows within 1 % and 5 %."""
    out = []
    for check in dict.fromkeys(r["check"] for r in rows):
        e = np.array([r["area_error_pct"] for r in rows if r["check"] == check])
        hd = np.array([r["hausdorff_scaled"] for r in rows if r["check"] == check])
        out.append({"check": check, "n": int(e.size), "max_area_error_pct": float(e.max()),
                    "median_area_error_pct": float(np.median(e)),
                    "max_hausdorff_scaled": float(hd.max()),
                    "within_1pct": float(np.mean(e <= 1.0)),
                    "within_5pct": float(np.mean(e <= 5.0))})
    return out
