"""Forward reachable set (FRS) of your own quadcopter model beside the thesis' `neutral`.

Builds a model in code, writes it as a model TOML file (the file every `sfe` command accepts),
loads it back, samples both FRS at T = 0.1 s from hover and draws them in one figure.

Run:  python examples/own_model_frs.py [OUTDIR]
Figures go to OUTDIR, else $SFE_EXAMPLE_OUT, else a new temporary directory.
Units: SI inside (rad, rad/s, s, kg m^2, N m); rotor speeds in eRPM; degrees only in the plot.
"""

import os
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only, no window

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from reach import estimate, sample  # noqa: E402
from sysid import PitchModel, load_model  # noqa: E402

out = Path(sys.argv[1] if len(sys.argv) > 1 else
           os.environ.get("SFE_EXAMPLE_OUT") or tempfile.mkdtemp(prefix="sfe-example-"))
out.mkdir(parents=True, exist_ok=True)

# "my-quad": centre of gravity at the rotor centre (M0 = 0), equal moment slopes for both
# signs of Uq, and a hover at 1150 eRPM, midway between the rotor limits 200 and 2100. Pitch up
# and pitch down are then mirror images, so its FRS must be symmetric about the origin.
# Motors are numbered as Betaflight quad-X: 1 rear-right, 2 front-right, 3 rear-left,
# 4 front-left; Uq = w2 + w4 - w1 - w3.
mine = PitchModel("my-quad", I_yy=0.0008, M0=0.0, M1=1.0e-4, M2=1.0e-4,
                  hover_eRPM=(1150.0,) * 4, tau_s=(0.03,) * 4)

# Model files keep their own rotor lags when loaded (provenance "file").
path = out / "my-quad.toml"
path.write_text(mine.to_toml())
mine = load_model(path)
print(f"model file: {path} (actuator: {mine.actuator}, tau_s: {mine.tau_s})")

neutral = load_model("neutral")  # thesis configuration with its default rotor lags
T = 0.1  # window [s]
fig, ax = plt.subplots(figsize=(6, 4.5))
for model, colour in ((neutral, "tab:blue"), (mine, "tab:red")):
    # The switch sampler traces the boundary with one switch per trajectory; seed fixed. The
    # thesis' semi-implicit Euler, asked for by name, to compare with its 18.85 rad^2/s.
    s = sample(model, T, n_traj=400, seed=0, scheme="euler")
    region, m = estimate(s)  # convex hull and its metrics
    print(f"{model.name} ({s.params['scheme']}): area_rad2_s = {m.area_rad2_s:.4f}, "
          f"theta_min_deg = {np.degrees(m.theta_min):.3f}, "
          f"theta_max_deg = {np.degrees(m.theta_max):.3f}")
    x, y = np.degrees(np.asarray(region.exterior.coords)).T
    ax.fill(x, y, alpha=0.3, color=colour, label=f"{model.name} ({m.area_rad2_s:.2f} rad^2/s)")
    ax.plot(*np.degrees(s.points).T, ".", ms=1.5, color=colour)
ax.set(xlabel="theta [deg]", ylabel="q [deg/s]", title=f"FRS from hover, T = {T} s")
ax.legend()
fig.savefig(out / "own_model_frs.png", dpi=120)
print(f"figure: {out / 'own_model_frs.png'}")
