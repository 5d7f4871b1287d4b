"""Validation of the backward reachable set against real recoveries (SPEC §12).

The exact minimum time ``t*(x)`` (:func:`ocp.lumped.min_time`, the model's lumped lag model,
wraps as elsewhere) is a lower bound on every recovery from ``x`` if the model is right. For
every sample ``x_i`` of a recovery (:mod:`verification.recoveries`), the measured time to the
safe box ``t_i = t_safe - t(x_i)`` is compared with it:

    t_i >= t*(x_i) - tol,   tol = t*_k(x_safe) + 2 dt.

The measured time ends where the flight *entered the box*, the exact time at the box's centre
``2 pi k``: the flight from ``x_i`` to the entry state ``x_safe`` followed by the best recovery
from there is a recovery from ``x_i``, so ``t*(x_i) <= t_i + t*_k(x_safe)`` exactly (the
triangle inequality of minimum times). ``2 dt`` covers the sampling of the entry time and of
the state. The integrated angle's drift ``delta`` (measured against a logged attitude) moves
the angle of every sample: ``t*(x_i)`` is taken at the angle shifted by ``-delta`` or
``+delta``, whichever is faster, and ``t*_k(x_safe)`` whichever is slower. Without a logged
attitude the drift is not known and not in ``tol``; each recovery's closing error is reported
beside the result (it bounds the drift and the pilot's offset from level together).

A violation means the flight recovered faster than the model can: the model is too slow (see
its full-stick authority check). The ratio ``t_i / t*(x_i)`` measures how far the pilot and the
rate loop are from time-optimal (over samples with ``t* >= 10 dt``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ocp.lumped import min_time
from ocp.target import DEFAULT_WRAPS
from sysid.models import PitchModel
from verification.recoveries import Recovery

__all__ = ["BrsCheck", "check_recoveries"]

#: samples of slack for the sampling of the entry time and the state
TOL_SAMPLES = 2
#: the ratio t / t* counts where t* is at least this many samples
RATIO_MIN_SAMPLES = 10


@dataclass(frozen=True)
class BrsCheck:
    """What :func:`check_recoveries` found.

    Attributes
    ----------
    recoveries : the recoveries checked (followed or not)
    traces : per followed recovery ``{"t", "t_measured", "t_star", "bound"}`` arrays [s]
        (the times since the manoeuvre's start, the measured time to the box, the exact time,
        the lower bound ``t* - tol``), keyed by the manoeuvre index
    summary : JSON-ready numbers (module docstring)
    """

    recoveries: list[Recovery]
    traces: dict[int, dict[str, np.ndarray]]
    summary: dict


def _times(lumped, theta, q, a, delta: float, target: float | None, slower: bool):
    """``t*`` at the angle shifted by ``-delta`` and ``+delta``: the faster (or slower)."""
    kw = {"target": target} if target is not None else {"wraps": DEFAULT_WRAPS}
    if delta == 0.0:                         # no drift: one angle
        return min_time(lumped, theta, q, a, **kw).time
    t = [min_time(lumped, theta + s * delta, q, a, **kw).time for s in (-1.0, 1.0)]
    return np.maximum(*t) if slower else np.minimum(*t)


def _trace(model: PitchModel, r: Recovery) -> dict[str, np.ndarray]:
    lumped = model.lumped()
    dt = r.manoeuvre.dt
    a = np.asarray(model.moment(r.w), float) / model.inertia
    delta = r.drift or 0.0
    t_star = _times(lumped, r.theta[:-1], r.q[:-1], a[:-1], delta, None, slower=False)
    at_safe = float(_times(lumped, r.theta[-1:], r.q[-1:], a[-1:], delta,
                           2 * np.pi * r.target_k, slower=True)[0])
    t_meas = r.t_safe - r.t[:-1]
    return {"t": r.t[:-1], "t_measured": t_meas, "t_star": t_star,
            "bound": t_star - (at_safe + TOL_SAMPLES * dt), "tol_s": at_safe + TOL_SAMPLES * dt}


def check_recoveries(model: PitchModel, recoveries: list[Recovery]) -> BrsCheck:
    """Measured times to the safe box against the model's exact minimum times (module
    docstring).

    Parameters
    ----------
    model : PitchModel
        The model of the log's axis, in the log's rotor units (its lags give the rotor state
        the recoveries carry in ``w``).
    recoveries : list of Recovery
        From :func:`verification.recoveries.follow_recoveries`.
    """
    traces = {r.manoeuvre.index: _trace(model, r) for r in recoveries
              if r.t_safe is not None and r.t.size > 1}
    rows = []
    for r in recoveries:
        row = r.summary()
        tr = traces.get(r.manoeuvre.index)
        if tr is not None:
            viol = tr["bound"] - tr["t_measured"]
            row.update(n_samples=int(viol.size), held=float(np.mean(viol <= 0)),
                       max_violation_s=float(np.max(viol)), tol_s=tr["tol_s"],
                       t_star_start_s=float(tr["t_star"][0]))
        rows.append(row)
    summary = _summary(rows, traces, recoveries)
    if recoveries:
        summary["box_deg"] = [math.degrees(x) for x in recoveries[0].box]
    return BrsCheck(recoveries, traces, summary)


def _summary(rows: list[dict], traces: dict, recoveries: list[Recovery]) -> dict:
    out = {"n_manoeuvres": len(recoveries), "n_followed": len(traces), "recoveries": rows,
           "tolerance": f"t*_k(entry state) + {TOL_SAMPLES} samples, the angle shifted by "
                        "the drift against a logged attitude (none without one)",
           "wraps": DEFAULT_WRAPS}
    if not traces:
        return out | {"n_samples": 0, "fraction_held": None, "max_violation_s": None,
                      "ratio": None}
    viol = np.concatenate([t["bound"] - t["t_measured"] for t in traces.values()])
    dts = {r.manoeuvre.index: r.manoeuvre.dt for r in recoveries}
    ratio = np.concatenate([t["t_measured"][t["t_star"] >= RATIO_MIN_SAMPLES * dts[k]]
                            / t["t_star"][t["t_star"] >= RATIO_MIN_SAMPLES * dts[k]]
                            for k, t in traces.items()])
    q = (lambda p: float(np.percentile(ratio, p))) if ratio.size else (lambda p: math.nan)
    return out | {"n_samples": int(viol.size), "fraction_held": float(np.mean(viol <= 0)),
                  "max_violation_s": float(np.max(viol)),
                  "ratio": {"n": int(ratio.size), "p10": q(10), "median": q(50), "p90": q(90)}}
