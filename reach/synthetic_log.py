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

Manoeuvre logs (:func:`fly_manoeuvres`, ``sfe sysid synth --manoeuvres N``) fly the model
closed loop instead: a rate-mode PID loop tracks ``stick x setpoint_deg_s`` (2000 deg/s at full
stick, as the thesis' validation flights), the pilot levels the vehicle between manoeuvres with
small stick inputs and then flies full-stick pitch-up and pitch-down manoeuvres in turn. They log
the pitch stick and the attitude besides the rates and rotors.

Logs are written as CSV (:meth:`SynthLog.csv_text`) or as Betaflight blackbox files
(:meth:`SynthLog.blackbox_bytes`, optionally without speed channels and with corrupt frames).
"""

from __future__ import annotations

import io
import math
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from sysid.blackbox_writer import encode_blackbox
from sysid.errors import InputError
from sysid.files import write_atomic
from sysid.models import UQ_SIGNS, PitchModel, require_pitch_model
from sysid.moment import COEFFICIENT_NAMES

__all__ = ["ManoeuvreConfig", "SynthConfig", "SynthLog", "fly_manoeuvres", "synthesize",
           "write_synth", "synth_truth"]

CSV_COLUMNS: tuple[str, ...] = ("time", "q", "w1", "w2", "w3", "w4", "cmd1", "cmd2", "cmd3",
                                "cmd4", "throttle", "ax", "ay", "az", "armed")
GROUNDS: tuple[str, ...] = ("stand", "idle")
ACC_1G = 2048          # accelerometer counts per g in the blackbox files written here
#: rate-loop answer to the landing's ringing, Uq per pitch rate [eRPM per rad/s]
LANDING_RATE_GAIN = 200.0


@dataclass(frozen=True)
class SynthConfig:
    """Excitation, phases and sensor parameters of a synthetic log.

    Attributes
    ----------
    duration_s : flight duration [s]
    dt : simulation and logging step [s] (1 kHz default)
    ground_s : time on the ground (or stand) before the flight, and after a landing [s]
    ground : ``"stand"`` (hover trim on a stand) or ``"idle"`` (idle rotors, take-off ramp)
    takeoff_s : take-off ramp from idle to hover on the ground [s] (``ground = "idle"`` only)
    landing_s : landing transient after the flight [s] (0 = the log ends in flight)
    idle_frac : idle rotor speed as a fraction of the rotor range above its minimum
    hover_throttle : throttle channel at hover, in (0, 1]
    doublet_uq : (min, max) doublet amplitude in ``Uq`` [eRPM]
    doublet_width_s : (min, max) half-width of a doublet [s]
    multisine_uq : peak amplitude of the multisine in ``Uq`` [eRPM]
    multisine_hz : (min, max) frequency band of the multisine [Hz]
    throttle_pulse : collective pulse amplitude per rotor [eRPM]
    gyro_noise_deg_s : white gyro noise std [deg/s]
    gyro_bias_deg_s : constant gyro bias [deg/s]
    rotor_noise_eRPM : white rotor-speed noise std [eRPM]
    acc_noise_g : white accelerometer noise std [g]
    disturbance_Nm : std of a white disturbance moment per step [N m] (0 = none)
    """

    duration_s: float = 30.0
    dt: float = 0.001
    ground_s: float = 1.0
    ground: str = "stand"
    takeoff_s: float = 0.5
    landing_s: float = 0.0
    idle_frac: float = 0.05
    hover_throttle: float = 0.4
    doublet_uq: tuple[float, float] = (300.0, 1500.0)
    doublet_width_s: tuple[float, float] = (0.05, 0.2)
    multisine_uq: float = 800.0
    multisine_hz: tuple[float, float] = (0.5, 8.0)
    throttle_pulse: float = 150.0
    gyro_noise_deg_s: float = 0.3
    gyro_bias_deg_s: float = 1.5
    rotor_noise_eRPM: float = 10.0
    acc_noise_g: float = 0.02
    disturbance_Nm: float = 0.005

    def __post_init__(self) -> None:
        for k in ("duration_s", "dt"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{k} = {v!r} is invalid: must be a finite number > 0 s")
        for k in ("ground_s", "takeoff_s", "landing_s"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"{k} = {v!r} is invalid: must be a finite number >= 0 s")
        if self.ground not in GROUNDS:
            raise InputError(f"ground = {self.ground!r} is invalid: choose one of "
                             f"{', '.join(GROUNDS)}")
        if not 0 < self.hover_throttle <= 1:
            raise InputError(f"hover_throttle = {self.hover_throttle!r} is invalid: must lie "
                             "in (0, 1]")

    @property
    def n_samples(self) -> float:
        """Samples of one log (all phases), as a float so that absurd durations do not
        overflow."""
        k_pre = self.ground_s / self.dt + (self.takeoff_s / self.dt if self.ground == "idle"
                                           else 0.0)
        k_post = (self.landing_s + self.ground_s) / self.dt if self.landing_s > 0 else 0.0
        return float(round(k_pre) + round(self.duration_s / self.dt) + 1 + round(k_post)) \
            if math.isfinite(k_pre + self.duration_s / self.dt + k_post) else math.inf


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
    cmd : (K, n, 4) commands [eRPM]; throttle : (K, n) in [0, 1]; acc : (K, n, 3) [g], or
    None on a stand (a fixed stand holds the vehicle: no flight evidence to log);
    q_true : (K, n) [rad/s]; moment_true : (K, n) [N m] (NaN off the flight);
    airborne : (K,) bool, True on the flight samples; stick : (K, n) pitch stick in [-1, 1]
    (positive nose up) and theta : (K, n) true attitude [rad], or None (open-loop logs)
    """

    t: np.ndarray
    q_deg_s: np.ndarray
    w: np.ndarray
    cmd: np.ndarray
    throttle: np.ndarray
    acc: np.ndarray | None
    q_true: np.ndarray
    moment_true: np.ndarray
    airborne: np.ndarray
    model: PitchModel
    config: SynthConfig | ManoeuvreConfig
    seeds: tuple[int, ...]
    stick: np.ndarray | None = None
    theta: np.ndarray | None = None

    def _provenance(self, j: int) -> str:
        m = self.model
        coeffs = " ".join(f"{k}={getattr(m, k)!r}" for k in COEFFICIENT_NAMES[m.structure])
        return (f"synthetic log: model={m.name} I_yy={m.I_yy!r} {coeffs} "
                f"tau_s={list(m.tau_s) if m.tau_s else None} seed={self.seeds[j]}")

    def csv_text(self, j: int = 0) -> str:
        """Log ``j`` in the CSV schema of :mod:`sysid.logs` (with ``#`` provenance lines)."""
        buf = io.StringIO()
        buf.write(f"# {self._provenance(j)}\n# config: {asdict(self.config)}\n")
        cols = [c for c in CSV_COLUMNS if self.acc is not None or c not in ("ax", "ay", "az")]
        acc = [] if self.acc is None else [self.acc[:, j]]
        extra, fmt = [], []
        if self.stick is not None:
            # the onboard attitude wraps to [-180, 180) deg
            att = (np.degrees(self.theta[:, j]) + 180.0) % 360.0 - 180.0
            cols, extra, fmt = cols + ["stick", "theta"], [self.stick[:, j], att], ["%.4f"] * 2
        buf.write(",".join(cols) + "\n")
        data = np.column_stack([self.t, self.q_deg_s[:, j], self.w[:, j], self.cmd[:, j],
                                self.throttle[:, j], *acc, np.ones(self.t.shape), *extra])
        np.savetxt(buf, data, delimiter=",", fmt=["%.6f", "%.5f"] + ["%.3f"] * 8 + ["%.4f"]
                   * (1 + 3 * len(acc)) + ["%d"] + fmt)
        return buf.getvalue()

    def blackbox_bytes(self, j: int = 0, speeds: bool = True, corrupt_frac: float = 0.0,
                       corrupt_seed: int = 0) -> bytes:
        """Log ``j`` as a Betaflight blackbox file (integer fields as Betaflight logs them).

        Parameters
        ----------
        j : int
            Which seed's log.
        speeds : bool
            Write the rotor speeds as ``eRPM[0..3]``; False leaves only the motor commands
            (a log without speed telemetry).
        corrupt_frac : float
            Fraction of frames, in [0, 0.5], replaced by garbage as seen in real logs: a gyro
            or motor value far outside its range, or a time stamp that goes backwards.
        corrupt_seed : int
            Seed of the choice of corrupt frames.
        """
        if not 0 <= corrupt_frac <= 0.5:
            raise InputError(f"corrupt_frac = {corrupt_frac!r} is invalid: must lie in [0, 0.5]")
        n = self.t.shape[0]
        main = {"loopIteration": np.arange(n), "time": np.round(self.t * 1e6).astype(np.int64)}
        main["gyroADC[0]"] = np.zeros(n, dtype=np.int64)
        main["gyroADC[1]"] = np.round(-self.q_deg_s[:, j]).astype(np.int64)   # nose down +
        main["gyroADC[2]"] = np.zeros(n, dtype=np.int64)
        main["rcCommand[3]"] = np.round(1000 + 1000 * self.throttle[:, j]).astype(np.int64)
        if self.stick is not None:   # Betaflight: positive rcCommand[1] is nose down
            main["rcCommand[1]"] = np.round(-500 * self.stick[:, j]).astype(np.int64)
        for i in range(4):
            main[f"motor[{i}]"] = np.round(self.cmd[:, j, i]).astype(np.int64)
        if speeds:
            for i in range(4):
                main[f"eRPM[{i}]"] = np.round(self.w[:, j, i]).astype(np.int64)
        for i in range(3 if self.acc is not None else 0):
            main[f"accSmooth[{i}]"] = np.round(self.acc[:, j, i] * ACC_1G).astype(np.int64)
        if corrupt_frac > 0:
            rng = np.random.default_rng(corrupt_seed)
            idx = rng.choice(np.arange(2, n), int(corrupt_frac * n), replace=False)
            kind = rng.integers(0, 3, idx.size)
            main["gyroADC[1]"][idx[kind == 0]] = 32000
            main["motor[2]"][idx[kind == 1]] = 60000
            main["time"][idx[kind == 2]] -= 5000
        lo, hi = self.model.rotor_min_eRPM, self.model.rotor_max_eRPM
        headers = {"Firmware revision": "sfe-workbench synthetic",
                   "motorOutput": f"{lo:.0f},{hi:.0f}",
                   "acc_1G": str(ACC_1G), "Craft name": self._provenance(j).replace(",", ";")}
        return encode_blackbox(main, {"flightModeFlags": np.ones(n, dtype=np.int64)}, headers)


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
    from reach.simulate import simulate

    cfg = config or SynthConfig()
    seeds = [seeds] if isinstance(seeds, int) else list(seeds)
    n = len(seeds)
    k_gnd, k_to, k_fly, k_post = _phase_lengths(cfg)
    rngs = [np.random.default_rng(s) for s in seeds]
    require_pitch_model(model, "synthesize")
    hover = model.hover
    lo, hi = model.rotor_min_eRPM, model.rotor_max_eRPM
    idle = lo + cfg.idle_frac * (hi - lo)
    cmd = np.empty((k_fly, n, 4))
    for j, rng in enumerate(rngs):
        duq, dw = excitation(cfg, rng, k_fly)
        cmd[:, j, :] = hover[None, :] + dw[:, None] + duq[:, None] * UQ_SIGNS[None, :] / 4.0
    cmd = np.clip(cmd, lo, hi)
    sim = simulate(model, cmd, cfg.dt, scheme="exact", history=True)
    # sim histories have k_fly + 1 samples; the command logged with sample i is the one applied
    # over [t_i, t_i+1) (the last sample repeats the last command)
    c_fly = np.concatenate([cmd, cmd[-1:]], axis=0)
    q_fly = sim.q.copy()
    m_fly = sim.moment.copy()
    w_fly = sim.w.copy()
    noise_q = np.empty((k_fly + 1, n))
    noise_w = np.empty((k_fly + 1, n, 4))
    extra = []
    for j, rng in enumerate(rngs):
        if cfg.disturbance_Nm > 0:
            d = rng.normal(0.0, cfg.disturbance_Nm, k_fly)
            q_fly[1:, j] += np.cumsum(d) * cfg.dt / model.I_yy
            m_fly[:-1, j] += d
        noise_q[:, j] = rng.normal(0.0, cfg.gyro_noise_deg_s, k_fly + 1)
        noise_w[:, j] = rng.normal(0.0, cfg.rotor_noise_eRPM, (k_fly + 1, 4))
        extra.append(np.random.default_rng([seeds[j], 1]))     # phases: a separate stream
    coll_hover = float(hover.mean())
    parts_w, parts_c, parts_q, parts_air, parts_acc = [], [], [], [], []
    # before the flight
    rest = hover if cfg.ground == "stand" else np.full(4, idle)
    pre_c = np.broadcast_to(rest, (k_gnd, n, 4))
    if k_to:
        ramp = np.linspace(0.0, 1.0, k_to, endpoint=False)[:, None]
        pre_c = np.concatenate([pre_c, np.broadcast_to(idle + ramp * (hover - idle)[None, :],
                                                       (n, k_to, 4)).transpose(1, 0, 2)])
    parts_c.append(pre_c)
    parts_w.append(_lag(pre_c, model, cfg.dt, pre_c[0] if len(pre_c) else hover))
    parts_q.append(np.zeros((pre_c.shape[0], n)))
    parts_air.append(np.zeros(pre_c.shape[0], dtype=bool))
    parts_acc.append(np.ones((pre_c.shape[0], n)))
    parts_c.append(c_fly)
    parts_w.append(w_fly)
    parts_q.append(q_fly)
    parts_air.append(np.ones(k_fly + 1, dtype=bool))
    parts_acc.append((w_fly ** 2).mean(axis=2) / float((hover ** 2).mean()))
    if k_post:
        k_land = int(round(cfg.landing_s / cfg.dt))
        tt = np.arange(1, k_post + 1) * cfg.dt
        # the ground stops the rotation; the frame rings (not caused by the rotors)
        ring = np.stack([r.uniform(4.0, 8.0) * r.choice([-1.0, 1.0]) for r in extra])
        q_post = (q_fly[-1][None] * np.exp(-tt / 0.02)[:, None]
                  + ring[None] * np.exp(-tt / 0.06)[:, None]
                  * np.sin(2 * np.pi * 12.0 * tt)[:, None])
        q_post[k_land:] = 0.0
        frac = np.minimum(1.0, tt / cfg.landing_s)[:, None, None]
        # throttle down to idle, while the rate loop answers the ringing: the rotors are excited
        # but the motion is the ground's
        react = -LANDING_RATE_GAIN * q_post[:, :, None] * UQ_SIGNS[None, None, :] / 4.0
        post_c = np.clip(c_fly[-1][None] + frac * (idle - c_fly[-1][None]) + react, lo, hi)
        parts_c.append(post_c)
        parts_w.append(_lag(post_c, model, cfg.dt, w_fly[-1]))
        parts_q.append(q_post)
        parts_air.append(np.zeros(k_post, dtype=bool))
        parts_acc.append(np.broadcast_to(1.0 + 4.0 * np.exp(-tt / 0.02)[:, None], (k_post, n)))
    cmd_all = np.ascontiguousarray(np.concatenate(parts_c))
    w_all = np.concatenate(parts_w)
    q_all = np.concatenate(parts_q)
    airborne = np.concatenate(parts_air)
    K = q_all.shape[0]
    t = np.arange(K) * cfg.dt
    k0 = pre_c.shape[0]
    m_all = np.full((K, n), np.nan)
    m_all[k0:k0 + k_fly + 1] = m_fly
    az = np.concatenate(parts_acc)
    q_meas = np.empty((K, n))
    w_meas = np.empty((K, n, 4))
    acc = np.zeros((K, n, 3))
    fly = slice(k0, k0 + k_fly + 1)
    for j, r in enumerate(extra):
        nq = r.normal(0.0, cfg.gyro_noise_deg_s, K)
        nq[fly] = noise_q[:, j]
        nw = r.normal(0.0, cfg.rotor_noise_eRPM, (K, 4))
        nw[fly] = noise_w[:, j]
        q_meas[:, j] = np.degrees(q_all[:, j]) + cfg.gyro_bias_deg_s + nq
        w_meas[:, j] = w_all[:, j] + nw
        acc[:, j] = r.normal(0.0, cfg.acc_noise_g, (K, 3))
        acc[:, j, 2] += az[:, j]
    throttle = np.clip(cfg.hover_throttle * (cmd_all.mean(axis=2) - idle)
                       / (coll_hover - idle), 0.0, 1.0)
    return SynthLog(t, q_meas, w_meas, cmd_all, throttle, None if cfg.ground == "stand" else acc,
                    q_all, m_all, airborne, model, cfg, tuple(seeds))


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


@dataclass(frozen=True)
class ManoeuvreConfig:
    """Full-stick manoeuvres flown through a rate-mode PID loop (:func:`fly_manoeuvres`).

    Attributes
    ----------
    n : manoeuvres, alternating pitch up (first) and pitch down
    dt : simulation and logging step [s]
    ground_s : time on a stand at hover trim before the flight (gyro bias window) [s]
    free_s : free flight before the first manoeuvre: rate commands of random size (at most
        ``free_stick`` of full deflection, zero mean) held for random 0.05-0.3 s, as a pilot
        flies between manoeuvres; data an identification can use when the manoeuvres are
        held out [s]
    free_stick : largest stick of the free flight, fraction of full deflection
    settle_s : levelled flight before each manoeuvre and after the last [s]
    hold_s : full stick held [s]
    ramp_s : stick travel from centre to full deflection [s] (0 = a step)
    setpoint_deg_s : pitch-rate setpoint at full stick [deg/s]
    kp : proportional gain [eRPM of Uq per rad/s of rate error]
    ki : integral gain [eRPM per rad]
    kd : derivative gain on the measured rate [eRPM per rad/s^2]
    level_gain : the pilot's levelling between manoeuvres, rate per angle [1/s]
    level_stick : largest stick of the levelling, fraction of full deflection
    hover_throttle : throttle channel at hover, in (0, 1]
    gyro_noise_deg_s, gyro_bias_deg_s, rotor_noise_eRPM, disturbance_Nm : as
        :class:`SynthConfig` (the loop sees the noisy gyro)
    disturbance_hz : 0 (default): the disturbance is white, ``disturbance_Nm`` per step; > 0:
        a coloured moment (Ornstein-Uhlenbeck, first order) with bandwidth ``disturbance_hz``
        [Hz] and stationary std ``disturbance_Nm`` [N m], as propwash that the rate loop
        rejects: the closed-loop case in which equation-error OLS is biased (science §10)
    """

    n: int = 10
    dt: float = 0.001
    ground_s: float = 1.0
    free_s: float = 0.0
    free_stick: float = 0.3
    settle_s: float = 2.5
    hold_s: float = 0.3
    ramp_s: float = 0.0
    setpoint_deg_s: float = 2000.0
    kp: float = 500.0
    ki: float = 1000.0
    kd: float = 10.0
    level_gain: float = 4.0
    level_stick: float = 0.1
    hover_throttle: float = 0.4
    gyro_noise_deg_s: float = 0.3
    gyro_bias_deg_s: float = 1.5
    rotor_noise_eRPM: float = 10.0
    disturbance_Nm: float = 0.002
    disturbance_hz: float = 0.0

    def __post_init__(self) -> None:
        if isinstance(self.n, bool) or not isinstance(self.n, (int, np.integer)) or self.n < 1:
            raise InputError(f"n = {self.n!r} is invalid: need an integer >= 1 manoeuvres")
        for k in ("dt", "settle_s", "hold_s", "setpoint_deg_s"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v > 0):
                raise InputError(f"{k} = {v!r} is invalid: must be a finite number > 0")
        for k in ("ground_s", "free_s", "ramp_s", "kp", "ki", "kd", "level_gain",
                  "gyro_noise_deg_s", "rotor_noise_eRPM", "disturbance_Nm", "disturbance_hz"):
            v = getattr(self, k)
            if not (math.isfinite(v) and v >= 0):
                raise InputError(f"{k} = {v!r} is invalid: must be a finite number >= 0")
        if not 0 < self.free_stick < 1:
            raise InputError(f"free_stick = {self.free_stick!r} is invalid: must lie in (0, 1)")
        if not 0 < self.level_stick < 1:
            raise InputError(f"level_stick = {self.level_stick!r} is invalid: must lie in (0, 1)")
        if not 0 < self.hover_throttle <= 1:
            raise InputError(f"hover_throttle = {self.hover_throttle!r} is invalid: must lie "
                             "in (0, 1]")

    @property
    def n_samples(self) -> float:
        """Samples of the log, as a float (no overflow for absurd settings)."""
        k = [v / self.dt for v in (self.ground_s, self.settle_s, self.ramp_s, self.hold_s,
                                   self.free_s)]
        if not all(math.isfinite(v) for v in k):
            return math.inf
        g, st, r, h, f = (round(v) for v in k)
        return float(g + f + self.n * (st + r + h) + st + 1)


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
    from reach.simulate import Plant

    cfg = config or ManoeuvreConfig()
    rng = np.random.default_rng(seed)
    plant = Plant(model, cfg.dt, "exact")
    hover = model.hover
    lo, hi = model.rotor_min_eRPM, model.rotor_max_eRPM
    sp_full = math.radians(cfg.setpoint_deg_s)
    plan, level = _stick_plan(cfg, seed)
    k_fly = plan.size
    noise = np.radians(rng.normal(0.0, cfg.gyro_noise_deg_s, k_fly + 1))
    dist = _disturbance(rng, cfg, k_fly)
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
        cmd = np.clip(hover + duq * UQ_SIGNS / 4.0, lo, hi)
        if np.all((cmd > lo) & (cmd < hi)):           # anti-windup: integrate unsaturated
            integ += err * cfg.dt
        q_prev = q_meas
        th_h[i], q_h[i], w_h[i], c_h[i], s_h[i] = theta[0], q[0], w[0], cmd, stick
        theta, q, w = plant.step(theta, q, w, cmd[None, :])
        q = q + dist[i] * cfg.dt / model.I_yy
    th_h[-1], q_h[-1], w_h[-1], c_h[-1], s_h[-1] = theta[0], q[0], w[0], c_h[-2], s_h[-2]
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
