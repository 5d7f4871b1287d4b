"""Synthetic flight logs for identification round trips (`sfe sysid synth`,
:func:`sysid.fit_log`). They live in ``reach`` because they fly a model with the simulator;
``sysid`` (the lowest layer) only reads and fits logs.

The pitch model is flown open loop with :func:`reach.simulate.simulate` (explicit rotor
commands, per-motor lags, exact ZOH scheme) under an excitation schedule that cycles through
pitch doublets (random amplitude and width), a multisine on ``Uq`` and collective throttle
pulses. Around the flight, :attr:`SynthConfig.ground` chooses what the log holds first:

* ``"stand"``: ``ground_s`` seconds at rest on a stand with the rotors at hover trim (``q = 0``),
  the stationary window for the gyro bias;
* ``"idle"``: a real start: ``ground_s`` on the ground with the rotors at idle, then a take-off
  ramp of ``takeoff_s`` from idle to hover while the vehicle still sits on the ground.

``landing_s > 0`` appends a landing: at touchdown the ground stops the rotation (``q`` decays
with a ringing of the frame that the rotors do not cause, and the accelerometer spikes), the
rotors ramp to idle while the rate loop answers the ringing (``Uq = -LANDING_RATE_GAIN q``, so
the rotors are excited but do not cause the motion), and the vehicle rests for ``ground_s``.
Only the flight obeys the model; ground, take-off and landing samples are what a fit must
exclude.

Measurement model: gyro ``q_meas = q + bias + white noise`` [deg/s], rotor speeds
``w_meas = w + white noise`` [eRPM], commands exact, throttle ``hover_throttle`` times the
collective command over its hover value (0 at idle), specific force ``az = mean(w^2) /
mean(hover^2)`` [g] in flight (thrust grows with the square of the speed; 1 g on the ground)
with white noise. An optional white disturbance moment (per step, std ``disturbance_Nm``) enters
``q`` by superposition: the pitch dynamics are linear in ``q`` and the moment depends only on
the rotor speeds, so ``q = q_sim + cumsum(d) dt / I_yy`` is the exact response to the
disturbance without a second simulator. The flight part depends only on the seed, whatever
the phases around it.

Manoeuvre logs (:func:`reach.synth_manoeuvres.fly_manoeuvres`, ``sfe sysid synth --manoeuvres
N``) fly the model closed loop instead: a rate-mode PID loop tracks ``stick x setpoint_deg_s``
(2000 deg/s at full stick, as the thesis' validation flights), the pilot levels the vehicle
between manoeuvres with small stick inputs and then flies full-stick pitch-up and pitch-down
manoeuvres in turn. They log the pitch stick and the attitude besides the rates and rotors.

Logs are written as CSV (:meth:`SynthLog.csv_text`) or as Betaflight blackbox files
(:meth:`SynthLog.blackbox_bytes`, optionally without speed channels and with corrupt frames).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from reach.synth_config import GROUNDS, ManoeuvreConfig, SynthConfig
from reach.synth_log import SynthLog
from reach.synth_manoeuvres import fly_manoeuvres
from sysid.errors import InputError
from sysid.files import write_atomic
from sysid.models import PitchModel, require_pitch_model
from sysid.moment import COEFFICIENT_NAMES

__all__ = ["ManoeuvreConfig", "SynthConfig", "SynthLog", "fly_manoeuvres", "synthesize",
           "write_synth", "synth_truth", "GROUNDS"]

#: rate-loop answer to the landing's ringing, Uq per pitch rate [eRPM per rad/s]
LANDING_RATE_GAIN = 200.0


def excitation(cfg: SynthConfig, rng: np.random.Generator, n_steps: int
               ) -> tuple[np.ndarray, np.ndarray]:
    """Open-loop excitation ``(dUq, dW)`` per step, shapes (n_steps,) each [eRPM].

    Blocks of 4 s cycle: doublets, multisine, throttle pulses, doublets, ... Doublets are
    zero-mean (+a for one half-width, -a for the next) separated by quiet gaps, with a random
    sign and amplitude; the multisine has Schroeder phases over ``multisine_hz``.
    """
    dt = cfg.dt
    duq = np.zeros(n_steps)
    dw = np.zeros(n_steps)
    block = int(round(4.0 / dt))
    kinds = ("doublets", "multisine", "doublets", "throttle")
    for b, start in enumerate(range(0, n_steps, block)):
        stop = min(n_steps, start + block)
        kind = kinds[b % len(kinds)]
        if kind == "doublets":
            k = start + int(round(0.2 / dt))
            while k < stop:
                a = rng.uniform(*cfg.doublet_uq) * rng.choice([-1.0, 1.0])
                h = int(round(rng.uniform(*cfg.doublet_width_s) / dt))
                if k + 2 * h >= stop:
                    break
                duq[k:k + h] = a
                duq[k + h:k + 2 * h] = -a
                k += 2 * h + int(round(rng.uniform(0.3, 0.7) / dt))
        elif kind == "multisine":
            f = np.linspace(*cfg.multisine_hz, 12)
            m = len(f)
            phase = -np.pi * np.arange(1, m + 1) * np.arange(m) / m       # Schroeder
            tt = np.arange(stop - start) * dt
            s = np.sin(2 * np.pi * f[None, :] * tt[:, None] + phase[None, :]).sum(axis=1)
            ramp = np.minimum(1.0, np.minimum(tt, tt[-1] - tt) / 0.2)
            duq[start:stop] = cfg.multisine_uq * ramp * s / np.max(np.abs(s))
        else:
            k = start + int(round(0.2 / dt))
            while k < stop:
                h = int(round(rng.uniform(0.2, 0.5) / dt))
                dw[k:min(stop, k + h)] = cfg.throttle_pulse * rng.choice([-1.0, 1.0])
                k += h + int(round(rng.uniform(0.3, 0.6) / dt))
    return duq, dw


def _phase_lengths(cfg: SynthConfig) -> tuple[int, int, int, int]:
    """Samples of: ground before, take-off ramp, flight steps, landing + rest."""
    k_gnd = int(round(cfg.ground_s / cfg.dt))
    k_to = int(round(cfg.takeoff_s / cfg.dt)) if cfg.ground == "idle" else 0
    k_fly = int(round(cfg.duration_s / cfg.dt))
    k_post = int(round((cfg.landing_s + cfg.ground_s) / cfg.dt)) if cfg.landing_s > 0 else 0
    return k_gnd, k_to, k_fly, k_post


def synthesize(model: PitchModel, seeds: list[int] | int = 0,
               config: SynthConfig | None = None) -> SynthLog:
    """Simulate synthetic logs for one or several seeds in one vectorized run.

    Parameters
    ----------
    model : PitchModel
        Needs ``tau_s`` for lagged rotors (without it the rotors follow the commands).
    seeds : int or list of int
        One log per seed; each seed fixes its excitation and its noise.
    config : SynthConfig, optional

    Returns
    -------
    SynthLog

    Examples
    --------
    >>> from sysid.models import load_model
    >>> log = synthesize(load_model("neutral"), 0, SynthConfig(duration_s=1.0))
    >>> log.t.shape, log.w.shape, float(log.t[-1])
    ((2001,), (2001, 1, 4), 2.0)
    """
    cfg = config or SynthConfig()
    seeds = [seeds] if isinstance(seeds, int) else list(seeds)
    require_pitch_model(model, "synthesize")
    k_gnd, k_to, k_fly, k_post = _phase_lengths(cfg)
    lo, hi = model.rotor_min_eRPM, model.rotor_max_eRPM
    idle = lo + cfg.idle_frac * (hi - lo)
    flight, m_fly, noise = _flight(model, cfg, [np.random.default_rng(s) for s in seeds], k_fly)
    extra = [np.random.default_rng([s, 1]) for s in seeds]      # phases: a separate stream
    parts = [_before(model, cfg, len(seeds), k_gnd, k_to, idle), flight]
    if k_post:
        parts.append(_landing(model, cfg, flight, extra, k_post, idle))
    whole = _Part(*(np.concatenate(a) for a in zip(*parts)))
    K = whole.q.shape[0]
    k0 = parts[0].q.shape[0]
    m_all = np.full((K, len(seeds)), np.nan)
    m_all[k0:k0 + k_fly + 1] = m_fly
    q_meas, w_meas, acc = _measure(cfg, whole, noise, extra, slice(k0, k0 + k_fly + 1))
    throttle = np.clip(cfg.hover_throttle * (whole.c.mean(axis=2) - idle)
                       / (float(model.hover.mean()) - idle), 0.0, 1.0)
    return SynthLog(np.arange(K) * cfg.dt, q_meas, w_meas, np.ascontiguousarray(whole.c),
                    throttle, None if cfg.ground == "stand" else acc, whole.q, m_all,
                    whole.airborne, model, cfg, tuple(seeds))


class _Part(NamedTuple):
    """One phase of the synthetic logs: commands and speeds (k, n, 4) [eRPM], true rate (k, n)
    [rad/s], airborne flags (k,), and the vertical specific force (k, n) [g]."""

    c: np.ndarray
    w: np.ndarray
    q: np.ndarray
    airborne: np.ndarray
    az: np.ndarray


def _flight(model: PitchModel, cfg: SynthConfig, rngs: list, k_fly: int
            ) -> tuple[_Part, np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """The flight of every seed: its phase, true moment (k_fly + 1, n) [N m] and the gyro and
    rotor noise drawn from each seed's stream (its excitation first)."""
    from reach.simulate import simulate

    n, hover = len(rngs), model.hover
    cmd = np.empty((k_fly, n, 4))
    for j, rng in enumerate(rngs):
        duq, dw = excitation(cfg, rng, k_fly)
        cmd[:, j, :] = hover[None, :] + dw[:, None] + duq[:, None] * model.signs[None, :] / 4.0
    cmd = np.clip(cmd, model.rotor_min_eRPM, model.rotor_max_eRPM)
    sim = simulate(model, cmd, cfg.dt, scheme="exact", history=True)
    # sim histories have k_fly + 1 samples; the command logged with sample i is the one applied
    # over [t_i, t_i+1) (the last sample repeats the last command)
    q_fly, m_fly, w_fly = sim.q.copy(), sim.moment.copy(), sim.w.copy()
    noise_q = np.empty((k_fly + 1, n))
    noise_w = np.empty((k_fly + 1, n, 4))
    for j, rng in enumerate(rngs):
        if cfg.disturbance_Nm > 0:
            d = rng.normal(0.0, cfg.disturbance_Nm, k_fly)
            q_fly[1:, j] += np.cumsum(d) * cfg.dt / model.inertia
            m_fly[:-1, j] += d
        noise_q[:, j] = rng.normal(0.0, cfg.gyro_noise_deg_s, k_fly + 1)
        noise_w[:, j] = rng.normal(0.0, cfg.rotor_noise_eRPM, (k_fly + 1, 4))
    az = (w_fly ** 2).mean(axis=2) / float((hover ** 2).mean())
    part = _Part(np.concatenate([cmd, cmd[-1:]], axis=0), w_fly, q_fly,
                 np.ones(k_fly + 1, dtype=bool), az)
    return part, m_fly, (noise_q, noise_w)


