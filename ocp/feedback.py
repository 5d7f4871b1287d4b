"""Recovery feedback laws on the lumped model: the thesis' heuristic and the exact law.

A law maps lumped states ``(theta, q, a)`` (n,) [rad, rad/s, rad/s^2] to a commanded
acceleration ``u`` (n,) in ``{u_lo, 0, u_hi}``; 0 means "command hover trim".

Where each law is optimal
-------------------------
* :class:`ThesisLaw` without lag (double integrator): the classic switching-curve law, which is
  time-optimal in continuous time; sampled at ``dt`` with a margin it loses O(dt) per switch.
* :class:`ThesisLaw` with lag (science §3.2): bang toward the thesis surface, then trim and coast.
  The surface is the set from which *one bang arc followed by coasting* ends at rest; coasting
  (``u = 0``) wastes authority, so the law is **not** time-optimal, and near the surface it
  chatters (sliding mode) because coasting drifts off the surface.
* :class:`ExactLaw`: re-solves the exact two-switch problem (:func:`ocp.lumped.min_time`) at
  every call and applies the first arc. It is time-optimal for the lumped model; on the
  per-motor plant (four different lags, piecewise moment) it is the optimal law of the
  lumped approximation, re-planned at every step.

The thesis surface in closed form. With ``y = theta + tau q`` and ``p = q + tau a`` the
lumped model is ``y' = p, p' = u``: after one bang arc ``u`` of length ``t_s`` that ends with
``p = y = 0``, coasting keeps ``p = 0, y = 0`` while ``a`` decays (science §3.2's phase-2 conditions
``q_s + tau a_s = 0``, ``theta_s - tau^2 a_s = 0``). So the surface is the double-integrator
switching curve in ``(y, p)``: ``y = Gamma(p)``.
"""

from __future__ import annotations

import numpy as np

from ocp.lumped import min_time
from ocp.solution import wrap_angle
from ocp.target import DEFAULT_WRAPS
from sysid import checks
from sysid.aliases import renamed_keywords
from sysid.errors import InputError
from sysid.models import DoubleIntegrator, LumpedModel, PitchModel, as_lumped

__all__ = ["ExactLaw", "LAWS", "ThesisLaw", "make_law", "thesis_surface_points",
           "thesis_surface_q", "wrap_angle"]

#: a model as the laws take it: converted with :func:`sysid.models.as_lumped`
Model = LumpedModel | DoubleIntegrator | PitchModel


def _tau(model: LumpedModel | DoubleIntegrator) -> float:
    return model.tau if isinstance(model, LumpedModel) else 0.0


def thesis_surface_q(model: Model, theta: np.ndarray,
                     a: np.ndarray | float = 0.0) -> np.ndarray:
    """Rate ``q`` [rad/s] on the thesis surface at angle ``theta`` [rad] and ``a`` [rad/s^2].

    Solves ``Gamma(p) - tau p = theta - tau^2 a`` for ``p = q + tau a`` (one root: the left
    side is strictly decreasing); ``tau = 0`` gives the double-integrator curve. A pitch
    model is taken as its lumped model (:func:`sysid.models.as_lumped`).
    """
    model = as_lumped(model)
    tau = _tau(model)
    lo, hi = -model.u_lo, model.u_hi
    c = np.asarray(theta, float) - tau**2 * np.asarray(a, float)
    p_pos = lo * (-tau + np.sqrt(tau**2 + 2 * np.maximum(-c, 0.0) / lo))      # c <= 0
    p_neg = hi * (tau - np.sqrt(tau**2 + 2 * np.maximum(c, 0.0) / hi))        # c > 0
    return np.where(c <= 0, p_pos, p_neg) - tau * np.asarray(a, float)


def thesis_surface_points(model: Model, a0: np.ndarray,
                          t_s: np.ndarray, u: float) -> tuple[np.ndarray, np.ndarray]:
    """Parametric thesis surface: ``(theta0, q0)`` [rad, rad/s] from which the bang ``u``
    [rad/s^2] for ``t_s`` [s] followed by trim ends at rest at the origin, for initial ``a0``
    [rad/s^2]. A pitch model is taken as its lumped model."""
    tau = _tau(as_lumped(model))
    t_s = np.asarray(t_s, float)
    p0 = -u * t_s
    y0 = 0.5 * u * t_s**2
    q0 = p0 - tau * np.asarray(a0, float)
    return y0 - tau * q0, q0


class ThesisLaw:
    """The thesis' recovery law (science §3.2; 3.1 without lag).

    Parameters
    ----------
    model : LumpedModel, DoubleIntegrator or PitchModel
        A pitch model is taken as its lumped model (:func:`sysid.models.as_lumped`).
    dt : float
        Control step [s] (sets the margin).
    margin : float
        Margin ``n``: a state within ``n dt |u_stop|`` of the surface rate (the rate change of
        ``n`` bang steps; ``n dt`` for the unit double integrator) counts as on the surface.
    periodic : bool
        The angle is periodic: wrap it to [-pi, pi) before classifying (the thesis does);
        False for a double integrator on a plain plane. ``wrap=`` is its deprecated name.
    """

    name = "thesis"

    @renamed_keywords(wrap="periodic")
    def __init__(self, model: Model, dt: float, margin: float = 2.0,
                 periodic: bool = True) -> None:
        checks.real("margin", margin, lo=0.0, unit="steps")
        checks.real("dt", dt, lo=0.0, lo_open=True, unit="s")
        self.model, self.dt, self.margin, self.periodic = as_lumped(model), float(dt), \
            float(margin), periodic

    def classify(self, theta, q, a=0.0) -> np.ndarray:
        """+1 above the surface (pitch down), -1 below (pitch up), 0 within the margin.

        ``theta`` [rad], ``q`` [rad/s], ``a`` [rad/s^2], arrays (n,)."""
        m = self.model
        if self.periodic:
            theta = wrap_angle(theta)
        qs = thesis_surface_q(m, theta, a)
        p = qs + _tau(m) * np.asarray(a, float)
        band = self.margin * self.dt * np.where(p < 0, m.u_hi, -m.u_lo)
        d = np.asarray(q, float) - qs
        return np.where(d > band, 1, np.where(d < -band, -1, 0))

    def __call__(self, theta, q, a=0.0) -> np.ndarray:
        """Commanded acceleration (n,) [rad/s^2] at states ``theta, q, a`` (n,) [SI]."""
        m = self.model
        side = self.classify(theta, q, a)
        bang = np.where(side > 0, m.u_lo, m.u_hi)
        if isinstance(m, LumpedModel):
            on_surface = 0.0                                  # phase 2: trim, coast to rest
        else:
            q = np.asarray(q, float)                          # switch onto the curve's bang
            on_surface = np.where(q < 0, m.u_hi, np.where(q > 0, m.u_lo, 0.0))
        return np.where(side == 0, on_surface, bang)


