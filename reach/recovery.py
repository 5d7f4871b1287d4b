"""Closed-loop recovery: return times of states under a feedback law (science §3).

The law acts on the lumped state ``(theta, q, a)``; the simulated plant is either the per-motor
pitch model (:class:`~sysid.models.PitchModel`, the thesis' plant), the lumped model itself
(:class:`~sysid.models.LumpedModel`, exact flow per step) or the double integrator. A state's
return time is the first time it is inside the safe box ``|theta| < 5 deg, |q| < 1 deg/s``
(angle wrapped to [-180, 180) deg). Every run stops at ``t_max``; states still outside are
reported as not recovered (time NaN), never looped on. Each result states the angle it
returned to (``2 pi k``, :attr:`Recovery.target_k`), since a wrapped box test accepts any turn.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ocp.feedback import wrap_angle
from ocp.lumped import model_flow
from ocp.target import SAFE_BOX
from reach.plant import DEFAULT_SCHEME
from reach.simulate import BYTES_PER_TRAJECTORY, DEFAULT_DT, STEP_OVERHEAD, Plant
from sysid.aliases import renamed_keywords
from sysid.errors import InputError
from sysid.models import DoubleIntegrator, LumpedModel, PitchModel
from sysid.units import warn_if_not_si

__all__ = ["DEFAULT_T_MAX", "Recovery", "in_box", "min_time_work", "plant_name", "recovery_work",
           "return_times"]

Law = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
#: closed-loop time limit [s] by default
DEFAULT_T_MAX = 2.0
#: cost of one exact min-time solve per state, in state updates (measured: about 10 us per
#: state for :func:`ocp.lumped.min_time` against about 90 ns per state update); each further
#: target angle costs about one state update per state (a lower bound prunes most solves)
MIN_TIME_COST = 120
#: bytes per state of an exact min-time solve with its temporaries (measured peak: 1.6 kB)
MIN_TIME_BYTES = 2000


@dataclass(frozen=True)
class Recovery:
    """Return times of ``n`` states.

    Attributes
    ----------
    time : (n,) return time [s]; NaN where not recovered by ``t_max``
    plant : description of the simulated plant
    law : law name
    dt, t_max : step and time limit [s]
    target_k : (n,) the angle returned to is ``2 pi k`` [rad] (0 without wrapping; NaN where
        not recovered)
    """

    time: np.ndarray
    plant: str
    law: str
    dt: float
    t_max: float
    target_k: np.ndarray | None = None

    @property
    def recovered(self) -> np.ndarray:
        """Mask (n,) of the states that reached the box within ``t_max``."""
        return np.isfinite(self.time)

    @property
    def n_unrecovered(self) -> int:
        """Number of states not in the box by ``t_max``."""
        return int(np.sum(~self.recovered))

    def targets_deg(self) -> dict[str, int]:
        """How many states returned to each target angle, keyed by the angle [deg]."""
        if self.target_k is None:
            return {}
        k = self.target_k[np.isfinite(self.target_k)].astype(int)
        values, counts = np.unique(k, return_counts=True)
        return {f"{360 * int(v)}": int(c) for v, c in zip(values, counts)}

    def stats(self) -> dict:
        """min, median, p95, max [s] over recovered states (None if none recovered)."""
        t = self.time[self.recovered]
        if t.size == 0:
            return {"min": None, "median": None, "p95": None, "max": None}
        return {"min": float(t.min()), "median": float(np.median(t)),
                "p95": float(np.percentile(t, 95)), "max": float(t.max())}


def in_box(theta: np.ndarray, q: np.ndarray, box: tuple[float, float] = SAFE_BOX,
           wraps: int | None = None, k0: np.ndarray | float = 0.0) -> np.ndarray:
    """Inside the box ``|theta - 2 pi k| < box[0], |q| < box[1]`` around a target ``2 pi k``.

    ``theta`` [rad], ``q`` [rad/s], ``box`` half-widths [rad, rad/s] (default the safe box
    :data:`ocp.target.SAFE_BOX`). The targets are every ``2 pi k`` for ``wraps=None``, else
    those with ``|k - k0| <= wraps`` (``k0`` per state, as the solvers' nearest multiple).
    """
    if wraps is None:
        th = wrap_angle(theta)
    else:
        k = np.clip(np.round(np.asarray(theta) / (2 * np.pi)), k0 - wraps, k0 + wraps)
        th = np.asarray(theta) - 2 * np.pi * k
    return (np.abs(th) < box[0]) & (np.abs(q) < box[1])


def _check_plant(plant) -> None:
    if not isinstance(plant, (PitchModel, LumpedModel, DoubleIntegrator)):
        raise TypeError(f"expected a PitchModel, LumpedModel or DoubleIntegrator as the plant, "
                        f"got {type(plant).__name__}")


def plant_name(model: PitchModel | LumpedModel | DoubleIntegrator) -> str:
    """One-line description of a simulated plant (for results)."""
    _check_plant(model)
    if isinstance(model, PitchModel):
        lag = "no actuator dynamics" if model.tau_s is None else \
            f"per-motor lags {model.actuator} tau_s={list(model.tau_s)}"
        return f"{model.axis} model {model.name} ({lag})"
    if isinstance(model, LumpedModel):
        return f"lumped lag model {model.name} (tau={model.tau:.4g} s, exact flow)"
    return f"double integrator [{model.u_lo:g}, {model.u_hi:g}]"


def _check_time(dt: float, t_max: float) -> float:
    """Closed-loop steps ``ceil(t_max / dt)`` as a float (InputError for bad values)."""
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"dt = {dt!r} is invalid: must be a finite number > 0 s")
    if not (math.isfinite(t_max) and t_max > 0):
        raise InputError(f"t_max = {t_max!r} is invalid: must be a finite number > 0 s")
    ratio = t_max / dt
    return float(math.ceil(ratio - 1e-9)) if math.isfinite(ratio) else math.inf


def min_time_work(n: float, wraps: int) -> float:
    """Elementary steps of one :func:`ocp.lumped.min_time` call on ``n`` states with
    ``wraps`` angle wraps (see :data:`MIN_TIME_COST`)."""
    return float(n) * MIN_TIME_COST + 2.0 * float(wraps) * (float(n) + STEP_OVERHEAD)


def recovery_work(n: int, dt: float, t_max: float, law: Law | None = None,
                  plant: PitchModel | LumpedModel | DoubleIntegrator | None = None
                  ) -> tuple[float, float]:
    """Size of a :func:`return_times` run at worst (no state returns before ``t_max``).

    Parameters
    ----------
    n : int
        States.
    dt, t_max : float
        Step and time limit [s].
    law : callable, optional
        The law; a planning law (``plan``, ``replan``, ``wraps``: :class:`ocp.feedback.ExactLaw`)
        adds one exact solve per state and re-plan, and a pass over the states for each of the
        ``2 wraps`` further target angles.
    plant : model, optional
        The plant (a pitch-model plant keeps 4 rotor speeds per state).

    Returns
    -------
    memory_bytes, steps : float
        Peak memory and elementary steps (state updates; a min-time solve counts
        :data:`MIN_TIME_COST`), as floats so that huge sizes do not overflow.
    """
    k = _check_time(dt, t_max)
    n = float(n)
    mem = n * BYTES_PER_TRAJECTORY
    steps = k * (n + STEP_OVERHEAD)
    if law is not None and hasattr(law, "plan"):
        mem += n * MIN_TIME_BYTES
        if math.isfinite(k):                    # (else steps is already inf)
            plans = math.ceil(k / max(1.0, round(getattr(law, "replan", dt) / dt)))
            steps += plans * min_time_work(n, getattr(law, "wraps", 0))
    return mem, steps


@renamed_keywords(wrap="wraps")
def return_times(plant: PitchModel | LumpedModel | DoubleIntegrator, law: Law,
                 theta0: np.ndarray, q0: np.ndarray, *, a0: np.ndarray | float = 0.0,
                 w0: np.ndarray | None = None, dt: float = DEFAULT_DT,
                 t_max: float = DEFAULT_T_MAX,
                 scheme: str = DEFAULT_SCHEME, box: tuple[float, float] = SAFE_BOX,
                 wraps: int | bool | None = None, law_name: str | None = None,
                 progress: Callable = lambda it: it) -> Recovery:
    """Simulate the closed loop until each state is in the safe box (or ``t_max``).

    Parameters
    ----------
    plant : PitchModel, LumpedModel or DoubleIntegrator
        The simulated plant, used as given (TypeError for any other type): a PitchModel is
        simulated per motor, a LumpedModel or DoubleIntegrator with its exact flow.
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
    scheme : {"exact", "euler"}, default "exact" (:data:`reach.plant.DEFAULT_SCHEME`)
        Integration of the pitch-model plant.
    box : (float, float)
        Target box half-widths (angle [rad], rate [rad/s]); default the safe box
        :data:`ocp.target.SAFE_BOX`.
    wraps : int or None
        The box around every ``2 pi k`` ends a recovery (None), or around those within ``wraps``
        of the one nearest the start (0: a plain plane). ``wrap=`` (True/False) is deprecated.
    progress : callable
        Wraps the step iterator (a progress bar).

    Returns
    -------
    Recovery
        With the angle each state returned to (``target_k``).
    """
    _check_plant(plant)
    steps = _check_time(dt, t_max)
    if not math.isfinite(steps):
        raise InputError(f"t_max / dt = {t_max!r} / {dt!r} s overflows: too many steps")
    steps = int(steps)
    if isinstance(wraps, bool):                       # the deprecated wrap= flag
        wraps = None if wraps else 0
    warn_if_not_si("return_times", theta=theta0, q=q0, a=a0)
    theta, q, a, w = _initial_states(plant, theta0, q0, a0, w0)
    k0 = np.round(theta / (2 * np.pi))
    time = np.full(theta.size, np.nan)
    target_k = np.full(theta.size, np.nan)
    stepper = Plant(plant, dt, scheme) if isinstance(plant, PitchModel) else None
    schedule = _Schedule(law, dt)
    active = np.arange(theta.size)
    for k in progress(range(steps + 1)):
        done = in_box(theta, q, box, wraps, k0)
        time[active[done]] = k * dt
        target_k[active[done]] = np.round(theta[done] / (2 * np.pi))
        keep = ~done
        active, theta, q, k0 = active[keep], theta[keep], q[keep], k0[keep]
        schedule.keep(keep)
        if stepper is not None:
            w = w[keep]
            acc = stepper.accel(w)
        else:
            a = a[keep]
            acc = a
        if active.size == 0 or k == steps:
            break
        u = schedule.command(k, theta, q, acc)
        if stepper is not None:
            theta, q, w = stepper.step(theta, q, w, stepper.commands(np.sign(u)))
        else:
            theta, q, a = model_flow(plant, theta, q, a, u, dt)
    return Recovery(time, plant_name(plant), law_name or getattr(law, "name", "law"), dt,
                    t_max, target_k)


def _initial_states(plant, theta0, q0, a0, w0) -> tuple[np.ndarray, ...]:
    """``theta, q, a`` (n,) and the rotor speeds (n, 4) (None without rotors) of ``n``
    states; InputError for shapes that do not fit or values that are not finite."""
    theta = np.array(theta0, dtype=float, ndmin=1).ravel()
    n = theta.size
    w = None
    try:
        q = np.broadcast_to(np.asarray(q0, float), theta.shape).copy()
        a = np.broadcast_to(np.asarray(a0, float), (n,)).copy()
        if isinstance(plant, PitchModel):
            w = np.broadcast_to(plant.hover if w0 is None else np.asarray(w0, float),
                                (n, 4)).copy()
    except ValueError:
        raise InputError(f"initial states of shapes theta0 {np.shape(theta0)}, q0 "
                         f"{np.shape(q0)}, a0 {np.shape(a0)}, w0 {np.shape(w0)} do not fit "
                         f"{n} states: need (n,) or scalars, and (4,) or (n, 4) rotor speeds"
                         ) from None
    if not (np.all(np.isfinite(theta)) and np.all(np.isfinite(q)) and np.all(np.isfinite(a))):
        raise InputError("initial states must be finite (theta, q, a)")
    return theta, q, a, w


class _Schedule:
    """The commands of a law over the steps: called every step, or (a law with ``plan``) a
    plan re-made every ``replan`` seconds and followed in between."""

    def __init__(self, law: Law, dt: float):
        self.law, self.dt = law, dt
        self.planner = hasattr(law, "plan")
        self.replan = max(1, int(round(getattr(law, "replan", dt) / dt)))
        self.plan_u = self.plan_end = None
        self.t_plan = 0.0

    def keep(self, keep: np.ndarray) -> None:
        """Drop the states that recovered (``keep`` False) from the current plan."""
        if self.plan_u is not None:
            self.plan_u, self.plan_end = self.plan_u[keep], self.plan_end[keep]

    def command(self, k: int, theta, q, acc) -> np.ndarray:
        """The command of step ``k`` [rad/s^2] for the states still recovering."""
        if not self.planner:
            return self.law(theta, q, acc)
        if k % self.replan == 0:
            self.plan_u, self.plan_end = self.law.plan(theta, q, acc)
            self.t_plan = k * self.dt
        return self.law.command(self.plan_u, self.plan_end,
                                np.full(theta.size, (k + 1) * self.dt - self.t_plan))