def _before(model: PitchModel, cfg: SynthConfig, n: int, k_gnd: int, k_to: int, idle: float
            ) -> _Part:
    """Ground (or stand) before the flight, with the take-off ramp from idle when on the ground."""
    hover = model.hover
    rest = hover if cfg.ground == "stand" else np.full(4, idle)
    c = np.broadcast_to(rest, (k_gnd, n, 4))
    if k_to:
        ramp = np.linspace(0.0, 1.0, k_to, endpoint=False)[:, None]
        c = np.concatenate([c, np.broadcast_to(idle + ramp * (hover - idle)[None, :],
                                               (n, k_to, 4)).transpose(1, 0, 2)])
    k = c.shape[0]
    return _Part(c, _lag(c, model, cfg.dt, c[0] if k else hover), np.zeros((k, n)),
                 np.zeros(k, dtype=bool), np.ones((k, n)))


def _landing(model: PitchModel, cfg: SynthConfig, flight: _Part, extra: list, k_post: int,
             idle: float) -> _Part:
    """Touchdown after the flight, the ramp to idle and the rest (module docstring)."""
    n = flight.q.shape[1]
    k_land = int(round(cfg.landing_s / cfg.dt))
    tt = np.arange(1, k_post + 1) * cfg.dt
    # the ground stops the rotation; the frame rings (not caused by the rotors)
    ring = np.stack([r.uniform(4.0, 8.0) * r.choice([-1.0, 1.0]) for r in extra])
    q_post = (flight.q[-1][None] * np.exp(-tt / 0.02)[:, None]
              + ring[None] * np.exp(-tt / 0.06)[:, None] * np.sin(2 * np.pi * 12.0 * tt)[:, None])
    q_post[k_land:] = 0.0
    frac = np.minimum(1.0, tt / cfg.landing_s)[:, None, None]
    # throttle down to idle, while the rate loop answers the ringing: the rotors are excited
    # but the motion is the ground's
    react = -LANDING_RATE_GAIN * q_post[:, :, None] * model.signs[None, None, :] / 4.0
    last = flight.c[-1][None]
    c = np.clip(last + frac * (idle - last) + react, model.rotor_min_eRPM, model.rotor_max_eRPM)
    return _Part(c, _lag(c, model, cfg.dt, flight.w[-1]), q_post, np.zeros(k_post, dtype=bool),
                 np.broadcast_to(1.0 + 4.0 * np.exp(-tt / 0.02)[:, None], (k_post, n)))


