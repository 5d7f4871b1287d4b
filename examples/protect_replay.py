"""A pilot's stick replayed in closed loop, with and without the safety filter, on a drone
whose front-right motor loses 40 % of its maximum mid-flight.

A synthetic rate-mode flight of the neutral configuration (four full-stick flips) gets the rate
settings of a Betaflight header (rc_rate 100, expo 0, super rate 70, pitch PID 50/50/27).
verification.replay flies its stick through that rate curve and PID, the airmode mixer and the
model's rotor lags, once unprotected and once through the filter with T_back = 0.25 s. The
protected run's worst state is checked independently: the exact recovery's bang-bang arcs from
it, integrated with scipy's adaptive Runge-Kutta solver, end at hover within T_back.

Run:  python examples/protect_replay.py [OUTDIR]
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
from reach.synthetic_log import ManoeuvreConfig, fly_manoeuvres  # noqa: E402
from sysid import load_model  # noqa: E402
from sysid.logs import FlightLog  # noqa: E402
from verification.replay import Degrade, ReplayConfig, degraded_lumped, replay_log  # noqa: E402
from verification.replay_report import replay_figure  # noqa: E402

out = Path(sys.argv[1] if len(sys.argv) > 1 else
           os.environ.get("SFE_EXAMPLE_OUT") or tempfile.mkdtemp(prefix="sfe-example-"))
out.mkdir(parents=True, exist_ok=True)
model = load_model("neutral")
syn = fly_manoeuvres(model, 3, ManoeuvreConfig(n=4, settle_s=1.0))
header = {"rc_rates": [100] * 3, "rc_expo": [0] * 3, "rates": [70] * 3,
          "pitchPID": [50, 50, 27], "pidsum_limit": 500}
log = FlightLog(t=syn.t, q=np.radians(syn.q_deg_s[:, 0]), w=syn.w[:, 0], cmd=syn.cmd[:, 0],
                stick=syn.stick[:, 0], source="flips",
                meta={"controller": header, "firmware": "Betaflight 3.4.0",
                      "motor_output": [model.rotor_min_eRPM, model.rotor_max_eRPM]})
T_back = 0.25
rep = replay_log(log, model, ReplayConfig(T_back=T_back, degrade=Degrade(2, 0.6, 0.5),
                                          n_traj=300))
s = rep.summary
for run in ("unprotected", "protected"):
    r = s[run]
    print(f"{run}: largest t* = {r['max_return_time_s']:.4f} s, beyond BRS({T_back:g} s) for "
          f"{r['time_outside_brs_s']:.3f} s, interventions: {100 * r['intervention_fraction']:.2f}"
          f" % of the steps")

pr = rep.runs["degraded"]["protected"]
i = int(np.nanargmax(pr["t_star"]))                  # after the cut: the degraded model
lumped = degraded_lumped(model, Degrade(2, 0.6, 0.5))
theta = (pr["theta"][i] + np.pi) % (2 * np.pi) - np.pi
one = ocp.min_time(lumped, theta, pr["q"][i], pr["a"][i])[0]
x = np.array(one.x0)
for u, duration in one.arcs:
    x = solve_ivp(lambda t, y, u=u: [y[1], y[2], (u - y[2]) / lumped.tau], (0.0, duration), x,
                  rtol=1e-10, atol=1e-12).y[:, -1]
error = float(np.max(np.abs(x - [one.target_theta, 0.0, 0.0]) * [1.0, one.time, one.time**2]))
print(f"independent check of the protected worst state: t* = {one.time:.4f} s, "
      f"end-state error = {error:.2e} rad")
fig = replay_figure(rep)
fig.savefig(out / "protect_replay.png", dpi=110)
print(f"figure: {out / 'protect_replay.png'}")
