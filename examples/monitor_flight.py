"""A flight monitored against its safe flight envelope, sample by sample.

A synthetic rate-mode flight of the neutral configuration (two full-stick flips, the attitude
logged) is written as a CSV log and read back; verification.monitor gives the minimum return
time t* of every sample and whether the state lies in SFE(0.1 s, 0.3 s). Five samples are
checked independently: the exact recovery's bang-bang arcs from each, integrated with scipy's
adaptive Runge-Kutta solver, must end at hover within t*.

Run:  python examples/monitor_flight.py [OUTDIR]
Figures go to OUTDIR, else $SFE_EXAMPLE_OUT, else a new temporary directory.
"""

import os
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

import ocp  # noqa: E402
from reach.synthetic_log import ManoeuvreConfig, write_synth  # noqa: E402
from sysid import load_model  # noqa: E402
from sysid.logs import read_log  # noqa: E402
from verification.monitor import MonitorConfig, monitor_log  # noqa: E402
from verification.monitor_report import timeline_figure  # noqa: E402

out = Path(sys.argv[1] if len(sys.argv) > 1 else
           os.environ.get("SFE_EXAMPLE_OUT") or tempfile.mkdtemp(prefix="sfe-example-"))
out.mkdir(parents=True, exist_ok=True)
model = load_model("neutral")
path = write_synth(out / "flips.csv", model, 1, ManoeuvreConfig(n=2, settle_s=1.5))
mon = monitor_log(read_log(path), model, MonitorConfig(T_forward=0.1, T_back=0.3, n_traj=300))
s = mon.summary
print(f"monitored: {s['duration_s']:.1f} s, attitude: {s['attitude']}")
print(f"outside the SFE: {s['time_outside_s']:.2f} s in {s['n_excursions']} excursions; "
      f"largest t* = {s['max_t_star_s']:.4f} s")

lumped = model.lumped()
worst = 0.0
for i in np.random.default_rng(0).choice(mon.t.size, 5, replace=False):
    one = ocp.min_time(lumped, mon.theta[i], mon.q[i], mon.a[i])[0]
    x = np.array(one.x0)
    for u, duration in one.arcs:
        x = solve_ivp(lambda t, y, u=u: [y[1], y[2], (u - y[2]) / lumped.tau], (0.0, duration),
                      x, rtol=1e-10, atol=1e-12).y[:, -1]
    error = np.abs(x - [one.target_theta, 0.0, 0.0]) * [1.0, one.time, one.time**2]
    worst = max(worst, float(error.max()))
    assert abs(one.time - mon.t_star[i]) < 1e-12
print(f"independent check, 5 samples: worst end-state error = {worst:.2e} rad")
fig = timeline_figure(mon)
fig.savefig(out / "monitor_timeline.png", dpi=110)
print(f"figure: {out / 'monitor_timeline.png'}")
