"""Synthetic logs of full-stick pitch manoeuvres flown through a rate-mode PID loop
(``sfe sysid synth --manoeuvres N``): the pilot levels the vehicle between manoeuvres with small
stick inputs and then flies full-stick pitch-up and pitch-down manoeuvres in turn. They log the
pitch stick and the attitude besides the rates and rotors."""

from __future__ import annotations

import math

import numpy as np

from reach.synth_config import ManoeuvreConfig
from reach.synth_log import SynthLog
from sysid.models import PitchModel, require_pitch_model

__all__ = ["fly_manoeuvres"]


def _stick_plan(cfg: ManoeuvreConfig, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Per flight step: the pilot's stick (0 while levelling) and a levelling flag."""
    k_set, k_ramp, k_hold, k_free = (int(round(v / cfg.dt)) for v in (
        cfg.settle_s, cfg.ramp_s, cfg.hold_s, cfg.free_s))
    # its own stream, so the noise of a log without free flight does not change
    rng = np.random.default_rng([int(seed), 1])
    free: list[np.ndarray] = []
    while sum(map(len, free)) < k_free:
        k = max(1, int(round(rng.uniform(0.05, 0.3) / cfg.dt)))
        free.append(np.full(k, rng.uniform(-cfg.free_stick, cfg.free_stick)))
    stick = [np.concatenate(free)[:k_free] if free else np.zeros(0)]
    level = [np.zeros(k_free, bool)]
    for m in range(cfg.n):
        d = 1.0 if m % 2 == 0 else -1.0
        stick += [np.zeros(k_set), d * np.arange(1, k_ramp + 1) / max(k_ramp, 1),
                  np.full(k_hold, d)]
        level += [np.ones(k_set, bool), np.zeros(k_ramp + k_hold, bool)]
    stick.append(np.zeros(k_set))
    level.append(np.ones(k_set, bool))
    return np.concatenate(stick), np.concatenate(level)


def _disturbance(rng: np.random.Generator, cfg: ManoeuvreConfig, k: int) -> np.ndarray:
    """Disturbance moment per step (k,) [N m]: white, or Ornstein-Uhlenbeck with bandwidth
    ``cfg.disturbance_hz`` and stationary std ``cfg.disturbance_Nm`` (exact discretization)."""
    from scipy.signal import lfilter

    white = rng.normal(0.0, cfg.disturbance_Nm, k)
    if cfg.disturbance_hz == 0:
        return white
    a = math.exp(-2.0 * math.pi * cfg.disturbance_hz * cfg.dt)
    x0 = white[0]                                   # start in the stationary distribution
    out, _ = lfilter([math.sqrt(1.0 - a * a)], [1.0, -a], white[1:], zi=[a * x0])
    return np.concatenate([[x0], out])


def _fly(model: PitchModel, cfg: ManoeuvreConfig, plan: np.ndarray, level: np.ndarray,
         noise: np.ndarray, dist: np.ndarray) -> tuple[np.ndarray, ...]:
    """Fly the stick ``plan`` (k,) through the rate loop, levelling where ``level``; the loop
    sees the gyro ``noise`` [rad/s] and the vehicle the disturbance ``dist`` [N m] per step.
    Returns the histories (k + 1 samples) of theta, q, rotor speeds, commands and stick."""
    from reach.simulate import Plant

    plant = Plant(model, cfg.dt, "exact")
    hover, k_fly = model.hover, plan.size
    lo, hi = model.rotor_min_eRPM, model.rotor_max_eRPM
    sp_full = math.radians(cfg.setpoint_deg_s)
    theta, q, w = np.zeros(1), np.zeros(1), hover[None, :].copy()
    th_h, q_h, w_h = np.empty(k_fly + 1), np.empty(k_fly + 1), np.empty((k_fly + 1, 4))
    c_h, s_h = np.empty((k_fly + 1, 4)), np.empty(k_fly + 1)
    integ, q_prev = 0.0, 0.0
    for i in range(k_fly):
        q_meas = float(q[0]) + noise[i]               # the FC's calibrated gyro
        if level[i]:
            wrapped = (float(theta[0]) + math.pi) % (2 * math.pi) - math.pi
            stick = float(np.clip(-cfg.level_gain * wrapped / sp_full, -cfg.level_stick,
                                  cfg.level_stick))
        else:
            stick = float(plan[i])
        err = stick * sp_full - q_meas
        duq = cfg.kp * err + cfg.ki * integ - cfg.kd * (q_meas - q_prev) / cfg.dt
        cmd = np.clip(hover + duq * model.signs / 4.0, lo, hi)
        if np.all((cmd > lo) & (cmd < hi)):           # anti-windup: integrate unsaturated
            integ += err * cfg.dt
        q_prev = q_meas
        th_h[i], q_h[i], w_h[i], c_h[i], s_h[i] = theta[0], q[0], w[0], cmd, stick
        theta, q, w = plant.step(theta, q, w, cmd[None, :])
        q = q + dist[i] * cfg.dt / model.inertia
    th_h[-1], q_h[-1], w_h[-1], c_h[-1], s_h[-1] = theta[0], q[0], w[0], c_h[-2], s_h[-2]
    return th_h, q_h, w_h, c_h, s_h


def fly_manoeuvres(model: PitchModel, seed: int = 0, config: ManoeuvreConfig | None = None
                   ) -> SynthLog:
    """Simulate a log of full-stick manoeuvres flown in rate mode (module docstring).

    The flight controller tracks the setpoint ``stick x setpoint_deg_s`` with a PID loop on the
    measured rate (derivative on the measurement); its output ``Uq`` is mixed as
    ``hover + Uq sign_i / 4`` and clipped to the rotor limits, so a large rate error commands
    the bang input (front rotors at the maximum, aft at the minimum, or the reverse). The model
    flies with the exact ZOH scheme. Between manoeuvres the pilot levels the vehicle (angle
    wrapped to [-180, 180) deg) with at most ``level_stick`` of stick; before the first one
    the pilot flies freely for ``free_s`` (partial-stick rate commands).

    Parameters
    ----------
    model : PitchModel
    seed : int
        Seeds the sensor noise and the disturbance.
    config : ManoeuvreConfig, optional

    Returns
    -------
    SynthLog
        One log (``n = 1``) with ``stick`` and ``theta``; ``acc`` is None (the flight starts on
        a stand).

    Examples
    --------
    >>> from sysid.models import load_model
    >>> log = fly_manoeuvres(load_model("neutral"), 0, ManoeuvreConfig(n=1, settle_s=0.5))
    >>> float(log.stick.max()), bool(log.q_true.max() > np.radians(1500))
    (1.0, True)
    """
    require_pitch_model(model, "fly_manoeuvres")
    cfg = config or ManoeuvreConfig()
    rng = np.random.default_rng(seed)
    hover = model.hover
    lo, hi = model.rotor_min_eRPM, model.rotor_max_eRPM
    plan, level = _stick_plan(cfg, seed)
    k_fly = plan.size
    noise = np.radians(rng.normal(0.0, cfg.gyro_noise_deg_s, k_fly + 1))
    th_h, q_h, w_h, c_h, s_h = _fly(model, cfg, plan, level, noise, _disturbance(rng, cfg, k_fly))
    k_gnd = int(round(cfg.ground_s / cfg.dt))
    K = k_gnd + k_fly + 1
    t = np.arange(K) * cfg.dt
    q_all = np.concatenate([np.zeros(k_gnd), q_h])
    th_all = np.concatenate([np.zeros(k_gnd), th_h])
    w_all = np.concatenate([np.broadcast_to(hover, (k_gnd, 4)), w_h])
    c_all = np.concatenate([np.broadcast_to(hover, (k_gnd, 4)), c_h])
    stick_all = np.concatenate([np.zeros(k_gnd), s_h])
    m_all = np.full(K, np.nan)
    m_all[k_gnd:] = model.moment(w_h)
    q_noise = np.concatenate([rng.normal(0.0, cfg.gyro_noise_deg_s, k_gnd),
                              np.degrees(noise)])
    q_meas = np.degrees(q_all) + cfg.gyro_bias_deg_s + q_noise
    w_meas = w_all + rng.normal(0.0, cfg.rotor_noise_eRPM, (K, 4))
    airborne = np.concatenate([np.zeros(k_gnd, bool), np.ones(k_fly + 1, bool)])
    idle = lo + 0.05 * (hi - lo)
    throttle = np.clip(cfg.hover_throttle * (c_all.mean(axis=1) - idle)
                       / (float(hover.mean()) - idle), 0.0, 1.0)
    return SynthLog(t, q_meas[:, None], w_meas[:, None], c_all[:, None], throttle[:, None],
                    None, q_all[:, None], m_all[:, None], airborne, model, cfg, (int(seed),),
                    stick=stick_all[:, None], theta=th_all[:, None])
