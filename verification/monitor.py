"""Monitoring a flight against its safe flight envelope (SPEC §12): at every sample, the
minimum return time and whether the state lies in SFE(T_F, T_B).

* **Attitude.** A logged attitude is used when the log has one. Otherwise the angle is the
  bias-corrected gyro integrated from the log's start, reset to level at the stated level
  moments: the log's start (the drone on the ground) and the start of every full-stick
  manoeuvre (the validation's assumption, :mod:`sysid.manoeuvres`). The integrated angle's
  disagreement with level just before each reset (modulo a turn) is its drift, reported.
* **State.** ``(theta, q)`` and the angular acceleration ``a`` of the model's moment at the
  estimated rotor state (the model's lags on the logged commands,
  :func:`verification.validation.rotor_state_log`).
* **t*(x)**: the exact minimum time of the model's lumped model (:func:`ocp.lumped.min_time`,
  wraps as elsewhere). ``margin = T_B - t*`` [s].
* **In the SFE**: inside the FRS(T_F) hull from hover (:func:`reach.envelope.safe_envelope`;
  the angle taken modulo a turn, as a full flip is level again) and ``t*(x) <= T_B`` with the
  state's own ``a``.
* **Excursions**: the runs of samples outside the SFE, with their duration and largest ``t*``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ocp.lumped import min_time
from ocp.target import DEFAULT_WRAPS
from sysid.errors import InputError
from sysid.flight_log import FlightLog
from sysid.models import PitchModel

__all__ = ["Monitor", "MonitorConfig", "attitude", "frs_hull", "in_hull",
           "monitor_log"]


@dataclass(frozen=True)
class MonitorConfig:
    """Windows [s] and sizes of a monitor run."""

    T_forward: float = 0.1
    T_back: float = 0.3
    n_traj: int = 1000
    wraps: int = DEFAULT_WRAPS

    def __post_init__(self) -> None:
        for name in ("T_forward", "T_back"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{name} = {v!r} is invalid: must be a finite number > 0 s")


@dataclass(frozen=True)
class Monitor:
    """A monitored flight: per-sample arrays (N,) and the summary.

    Attributes
    ----------
    t : [s]; theta : [rad]; q : [rad/s]; a : [rad/s^2]; t_star : [s]; in_sfe : bool
    resets : log times of the attitude resets [s]; manoeuvres : their start times [s]
    summary : JSON-ready numbers (module docstring)
    """

    t: np.ndarray
    theta: np.ndarray
    q: np.ndarray
    a: np.ndarray
    t_star: np.ndarray
    in_sfe: np.ndarray
    resets: np.ndarray
    manoeuvres: np.ndarray
    summary: dict


def attitude(log: FlightLog, resets: np.ndarray, bias: float
             ) -> tuple[np.ndarray, str, np.ndarray]:
    """The angle of every sample [rad], its source, and the drift at each reset [rad]
    (module docstring); ``resets`` are log times [s], ``bias`` the gyro bias [rad/s]."""
    from scipy.integrate import cumulative_trapezoid

    if log.theta is not None:
        return log.theta.astype(float), "logged attitude", np.zeros(0)
    raw = cumulative_trapezoid(log.q - bias, log.t, initial=0.0)
    idx = np.unique(np.searchsorted(log.t, np.concatenate([[log.t[0]], resets])))
    theta, drift = np.empty_like(raw), []
    for i, j in zip(idx, np.append(idx[1:], log.n), strict=True):
        if i > 0:                            # the angle the last segment ended at: level?
            drift.append((theta[i - 1] + math.pi) % (2 * math.pi) - math.pi)
        theta[i:j] = raw[i:j] - raw[i]
    return theta, ("integrated gyro, reset to level at the log's start and at each "
                   "manoeuvre's start"), np.asarray(drift)


def _excursions(t: np.ndarray, outside: np.ndarray, t_star: np.ndarray) -> list[dict]:
    edges = np.flatnonzero(np.diff(np.concatenate([[0], outside.astype(int), [0]])))
    return [{"start_s": float(t[a]), "end_s": float(t[b - 1]),
             "duration_s": float(t[b - 1] - t[a]) + float(np.median(np.diff(t))),
             "max_t_star_s": float(np.max(t_star[a:b]))}
            for a, b in zip(edges[::2], edges[1::2], strict=True)]


def frs_hull(model: PitchModel, T_forward: float, T_back: float, n_traj: int):
    """The FRS(T_forward) hull from hover of ``model``'s SFE (a shapely polygon in rad,
    rad/s; :func:`reach.envelope.safe_envelope`)."""
    from reach.envelope import safe_envelope

    return safe_envelope(model, T_forward, T_back, n_traj=n_traj, nodes=41).frs


def in_hull(hull, theta: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Whether each state (n,) [rad, rad/s] lies in ``hull``; the angle is taken modulo a
    turn, as a full flip is level again."""
    import shapely

    wrapped = (theta + math.pi) % (2 * math.pi) - math.pi
    return shapely.covers(hull, shapely.points(wrapped, q))


def monitor_log(log: FlightLog, model: PitchModel, config: MonitorConfig | None = None
                ) -> Monitor:
    """Monitor ``log`` against ``model``'s SFE (module docstring); a roll model monitors the
    roll axis (:mod:`sysid.axis_view`)."""
    from sysid.axis_view import axis_view, view_model
    from sysid.manoeuvres import detect_manoeuvres
    from verification.validation import rotor_state_log

    cfg = config or MonitorConfig()
    vm = view_model(model)
    rotor = rotor_state_log(axis_view(log, model.axis), vm)
    det = detect_manoeuvres(rotor)
    starts = np.array([m.t_start for m in det.manoeuvres])
    bias = math.radians(det.bias_deg_s)
    theta, source, drift = attitude(rotor, starts, bias)
    q = rotor.q - bias
    a = np.asarray(vm.moment(rotor.w), float) / vm.inertia
    t_star = min_time(vm.lumped(), theta, q, a, wraps=cfg.wraps).time
    in_frs = in_hull(frs_hull(vm, cfg.T_forward, cfg.T_back, cfg.n_traj), theta, q)
    in_sfe = in_frs & (t_star <= cfg.T_back)
    exc = _excursions(rotor.t, ~in_sfe, t_star)
    dt = float(np.median(np.diff(rotor.t)))
    summary = {
        "axis": model.axis, "T_forward_s": cfg.T_forward, "T_back_s": cfg.T_back,
        "duration_s": log.duration_s, "n_samples": log.n, "attitude": source,
        "drift_deg": {"n": int(drift.size),
                      "median": float(np.degrees(np.median(np.abs(drift)))) if drift.size
                      else None,
                      "max": float(np.degrees(np.max(np.abs(drift)))) if drift.size else None},
        "time_outside_s": float(np.sum(~in_sfe) * dt),
        "fraction_outside": float(np.mean(~in_sfe)),
        "outside_brs_s": float(np.sum(t_star > cfg.T_back) * dt),
        "outside_frs_s": float(np.sum(~in_frs) * dt),
        "max_t_star_s": float(np.max(t_star[np.isfinite(t_star)])),
        "longest_excursion_s": max((e["duration_s"] for e in exc), default=0.0),
        "n_excursions": len(exc), "excursions": exc, "n_manoeuvres": int(starts.size),
        "wraps": cfg.wraps,
    }
    return Monitor(rotor.t, theta, q, a, t_star, in_sfe, starts, starts, summary)
