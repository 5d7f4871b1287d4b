"""The replay's inputs and its closed loop (:mod:`verification.replay`): the pilot's stick
through the rate curve, the rate PID, the airmode mixer and the plant, with and without the
safety filter. Units: rad, rad/s, rad/s^2, s; motor commands in the model's rotor units."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from reach.synth_config import ManoeuvreConfig
from sysid.errors import InputError, LogError
from sysid.flight_log import FlightLog
from sysid.models import LumpedModel, PitchModel
from sysid.rate_settings import SETPOINT_LIMIT_DEG_S, RateCurve, RatePid, rate_curve, rate_pid

__all__ = ["Scenario", "Setup", "RUNS", "inputs", "fly"]

#: the replayed runs, in the order of the plant's trajectories
RUNS = ("unprotected", "protected")
_SP_LIMIT = math.radians(SETPOINT_LIMIT_DEG_S)


@dataclass(frozen=True)
class Scenario:
    """One replayed drone: ``name``, its degraded rotor (None: nominal), the lumped model
    after the fault's onset, each motor's maximum after it (4,) and the onset's step index
    (K when there is no fault)."""

    name: str
    degrade: object
    lumped_fault: LumpedModel
    hi_fault: np.ndarray
    k_fault: int


@dataclass(frozen=True)
class Setup:
    """A replay's inputs: uniform times (K + 1,) [s] from the replay's start, the step ``dt``
    [s], the stick and the collective (K,), the controller, the axis's pitch-signed model and
    its lumped model, the scenarios, and the log's time of ``t[0]``."""

    t: np.ndarray
    dt: float
    stick: np.ndarray
    collective: np.ndarray
    curve: RateCurve
    pid: RatePid
    model: PitchModel
    lumped: LumpedModel
    scenarios: tuple[Scenario, ...]
    t0_log: float
    collective_source: str


def _window(log: FlightLog, start: float | None, end: float | None) -> tuple[int, int]:
    t = log.t - log.t[0]
    i = 0 if start is None else int(np.searchsorted(t, start))
    j = log.n if end is None else int(np.searchsorted(t, end, side="right"))
    if j - i < 10:
        raise InputError(f"the replay window [{start}, {end}] s holds {max(j - i, 0)} samples "
                         f"of a {t[-1]:.1f} s log: need at least 10")
    return i, j


def _collective(log: FlightLog, model: PitchModel, sl: slice) -> tuple[np.ndarray, str]:
    """The logged mean motor command at its place within the model's rotor range."""
    lo, hi = model.rotor_min_eRPM, model.rotor_max_eRPM
    out = log.meta.get("motor_output")
    motors = log.cmd if log.cmd is not None else (log.w if log.input == "motor" else None)
    if motors is None or not out:
        return (np.full(sl.stop - sl.start, float(model.hover.mean())),
                "the model's hover (the log has no motor commands with their range)")
    frac = (motors[sl].mean(axis=1) - out[0]) / (out[1] - out[0])
    return lo + np.clip(frac, 0.0, 1.0) * (hi - lo), ("the logged mean motor command, at its "
                                                      "place within the motor range")


def inputs(log: FlightLog, model: PitchModel, cfg, degrades: tuple = (None,)) -> Setup:
    """The :class:`Setup` of replaying ``log`` on ``model`` (its axis) under ``cfg``, one
    scenario per entry of ``degrades`` (a :class:`verification.replay_config.Degrade` or None)."""
    from sysid.axis_view import axis_view, view_model
    from verification.replay_config import degraded_lumped

    curve = rate_curve(log, model.axis)
    pid = rate_pid(log, model.rotor_max_eRPM - model.rotor_min_eRPM, model.axis,
                   _fallback_gains())
    view = axis_view(log, model.axis)
    if view.stick is None:
        raise LogError(f"{log.source}: the log has no {model.axis} stick to replay")
    vm = view_model(model)
    i, j = _window(view, cfg.start_s, cfg.end_s)
    n = j - i
    dt = float(np.median(np.diff(view.t[i:j])))
    t = dt * np.arange(n + 1)
    t_log = view.t[i:j] - view.t[i]
    stick = np.interp(t[:-1], t_log, view.stick[i:j])
    coll, source = _collective(view, vm, slice(i, j))
    coll = np.interp(t[:-1], t_log, coll)
    scen = tuple(_scenario(vm, d, model.axis, dt, n) for d in degrades)
    return Setup(t, dt, stick, coll, curve, pid, vm, degraded_lumped(vm, None), scen,
                 float(view.t[i] - view.t[0]), source)