class ExactLaw:
    """Exact time-optimal feedback built on :func:`ocp.lumped.min_time`.

    Sampled at a step ``dt`` it commands, for the step ``[t, t + dt]``, the arc that is active
    at the *end* of the step: an arc that would end inside the step is cut short rather than
    overrun. Overrunning a braking switch by up to a step makes the vehicle overshoot and pay
    an O(sqrt(dt)) correction; switching early keeps it on the safe side of the switching
    surface, where it slides along the surface and loses only O(dt) (measured on the double
    integrator: worst grid error 33 dt with mid-step switching, 2.5 dt with early switching).
    On the lumped lag model the loss is not O(dt): a switch taken up to a step early leaves the
    acceleration off the optimal arc and the correction costs a fractional power of dt
    (measured on 12 random states of neutral, arrival within 20 ms of hover: worst lateness
    43, 30, 22 ms at dt = 4, 1, 0.5 ms; ``tests/test_ocp_closed_loop.py``).
    :meth:`plan` returns the full arc schedule, which :func:`reach.recovery.return_times`
    follows between re-plans; it solves with the compiled kernel (``min_time(...,
    backend="numba")``) whatever the batch size, so a law's commands do not depend on it.

    Parameters
    ----------
    model : LumpedModel, DoubleIntegrator or PitchModel
        A pitch model is taken as its lumped model (:func:`sysid.models.as_lumped`).
    dt : float
        Control step [s].
    wraps : int
        Angle wraps ``2 pi k``, ``|k| <= wraps``, considered by the solver (default
        :data:`ocp.target.DEFAULT_WRAPS`).
    replan : float, optional
        Re-plan period [s] used by the closed-loop simulation (>= dt). Default: every step for
        the double integrator (closed form, cheap), 5 ms for the lumped model (measured: the
        return times change by < 3 % against re-planning every 1 ms, at a fifth of the cost).
    """

    name = "optimal"

    def __init__(self, model: Model, dt: float, wraps: int = DEFAULT_WRAPS,
                 replan: float | None = None) -> None:
        model = as_lumped(model)
        dt = checks.real("dt", dt, lo=0.0, lo_open=True, unit="s")
        if replan is None:
            replan = max(dt, 0.005) if isinstance(model, LumpedModel) else dt
        checks.real("replan", replan, lo=dt, unit="s (the step dt)")
        wraps = checks.integer("wraps", wraps, lo=0)
        self.model, self.dt, self.wraps, self.replan = model, float(dt), wraps, float(replan)

    def plan(self, theta, q, a=0.0) -> tuple[np.ndarray, np.ndarray]:
        """Arc commands (n, 3) [rad/s^2] and arc end times (n, 3) [s] from now."""
        sol = min_time(self.model, theta, q, a, wraps=self.wraps, backend="numba")
        return sol.arc_u, np.cumsum(sol.arc_t, axis=1)

    @staticmethod
    def command(arc_u: np.ndarray, arc_end: np.ndarray, t_end: np.ndarray) -> np.ndarray:
        """Command of the arc active just before ``t_end`` (n,) [s] after planning.

        ``t_end`` is the end of the coming step; past the plan's end the command is 0 (trim).
        """
        idx = np.sum(arc_end < t_end[:, None], axis=1)
        u = np.take_along_axis(arc_u, np.minimum(idx, 2)[:, None], axis=1)[:, 0]
        return np.where(idx > 2, 0.0, u)

    def __call__(self, theta, q, a=0.0) -> np.ndarray:
        """Commanded acceleration (n,) [rad/s^2] for the coming step from states (n,) [SI]."""
        arc_u, arc_end = self.plan(theta, q, a)
        return self.command(arc_u, arc_end, np.full(arc_u.shape[0], self.dt))


#: recovery laws by CLI name
LAWS = ("thesis", "optimal")


def make_law(name: str, model: Model, dt: float, margin: float = 2.0,
             wraps: int = DEFAULT_WRAPS) -> ThesisLaw | ExactLaw:
    """The law ``"thesis"`` (margin in steps) or ``"optimal"`` (angle wraps, default
    :data:`ocp.target.DEFAULT_WRAPS`) on ``model`` at the control step ``dt`` [s]."""
    if name == "thesis":
        return ThesisLaw(model, dt, margin)
    if name == "optimal":
        return ExactLaw(model, dt, wraps=wraps)
    raise InputError(f"law = {name!r} is invalid: choose one of {', '.join(LAWS)}")
