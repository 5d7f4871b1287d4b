"""Trajectory simulator of the pitch model (SPEC 1.2), vectorized over trajectories.

State of ``n`` trajectories: pitch angle ``theta`` (n,) [rad, unwrapped], pitch rate ``q`` (n,)
[rad/s] and rotor speeds ``w`` (n, 4) [eRPM]. Inputs per step are bang-bang signs (+1 pitch up,
-1 pitch down, 0 hover trim) or explicit rotor commands [eRPM].

Schemes
-------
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

from dataclasses import dataclass

import numpy as np

from sysid.models import UQ_SIGNS, DoubleIntegrator, PitchModel

SCHEMES = ("euler", "exact")


def lag_discretization(tau: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretization of ``tau y' + y = u``: ``y[k+1] = A y[k] + B u[k]``.

    Parameters
    ----------
    tau : array, shape (m,)
        Time constants [s].
    dt : float
        Step [s].

    Returns
    -------
    A, B : arrays, shape (m,)
    """
    import control  # imported here: python-control takes ~1 s to import (CLI start-up)

    a, b = [], []
    for t in np.atleast_1d(tau):
        sysd = control.c2d(control.ss([[-1.0 / t]], [[1.0 / t]], [[1.0]], [[0.0]]), dt, "zoh")
        a.append(float(sysd.A[0, 0]))
        b.append(float(sysd.B[0, 0]))
    return np.array(a), np.array(b)


@dataclass(frozen=True)
class SimResult:
    """Result of :func:`simulate`.

    End states have shape (n,) (``w``: (n, 4)); histories have a leading time axis of
    length ``n_steps + 1`` (``t`` [s] has shape (n_steps + 1,)).
    """

    theta: np.ndarray
    q: np.ndarray
    w: np.ndarray
    moment: np.ndarray
    t: np.ndarray


class Plant:
    """One-step integrator of a :class:`PitchModel` for a fixed ``dt`` and scheme.

    Parameters
    ----------
    model : PitchModel
    dt : float
        Step [s], > 0.
    scheme : {"euler", "exact"}
    """

    def __init__(self, model: PitchModel, dt: float, scheme: str = "euler") -> None:
        if not dt > 0:
            raise ValueError(f"dt = {dt!r} is invalid: must be > 0 s")
        if scheme not in SCHEMES:
            raise ValueError(f"scheme = {scheme!r} is invalid: choose one of {', '.join(SCHEMES)}")
        self.model, self.dt, self.scheme = model, float(dt), scheme
        self.w_lo, self.w_hi = model.rotor_min_eRPM, model.rotor_max_eRPM
        # rows: sign -1, 0, +1
        self._table = np.stack([model.bang_commands(s) for s in (-1, 0, 1)])
        if model.tau_s is not None:
            self.tau = np.asarray(model.tau_s, dtype=float)
            self._ad, self._bd = lag_discretization(self.tau, self.dt)
            self._gain = self.dt / self.tau
            # Euler stays a convex combination (inside the limits) when dt <= tau
            self._clip_w = bool(np.any(self._gain > 1.0))

    # --- inputs -----------------------------------------------------------------------
    def commands(self, sign: np.ndarray) -> np.ndarray:
        """Rotor commands (n, 4) [eRPM] for bang signs (n,) in {-1, 0, +1}."""
        return self._table[np.sign(sign).astype(np.intp) + 1]

    def accel(self, w: np.ndarray) -> np.ndarray:
        """Angular acceleration ``M_y / I_yy`` [rad/s^2] for rotor speeds (n, 4)."""
        return self.model.moment(w) / self.model.I_yy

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
        m, dt, tau = self.model, self.dt, self.tau
        d = w - cmd                                  # (n, 4), w(s) = cmd + d exp(-s/tau)
        c_uq = cmd @ UQ_SIGNS                        # (n,)
        sd = d * UQ_SIGNS                            # signed lag amplitudes

        def uq_at(s):                                # s: (n,)
            return c_uq + (sd * np.exp(-s[:, None] / tau)).sum(axis=1)

        n = theta.shape[0]
        zero, full = np.zeros(n), np.full(n, dt)
        u0, u1 = uq_at(zero), uq_at(full)
        split = full.copy()
        cross = (u0 > 0) != (u1 > 0)
        if np.any(cross):
            lo, hi = zero[cross], full[cross]
            f_lo = u0[cross] > 0
            sd_c, c_c = sd[cross], c_uq[cross]
            for _ in range(60):                      # bisection to round-off
                mid = 0.5 * (lo + hi)
                f_mid = (c_c + (sd_c * np.exp(-mid[:, None] / tau)).sum(axis=1)) > 0
                same = f_mid == f_lo
                lo, hi = np.where(same, mid, lo), np.where(same, hi, mid)
            split[cross] = 0.5 * (lo + hi)

        j1 = np.zeros(n)
        j2 = np.zeros(n)
        for alpha, beta in ((zero, split), (split, full)):
            slope = np.where(uq_at(0.5 * (alpha + beta)) >= 0, m.M1, m.M2)
            length = beta - alpha
            lever = dt * length - 0.5 * (beta**2 - alpha**2)   # int (dt - s) ds
            ea, eb = np.exp(-alpha[:, None] / tau), np.exp(-beta[:, None] / tau)
            e1 = tau * (ea - eb)                                # int exp(-s/tau) ds
            s1 = tau * ((alpha[:, None] + tau) * ea - (beta[:, None] + tau) * eb)
            j1 += m.M0 * length + slope * (c_uq * length + (sd * e1).sum(axis=1))
            j2 += m.M0 * lever + slope * (c_uq * lever + (sd * (dt * e1 - s1)).sum(axis=1))
        w_new = np.clip(self._ad * w + self._bd * cmd, self.w_lo, self.w_hi)
        return theta + dt * q + j2 / m.I_yy, q + j1 / m.I_yy, w_new


