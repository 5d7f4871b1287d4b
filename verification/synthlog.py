"""Synthetic flight logs for identification round trips (`sfe sysid synth`).

The pitch model is flown open loop with :func:`reach.simulate.simulate` (explicit rotor
commands, per-motor lags, exact ZOH scheme). A log has two parts:

1. ``ground_s`` seconds at rest on a stand with the rotors at hover trim (``q = 0``): the
   stationary window for the gyro bias;
2. the flight from hover trim under an excitation schedule that cycles through pitch doublets
   (random amplitude and width), a multisine on ``Uq`` and collective throttle pulses.

Measurement model: gyro ``q_meas = q + bias + white noise`` [deg/s], rotor speeds
``w_meas = w + white noise`` [eRPM], commands exact. An optional white disturbance moment
(per step, std ``disturbance_Nm``) enters ``q`` by superposition: the pitch dynamics are linear
in ``q`` and the moment depends only on the rotor speeds, so ``q = q_sim + cumsum(d) dt / I_yy``
is the exact response to the disturbance without a second simulator.
"""

from __future__ import annotations

import io
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from reach.simulate import simulate
from sysid.models import UQ_SIGNS, PitchModel
from verification.io import write_text

CSV_COLUMNS: tuple[str, ...] = ("time", "q", "w1", "w2", "w3", "w4",
                                "cmd1", "cmd2", "cmd3", "cmd4")


@dataclass(frozen=True)
class SynthConfig:
    """Excitation and sensor parameters of a synthetic log.

    Attributes
    ----------
    duration_s : flight duration after the ground segment [s]
    dt : simulation and logging step [s] (1 kHz default)
    ground_s : stationary segment before the flight [s]
    doublet_uq : (min, max) doublet amplitude in ``Uq`` [eRPM]
    doublet_width_s : (min, max) half-width of a doublet [s]
    multisine_uq : peak amplitude of the multisine in ``Uq`` [eRPM]
    multisine_hz : (min, max) frequency band of the multisine [Hz]
    throttle_pulse : collective pulse amplitude per rotor [eRPM]
    gyro_noise_deg_s : white gyro noise std [deg/s]
    gyro_bias_deg_s : constant gyro bias [deg/s]
    rotor_noise_eRPM : white rotor-speed noise std [eRPM]
    disturbance_Nm : std of a white disturbance moment per step [N m] (0 = none)
    """

    duration_s: float = 30.0
    dt: float = 0.001
    ground_s: float = 1.0
    doublet_uq: tuple[float, float] = (300.0, 1500.0)
    doublet_width_s: tuple[float, float] = (0.05, 0.2)
    multisine_uq: float = 800.0
    multisine_hz: tuple[float, float] = (0.5, 8.0)
    throttle_pulse: float = 150.0
    gyro_noise_deg_s: float = 0.3
    gyro_bias_deg_s: float = 1.5
    rotor_noise_eRPM: float = 10.0
    disturbance_Nm: float = 0.005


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


