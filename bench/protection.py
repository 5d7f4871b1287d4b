"""Decision latency of the safety filter (reach.protection): one state, one decision per call,
as a 1 kHz flight controller would ask.

Target (issue 31): at most 50 us per decision (p99) on one core. ``--json`` prints
``{"p50_us": ..., "p99_us": ...}``.

Run: ``python -m bench.protection [--json]``
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from reach.protection import ProtectionFilter
from sysid.models import load_model

#: the latency target [us]
TARGET_US = 50.0


def latencies(n: int = 2000, seed: int = 0) -> np.ndarray:
    """Per-decision wall times [us] of the compiled decision
    (:meth:`~reach.protection.ProtectionFilter.decide_state`, the Python call included) along
    a random protected flight of the neutral lumped model (T_back 0.2 s, dt 1 ms): the pilot's
    held random commands, one state at a time."""
    m = load_model("neutral").lumped()
    f = ProtectionFilter(m, T_back=0.2, dt=0.001)
    rng = np.random.default_rng(seed)
    pilot = np.repeat(rng.uniform(m.u_lo, m.u_hi, n // 50 + 1), 50)[:n]
    th, q, a, rec = 0.0, 0.0, 0.0, False
    f.decide_state(th, q, a, 0.0)                           # load the compiled kernel
    out = np.empty(n)
    for i in range(n):
        t0 = time.perf_counter()
        u, _, rec = f.decide_state(th, q, a, pilot[i], rec)
        out[i] = (time.perf_counter() - t0) * 1e6
        th, q, a = (float(v) for v in f.step(th, q, a, u))
    return out


def main() -> None:
    lat = latencies()
    res = {"p50_us": float(np.percentile(lat, 50)), "p99_us": float(np.percentile(lat, 99)),
           "target_p99_us": TARGET_US, "met": bool(np.percentile(lat, 99) <= TARGET_US),
           "decisions": int(lat.size)}
    if "--json" in sys.argv[1:]:
        print(json.dumps(res))
        return
    print(f"protection filter decision: p50 {res['p50_us']:.0f} us, p99 {res['p99_us']:.0f} us "
          f"over {res['decisions']} decisions (target p99 <= {TARGET_US:g} us: "
          f"{'met' if res['met'] else 'NOT met'})")


if __name__ == "__main__":
    main()
