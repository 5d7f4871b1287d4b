"""The shooting formulations: states, controls, dynamics, bounds and scaling per model type.

``"no-lag"`` (:class:`~sysid.models.DoubleIntegrator`)
    ``x = (theta, q)``, ``u`` [rad/s^2] in ``[u_lo, u_hi]``: science §1.1 / 3.1.
``"lumped"`` (:class:`~sysid.models.LumpedModel`)
    ``x = (theta, q, a)``, ``a' = (u - a) / tau``: science §1.3 / 3.3.
``"per-motor"``, ``"per-motor-nolag"`` (:class:`~sysid.models.PitchModel`)
    See :mod:`ocp.per_motor`.

Scaling: IPOPT sees variables of order one. With ``U = max(|u_lo|, u_hi)`` and the time scale
``T_c = 1 / sqrt(U)`` (the time to turn 1 rad at full acceleration; 0.05 s for the thesis
models, 1 s for the unit double integrator): ``theta`` [rad] as is, ``q T_c``, ``a / U``,
``u / U``, ``t_f / T_c``, and rotor speeds mapped from the limits onto ``[-1, 1]``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ocp.lumped import model_flow
from sysid.models import DoubleIntegrator, LumpedModel, PitchModel

__all__ = ["BUILDERS", "Formulation", "formulation_of", "register"]


@dataclass(frozen=True)
class Formulation:
    """Everything the shooting builder needs about one model (physical units, SI / eRPM)."""

    name: str
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    rhs: Callable[[ca.SX, ca.SX], ca.SX]
    x_scale: np.ndarray
    x_offset: np.ndarray
    u_scale: np.ndarray
    u_offset: np.ndarray
    u_lo: np.ndarray
    u_hi: np.ndarray
    x_lo: np.ndarray
    x_hi: np.ndarray
    target: np.ndarray                 # terminal state for "origin"
    bang_lo: float                     # bounds of the scalar bang signal (see bang_signal)
    bang_hi: float
    bang_signal: Callable[[np.ndarray], np.ndarray]   # (N, nu) controls -> (N,) scalar
    t_char: float                      # time scale [s]
    terminal_g: Callable[[ca.SX], ca.SX] | None = None  # extra terminal function (scaled)
    terminal_g_name: str = ""
    #: closed-form flow ``(x, u, h) -> x(h)`` under a held control, where the model has one
    exact_flow: Callable[[ca.SX, ca.SX, ca.SX], ca.SX] | None = None

    @property
    def nx(self) -> int:
        """Number of states."""
        return len(self.state_names)

    @property
    def nu(self) -> int:
        """Number of controls."""
        return len(self.control_names)

    @property
    def per_motor(self) -> bool:
        """The states hold the pitch model's rotors (or its commands act on them directly)."""
        return self.name.startswith("per-motor")


def accel_scale(u_lo: float, u_hi: float) -> tuple[float, float]:
    """Acceleration scale ``U = max(|u_lo|, u_hi)`` [rad/s^2] and time scale ``1/sqrt(U)`` [s]."""
    s = max(abs(u_lo), abs(u_hi))
    return s, 1.0 / math.sqrt(s)


def no_lag(model: DoubleIntegrator) -> Formulation:
    """The 2-state double integrator ``theta' = q, q' = u``."""
    s, tc = accel_scale(model.u_lo, model.u_hi)
    inf = np.inf
    return Formulation(
        name="no-lag", state_names=("theta", "q"), control_names=("u",),
        rhs=lambda x, u: ca.vertcat(x[1], u[0]),
        x_scale=np.array([s * tc**2, s * tc]), x_offset=np.zeros(2),
        u_scale=np.array([s]), u_offset=np.zeros(1),
        u_lo=np.array([model.u_lo]), u_hi=np.array([model.u_hi]),
        x_lo=np.array([-inf, -inf]), x_hi=np.array([inf, inf]),
        target=np.zeros(2),
        bang_lo=model.u_lo, bang_hi=model.u_hi, bang_signal=lambda u: u[:, 0], t_char=tc,
        exact_flow=lambda x, u, h: ca.vertcat(
            *model_flow(model, x[0], x[1], 0.0, u[0], h, exp=ca.exp)[:2]))


def lumped(model: LumpedModel) -> Formulation:
    """The 3-state lumped lag model ``theta' = q, q' = a, a' = (u - a) / tau``."""
    s, tc = accel_scale(model.u_lo, model.u_hi)
    tau = model.tau
    inf = np.inf
    return Formulation(
        name="lumped", state_names=("theta", "q", "a"), control_names=("u",),
        rhs=lambda x, u: ca.vertcat(x[1], x[2], (u[0] - x[2]) / tau),
        x_scale=np.array([s * tc**2, s * tc, s]), x_offset=np.zeros(3),
        u_scale=np.array([s]), u_offset=np.zeros(1),
        u_lo=np.array([model.u_lo]), u_hi=np.array([model.u_hi]),
        x_lo=np.full(3, -inf), x_hi=np.full(3, inf),
        target=np.zeros(3),
        bang_lo=model.u_lo, bang_hi=model.u_hi, bang_signal=lambda u: u[:, 0], t_char=tc,
        exact_flow=lambda x, u, h: ca.vertcat(
            *model_flow(model, x[0], x[1], x[2], u[0], h, exp=ca.exp)))


#: formulation builders ``(model, kink_width) -> Formulation`` by model type; the per-motor
#: model's is registered by :mod:`ocp.per_motor` (which builds on this module)
BUILDERS: dict[type, Callable] = {
    DoubleIntegrator: lambda model, kink_width: no_lag(model),
    LumpedModel: lambda model, kink_width: lumped(model),
}


def register(model_type: type, builder: Callable) -> None:
    """Make ``builder(model, kink_width) -> Formulation`` the formulation of ``model_type``."""
    BUILDERS[model_type] = builder


def formulation_of(model: DoubleIntegrator | LumpedModel | PitchModel,
                   kink_width: float) -> Formulation:
    """The formulation of ``model`` (``kink_width`` [eRPM]: per-motor only).

    Raises
    ------
    TypeError
        For a model type without a registered formulation (a PitchModel's comes with
        :mod:`ocp.per_motor`, which :mod:`ocp.shooting` imports).
    """
    for model_type, builder in BUILDERS.items():
        if isinstance(model, model_type):
            return builder(model, kink_width)
    raise TypeError(f"model of type {type(model).__name__} is not supported: pass a "
                    "DoubleIntegrator, LumpedModel or PitchModel")
