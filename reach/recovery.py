"""Closed-loop recovery: return times of states under a feedback law (SPEC §3).

The law acts on the lumped state ``(theta, q, a)``; the simulated plant is either the per-motor
pitch model (:class:`~sysid.models.PitchModel`, the thesis' plant), the lumped model itself
(:class:`~sysid.models.LumpedModel`, exact flow per step) or the double integrator. A state's
return time is the first time it is inside the safe box ``|theta| < 5 deg, |q| < 1 deg/s``
(angle wrapped to [-180, 180) deg). Every run stops at ``t_max``; states still outside are
reported as not recovered (time NaN), never looped on.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ocp.feedback import wrap_angle
from ocp.lumped import model_flow
from reach.simulate import Plant
from sysid.models import DoubleIntegrator, LumpedModel, PitchModel

SAFE_THETA = np.radians(5.0)
SAFE_Q = np.radians(1.0)

Law = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


@dataclass(frozen=True)
class Recovery:
    """Return times of ``n`` states.

    Attributes
    ----------
    time : (n,) return time [s]; NaN where not recovered by ``t_max``
    plant : description of the simulated plant
    law : law name
    dt, t_max : step and time limit [s]
    """

    time: np.ndarray
    plant: str
    law: str
    dt: float
    t_max: float

    @property
    def recovered(self) -> np.ndarray:
        return np.isfinite(self.time)

    @property
    def n_unrecovered(self) -> int:
        return int(np.sum(~self.recovered))

    def stats(self) -> dict:
        """min, median, p95, max [s] over recovered states (None if none recovered)."""
        t = self.time[self.recovered]
        if t.size == 0:
            return {"min": None, "median": None, "p95": None, "max": None}
        return {"min": float(t.min()), "median": float(np.median(t)),
                "p95": float(np.percentile(t, 95)), "max": float(t.max())}


def in_box(theta: np.ndarray, q: np.ndarray, box: tuple[float, float] = (SAFE_THETA, SAFE_Q),
           wrap: bool = True) -> np.ndarray:
    """Inside the box ``|theta| < box[0], |q| < box[1]`` (angle wrapped unless ``wrap=False``)."""
    th = wrap_angle(theta) if wrap else np.asarray(theta)
    return (np.abs(th) < box[0]) & (np.abs(q) < box[1])


def plant_name(model: PitchModel | LumpedModel | DoubleIntegrator) -> str:
    if isinstance(model, PitchModel):
        lag = "no actuator dynamics" if model.tau_s is None else \
            f"per-motor lags {model.actuator} tau_s={list(model.tau_s)}"
        return f"pitch model {model.name} ({lag})"
    if isinstance(model, LumpedModel):
        return f"lumped lag model {model.name} (tau={model.tau:.4g} s, exact flow)"
    return f"double integrator [{model.u_lo:g}, {model.u_hi:g}]"


def return_times(plant: PitchModel | LumpedModel | DoubleIntegrator, law: Law,
                 theta0: np.ndarray, q0: np.ndarray, *, a0: np.ndarray | float = 0.0,
                 w0: np.ndarray | None = None, dt: float = 0.001, t_max: float = 2.0,
                 scheme: str = "euler", box: tuple[float, float] = (SAFE_THETA, SAFE_Q),
                 wrap: bool = True, law_name: str | None = None,
                 progress: Callable = lambda it: it) -> Recovery:
    """Simulate the closed loop until each state is in the safe box (or ``t_max``).

    Parameters
    ----------
    plant : PitchModel, LumpedModel or DoubleIntegrator
    law : callable ``(theta, q, a) -> u``
        Commanded acceleration in {u_lo, 0, u_hi} [rad/s^2] (0 = hover trim). A law with
        ``plan``/``command`` methods and a ``replan`` period [s] (:class:`ocp.feedback.ExactLaw`)
        is re-planned every ``replan`` and its schedule followed in between.
    theta0, q0 : arrays (n,)
        Initial angle [rad] and rate [rad/s].
    a0 : float or array (n,)
        Initial acceleration [rad/s^2] (lumped plant).
    w0 : array (n, 4), optional
        Initial rotor speeds [eRPM] (pitch-model plant; default hover trim).
    dt, t_max : float
        Step and time limit [s].
    scheme : {"euler", "exact"}
        Integration of the pitch-model plant.
    box : (float, float)
        Target box half-widths (angle [rad], rate [rad/s]); default the safe box.
    wrap : bool
        Wrap the angle before the box test (False for a double integrator on a plain plane).
    progress : callable
        Wraps the step iterator (a progress bar).

    Returns
    -------
    Recovery
    """
    if not (np.isfinite(t_max) and t_max > 0):
        raise ValueError(f"t_max = {t_max!r} is invalid: must be > 0 s")
    theta = np.array(theta0, dtype=float, ndmin=1)
    q = np.broadcast_to(np.asarray(q0, float), theta.shape).copy()
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(q))):
        raise ValueError("initial states must be finite (theta, q)")
    n = theta.size
    time = np.full(n, np.nan)
    if isinstance(plant, PitchModel):
        stepper = Plant(plant, dt, scheme)
        w = np.broadcast_to(plant.hover if w0 is None else np.asarray(w0, float), (n, 4)).copy()
        accel = stepper.accel
    else:
        a = np.broadcast_to(np.asarray(a0, float), (n,)).copy()
    active = np.arange(n)
    steps = int(np.ceil(t_max / dt - 1e-9))
    planner = hasattr(law, "plan")
    replan = max(1, int(round(getattr(law, "replan", dt) / dt)))
    plan_u = plan_end = None
    t_plan = 0.0
    for k in progress(range(steps + 1)):
        done = in_box(theta, q, box, wrap)
        time[active[done]] = k * dt
        keep = ~done
        active, theta, q = active[keep], theta[keep], q[keep]
        if plan_u is not None:
            plan_u, plan_end = plan_u[keep], plan_end[keep]
        if isinstance(plant, PitchModel):
            w = w[keep]
            acc = accel(w)
        else:
            a = a[keep]
            acc = a
        if active.size == 0 or k == steps:
            break
        if planner:
            if k % replan == 0:
                plan_u, plan_end = law.plan(theta, q, acc)
                t_plan = k * dt
            u = law.command(plan_u, plan_end, np.full(active.size, (k + 1) * dt - t_plan))
        else:
            u = law(theta, q, acc)
        if isinstance(plant, PitchModel):
            theta, q, w = stepper.step(theta, q, w, stepper.commands(np.sign(u)))
        else:
            theta, q, a = model_flow(plant, theta, q, a, u, dt)
    return Recovery(time, plant_name(plant), law_name or getattr(law, "name", "law"), dt,
                    t_max)
