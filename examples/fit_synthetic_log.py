"""Identify a pitch model from a (synthetic) flight log, then use the identified model.

A synthetic CSV log of the thesis' `forward` configuration (open-loop doublets, multisine and
throttle pulses with gyro and rotor-speed noise, default rotor lags), flown by the workbench's
simulator (`reach.write_synth`), stands in for a flight log.
`fit_log` runs the whole identification (resampling, bias removal, zero-phase low-pass,
excitation segments, OLS of M_y = M0 + M1 Uq_plus + M2 Uq_minus, rotor lags) and returns a
model every other function and `sfe` command accepts, plus a report. The identified model is
then written as a model file, loaded back, and its FRS compared with the true model's.

Run:  python examples/fit_synthetic_log.py [OUTDIR]
Files go to OUTDIR, else $SFE_EXAMPLE_OUT, else a new temporary directory.
Units: SI (N m, kg m^2, s), rotor speeds in eRPM.
"""

import os
import sys
import tempfile
from pathlib import Path

import reach
from reach import SynthConfig, write_synth
from sysid import fit_log, load_model

out = Path(sys.argv[1] if len(sys.argv) > 1 else
           os.environ.get("SFE_EXAMPLE_OUT") or tempfile.mkdtemp(prefix="sfe-example-"))
out.mkdir(parents=True, exist_ok=True)

truth = load_model("forward")
log_path = write_synth(out / "synthetic.csv", truth, seed=1, config=SynthConfig(duration_s=15.0))
print(f"log: {log_path}")

# The inertia cannot be identified from q and the rotor speeds alone: give it (kg m^2).
model, report = fit_log(log_path, I_yy=truth.I_yy, name="fitted")
s = report.summary
for k in ("M0", "M1", "M2"):
    print(f"{k} = {s['coefficients'][k]:.6e} (std {s['std'][k]:.2e}), "
          f"true {getattr(truth, k):.6e}")
print(f"validation: r2_adj = {s['validation']['r2_adj']:.4f}, "
      f"nrmse = {s['validation']['nrmse']:.4f}")
print(f"tau_s fitted = {[round(t, 4) for t in model.tau_s]}, true = {list(truth.tau_s)}")

# The identified model is an ordinary model file for every command (`sfe frs --model ...`).
model_path = out / "fitted.toml"
model_path.write_text(model.to_toml())
fitted = load_model(model_path)
for m in (truth, fitted):
    _, metrics = reach.estimate(reach.sample(m, 0.1, n_traj=300, seed=0))
    print(f"FRS {m.name}: area_rad2_s = {metrics.area_rad2_s:.3f}")