def _measure(cfg: SynthConfig, whole: _Part, noise: tuple[np.ndarray, np.ndarray], extra: list,
             fly: slice) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Measured gyro [deg/s] (K, n), rotor speeds (K, n, 4) and specific force (K, n, 3) [g];
    the flight's noise is the one drawn with it, the rest comes from the phase streams."""
    K, n = whole.q.shape
    q_meas, w_meas, acc = np.empty((K, n)), np.empty((K, n, 4)), np.zeros((K, n, 3))
    for j, r in enumerate(extra):
        nq = r.normal(0.0, cfg.gyro_noise_deg_s, K)
        nq[fly] = noise[0][:, j]
        nw = r.normal(0.0, cfg.rotor_noise_eRPM, (K, 4))
        nw[fly] = noise[1][:, j]
        q_meas[:, j] = np.degrees(whole.q[:, j]) + cfg.gyro_bias_deg_s + nq
        w_meas[:, j] = whole.w[:, j] + nw
        acc[:, j] = r.normal(0.0, cfg.acc_noise_g, (K, 3))
        acc[:, j, 2] += whole.az[:, j]
    return q_meas, w_meas, acc


def _lag(cmd: np.ndarray, model: PitchModel, dt: float, w0: np.ndarray) -> np.ndarray:
    """Rotor speeds of commands ``cmd`` (K, n, 4) through the model's lags (exact ZOH)."""
    from scipy.signal import lfilter

    if cmd.shape[0] == 0:
        return cmd.copy()
    if model.tau_s is None:
        return np.array(cmd, dtype=float)
    w0 = np.broadcast_to(np.asarray(w0, float), cmd.shape[1:])
    out = np.empty(cmd.shape)
    for i, tau in enumerate(model.tau_s):
        a = math.exp(-dt / tau)
        # y[k] = a y[k-1] + (1 - a) u[k-1], y[-1] = w0: the state before the first command
        y, _ = lfilter([0.0, 1.0 - a], [1.0, -a], cmd[:, :, i], axis=0,
                       zi=(a * w0[:, i])[None, :])
        out[:, :, i] = y
    out[0] = w0
    return out


