"""`sfe verify frs-mc`: Monte Carlo FRS against the double integrator's closed form (SPEC §6).

The thesis sampler (p_c = 0.1, N_switch = 100 %) is run as the thesis did, with semi-implicit
Euler at each dt; the switch sampler with exact integration. Each row is ``realizations``
independent sets (seeds seed..seed+R-1) compared with the closed-form FRS polygon.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from reach.frs import estimate, sample
from reach.geometry import area_error_pct, hausdorff_normalized
from sysid.models import DoubleIntegrator
from verification import io
from verification.cli_common import int_at_least, progress
from verification.references import frs_polygon

NAME = "frs-mc"
HELP = "MC FRS (thesis and switch samplers) vs the double-integrator closed form"
N_TRAJ = (100, 250, 500, 1000, 2000, 4000)
WINDOWS = (1.0, 1.5, 2.0, 2.5)
STEPS = (0.01, 0.001)
#: the thesis' worst average area error (N_traj = 500, dt = 0.01), SPEC §6
THESIS_WORST_PCT = 3.84


def add_arguments(p) -> None:
    p.add_argument("--realizations", type=int_at_least(2), default=10,
                   help="sets per row, >= 2 for a spread (10)")


def plan(args) -> dict:
    if args.quick:
        return {"n_traj": (100, 500, 1000), "T": (1.0, 2.5), "dt": (0.01,),
                "realizations": min(args.realizations, 3)}
    return {"n_traj": N_TRAJ, "T": WINDOWS, "dt": STEPS, "realizations": args.realizations}


def run(args) -> dict:
    cfg = plan(args)
    di = DoubleIntegrator(-1.0, 1.0)
    refs = {T: frs_polygon(T, n=2000) for T in cfg["T"]}
    samplers = (("thesis", "euler"), ("switch", "exact"))
    combos = [(s, sch, n, T, dt) for s, sch in samplers for n in cfg["n_traj"]
              for T in cfg["T"] for dt in cfg["dt"]]
    rows = []
    t_all = time.perf_counter()
    for smp, scheme, n, T, dt in progress(combos, args, desc="verify frs-mc"):
        errs, hds, walls = [], [], []
        for r in range(cfg["realizations"]):
            t0 = time.perf_counter()
            s = sample(di, T, n, sampler=smp, dt=dt, scheme=scheme, seed=args.seed + r,
                       p_c=0.1, n_switch=100.0)
            region, _ = estimate(s, "hull")
            walls.append(time.perf_counter() - t0)
            errs.append(area_error_pct(region, refs[T]))
            hds.append(hausdorff_normalized(region, refs[T]))
        rows.append({"sampler": smp, "scheme": scheme, "n_traj": n, "T_s": T, "dt_s": dt,
                     "area_error_pct_mean": float(np.mean(errs)),
                     "area_error_pct_std": float(np.std(errs, ddof=1)) if len(errs) > 1 else 0.0,
                     "hausdorff_norm_mean": float(np.mean(hds)),
                     "wall_s_mean": float(np.mean(walls)),
                     "command": f"sfe frs --model <double integrator> --sampler {smp} "
                     f"--n-traj {n} --T {T:g} --dt {dt:g} --scheme {scheme}"})
    result = {"rows": rows, "wall_s": time.perf_counter() - t_all,
              "settings": {**{k: list(v) if isinstance(v, tuple) else v for k, v in cfg.items()},
                           "seed": args.seed, "boundary": "convex hull",
                           "thesis_sampler": {"p_c": 0.1, "n_switch_pct": 100},
                           "reference": "closed-form FRS polygon, 4000 vertices"},
              "thesis_worst_area_error_pct": THESIS_WORST_PCT}
    if args.out:
        write_report(Path(args.out), result, args)
    return result


def figure(rows):
    from verification.plots import plt  # Agg backend

    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for ax, smp in zip(axes, ("thesis", "switch")):
        for i, (T, dt) in enumerate(sorted({(r["T_s"], r["dt_s"]) for r in rows})):
            sel = sorted((r for r in rows if r["sampler"] == smp and r["T_s"] == T
                          and r["dt_s"] == dt), key=lambda r: r["n_traj"])
            if not sel:
                continue
            n = [r["n_traj"] for r in sel]
            m = np.array([r["area_error_pct_mean"] for r in sel])
            s = np.array([r["area_error_pct_std"] for r in sel])
            ax.errorbar(n, m, yerr=s, marker="o", ms=3, capsize=2, color=f"C{i}",
                        label=f"T={T:g} s, dt={dt:g} s")
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel("n_traj")
        ax.set_ylabel("area error [%]")
        ax.set_title(f"{smp} sampler ({sel[0]['scheme'] if sel else ''})")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=7)
    fig.tight_layout()
    return fig


def write_report(out: Path, result: dict, args) -> None:
    rows = result["rows"]
    io.write_csv(out / "frs_mc.csv", rows)
    io.write_json(out / "frs_mc.json", result)
    io.write_figure(out / "frs_mc.png", figure(rows))
    lines = ["# MC FRS against the double-integrator closed form", "",
             "Rerun: `sfe verify frs-mc" + (" --quick" if args.quick else "")
             + f" --seed {args.seed} --out DIR`.", "",
             "Thesis sampler: p_c = 0.1, N_switch = 100 %, semi-implicit Euler at dt (as the "
             "thesis). Switch sampler: one switch per trajectory, exact integration. Boundary: "
             "convex hull. Reference: the closed-form FRS polygon. Area error = "
             "area(A xor B) / area(B) * 100; Hausdorff distance normalized by area(B).", "",
             f"The thesis reports a worst average area error of {THESIS_WORST_PCT} % "
             "(N_traj = 500, dt = 0.01). Our faithful reading of its sampler gives the values "
             "below; the thesis does not state its boundary fit or reference set, which is "
             "the likely source of the difference. Nothing here is tuned to match it.", "",
             "![errors](frs_mc.png)", "",
             "| sampler | scheme | n_traj | T [s] | dt [s] | area error [%] | std | "
             "Hausdorff/area | wall [s] |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['sampler']} | {r['scheme']} | {r['n_traj']} | {r['T_s']:g} | "
                     f"{r['dt_s']:g} | {r['area_error_pct_mean']:.4f} | "
                     f"{r['area_error_pct_std']:.4f} | {r['hausdorff_norm_mean']:.2e} | "
                     f"{r['wall_s_mean']:.4f} |")
    io.write_text(out / "frs_mc.md", "\n".join(lines) + "\n")
