"""One integration step of the pitch model (science §1.2), vectorized over trajectories:
:class:`Plant` and its schemes.

State of ``n`` trajectories: pitch angle ``theta`` (n,) [rad, unwrapped], pitch rate ``q`` (n,)
[rad/s] and rotor speeds ``w`` (n, 4) [eRPM]. Inputs per step are bang-bang signs (+1 pitch up,
-1 pitch down, 0 hover trim) or explicit rotor commands [eRPM].

Schemes (:data:`INTEGRATION_SCHEMES`)
-------------------------------------
``"exact"`` is the default of every simulation (:data:`DEFAULT_SCHEME`); ``"euler"``
(:data:`THESIS_SCHEME`) is asked for by name where the thesis' tables are reproduced.

``"euler"``
    The thesis' semi-implicit Euler: ``w += dt (cmd - w) / tau``, then ``q += dt M(w) / I``,
    then ``theta += dt q`` with the new ``q``. It reproduces the thesis' tables.
``"exact"``
    Exact zero-order-hold integration: the rotor lags are discretized exactly
    (:func:`lag_discretization`), and the moment -- a sum of exponentials between the kinks of
    ``max(Uq, 0)`` -- is integrated in closed form into ``q`` and ``theta``, splitting a step at
    the zero crossing of ``Uq``. It is exact up to round-off unless ``Uq`` crosses zero twice
    within one step (possible only with unequal lags, and then only in a sliver of one step).
"""

from __future__ import annotations

import math

import numpy as np

from sysid.errors import InputError
from sysid.models import PitchModel, require_pitch_model
from sysid.moment import moment_of

__all__ = ["DEFAULT_DT", "DEFAULT_SCHEME", "INTEGRATION_SCHEMES", "THESIS_SCHEME", "Plant",
           "check_scheme", "lag_discretization"]

#: the thesis' simulation step [s], the default of every simulation
DEFAULT_DT = 0.001
#: integration schemes of the trajectory simulator (see the module docstring)
INTEGRATION_SCHEMES: tuple[str, ...] = ("euler", "exact")
#: the scheme of every simulation of the library and the CLI unless one is asked for by name
DEFAULT_SCHEME = "exact"
#: the thesis' scheme: what reproductions of its tables ask for
THESIS_SCHEME = "euler"