def write_synth(path: str | Path, model: PitchModel, seed: int = 0,
                config: SynthConfig | ManoeuvreConfig | None = None, fmt: str = "csv",
                speeds: bool = True, corrupt_frac: float = 0.0) -> Path:
    """Simulate one synthetic log and write it atomically.

    Parameters
    ----------
    path : str or Path
    model : PitchModel
    seed : int
    config : SynthConfig or ManoeuvreConfig, optional
        A :class:`ManoeuvreConfig` flies full-stick manoeuvres (:func:`fly_manoeuvres`).
    fmt : {"csv", "blackbox"}
    speeds, corrupt_frac : see :meth:`SynthLog.blackbox_bytes` (blackbox only)

    Returns
    -------
    Path of the written file.
    """

    if fmt not in ("csv", "blackbox"):
        raise InputError(f"fmt = {fmt!r} is invalid: choose csv or blackbox")
    if fmt == "csv" and (not speeds or corrupt_frac):
        raise InputError("a CSV log always holds the rotor speeds and no corrupt frames: use "
                         "fmt='blackbox' for speeds=False or corrupt_frac > 0")
    log = (fly_manoeuvres(model, seed, config) if isinstance(config, ManoeuvreConfig)
           else synthesize(model, seed, config))
    data = (log.csv_text(0).encode() if fmt == "csv"
            else log.blackbox_bytes(0, speeds=speeds, corrupt_frac=corrupt_frac,
                                    corrupt_seed=seed))
    return write_atomic(Path(path), data)


def synth_truth(model: PitchModel) -> dict[str, float]:
    """The parameters a fit of a synthetic log of ``model`` should recover (SI, eRPM)."""
    require_pitch_model(model, "synth_truth")
    out = {k: getattr(model, k) for k in COEFFICIENT_NAMES[model.structure]}
    out["I_yy"] = model.I_yy
    if model.tau_s is not None:
        out.update({f"tau{i + 1}_s": float(t) for i, t in enumerate(model.tau_s)})
    return {k: float(v) for k, v in out.items() if math.isfinite(v)}