def n_steps(T: float, dt: float) -> int:
    """Number of steps of a window ``T`` [s] at step ``dt`` [s] (``round(T / dt)``, >= 1)."""
    if not (np.isfinite(T) and T > 0):
        raise ValueError(f"T = {T!r} is invalid: must be a finite number > 0 s")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt = {dt!r} is invalid: must be a finite number > 0 s")
    k = int(round(T / dt))
    if k < 1:
        raise ValueError(f"T = {T!r} is shorter than one step dt = {dt!r}")
    return k


def simulate(model: PitchModel, inputs: np.ndarray, dt: float, *, scheme: str = "euler",
             history: bool = False, theta0: np.ndarray | float = 0.0,
             q0: np.ndarray | float = 0.0, w0: np.ndarray | None = None) -> SimResult:
    """Simulate ``n`` open-loop trajectories from hover trim (or a given state).

    Parameters
    ----------
    model : PitchModel
    inputs : array, shape (n_steps, n) or (n_steps, n, 4)
        Bang signs (+1 up, -1 down, 0 trim) per step, or rotor commands [eRPM] per step.
    dt : float
        Step [s].
    scheme : {"euler", "exact"}
    history : bool
        Return the full histories instead of the end states.
    theta0, q0 : float or array (n,)
        Initial angle [rad] and rate [rad/s]; default hover (0, 0).
    w0 : array (4,) or (n, 4), optional
        Initial rotor speeds [eRPM]; default hover trim.

    Returns
    -------
    SimResult
        ``theta``, ``q`` [rad, rad/s], ``w`` [eRPM] and ``moment`` [N m], end states or histories.

    Examples
    --------
    >>> from sysid import load_model
    >>> m = load_model("neutral", "none")
    >>> r = simulate(m, np.ones((100, 1)), 0.001)
    >>> round(float(np.degrees(r.theta[0])), 1)
    118.2
    """
    inputs = np.asarray(inputs, dtype=float)
    if inputs.ndim not in (2, 3) or (inputs.ndim == 3 and inputs.shape[2] != 4):
        raise ValueError(f"inputs have shape {inputs.shape}: need (n_steps, n) signs or "
                         "(n_steps, n, 4) rotor commands")
    plant = Plant(model, dt, scheme)
    k, n = inputs.shape[:2]
    theta = np.broadcast_to(np.asarray(theta0, dtype=float), (n,)).copy()
    q = np.broadcast_to(np.asarray(q0, dtype=float), (n,)).copy()
    w = np.broadcast_to(model.hover if w0 is None else np.asarray(w0, float), (n, 4)).copy()
    if history:
        th_h, q_h = np.empty((k + 1, n)), np.empty((k + 1, n))
        w_h = np.empty((k + 1, n, 4))
        th_h[0], q_h[0], w_h[0] = theta, q, w
    for i in range(k):
        cmd = plant.commands(inputs[i]) if inputs.ndim == 2 else inputs[i]
        theta, q, w = plant.step(theta, q, w, cmd)
        if history:
            th_h[i + 1], q_h[i + 1], w_h[i + 1] = theta, q, w
    if history:
        return SimResult(th_h, q_h, w_h, model.moment(w_h), dt * np.arange(k + 1))
    return SimResult(theta, q, w, model.moment(w), np.array([k * dt]))


def constant_input(model: PitchModel, sign: int, T: float, dt: float = 0.001,
                   scheme: str = "euler") -> SimResult:
    """End state of one trajectory under a constant bang input ``sign`` (+1 up, -1 down)."""
    return simulate(model, np.full((n_steps(T, dt), 1), float(sign)), dt, scheme=scheme)


def simulate_double_integrator(model: DoubleIntegrator, signs: np.ndarray, dt: float, *,
                               scheme: str = "euler", x1: np.ndarray | float = 0.0,
                               x2: np.ndarray | float = 0.0
                               ) -> tuple[np.ndarray, np.ndarray]:
    """End states of ``n`` double-integrator trajectories under bang signs.

    Parameters
    ----------
    model : DoubleIntegrator
    signs : array, shape (n_steps, n)
        +1 applies ``u_hi``, -1 ``u_lo``, 0 no input.
    dt : float
        Step [s].
    scheme : {"euler", "exact"}
        Semi-implicit Euler as the thesis (``x2 += dt u; x1 += dt x2``), or the exact flow.
    x1, x2 : float or array (n,)
        Initial state (default the origin).

    Returns
    -------
    x1, x2 : arrays (n,)
    """
    if scheme not in SCHEMES:
        raise ValueError(f"scheme = {scheme!r} is invalid: choose one of {', '.join(SCHEMES)}")
    signs = np.asarray(signs)
    k, n = signs.shape
    u = np.array([model.u_lo, 0.0, model.u_hi])[np.sign(signs).astype(np.intp) + 1]
    # both schemes are linear recursions: the end state is a weighted sum of the inputs
    # (no loop over steps); step j's input acts for the remaining (k - j) steps
    remaining = (k - np.arange(k)).astype(float)
    w1 = dt * dt * (remaining if scheme == "euler" else remaining - 0.5)
    x1 = np.asarray(x1, float) + np.asarray(x2, float) * k * dt + w1 @ u
    x2 = np.asarray(x2, float) + dt * u.sum(axis=0)
    return np.broadcast_to(x1, (n,)).copy(), np.broadcast_to(x2, (n,)).copy()
