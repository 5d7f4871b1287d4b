"""Flight envelope protection: a safety filter between the pilot's command and the plant
(SPEC §12), on one axis's lumped model (science §1.3).

At each control step of length ``dt`` the filter takes the pilot's commanded angular
acceleration ``u_p`` and the state ``x = (theta, q, a)``:

* it **accepts** ``u_p`` if the state one step ahead under ``u_p`` (the exact flow,
  :func:`ocp.lumped_flow.model_flow`) can still be brought back to level within ``T_back``:
  ``t*(x+) <= T_back`` (:func:`ocp.lumped.min_time`, wraps as elsewhere);
* otherwise it **intervenes** with the candidate among the two bang commands and the exact
  law's command (:class:`ocp.feedback.ExactLaw`) whose next state has the smallest ``t*``:
  the time-optimal recovery, one step at a time. It keeps recovering until there is margin,
  ``t*(x) <= T_back - hand_back_s``, then hands back (a simplex / runtime-assurance switch;
  without the margin it would chatter along the boundary, one step the pilot's, one step its
  own).

From a state with ``t* <= T_back`` the filter keeps ``t* <= T_back``: the recovery's next
state lies on (or, where an optimal switch falls inside a step, next to) the optimal path, whose
``t*`` falls by ``dt`` per step; ``tests/test_protection.py`` checks it in closed form on the
double integrator for random pilots. Inside the envelope (``t*(x+) <= T_back``) the filter
passes the pilot's command through unchanged.

``backend="numba"`` (default) decides in a compiled kernel (:mod:`reach.protection_kernel`),
the same rule state by state; ``"numpy"`` is the vectorized reference path. They agree to the
solver's rounding (:func:`ocp.lumped.min_time`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ocp.feedback import ExactLaw
from ocp.lumped import min_time
from ocp.lumped_flow import model_flow
from ocp.lumped_numpy import kernel_settings
from ocp.target import DEFAULT_WRAPS
from sysid.errors import InputError
from sysid.models import DoubleIntegrator, LumpedModel, PitchModel, as_lumped

__all__ = ["FilterRun", "HAND_BACK", "ProtectionFilter"]

#: the default hand-back margin, a share of ``T_back``
HAND_BACK = 0.2
#: the filter's backends
BACKENDS = ("numba", "numpy")


@dataclass(frozen=True)
class FilterRun:
    """A closed-loop run of :meth:`ProtectionFilter.run`, ``k`` steps of ``n`` trajectories.

    Attributes
    ----------
    t : (k + 1,) times [s]
    theta, q, a : (k + 1, n) states [rad, rad/s, rad/s^2]
    u_pilot, u : (k, n) the pilot's and the applied command [rad/s^2]
    intervened : (k, n) bool, where the filter replaced the pilot's command
    t_star : (k + 1, n) the minimum return time of every state [s]
    """

    t: np.ndarray
    theta: np.ndarray
    q: np.ndarray
    a: np.ndarray
    u_pilot: np.ndarray
    u: np.ndarray
    intervened: np.ndarray
    t_star: np.ndarray

    @property
    def intervention_fraction(self) -> float:
        """Share of the steps where the filter intervened."""
        return float(np.mean(self.intervened))

    @property
    def rms_change(self) -> float:
        """RMS of the change the filter made to the pilot's command [rad/s^2]."""
        return float(np.sqrt(np.mean((self.u - self.u_pilot) ** 2)))


