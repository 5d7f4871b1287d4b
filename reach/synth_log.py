"""A synthetic log in memory (:class:`SynthLog`) and its writers: the workbench CSV schema and
Betaflight blackbox files."""

from __future__ import annotations

import io
from dataclasses import asdict, dataclass

import numpy as np

from reach.synth_config import ManoeuvreConfig, SynthConfig
from sysid.blackbox_writer import encode_blackbox
from sysid.errors import InputError
from sysid.models import PitchModel
from sysid.moment import COEFFICIENT_NAMES

__all__ = ["SynthLog", "CSV_COLUMNS", "ACC_1G"]

CSV_COLUMNS: tuple[str, ...] = ("time", "q", "w1", "w2", "w3", "w4", "cmd1", "cmd2", "cmd3",
                                "cmd4", "throttle", "ax", "ay", "az", "armed")
ACC_1G = 2048          # accelerometer counts per g in the blackbox files written here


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
        """Log ``j`` in the CSV schema of :mod:`sysid.csv_log` (with ``#`` provenance lines)."""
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
                       corrupt_seed: int = 0, headers: dict | None = None) -> bytes:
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
        headers : dict, optional
            Extra header lines ``name -> value`` (lists as comma-separated text), e.g. the
            rate settings ``rc_rates``, ``rc_expo``, ``rates``, ``rates_type`` and
            ``pitchPID`` that ``sfe protect`` replays a log with.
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
        lines = {"Firmware revision": "sfe-workbench synthetic",
                 "motorOutput": f"{lo:.0f},{hi:.0f}",
                 "acc_1G": str(ACC_1G), "Craft name": self._provenance(j).replace(",", ";"),
                 **(headers or {})}
        return encode_blackbox(main, {"flightModeFlags": np.ones(n, dtype=np.int64)}, lines)
