"""Validation of predicted reachable sets against flight manoeuvres (science §8, thesis Ch. IX).

For every manoeuvre found by :func:`sysid.manoeuvres.detect_manoeuvres` the model predicts the
forward reachable set FRS(t) over the analysed window in two ways:

``hover``
    As the thesis: from hover trim, with the rotor range of the manoeuvre's direction measured
    from the flight (thesis Table XIV method: the mean over the direction's manoeuvres of the
    extreme front and aft rotor commands up to the steady-state time; the rotor signals when
    the log has no separate commands). The range is widened to hold the hover speeds.
``initial``
    From the manoeuvre's measured initial state ``(theta0, q0, w0)`` with the model's rotor
    range. For a motor-command log the rotor state ``w0`` is the commands passed through the
    model's lag.

One simulation per manoeuvre and prediction gives FRS(t) at every step: the switch sampler's
one-switch bang-bang trajectories (``reach.frs.make_signs``) with their histories; the set at
time t is the convex hull of the states at t (the trajectories that have not switched yet are
the corners of FRS(t)).

Metrics
-------
* **Validation error** (Tables XVI-XIX): at each window T up to the steady-state time, the
  predicted extreme (max theta and q for pitch up, min for pitch down) minus the measured
  value, signed so that a negative error is an underestimation in both directions:
  ``direction x (predicted - measured)``, in deg and deg/s and in % of ``|measured|``; mean and
  sd over the manoeuvres. A window is *saturated* when the manoeuvre's differential command
  stayed at its extreme up to T.
* **Containment**: the fraction of the measured states (theta(t), q(t)), 0 < t <= the
  steady-state time, inside the predicted FRS(t) within the tolerances (a state outside whose
  nearest boundary point is closer than ``tol_deg`` and ``tol_deg_s`` counts as inside), and
  the largest violation in deg and deg/s (the components of the offset to the nearest point of
  the set, found in coordinates scaled by the set's extent at t).
* **Tightness**: the same offset for the saturated samples inside the set: how far inside the
  boundary the flight stayed while the motors were at their limits.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from reach.plant import DEFAULT_SCHEME
from sysid.errors import InputError
from sysid.flight_log import FlightLog
from sysid.manoeuvres import DetectConfig, Detection, Manoeuvre, detect_manoeuvres
from sysid.models import PitchModel, require_pitch_model
from verification.rotor_state import rotor_ranges, rotor_state_log
from verification.validation_report import format_table, frs_windows_figure, trace_figure

__all__ = ["PREDICTIONS", "THESIS_WINDOWS", "ManoeuvreResult", "Validation", "ValidationConfig",
           "error_table", "format_table", "frs_windows_figure", "rotor_ranges",
           "rotor_state_log", "trace_figure", "validate", "validate_log"]

#: the thesis' validation windows [s]
THESIS_WINDOWS: tuple[float, ...] = (0.04, 0.08, 0.1, 0.14, 0.18, 0.2)
#: the two predictions (module docstring)
PREDICTIONS: tuple[str, ...] = ("hover", "initial")
#: floors of the set extent used to scale the coordinates [rad, rad/s]
_SCALE_FLOOR = (1e-4, 1e-3)


@dataclass(frozen=True)
class ValidationConfig:
    """Settings of :func:`validate`.

    Attributes
    ----------
    windows_s : windows T of the error tables [s]
    n_traj : trajectories per predicted set (>= 3)
    dt : simulation step [s]
    scheme : ``"exact"`` (default: the thesis' semi-implicit Euler moves each rotor faster by
        about ``dt / (2 tau)`` per step, a bias of several % at T = 0.04 s) or ``"euler"``
    seed : seed of the switch sampler
    tol_deg, tol_deg_s : containment tolerance of a state outside the set [deg, deg/s]
    """

    windows_s: tuple[float, ...] = THESIS_WINDOWS
    n_traj: int = 1000
    dt: float = 0.001
    scheme: str = DEFAULT_SCHEME
    seed: int = 0
    tol_deg: float = 0.5
    tol_deg_s: float = 10.0

    def __post_init__(self) -> None:
        if not self.windows_s or not all(math.isfinite(w) and w > 0 for w in self.windows_s):
            raise InputError(f"windows = {self.windows_s!r} are invalid: need times > 0 s")
        if self.n_traj < 3:
            raise InputError(f"n_traj = {self.n_traj!r} is invalid: need at least 3")
        for k in ("tol_deg", "tol_deg_s"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"{k} = {v!r} is invalid: must be a finite number >= 0")

    @property
    def horizon_s(self) -> float:
        """Longest window [s]."""
        return max(self.windows_s)


@dataclass(frozen=True)
class ManoeuvreResult:
    """One manoeuvre under one prediction.

    Attributes
    ----------
    manoeuvre : the measured manoeuvre; prediction : ``"hover"`` or ``"initial"``
    t : (K + 1,) simulation times [s]; theta, q : (K + 1, n) predicted states [rad, rad/s]
    theta_meas, q_meas : (K + 1,) measured states on the same times (NaN past the window)
    inside : (K + 1,) bool, within the set (tolerances applied)
    offset : (K + 1, 2) offset of an outside state to the nearest point of the set [rad, rad/s]
        (0 inside)
    depth : (K + 1, 2) offset of an inside state to the set's boundary [rad, rad/s] (0 outside)
    compared : (K + 1,) bool, the steps compared (0 < t <= the steady-state time)
    errors : per window, a dict of the error in deg / deg/s and %
    range_eRPM : (lo, hi) rotor range of the prediction
    """

    manoeuvre: Manoeuvre
    prediction: str
    t: np.ndarray
    theta: np.ndarray
    q: np.ndarray
    theta_meas: np.ndarray
    q_meas: np.ndarray
    inside: np.ndarray
    offset: np.ndarray
    depth: np.ndarray
    compared: np.ndarray
    errors: list[dict]
    range_eRPM: tuple[float, float]


@dataclass(frozen=True)
class Validation:
    """What :func:`validate` found: per-manoeuvre results and a JSON-ready summary."""

    results: list[ManoeuvreResult]
    summary: dict
    tables: dict = field(default_factory=dict)




def _predict(model: PitchModel, m: Manoeuvre, prediction: str, rng_range: tuple[float, float],
             cfg: ValidationConfig, k: int) -> tuple[np.ndarray, np.ndarray, tuple]:
    from reach.frs import make_signs
    from reach.simulate import simulate

    signs = make_signs("switch", cfg.n_traj, k, np.random.default_rng(cfg.seed))
    if prediction == "hover":
        lo = min(rng_range[0], float(model.hover.min()))
        hi = max(rng_range[1], float(model.hover.max()))
        mdl = replace(model, rotor_min_eRPM=lo, rotor_max_eRPM=hi)
        r = simulate(mdl, signs, cfg.dt, scheme=cfg.scheme, history=True)
        return r.theta, r.q, (lo, hi)
    theta0, q0, w0 = m.initial_state
    w0 = np.clip(w0, model.rotor_min_eRPM, model.rotor_max_eRPM)
    r = simulate(model, signs, cfg.dt, scheme=cfg.scheme, history=True, theta0=theta0, q0=q0,
                 w0=w0)
    return r.theta, r.q, (model.rotor_min_eRPM, model.rotor_max_eRPM)


def _offsets(theta: np.ndarray, q: np.ndarray, pt: np.ndarray) -> tuple[np.ndarray, ...]:
    """Per step: covered?, offset to the nearest set point and to the boundary [rad, rad/s].

    ``theta, q`` (S, n) predicted states, ``pt`` (S, 2) measured states."""
    import shapely

    lo = np.stack([theta.min(axis=1), q.min(axis=1)], axis=1)
    scale = np.maximum(np.stack([np.ptp(theta, axis=1), np.ptp(q, axis=1)], axis=1),
                       np.asarray(_SCALE_FLOOR))
    pts = np.stack([theta, q], axis=2)
    hulls = shapely.convex_hull(shapely.multipoints((pts - lo[:, None]) / scale[:, None]))
    p = shapely.points((pt - lo) / scale)
    covered = shapely.covers(hulls, p)
    poly = shapely.get_type_id(hulls) == shapely.GeometryType.POLYGON
    edge = np.where(poly, shapely.boundary(hulls), hulls)

    def offset(target):
        c = shapely.get_coordinates(shapely.shortest_line(p, target)).reshape(-1, 2, 2)
        return (c[:, 1] - c[:, 0]) * scale

    near = np.where(covered[:, None], 0.0, offset(edge))
    return covered, near, offset(edge)


def _errors(res_theta, res_q, m: Manoeuvre, t_sim, theta_m, q_m, windows) -> list[dict]:
    rows = []
    for T in windows:
        k = int(round(T / (t_sim[1] - t_sim[0])))
        if k >= t_sim.size or T > m.t_steady + 1e-9 or not np.isfinite(q_m[k]):
            continue
        ext = np.max if m.direction > 0 else np.min
        pt, pq = float(ext(res_theta[k])), float(ext(res_q[k]))
        et = m.direction * (pt - theta_m[k])
        eq = m.direction * (pq - q_m[k])
        rows.append({"T_s": T, "saturated": bool(T <= m.t_saturated + 1e-9),
                     "theta_pred_deg": math.degrees(pt), "theta_meas_deg": math.degrees(theta_m[k]),
                     "q_pred_deg_s": math.degrees(pq), "q_meas_deg_s": math.degrees(q_m[k]),
                     "err_theta_deg": math.degrees(et), "err_q_deg_s": math.degrees(eq),
                     "err_theta_pct": 100.0 * et / abs(theta_m[k]) if theta_m[k] else math.nan,
                     "err_q_pct": 100.0 * eq / abs(q_m[k]) if q_m[k] else math.nan})
    return rows


def validate(model: PitchModel, detection: Detection, config: ValidationConfig | None = None,
             progress=None, models: list[PitchModel] | None = None) -> Validation:
    """Compare the predicted FRS(t) of ``model`` with every detected manoeuvre.

    Parameters
    ----------
    model : PitchModel
        In the units of the log's rotor signals (eRPM, or motor-command units for a model
        identified from motor commands).
    detection : Detection
        The manoeuvres (for a motor-command log, detected on :func:`rotor_state_log`).
    config : ValidationConfig, optional
    progress : callable, optional
        Wraps the loop over manoeuvres (a progress bar).
    models : list of PitchModel, optional
        One model per manoeuvre (leave-one-manoeuvre-out, :mod:`verification.holdout`),
        used instead of ``model`` for its manoeuvre's predictions.

    Returns
    -------
    Validation
        With no manoeuvres, a summary saying so (``n_manoeuvres = 0`` and the reason).
    """
    from reach.simulate import n_steps

    require_pitch_model(model, "validate")
    cfg = config or ValidationConfig()
    ms = detection.manoeuvres
    ranges = rotor_ranges(ms)
    base = {"n_manoeuvres": len(ms), "reason": detection.reason,
            "n_up": sum(m.direction > 0 for m in ms), "n_down": sum(m.direction < 0 for m in ms),
            "rejected": detection.rejected, "gyro_bias_deg_s": detection.bias_deg_s,
            "gyro_bias_note": detection.bias_note,
            "model": model.name, "actuator": model.actuator, "tau_s": model.tau_s,
            "rotor_range_measured": ranges, "config": {
                "windows_s": list(cfg.windows_s), "n_traj": cfg.n_traj, "dt_s": cfg.dt,
                "scheme": cfg.scheme, "seed": cfg.seed, "tol_deg": cfg.tol_deg,
                "tol_deg_s": cfg.tol_deg_s, "sampler": "switch (one switch)"},
            "detection": {k: v for k, v in detection.config.__dict__.items()}}
    if not ms:
        return Validation([], base)
    k = n_steps(cfg.horizon_s, cfg.dt)
    t_sim = np.arange(k + 1) * cfg.dt
    tol = np.radians([cfg.tol_deg, cfg.tol_deg_s])
    results = []
    loop = progress(ms) if progress is not None else ms
    own = dict(zip((m.index for m in ms), models)) if models is not None else {}
    for m in loop:
        mdl = own.get(m.index, model)
        span = t_sim <= min(m.t[-1], cfg.horizon_s) + 1e-12
        theta_m = np.where(span, np.interp(t_sim, m.t, m.theta), np.nan)
        q_m = np.where(span, np.interp(t_sim, m.t, m.q), np.nan)
        compared = span & (t_sim > 0) & (t_sim <= m.t_steady + 1e-9)
        for pred in PREDICTIONS:
            th, q, rng = _predict(mdl, m, pred, ranges[m.name], cfg, k)
            inside = np.zeros(k + 1, bool)
            offset = np.zeros((k + 1, 2))
            depth = np.zeros((k + 1, 2))
            idx = np.flatnonzero(compared)
            if idx.size:
                cov, near, edge = _offsets(th[idx], q[idx],
                                           np.column_stack([theta_m[idx], q_m[idx]]))
                inside[idx] = cov | np.all(np.abs(near) <= tol, axis=1)
                offset[idx] = near
                depth[idx] = np.where(cov[:, None], edge, 0.0)
            results.append(ManoeuvreResult(m, pred, t_sim, th, q, theta_m, q_m, inside, offset,
                                           depth, compared,
                                           _errors(th, q, m, t_sim, theta_m, q_m,
                                                   cfg.windows_s), rng))
    summary = dict(base)
    summary["manoeuvres"] = [m.summary() for m in ms]
    summary["predictions"] = {p: _summarize([r for r in results if r.prediction == p], cfg)
                              for p in PREDICTIONS}
    tables = {p: error_table([r for r in results if r.prediction == p], cfg.windows_s)
              for p in PREDICTIONS}
    return Validation(results, summary, tables)


def validate_log(log: FlightLog, model: PitchModel, detect: DetectConfig | None = None,
                 config: ValidationConfig | None = None, progress=None
                 ) -> tuple[Detection, Validation]:
    """Detect the manoeuvres of ``log`` on ``model``'s axis (on the rotor state of
    :func:`rotor_state_log`) and :func:`validate` ``model`` against them.

    A roll model is validated in the roll view of the log (:func:`sysid.axis_view.axis_view`):
    the full-stick rolls, the roll rate and ``Up``."""
    from sysid.axis_view import axis_view, view_model

    model_axis, model = model.axis, view_model(model)
    detection = detect_manoeuvres(rotor_state_log(axis_view(log, model_axis), model), detect)
    return detection, validate(model, detection, config, progress)


def _mean_sd(x: list[float]) -> tuple[float, float]:
    a = np.asarray([v for v in x if np.isfinite(v)], float)
    if a.size == 0:
        return math.nan, math.nan
    return float(a.mean()), float(a.std(ddof=1)) if a.size > 1 else 0.0


def error_table(results: list[ManoeuvreResult], windows: tuple[float, ...]) -> list[dict]:
    """Rows of the thesis' Tables XVI-XIX: per direction and window, mean and sd over the
    manoeuvres of the angle and rate errors (deg, deg/s and %), with the count of manoeuvres
    compared (up to their steady-state time) and of those saturated up to T."""
    rows = []
    for name, d in (("up", 1), ("down", -1)):
        for T in windows:
            e = [row for r in results if r.manoeuvre.direction == d for row in r.errors
                 if abs(row["T_s"] - T) < 1e-12]
            if not e:
                continue
            row = {"direction": name, "T_s": T, "n": len(e),
                   "n_saturated": sum(x["saturated"] for x in e)}
            for key in ("err_theta_deg", "err_theta_pct", "err_q_deg_s", "err_q_pct"):
                row[f"{key}_mean"], row[f"{key}_sd"] = _mean_sd([x[key] for x in e])
            rows.append(row)
    return rows


def _summarize(results: list[ManoeuvreResult], cfg: ValidationConfig) -> dict:
    comp = np.concatenate([r.compared for r in results])
    ins = np.concatenate([r.inside for r in results])[comp]
    off = np.abs(np.concatenate([r.offset for r in results])[comp])
    sat = np.concatenate([r.compared & (r.t <= r.manoeuvre.t_saturated + 1e-9)
                          & r.inside for r in results])
    dep = np.abs(np.concatenate([r.depth for r in results])[sat])
    errs = [row for r in results for row in r.errors if row["saturated"]]
    return {
        "containment": float(ins.mean()) if ins.size else math.nan,
        "n_states": int(ins.size),
        "max_violation_deg": math.degrees(float(off[:, 0].max())) if off.size else 0.0,
        "max_violation_deg_s": math.degrees(float(off[:, 1].max())) if off.size else 0.0,
        "per_manoeuvre_containment": [float(r.inside[r.compared].mean())
                                      if r.compared.any() else None for r in results],
        "tightness_median_deg": math.degrees(float(np.median(dep[:, 0]))) if dep.size else None,
        "tightness_median_deg_s": math.degrees(float(np.median(dep[:, 1]))) if dep.size
        else None,
        "n_saturated_states": int(dep.shape[0]),
        "max_abs_saturated_error_pct": {
            "theta": max((abs(x["err_theta_pct"]) for x in errs), default=None),
            "q": max((abs(x["err_q_pct"]) for x in errs), default=None)},
        "rotor_range": sorted({tuple(r.range_eRPM) for r in results}),
        "errors": [dict(manoeuvre=r.manoeuvre.index, direction=r.manoeuvre.name, **row)
                   for r in results for row in r.errors],
    }
