"""`sfe verify frs-mc`: Monte Carlo FRS against the double integrator's closed form (science §6).

The thesis sampler (p_c = 0.1, N_switch = 100 %) is run as the thesis did, with semi-implicit
Euler at each dt; the switch sampler with exact integration. Each row is ``realizations``
independent sets (seeds seed..seed+R-1) compared with the closed-form FRS polygon.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reach.frs import estimate, sample, sample_work
from reach.frs_sweep import pct_change
from reach.geometry import area_error_pct, hausdorff_normalized
from sysid.models import DoubleIntegrator
from verification import io
from verification.cli_common import (
    add_executor_args,
    check_work,
    executor_from_args,
    int_at_least,
    store_from_args,
)
from verification.experiment_config import ExperimentResult, RunOptions
from verification.references import frs_polygon

NAME = "frs-mc"
HELP = "MC FRS (thesis and switch samplers) vs the double-integrator closed form"
#: its tasks run on the executor of ``--workers``/``--scheduler``
USES_EXECUTOR = True
N_TRAJ = (100, 250, 500, 1000, 2000, 4000)
WINDOWS = (1.0, 1.5, 2.0, 2.5)
STEPS = (0.01, 0.001)
#: the thesis' worst average area error of its sampler (N_traj = 500, dt = 0.01 s) [%]
THESIS_WORST_PCT = 3.84
THESIS_WORST_AT = {"n_traj": 500, "dt_s": 0.01}
#: vertices per arc of the closed-form reference polygon
N_REF = 2000
#: the thesis sampler's settings (its Table IX default)
THESIS_PC, THESIS_NSWITCH = 0.1, 100.0


@dataclass(frozen=True)
class Config(RunOptions):
    """Settings of `sfe verify frs-mc`: sets per row (>= 2 for a spread)."""

    realizations: int = 10


def add_arguments(p) -> None:
    """``--realizations`` and the executor options."""
    p.add_argument("--realizations", type=int_at_least(2), default=Config.realizations,
                   help="sets per row, >= 2 for a spread (10)")
    add_executor_args(p, checkpoint=True)


def plan(opts: Config) -> dict:
    """Sizes of the run: n_traj, T [s], dt [s] and realizations (smaller with ``--quick``)."""
    if opts.quick:
        return {"n_traj": (100, 500, 1000), "T": (1.0, 2.5), "dt": (0.01,),
                "realizations": min(opts.realizations, 3)}
    return {"n_traj": N_TRAJ, "T": WINDOWS, "dt": STEPS, "realizations": opts.realizations}


SAMPLERS = (("thesis", "euler"), ("switch", "exact"))


def check(opts: Config) -> list[tuple]:
    """The runs of the plan as (sampler, scheme, n_traj, T, dt), after checking their size
    against the work limits (``sfe verify`` calls it before it stages any output)."""
    cfg = plan(opts)
    combos = [(s, sch, n, T, dt) for s, sch in SAMPLERS for n in cfg["n_traj"]
              for T in cfg["T"] for dt in cfg["dt"]]
    sizes = [sample_work(n, T, dt, cfg["realizations"]) for _, _, n, T, dt in combos]
    check_work(opts, f"{len(combos)} sample sets x {cfg['realizations']} realizations",
               memory_bytes=max(m for m, _ in sizes), steps=sum(st for _, st in sizes))
    return combos


@functools.lru_cache(maxsize=8)
def _reference(T: float):
    """The closed-form FRS polygon over ``T`` [s] (cached per process: a worker builds it once)."""
    return frs_polygon(T, n=N_REF)


def _row(sampler: str, scheme: str, n_traj: int, T: float, dt: float, *, realizations: int,
         seed: int) -> dict:
    """One row: ``realizations`` sets (seeds ``seed .. seed + R - 1``, the same for every row:
    common random numbers) against the closed form."""
    di = DoubleIntegrator(-1.0, 1.0)
    ref = _reference(T)
    errs, hds, walls = [], [], []
    for r in range(realizations):
        t0 = time.perf_counter()
        s = sample(di, T, n_traj, sampler=sampler, dt=dt, scheme=scheme, seed=seed + r,
                   p_c=THESIS_PC, n_switch=THESIS_NSWITCH)
        region, _ = estimate(s, "hull")
        walls.append(time.perf_counter() - t0)
        errs.append(area_error_pct(region, ref))
        hds.append(hausdorff_normalized(region, ref))
    return {"sampler": sampler, "scheme": scheme, "n_traj": n_traj, "T_s": T, "dt_s": dt,
            "area_error_pct_mean": float(np.mean(errs)),
            "area_error_pct_std": float(np.std(errs, ddof=1)) if len(errs) > 1 else 0.0,
            "hausdorff_norm_mean": float(np.mean(hds)),
            "wall_s_mean": float(np.mean(walls)),
            "command": f"sfe frs --model <double integrator> --sampler {sampler} "
            f"--n-traj {n_traj} --T {T:g} --dt {dt:g} --scheme {scheme}"}


def run(opts: Config) -> ExperimentResult:
    """Run the experiment (sizes from :func:`plan`); writes the report into ``opts.out``.

    The rows run on the executor of ``--workers``/``--scheduler`` (one task each) and are
    kept in ``--checkpoint`` if given."""
    cfg = plan(opts)
    combos = check(opts)
    store = store_from_args(opts)
    t_all = time.perf_counter()
    with executor_from_args(opts) as ex:
        rows = ex.map(_row, [dict(zip(("sampler", "scheme", "n_traj", "T", "dt"), c))
                             for c in combos],
                      shared={"realizations": cfg["realizations"], "seed": opts.seed},
                      store=store, desc="verify frs-mc")
    result = {"rows": rows, "wall_s": time.perf_counter() - t_all,
              "settings": {**{k: list(v) if isinstance(v, tuple) else v for k, v in cfg.items()},
                           "seed": opts.seed, "boundary": "convex hull",
                           "thesis_sampler": {"p_c": THESIS_PC, "n_switch_pct": THESIS_NSWITCH},
                           "reference": f"closed-form FRS polygon, {2 * N_REF} vertices"},
              "thesis_worst_area_error_pct": THESIS_WORST_PCT}
    result["findings"] = findings(result)
    if opts.out:
        write_report(Path(opts.out), result, opts)
    return ExperimentResult.of(result)


def findings(result: dict) -> list[str]:
    """Sentences on a result of :func:`run`, each computed from its rows.

    Compares the thesis sampler with the thesis' published worst error (where this run has
    its setting), the two samplers on equal settings, and each sampler's trend in ``n_traj``.
    """
    rows = result["rows"]
    out = []
    at = [r for r in rows if r["sampler"] == "thesis" and r["n_traj"] == THESIS_WORST_AT[
        "n_traj"] and math.isclose(r["dt_s"], THESIS_WORST_AT["dt_s"])]
    if at:
        worst = max(at, key=lambda r: r["area_error_pct_mean"])
        out.append(f"The thesis reports a worst average area error of {THESIS_WORST_PCT} % "
                   f"for its sampler at n_traj = {THESIS_WORST_AT['n_traj']}, dt = "
                   f"{THESIS_WORST_AT['dt_s']:g} s; this run's thesis sampler gives at most "
                   f"{worst['area_error_pct_mean']:.3f} % there (T = {worst['T_s']:g} s), "
                   f"{pct_change(worst['area_error_pct_mean'], THESIS_WORST_PCT):+.0f} % against "
                   "the thesis. The thesis does not state its boundary fit or reference set.")
    else:
        out.append("This run has no thesis-sampler row at the thesis' setting (n_traj = "
                   f"{THESIS_WORST_AT['n_traj']}, dt = {THESIS_WORST_AT['dt_s']:g} s), so it is "
                   f"not compared with the thesis' {THESIS_WORST_PCT} %.")
    key = lambda r: (r["n_traj"], r["T_s"], r["dt_s"])  # noqa: E731
    switch = {key(r): r for r in rows if r["sampler"] == "switch"}
    ratios = [r["area_error_pct_mean"] / switch[key(r)]["area_error_pct_mean"]
              for r in rows if r["sampler"] == "thesis" and key(r) in switch
              and switch[key(r)]["area_error_pct_mean"] > 0]
    if ratios:
        out.append(f"On the {len(ratios)} equal settings the thesis sampler's mean error is "
                   f"{min(ratios):.3g} to {max(ratios):.3g} times the switch sampler's "
                   f"(the switch sampler is smaller on {sum(x > 1 for x in ratios)} of them).")
    for smp in dict.fromkeys(r["sampler"] for r in rows):
        pairs = 0
        down = 0
        for T, dt in dict.fromkeys((r["T_s"], r["dt_s"]) for r in rows):
            e = [r["area_error_pct_mean"] for r in sorted(rows, key=lambda r: r["n_traj"])
                 if r["sampler"] == smp and r["T_s"] == T and r["dt_s"] == dt]
            pairs += len(e) - 1
            down += sum(b < a for a, b in zip(e, e[1:]))
        if pairs:
            out.append(f"{smp} sampler: the error falls with more trajectories in {down} of "
                       f"{pairs} steps of n_traj.")
    return out


def figure(rows):
    """Mean area error (+- std) against n_traj per sampler, one line per (T, dt)."""
    import matplotlib.pyplot as plt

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


def write_report(out: Path, result: dict, opts) -> None:
    """Write frs_mc.{csv,json,png,md} into ``out``."""
    rows = result["rows"]
    io.write_csv(out / "frs_mc.csv", rows)
    io.write_json(out / "frs_mc.json", result)
    io.write_figure(out / "frs_mc.png", figure(rows))
    lines = ["# MC FRS against the double-integrator closed form", "",
             "Rerun: `sfe verify frs-mc" + (" --quick" if opts.quick else "")
             + f" --seed {opts.seed} --out DIR`.", "",
             f"Thesis sampler: p_c = {THESIS_PC:g}, N_switch = {THESIS_NSWITCH:g} %, "
             "semi-implicit Euler at dt (as the thesis). Switch sampler: one switch per "
             "trajectory, exact integration. Boundary: convex hull. Reference: the closed-form "
             f"FRS polygon ({2 * N_REF} vertices). Seeds {opts.seed} to "
             f"{opts.seed + result['settings']['realizations'] - 1}. Area error = "
             "area(A xor B) / area(B) * 100; Hausdorff distance normalized by area(B).", "",
             *[line for f in result["findings"] for line in (f, "")],
             "![errors](frs_mc.png)", "",
             "| sampler | scheme | n_traj | T [s] | dt [s] | area error [%] | std | "
             "Hausdorff/area | wall [s] |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['sampler']} | {r['scheme']} | {r['n_traj']} | {r['T_s']:g} | "
                     f"{r['dt_s']:g} | {r['area_error_pct_mean']:.4f} | "
                     f"{r['area_error_pct_std']:.4f} | {r['hausdorff_norm_mean']:.2e} | "
                     f"{r['wall_s_mean']:.4f} |")
    io.write_text(out / "frs_mc.md", "\n".join(lines) + "\n")