class ProtectionFilter:
    """The safety filter (module docstring).

    Parameters
    ----------
    model : LumpedModel, DoubleIntegrator or PitchModel
        The axis's model (a pitch or roll model is taken as its lumped model).
    T_back : float
        The backward window [s], > 0: the filter keeps ``t* <= T_back``.
    dt : float
        Control step [s], > 0.
    wraps : int
        Angle wraps of the minimum time (:data:`ocp.target.DEFAULT_WRAPS`).
    hand_back_s : float, optional
        Margin [s] a recovery gains before the pilot gets the command back (default
        :data:`HAND_BACK` of ``T_back``; ``T_back`` recovers all the way to level).
    backend : {"numba", "numpy"}
        The compiled kernel (default) or the vectorized reference.

    Examples
    --------
    >>> from sysid.models import DoubleIntegrator
    >>> f = ProtectionFilter(DoubleIntegrator(-1.0, 1.0), T_back=1.0, dt=0.01)
    >>> f.decide(0.0, 0.0, 0.0, 0.5)[1].tolist()              # level: the pilot's command
    [False]
    >>> f.decide(0.2, 0.6, 0.0, 1.0)[1].tolist()              # near the edge, pushing out
    [True]
    """

    def __init__(self, model: LumpedModel | DoubleIntegrator | PitchModel, T_back: float,
                 dt: float, wraps: int = DEFAULT_WRAPS, hand_back_s: float | None = None,
                 backend: str = "numba") -> None:
        for name, v in (("T_back", T_back), ("dt", dt)):
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise InputError(f"{name} = {v!r} is invalid: must be a finite number > 0 s")
        hand_back_s = HAND_BACK * T_back if hand_back_s is None else hand_back_s
        if not (math.isfinite(hand_back_s) and 0 <= hand_back_s <= T_back):
            raise InputError(f"hand_back_s = {hand_back_s!r} is invalid: must lie in "
                             f"[0, T_back = {T_back:g}] s")
        self.model = as_lumped(model)
        self.T_back, self.dt, self.wraps = float(T_back), float(dt), int(wraps)
        self.hand_back_s = float(hand_back_s)
        self.law = ExactLaw(self.model, self.dt, wraps=self.wraps)
        if backend not in BACKENDS:
            raise InputError(f"backend = {backend!r} is invalid: choose numba or numpy")
        self.backend = backend
        self._kernel = None

    def _compiled(self):
        """The kernel module and its packed parameters (numba loads on first use)."""
        if self._kernel is None:
            from reach import protection_kernel as k

            m = self.model
            tau = m.tau if isinstance(m, LumpedModel) else 0.0
            grid, tols = kernel_settings()
            p = k.pack(m.u_lo, m.u_hi, tau, self.dt, self.T_back, self.hand_back_s,
                       self.wraps, tols, grid)
            self._kernel = (k, p, k.scratch_for(p), np.empty(8))
        return self._kernel

    def decide_state(self, theta: float, q: float, a: float, u_pilot: float,
                     recovering: bool = False) -> tuple[float, bool, bool]:
        """One decision for one state, as a flight controller's loop would call it: ``(u
        [rad/s^2], intervened, recovering after this step)``. Always the compiled kernel,
        whatever ``backend`` is."""
        k, p, scratch, res = self._compiled()
        return k.decide_one(float(theta), float(q), float(a), float(u_pilot),
                            bool(recovering), p, scratch, res)

    def t_star(self, theta, q, a) -> np.ndarray:
        """The minimum return time [s] of states (n,)."""
        return min_time(self.model, theta, q, a, wraps=self.wraps).time

    def step(self, theta, q, a, u):
        """The states one step ahead under the held commands ``u`` (n,) [rad/s^2]."""
        return model_flow(self.model, theta, q, a, u, self.dt)

    def decide(self, theta, q, a, u_pilot, recovering=None
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The applied commands (n,) [rad/s^2], where the filter intervened (n,) bool, and
        which trajectories are recovering after this step (pass it to the next call)."""
        theta, q, a, u_pilot = (np.atleast_1d(np.asarray(v, float))
                                for v in (theta, q, a, u_pilot))
        keep = np.zeros(theta.shape, bool) if recovering is None else np.asarray(recovering)
        if self.backend == "numba":
            k, p = self._compiled()[:2]
            u_pilot = np.broadcast_to(u_pilot, theta.shape).astype(float)
            return k.decide_many(theta, q, a, u_pilot, np.broadcast_to(keep, theta.shape)
                                 .astype(bool), p)
        if keep.any():                       # recovering: until there is margin
            keep = keep & (self.t_star(theta, q, a) > self.T_back - self.hand_back_s)
        ok = ~keep
        ok[ok] = self.t_star(*self.step(theta[ok], q[ok], a[ok], u_pilot[ok])) <= self.T_back
        u = u_pilot.copy()
        bad = np.flatnonzero(~ok)
        if bad.size:
            xs = (theta[bad], q[bad], a[bad])
            cands = np.stack([np.full(bad.size, self.model.u_lo),
                              np.full(bad.size, self.model.u_hi), self.law(*xs)])
            t = np.stack([self.t_star(*self.step(*xs, c)) for c in cands])
            u[bad] = np.take_along_axis(cands, np.argmin(t, axis=0)[None, :], axis=0)[0]
        return u, ~ok, ~ok

    def run(self, theta0, q0, a0, u_pilot: np.ndarray) -> FilterRun:
        """Fly the pilot's commands ``u_pilot`` (k, n) [rad/s^2] through the filter from the
        states (n,) (broadcast) on the exact flow of the model."""
        u_pilot = np.clip(np.atleast_2d(np.asarray(u_pilot, float)), self.model.u_lo,
                          self.model.u_hi)
        k, n = u_pilot.shape
        th, q, a = (np.broadcast_to(np.asarray(v, float), (n,)).copy()
                    for v in (theta0, q0, a0))
        if self.backend == "numba":
            kern, p = self._compiled()[:2]
            th_all, q_all, a_all, ts, u_all, inter = kern.run_filter(th, q, a, u_pilot, p)
            return FilterRun(self.dt * np.arange(k + 1), th_all, q_all, a_all, u_pilot, u_all,
                             inter, ts)
        out = {name: np.empty((k + 1, n)) for name in ("theta", "q", "a", "t_star")}
        u_all, inter = np.empty((k, n)), np.empty((k, n), bool)
        recovering = np.zeros(n, bool)
        for i in range(k):
            out["theta"][i], out["q"][i], out["a"][i] = th, q, a
            out["t_star"][i] = self.t_star(th, q, a)
            u_all[i], inter[i], recovering = self.decide(th, q, a, u_pilot[i], recovering)
            th, q, a = self.step(th, q, a, u_all[i])
        out["theta"][k], out["q"][k], out["a"][k] = th, q, a
        out["t_star"][k] = self.t_star(th, q, a)
        return FilterRun(self.dt * np.arange(k + 1), out["theta"], out["q"], out["a"],
                         u_pilot, u_all, inter, out["t_star"])