def lag_discretization(tau: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretization of ``tau y' + y = u``: ``y[k+1] = A y[k] + B u[k]``.

    ``A = exp(-dt / tau)`` and ``B = 1 - A`` (the step response of a first-order lag).

    Parameters
    ----------
    tau : array, shape (m,)
        Time constants [s], > 0.
    dt : float
        Step [s], > 0.

    Returns
    -------
    A, B : arrays, shape (m,)

    Examples
    --------
    >>> a, b = lag_discretization(np.array([0.02]), 0.001)
    >>> round(float(a[0]), 6), round(float(a[0] + b[0]), 12)
    (0.951229, 1.0)
    """
    tau = np.atleast_1d(np.asarray(tau, dtype=float))
    if not np.all(tau > 0) or not dt > 0:
        raise InputError(f"lag discretization needs tau > 0 s and dt > 0 s, got tau = "
                         f"{tau.tolist()}, dt = {dt!r}")
    a = np.exp(-float(dt) / tau)
    return a, -np.expm1(-float(dt) / tau)


class Plant:
    """One-step integrator of a :class:`PitchModel` for a fixed ``dt`` and scheme.

    Parameters
    ----------
    model : PitchModel
        The per-motor model (a lumped model or double integrator has no rotors: TypeError).
    dt : float
        Step [s], > 0.
    scheme : {"exact", "euler"}, default "exact" (:data:`reach.plant.DEFAULT_SCHEME`)
    coeffs : array (n, 3), optional
        Moment coefficients of each of ``n`` trajectories (``(M0, M1, M2)`` [N m, N m/eRPM],
        or ``(M0, kF, kA)`` for the rotor-thrust structure, :mod:`sysid.moment`) instead of
        the model's (parameter draws, :mod:`reach.uncertain`); not validated as a
        model is, so any values (also unit vectors) may be given. The plant then steps
        exactly ``n`` trajectories.
    tau : array (n, 4), optional
        Rotor lags [s] (> 0) of each trajectory instead of the model's (which must have lags).
    """

    def __init__(self, model: PitchModel, dt: float, scheme: str = DEFAULT_SCHEME, *,
                 coeffs: np.ndarray | None = None, tau: np.ndarray | None = None) -> None:
        require_pitch_model(model, "Plant")
        if not (math.isfinite(dt) and dt > 0):
            raise InputError(f"dt = {dt!r} is invalid: must be a finite number > 0 s")
        check_scheme(scheme)
        self.model, self.dt, self.scheme = model, float(dt), scheme
        self.w_lo, self.w_hi = model.rotor_min_eRPM, model.rotor_max_eRPM
        # rows: sign -1, 0, +1
        self._table = np.stack([model.bang_commands(s) for s in (-1, 0, 1)])
        self._coeffs = None if coeffs is None else _per_trajectory(coeffs, 3, "coeffs")
        if self._coeffs is not None and not np.all(np.isfinite(self._coeffs)):
            raise InputError("coeffs must be finite")
        if tau is not None and model.tau_s is None:
            raise InputError("per-trajectory tau needs a model with rotor lags (tau_s)")
        if model.tau_s is not None:
            self.tau = (np.asarray(model.tau_s, dtype=float) if tau is None
                        else _per_trajectory(tau, 4, "tau"))
            self._ad, self._bd = lag_discretization(self.tau, self.dt)
            self._gain = self.dt / self.tau
            # Euler stays a convex combination (inside the limits) when dt <= tau
            self._clip_w = bool(np.any(self._gain > 1.0))

    # --- inputs -----------------------------------------------------------------------
    def commands(self, sign: np.ndarray) -> np.ndarray:
        """Rotor commands (n, 4) [eRPM] for bang signs (n,) in {-1, 0, +1}."""
        return np.take(self._table, np.sign(sign).astype(np.intp) + 1, axis=0)

    def moment(self, w: np.ndarray) -> np.ndarray:
        """Pitching moment ``M_y`` [N m] for rotor speeds (..., n, 4), with the per-trajectory
        coefficients if given."""
        if self._coeffs is None:
            return self.model.moment(w)
        return moment_of(w, self._coeffs, self.model.structure, self.model.axis)

    def accel(self, w: np.ndarray) -> np.ndarray:
        """Angular acceleration ``M / inertia`` [rad/s^2] for rotor speeds (n, 4)."""
        return self.moment(w) / self.model.inertia

    # --- one step ---------------------------------------------------------------------
    def step(self, theta: np.ndarray, q: np.ndarray, w: np.ndarray, cmd: np.ndarray
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Advance all trajectories by ``dt`` under rotor commands ``cmd`` (n, 4) [eRPM]."""
        cmd = np.clip(cmd, self.w_lo, self.w_hi)
        dt = self.dt
        if self.model.tau_s is None:
            a = self.accel(cmd)
            if self.scheme == "euler":
                q = q + dt * a
                return theta + dt * q, q, cmd
            return theta + dt * q + 0.5 * dt * dt * a, q + dt * a, cmd
        if self.scheme == "euler":
            w = w + self._gain * (cmd - w)
            if self._clip_w:
                w = np.clip(w, self.w_lo, self.w_hi)
            q = q + dt * self.accel(w)
            return theta + dt * q, q, w
        return self._exact_lag_step(theta, q, w, cmd)

    def _exact_lag_step(self, theta, q, w, cmd):
        if self.model.structure == "thrust":
            return self._exact_thrust_step(theta, q, w, cmd)
        dt, tau, i_yy = self.dt, self.tau, self.model.inertia
        n = theta.shape[0]
        m0, m1, m2 = (np.broadcast_to(np.asarray(c, float), (n,)) for c in
                      ((self.model.M0, self.model.M1, self.model.M2) if self._coeffs is None
                       else self._coeffs.T))
        d = w - cmd                                  # (n, 4), w(s) = cmd + d exp(-s/tau)
        signs = self.model.signs
        c_uq = cmd @ signs                           # (n,)
        sd = d * signs                               # signed lag amplitudes
        a_full = np.broadcast_to(self._ad, (n, 4))   # exp(-dt / tau)
        u0, u1 = c_uq + sd.sum(axis=1), c_uq + (sd * a_full).sum(axis=1)
        split = np.full(n, dt)
        cross = np.flatnonzero((u0 > 0) != (u1 > 0))
        tau_c = tau[cross] if tau.ndim == 2 else tau
        if cross.size:
            split[cross] = _zero_crossing(c_uq[cross], sd[cross], tau_c, u0[cross] > 0, dt)
        # [0, split] for every trajectory; [split, dt] only where Uq crosses zero
        e_split = a_full.copy()
        e_split[cross] = np.exp(-split[cross][:, None] / tau_c)
        mid = np.exp(-(0.5 * split)[:, None] / tau)
        slope = np.where(c_uq + (sd * mid).sum(axis=1) >= 0, m1, m2)
        j1, j2 = _segment(dt, split, tau, sd, c_uq, m0, slope, e_split)
        if cross.size:
            alpha, full = split[cross], np.full(cross.size, dt)
            sd_c, c_c = sd[cross], c_uq[cross]
            mid = np.exp(-(0.5 * (alpha + full))[:, None] / tau_c)
            slope = np.where(c_c + (sd_c * mid).sum(axis=1) >= 0, m1[cross], m2[cross])
            k1, k2 = _segment(dt, full, tau_c, sd_c, c_c, m0[cross], slope, a_full[cross],
                              alpha, e_split[cross])
            j1[cross] += k1
            j2[cross] += k2
        w_new = np.clip(self._ad * w + self._bd * cmd, self.w_lo, self.w_hi)
        return theta + dt * q + j2 / i_yy, q + j1 / i_yy, w_new

    def _exact_thrust_step(self, theta, q, w, cmd):
        """Exact ZOH step of the rotor-thrust structure: with ``w_i(s) = c_i + d_i e^{-s/tau_i}``
        the moment ``M0 + sum_i k_i w_i^2`` (``k_i = kF`` front, ``-kA`` aft) holds the rates
        ``0, 1/tau_i, 2/tau_i``, each integrated once and twice in closed form."""
        dt, tau, i_yy = self.dt, self.tau, self.model.inertia
        c = self.model.coefficients[None, :] if self._coeffs is None else self._coeffs
        k = np.where(self.model.positive, c[:, 1:2], -c[:, 2:3])   # (n, 4)
        d = w - cmd

        def ints(rate):          # int_0^dt exp(-r s) ds and int_0^dt (dt - s) exp(-r s) ds
            em = np.expm1(-rate * dt)
            return -em / rate, (rate * dt + em) / rate ** 2

        e1, f1 = ints(1.0 / tau)
        e2, f2 = ints(2.0 / tau)
        j1 = c[:, 0] * dt + (k * (cmd * cmd * dt + 2 * cmd * d * e1 + d * d * e2)).sum(axis=1)
        j2 = (c[:, 0] * dt * dt / 2
              + (k * (cmd * cmd * dt * dt / 2 + 2 * cmd * d * f1 + d * d * f2)).sum(axis=1))
        w_new = np.clip(self._ad * w + self._bd * cmd, self.w_lo, self.w_hi)
        return theta + dt * q + j2 / i_yy, q + j1 / i_yy, w_new


def _zero_crossing(c_uq, sd, tau, positive_at_0, dt: float) -> np.ndarray:
    """Time in (0, dt) where ``c_uq + sum(sd exp(-s / tau))`` changes sign, to round-off;
    rows (m,), ``sd`` (m, 4), ``positive_at_0`` the sign at s = 0.

    Newton steps on the sum of exponentials, kept inside a bracket that shrinks around each
    iterate (a step that would leave it bisects it instead); a row stops once its step is
    below four ulps of ``dt``."""
    rate = 1.0 / np.broadcast_to(tau, sd.shape)
    lo, hi = np.zeros(c_uq.size), np.full(c_uq.size, dt)
    g0, g1 = c_uq + sd.sum(axis=1), c_uq + (sd * np.exp(-dt * rate)).sum(axis=1)
    x = np.clip(dt * g0 / (g0 - g1), 0.25 * dt, 0.75 * dt)     # the chord, kept inside
    tol = 4 * np.spacing(dt)
    todo = np.arange(c_uq.size)
    for _ in range(60):
        xt = x[todo]
        e = sd[todo] * np.exp(-xt[:, None] * rate[todo])
        g, slope = c_uq[todo] + e.sum(axis=1), -(e * rate[todo]).sum(axis=1)
        with np.errstate(divide="ignore", invalid="ignore"):
            step = g / slope
        done = np.abs(step) <= tol                  # includes g == 0
        same = (g > 0) == positive_at_0[todo]
        lo[todo] = np.where(same, xt, lo[todo])
        hi[todo] = np.where(same, hi[todo], xt)
        nxt = xt - step
        inside = np.isfinite(nxt) & (nxt > lo[todo]) & (nxt < hi[todo])
        x[todo] = np.where(done | inside, nxt, 0.5 * (lo[todo] + hi[todo]))
        todo = todo[~done]
        if todo.size == 0:
            break
    return x


def _segment(dt, beta, tau, sd, c_uq, m0, slope, e_beta, alpha=None, e_alpha=None):
    """``(int_alpha^beta M ds, int_alpha^beta (dt - s) M ds)`` of the linear moment on one
    sign of ``Uq`` (``alpha`` 0 when None; ``e_*`` = ``exp(-* / tau)``), rows (m,)."""
    if alpha is None:
        alpha, e_alpha = 0.0, 1.0
        a_col = 0.0
    else:
        a_col = alpha[:, None]
    length = beta - alpha
    lever = dt * length - 0.5 * (beta**2 - alpha**2)           # int (dt - s) ds
    e1 = tau * (e_alpha - e_beta)                                # int exp(-s/tau) ds
    s1 = tau * ((a_col + tau) * e_alpha - (beta[:, None] + tau) * e_beta)
    return (m0 * length + slope * (c_uq * length + (sd * e1).sum(axis=1)),
            m0 * lever + slope * (c_uq * lever + (sd * (dt * e1 - s1)).sum(axis=1)))


def _per_trajectory(values, width: int, name: str) -> np.ndarray:
    """``values`` as a float array (n, width), else InputError."""
    a = np.asarray(values, dtype=float)
    if a.ndim != 2 or a.shape[1] != width:
        raise InputError(f"{name} has shape {a.shape}: need (n, {width}), one row per trajectory")
    return a


def check_scheme(scheme: str) -> None:
    """InputError unless ``scheme`` is one of :data:`INTEGRATION_SCHEMES`."""
    if scheme not in INTEGRATION_SCHEMES:
        raise InputError(f"scheme = {scheme!r} is invalid: choose one of "
                         f"{', '.join(INTEGRATION_SCHEMES)}")
