"""Closed-loop identification against a known truth (science §10, docs/sysid.md).

Synthetic rate-mode flights of ``neutral`` with equal rotor lags of 0.03 s: 60 s of
partial-stick free flight and 6 full-stick manoeuvres (held out of every fit), with a coloured
disturbance (Ornstein-Uhlenbeck, 0.05 N m stationary std, 2 Hz) that the rate loop rejects, as
propwash. Each seed is fitted from the log with rotor speeds and from the same flight with
motor commands only, by OLS, IV and OE (the linear structure, which is the truth here).

Per estimator and log: the mean relative error of M1, M2 and tau over the seeds, the scatter
of the estimates, the mean reported std, and their ratio (about 1 for a calibrated std).

Run: ``python -m bench.closed_loop [--seeds 20]``
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from reach.synthetic_log import ManoeuvreConfig, fly_manoeuvres
from sysid.flight_log import FlightLog
from sysid.models import load_model
from verification.holdout import fit_held_out

#: the flights of the benchmark (and of the slow test)
FLIGHT = ManoeuvreConfig(n=6, free_s=60.0, disturbance_Nm=0.05, disturbance_hz=2.0)
METHODS = ("ols", "iv", "oe")


def truth():
    """``neutral`` with equal lags (a motor-command log identifies one common lag)."""
    return replace(load_model("neutral"), tau_s=(0.03,) * 4, actuator="custom")


def logs(seed: int) -> dict[str, FlightLog]:
    """One flight as logged with rotor speeds (``rpm``) and with motor commands (``motor``)."""
    syn = fly_manoeuvres(truth(), seed, FLIGHT)
    common = dict(t=syn.t, q=np.radians(syn.q_deg_s[:, 0]), throttle=syn.throttle[:, 0],
                  stick=syn.stick[:, 0], theta=syn.theta[:, 0])
    return {"rpm": FlightLog(w=syn.w[:, 0], cmd=syn.cmd[:, 0], source=f"rpm-{seed}", **common),
            "motor": FlightLog(w=syn.cmd[:, 0], input="motor", source=f"motor-{seed}",
                               **common)}


def fit_seed(seed: int) -> list[dict]:
    """Every estimator on both logs of one seed: relative errors and reported std."""
    m = truth()
    rows = []
    for kind, log in logs(seed).items():
        for method in METHODS:
            _, rep = fit_held_out(log, I_yy=m.I_yy, method=method, structure="linear")
            s = rep.summary
            c, sd = s["coefficients"], s["std"]
            lag = s["lag"]
            rows.append({"seed": seed, "log": kind, "method": method,
                         "M1": c["M1"] / m.M1 - 1, "M2": c["M2"] / m.M2 - 1,
                         "sd_M1": sd["M1"] / m.M1, "sd_M2": sd["M2"] / m.M2,
                         "tau": float(np.mean(s["tau_s"])) / 0.03 - 1,
                         "sd_tau": None if lag is None else
                         (lag["interval_s"][1] - lag["interval_s"][0]) / 3.92 / 0.03,
                         "structure": s["structure"]})
    return rows


def summarize(rows: list[dict]) -> list[dict]:
    """Mean error, scatter, mean std and scatter / std per log and estimator."""
    out = []
    for kind in ("rpm", "motor"):
        for method in METHODS:
            r = [x for x in rows if x["log"] == kind and x["method"] == method]
            row = {"log": kind, "method": method, "n": len(r)}
            for k in ("M1", "M2"):
                e = np.array([x[k] for x in r])
                sd = np.mean([x[f"sd_{k}"] for x in r])
                row[k] = (float(e.mean()), float(e.std(ddof=1)) if len(e) > 1 else 0.0,
                          float(sd))
            t = np.array([x["tau"] for x in r])
            row["tau"] = (float(t.mean()), float(t.std(ddof=1)) if len(t) > 1 else 0.0)
            out.append(row)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    n = ap.parse_args().seeds
    rows = []
    t0 = time.perf_counter()
    for seed in range(n):
        rows += fit_seed(seed)
        print(f"seed {seed} done ({time.perf_counter() - t0:.0f} s)", flush=True)
    print(f"\n{n} seeds; error = estimate / truth - 1 (mean +- scatter), std = mean reported")
    print("| log | estimator | M1 error | M1 std | scatter / std | M2 error | M2 std | "
          "scatter / std | tau error |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in summarize(rows):
        (e1, s1, d1), (e2, s2, d2), (et, st) = r["M1"], r["M2"], r["tau"]
        print(f"| {r['log']} | {r['method']} | {100 * e1:+.1f} +- {100 * s1:.1f} % | "
              f"{100 * d1:.1f} % | {s1 / d1:.2f} | {100 * e2:+.1f} +- {100 * s2:.1f} % | "
              f"{100 * d2:.1f} % | {s2 / d2:.2f} | {100 * et:+.1f} +- {100 * st:.1f} % |")


if __name__ == "__main__":
    main()