def _scenario(vm: PitchModel, deg, axis: str, dt: float, n: int) -> Scenario:
    from verification.replay_config import degraded_lumped, rotor_max

    shown = deg
    if deg is not None and axis == "roll":                # the view swaps motors 2 and 3
        deg = type(deg)({2: 3, 3: 2}.get(deg.motor, deg.motor), deg.fraction, deg.t_s)
    k = n if deg is None else int(math.ceil(deg.t_s / dt))
    if deg is not None and k >= n:
        raise InputError(f"--degrade at {deg.t_s:g} s lies beyond the replay's {n * dt:.3g} s: "
                         "the fault would never act")
    return Scenario("nominal" if deg is None else "degraded", shown, degraded_lumped(vm, deg),
                    rotor_max(vm, deg), k)


def _fallback_gains() -> tuple[float, float, float]:
    c = ManoeuvreConfig()
    return c.kp, c.ki, c.kd


def _mix(c: float, du: float, signs: np.ndarray, lo: float, hi: np.ndarray,
         hi_nominal: float) -> np.ndarray:
    """Airmode mixer: shift the collective so that ``c +- du / 4`` fits the nominal range,
    then clip each motor to its own limits (4,)."""
    d = abs(du) / 4.0
    c = min(max(c, lo + d), hi_nominal - d)
    return np.clip(c + (du / 4.0) * signs, lo, hi)


def _setpoint_of(u: float, lm: LumpedModel) -> float:
    """The rate setpoint that makes the rate loop fly the filter's command ``u``."""
    return _SP_LIMIT if u >= lm.u_hi else (-_SP_LIMIT if u <= lm.u_lo else 0.0)


def fly(s: Setup, cfg, progress=None) -> dict:
    """Fly every scenario's two runs (:data:`RUNS`) in one plant; per scenario and run the
    arrays of :class:`verification.replay.Replay`."""
    from reach.plant import Plant
    from reach.protection import ProtectionFilter

    m, k_all, n_s = s.model, s.stick.size, len(s.scenarios)
    plant = Plant(m, s.dt, "exact")
    filters = [[ProtectionFilter(lm, cfg.filter_T_back, s.dt, cfg.wraps,
                                 cfg.hand_back * cfg.T_back)
                for lm in (s.lumped, sc.lumped_fault)] for sc in s.scenarios]
    hi_nom = np.full(4, float(m.rotor_max_eRPM))
    lo, signs, inertia = float(m.rotor_min_eRPM), m.signs, m.inertia
    n = 2 * n_s
    th, q, w = np.zeros(n), np.zeros(n), np.tile(m.hover, (n, 1))
    integ, q_prev, rec = np.zeros(n), np.zeros(n), [False] * n_s
    hist = {k: np.empty((k_all + 1, n)) for k in ("theta", "q")}
    hist["w"] = np.empty((k_all + 1, n, 4))
    hist.update(sp=np.empty((k_all, n)), intervened=np.zeros((k_all, n), bool))
    sp_pilot = s.curve.setpoint(s.stick)
    cmd = np.empty((n, 4))
    for i in (range(k_all) if progress is None else progress(range(k_all))):
        hist["theta"][i], hist["q"][i], hist["w"][i] = th, q, w
        for j in range(n):
            sc, qj = j // 2, float(q[j])
            fault = i >= s.scenarios[sc].k_fault
            hi = s.scenarios[sc].hi_fault if fault else hi_nom
            sp = sp_pilot[i]
            du = s.pid.output(sp - qj, integ[j], qj - q_prev[j], s.dt)
            cmd[j] = _mix(s.collective[i], du, signs, lo, hi, hi_nom[0])
            if j % 2:                                   # the protected run
                f = filters[sc][int(fault)]
                a, u_p = m.moment(np.stack([w[j], cmd[j]])) / inertia
                u, hit, rec[sc] = f.decide_state(th[j], qj, a, u_p, rec[sc])
                if hit:
                    sp = _setpoint_of(u, f.model)
                    du = s.pid.output(sp - qj, integ[j], qj - q_prev[j], s.dt)
                    cmd[j] = _mix(s.collective[i], du, signs, lo, hi, hi_nom[0])
                hist["intervened"][i, j] = hit
            hist["sp"][i, j] = sp
            # anti-windup: while saturated, integrate only what unwinds the output
            if abs(du) < s.pid.limit or (sp - qj) * du < 0:
                integ[j] += (sp - qj) * s.dt
            q_prev[j] = qj
        th, q, w = plant.step(th, q, w, cmd)
    hist["theta"][-1], hist["q"][-1], hist["w"][-1] = th, q, w
    a_all = m.moment(hist.pop("w")) / inertia
    return {sc.name: {r: {"theta": hist["theta"][:, j], "q": hist["q"][:, j],
                          "a": a_all[:, j], "sp_pilot": sp_pilot, "sp": hist["sp"][:, j],
                          "intervened": hist["intervened"][:, j]}
                      for r, j in zip(RUNS, (2 * k, 2 * k + 1))}
            for k, sc in enumerate(s.scenarios)}
