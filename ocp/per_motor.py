"""The per-motor shooting formulation (science §1.2): four rotor lags and the kinked moment.

``x = (theta, q, w1, w2, w3, w4)`` [rad, rad/s, eRPM], four rotor commands ``c_i`` in
``[rotor_min, rotor_max]`` [eRPM], ``tau_i w_i' = c_i - w_i``, rotor speeds bounded by the same
limits, and ``q' = M(Uq) / I_yy``. Without ``tau_s`` the rotors follow the commands instantly and
``x = (theta, q)`` (``"per-motor-nolag"``).

The kink of the moment: ``M0 + M1 max(Uq, 0) + M2 min(Uq, 0) = M0 + M2 Uq + (M1 - M2) max(Uq,
0)``, so only one ``max`` is needed. It is replaced by the smooth ``(Uq + sqrt(Uq^2 + eps^2)) /
2`` with the width ``eps`` [eRPM] (default :data:`KINK_WIDTH_ERPM`). The smoothed moment exceeds
the exact one by at most ``|M1 - M2| eps / 2`` (at ``Uq = 0``) and by ``|M1 - M2| eps^2 / (4
|Uq|)`` away from the kink; ``tests/test_ocp_per_motor.py`` measures the effect on ``t_f``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ocp.formulations import Formulation, accel_scale, register
from sysid.errors import InputError, ModelError
from sysid.models import PitchModel, require_pitch_model

__all__ = ["KINK_WIDTH_ERPM", "bang_rotor_commands", "per_motor", "smooth_moment"]

#: default width of the smoothed max(Uq, 0) [eRPM]
KINK_WIDTH_ERPM = 20.0


def smooth_moment(model: PitchModel, uq, width: float):
    """Smoothed moment ``M0 + M2 Uq + (M1 - M2) (Uq + sqrt(Uq^2 + width^2)) / 2`` [N m].

    Works on numbers, numpy arrays and CasADi expressions; ``Uq`` and ``width`` > 0 in eRPM.
    """
    require_pitch_model(model, "smooth_moment")
    sqrt = ca.sqrt if isinstance(uq, (ca.SX, ca.MX, ca.DM)) else np.sqrt
    smax = 0.5 * (uq + sqrt(uq * uq + width * width))
    return model.M0 + model.M2 * uq + (model.M1 - model.M2) * smax


def bang_rotor_commands(model: PitchModel, frac: np.ndarray) -> np.ndarray:
    """Rotor commands (N, 4) [eRPM] mixing the two bang sets: ``frac`` (N,) of pitch-up bang."""
    frac = np.asarray(frac, float)[:, None]
    return frac * model.bang_commands(+1)[None, :] + (1 - frac) * model.bang_commands(-1)[None, :]


def per_motor(model: PitchModel, kink_width: float = KINK_WIDTH_ERPM) -> Formulation:
    """The per-motor formulation of ``model``; ``kink_width`` [eRPM] > 0 (linear moment
    structure only: a rotor-thrust model is a ModelError)."""
    if model.structure != "linear":
        raise ModelError(f"model {model.name!r} has the {model.structure} moment structure: "
                         "the per-motor OCP formulates the linear one (use the lumped model)")
    if not kink_width > 0:
        raise InputError(f"kink_width = {kink_width!r} is invalid: must be > 0 eRPM")
    s, tc = accel_scale(model.u_lo, model.u_hi)
    lo, hi = model.rotor_min_eRPM, model.rotor_max_eRPM
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    signs = [float(v) for v in model.signs]
    inertia = model.inertia
    motors = ("1", "2", "3", "4")

    def uq_of(w):
        return sum(signs[i] * w[i] for i in range(4))

    def bang(u: np.ndarray) -> np.ndarray:
        return np.asarray(u) @ model.signs

    if model.tau_s is None:
        def rhs_nolag(x, u):
            return ca.vertcat(x[1], smooth_moment(model, uq_of(u), kink_width) / inertia)
        return Formulation(
            name="per-motor-nolag", state_names=("theta", "q"),
            control_names=tuple(f"c{i}" for i in motors), rhs=rhs_nolag,
            x_scale=np.array([s * tc**2, s * tc]), x_offset=np.zeros(2),
            u_scale=np.full(4, half), u_offset=np.full(4, mid),
            u_lo=np.full(4, lo), u_hi=np.full(4, hi),
            x_lo=np.full(2, -np.inf), x_hi=np.full(2, np.inf),
            target=np.zeros(2),
            bang_lo=-model.uq_max, bang_hi=model.uq_max, bang_signal=bang, t_char=tc)
    tau = [float(t) for t in model.tau_s]

    def rhs(x, u):
        w = [x[2 + i] for i in range(4)]
        dw = [(u[i] - w[i]) / tau[i] for i in range(4)]
        return ca.vertcat(x[1], smooth_moment(model, uq_of(w), kink_width) / inertia, *dw)

    return Formulation(
        name="per-motor", state_names=("theta", "q") + tuple(f"w{i}" for i in motors),
        control_names=tuple(f"c{i}" for i in motors), rhs=rhs,
        x_scale=np.array([s * tc**2, s * tc, half, half, half, half]),
        x_offset=np.array([0.0, 0.0, mid, mid, mid, mid]),
        u_scale=np.full(4, half), u_offset=np.full(4, mid),
        u_lo=np.full(4, lo), u_hi=np.full(4, hi),
        x_lo=np.array([-np.inf, -np.inf, lo, lo, lo, lo]),
        x_hi=np.array([np.inf, np.inf, hi, hi, hi, hi]),
        target=np.concatenate([[0.0, 0.0], model.hover]),
        bang_lo=-model.uq_max, bang_hi=model.uq_max, bang_signal=bang, t_char=tc,
        terminal_g=lambda x: smooth_moment(model, uq_of([x[2 + i] for i in range(4)]),
                                           kink_width) / inertia / s,
        terminal_g_name="terminal angular acceleration / U")


register(PitchModel, per_motor)