@dataclass(frozen=True)
class SynthLog:
    """Synthetic logs of ``n`` seeds sampled every ``dt``.

    Attributes
    ----------
    t : (K,) [s]; q_deg_s : (K, n) measured pitch rate; w : (K, n, 4) measured rotor speeds;
    cmd : (K, n, 4) commands [eRPM]; q_true : (K, n) [rad/s]; moment_true : (K, n) [N m]
    """

    t: np.ndarray
    q_deg_s: np.ndarray
    w: np.ndarray
    cmd: np.ndarray
    q_true: np.ndarray
    moment_true: np.ndarray
    model: PitchModel
    config: SynthConfig
    seeds: tuple[int, ...]

    def csv_text(self, j: int = 0) -> str:
        """Log ``j`` in the CSV schema of :mod:`sysid.logs` (with ``#`` provenance lines)."""
        buf = io.StringIO()
        cfg = asdict(self.config)
        buf.write(f"# synthetic log: model={self.model.name} I_yy={self.model.I_yy!r} "
                  f"M0={self.model.M0!r} M1={self.model.M1!r} M2={self.model.M2!r} "
                  f"tau_s={list(self.model.tau_s) if self.model.tau_s else None} "
                  f"seed={self.seeds[j]}\n# config: {cfg}\n")
        buf.write(",".join(CSV_COLUMNS) + "\n")
        data = np.column_stack([self.t, self.q_deg_s[:, j], self.w[:, j], self.cmd[:, j]])
        np.savetxt(buf, data, delimiter=",", fmt=["%.6f", "%.5f"] + ["%.3f"] * 8)
        return buf.getvalue()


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
    """
    cfg = config or SynthConfig()
    seeds = [seeds] if isinstance(seeds, int) else list(seeds)
    if not cfg.duration_s > 0 or not cfg.dt > 0 or cfg.ground_s < 0:
        raise ValueError("duration_s and dt must be > 0 s and ground_s >= 0 s")
    n = len(seeds)
    k_fly = int(round(cfg.duration_s / cfg.dt))
    k_gnd = int(round(cfg.ground_s / cfg.dt))
    rngs = [np.random.default_rng(s) for s in seeds]
    hover = model.hover
    cmd = np.empty((k_fly, n, 4))
    for j, rng in enumerate(rngs):
        duq, dw = excitation(cfg, rng, k_fly)
        cmd[:, j, :] = hover[None, :] + dw[:, None] + duq[:, None] * UQ_SIGNS[None, :] / 4.0
    cmd = np.clip(cmd, model.rotor_min_eRPM, model.rotor_max_eRPM)
    sim = simulate(model, cmd, cfg.dt, scheme="exact", history=True)
    # sim histories have k_fly + 1 samples; the command logged with sample i is the one applied
    # over [t_i, t_i+1) (the last sample repeats the last command)
    cmd_log = np.concatenate([cmd, cmd[-1:]], axis=0)
    q = sim.q.copy()
    moment = sim.moment.copy()
    for j, rng in enumerate(rngs):
        if cfg.disturbance_Nm > 0:
            d = rng.normal(0.0, cfg.disturbance_Nm, k_fly)
            q[1:, j] += np.cumsum(d) * cfg.dt / model.I_yy
            moment[:-1, j] += d
    # ground segment in front
    K = k_gnd + k_fly + 1
    t = np.arange(K) * cfg.dt
    q_all = np.concatenate([np.zeros((k_gnd, n)), q], axis=0)
    m_all = np.concatenate([np.full((k_gnd, n), np.nan), moment], axis=0)
    w_all = np.concatenate([np.broadcast_to(hover, (k_gnd, n, 4)), sim.w], axis=0)
    c_all = np.concatenate([np.broadcast_to(hover, (k_gnd, n, 4)), cmd_log], axis=0)
    q_meas = np.empty((K, n))
    w_meas = np.empty((K, n, 4))
    for j, rng in enumerate(rngs):
        q_meas[:, j] = (np.degrees(q_all[:, j]) + cfg.gyro_bias_deg_s
                        + rng.normal(0.0, cfg.gyro_noise_deg_s, K))
        w_meas[:, j] = w_all[:, j] + rng.normal(0.0, cfg.rotor_noise_eRPM, (K, 4))
    return SynthLog(t, q_meas, w_meas, np.ascontiguousarray(c_all), q_all, m_all, model, cfg,
                    tuple(seeds))


def write_synth_csv(path: str | Path, model: PitchModel, seed: int = 0,
                    config: SynthConfig | None = None) -> Path:
    """Simulate one synthetic log and write it atomically as CSV.

    Parameters
    ----------
    path : str or Path
    model : PitchModel
    seed : int
    config : SynthConfig, optional

    Returns
    -------
    Path of the written file.
    """
    log = synthesize(model, seed, config)
    return write_text(Path(path), log.csv_text(0))


def truth(model: PitchModel) -> dict[str, float]:
    """The parameters a fit of a synthetic log should recover."""
    out = {"M0": model.M0, "M1": model.M1, "M2": model.M2, "I_yy": model.I_yy}
    if model.tau_s is not None:
        out.update({f"tau{i + 1}_s": float(t) for i, t in enumerate(model.tau_s)})
    return {k: float(v) for k, v in out.items() if math.isfinite(v)}
