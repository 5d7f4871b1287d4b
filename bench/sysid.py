"""Identification benchmark: parse + fit throughput of flight logs.

Target (issue 8): a 137 s, 1 kHz blackbox log parses and fits in <= 20 s. Only a 5.6 s real log
is available, so this measures

1. the real blackbox log ``../shared/data/betaflight/LOG00010.BFL`` (parse with orangebox, then
   the full `sfe sysid fit` pipeline: lag proxy, resample, filter, moment, segments, OLS with
   Newey-West covariance), and extrapolates linearly in the number of frames to 137,000;
2. a synthetic 137 s, 1 kHz CSV log (read + the same fit + actuator fit), measured directly.

Run: ``python -m bench.sysid``
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from bench.common import median_time
from sysid.estimate import fit_actuators, fit_moment
from sysid.logs import read_blackbox, read_csv
from sysid.models import load_model, load_tau_set
from sysid.preprocess import lag_proxy, prepare
from verification.synthlog import SynthConfig, write_synth_csv

REAL = Path(__file__).resolve().parents[2] / "shared" / "data" / "betaflight" / "LOG00010.BFL"
TARGET_FRAMES = 137_000


def main() -> None:
    tau = load_tau_set("default")
    if REAL.exists():
        log = read_blackbox(REAL)
        t_parse = median_time(lambda: read_blackbox(REAL), repeat=5)
        t_fit = median_time(lambda: fit_moment(prepare(lag_proxy(log, tau))), repeat=5)
        per_frame = (t_parse + t_fit) / log.n
        print(f"real blackbox {REAL.name}: {log.n} frames, {log.duration_s:.2f} s: parse "
              f"{t_parse:.3f} s, fit {t_fit:.3f} s -> {log.n / (t_parse + t_fit):,.0f} frames/s")
        print(f"  linear extrapolation to {TARGET_FRAMES} frames (137 s at 1 kHz): "
              f"{per_frame * TARGET_FRAMES:.1f} s (target <= 20 s)")
    else:
        print(f"real log not found at {REAL}: skipped")
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "synth137.csv"
        t0 = time.perf_counter()
        write_synth_csv(path, load_model("neutral", "default"), 0,
                        SynthConfig(duration_s=136.0))
        t_syn = time.perf_counter() - t0
        t0 = time.perf_counter()
        log = read_csv(path)
        t_read = time.perf_counter() - t0
        t0 = time.perf_counter()
        fit_moment(prepare(log))
        t_fit = time.perf_counter() - t0
        t0 = time.perf_counter()
        fit_actuators(log)
        t_act = time.perf_counter() - t0
        print(f"synthetic CSV: {log.n} samples, {log.duration_s:.1f} s at 1 kHz (simulated in "
              f"{t_syn:.1f} s): read {t_read:.2f} s, fit {t_fit:.2f} s, actuator fit "
              f"{t_act:.2f} s, total {t_read + t_fit + t_act:.2f} s")


if __name__ == "__main__":
    main()
