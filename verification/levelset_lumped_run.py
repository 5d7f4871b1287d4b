"""The run of the 3-D lumped level-set experiment (its problems are
:mod:`verification.levelset_lumped`) and its report: the checked claims, the a = 0 sections
figure and the Markdown, JSON and CSV files."""

from __future__ import annotations

import time

import numpy as np

from sysid.errors import InputError
from verification import levelset_lumped
from verification.experiment_config import ExperimentResult
from verification.levelset_claims import falls_as_n_grows, smaller_everywhere
from verification.levelset_lumped import (
    EPS,
    MC_DT,
    METHODS,
    N_EXTREMAL,
    N_MC,
    SETS,
    SLICE_FRACTIONS,
    SLICE_NODES,
    check_size,
    grid_case,
    lumped_model,
    plan,
    problems,
    references,
    slice_label,
)

__all__ = ["run", "checks", "figure", "write_report", "TABLE"]


def _case(mode: str, n: int, *, problems: dict, refs: dict, threads: int):
    """One task: one set on one grid size."""
    return grid_case(problems[mode], n, refs[mode], threads)


def run(opts) -> ExperimentResult:
    """The 3-D baseline of ``opts.model`` / ``opts.actuator``; each (set, N) is one task on
    the executor of ``--workers``/``--scheduler``. Writes the report into ``opts.out``."""
    from ocp.lumped import extremal_states
    from reach.levelset import ConvexHullSet, SolverSettings
    from sysid.models import load_model
    from verification import io
    from verification.cli_common import executor_from_args

    if opts.model is None:
        raise InputError("--system lumped needs --model (aft, half-aft, neutral, "
                         "half-forward, forward or a model .toml)")
    pitch = load_model(opts.model, opts.actuator)
    model = lumped_model(pitch)
    cfg = plan(opts)
    probs = problems(model, cfg["T"])
    check_size(opts, cfg, probs)
    t_all = time.perf_counter()
    refs = {mode: references(p, seed=opts.seed) for mode, p in probs.items()}
    cases = [{"mode": mode, "n": n} for n in sorted(cfg["grids"], reverse=True)
             for mode in SETS]                             # largest grid first: balance
    with executor_from_args(opts) as ex:
        threads = 0 if ex.backend == "serial" else 1
        out = ex.map(_case, cases, shared={"problems": probs, "refs": refs,
                                           "threads": threads},
                     desc="verify levelset (lumped)")
    by = {(c["mode"], c["n"]): o for c, o in zip(cases, out)}
    rows, shapes = [], {}
    for mode in SETS:
        for n in cfg["grids"]:
            rows += by[(mode, n)][0]
            shapes.update({(mode, n) + k: v for k, v in by[(mode, n)][1].items()})
    # the MC reference against the deterministic extremal states' hull (same family)
    mc_volume = []
    for T in cfg["T"]:
        p = probs["frs"]
        det = ConvexHullSet(extremal_states(model, T, N_EXTREMAL, "forward")
                            / np.asarray(p.half)).volume
        mc_volume.append({"T_s": T, "ratio": refs["frs"]["hulls"][T].volume / det})
    s = SolverSettings()
    result = {"system": "lumped", "rows": rows, "wall_s": time.perf_counter() - t_all,
              "settings": {"model": pitch.name, "actuator": pitch.actuator,
                           "u_lo": model.u_lo, "u_hi": model.u_hi, "tau_s": model.tau,
                           "grids": list(cfg["grids"]), "T_s": list(cfg["T"]),
                           "seed_time_s": EPS,
                           "half_widths": {m: list(p.half) for m, p in probs.items()},
                           "slices_a": {k: v for k, v in probs["brs"].a_slices().items()},
                           "time_dependent": f"{s.scheme.upper()}, TVD-RK{s.time_order}, "
                           f"{s.dissipation} Lax-Friedrichs, CFL {s.cfl:g}, {s.dtype}",
                           "extremal_lattice": N_EXTREMAL, "mc_trajectories": N_MC,
                           "mc_dt_s": MC_DT, "seed": opts.seed, "slice_nodes": SLICE_NODES},
              "mc_volume_ratio": mc_volume,
              "checks": checks(rows, cfg, mc_volume)}
    if opts.out:
        with io.staged(opts.out) as d:
            write_report(d, result, shapes, refs, probs, cfg, opts)
    return ExperimentResult.of(result)


def _row(rows, mode, method, n, T) -> dict:
    (r,) = [r for r in rows if r["set"] == mode and r["method"] == method and r["N"] == n
            and r["T_s"] == T]
    return r


def checks(rows: list[dict], cfg: dict, mc_volume: list[dict]) -> list[dict]:
    """The report's conclusions, each checked on the run's rows (``held`` None: not testable
    with one grid size)."""
    grids, ts = sorted(cfg["grids"]), cfg["T"]
    out = []
    for mode in SETS:
        out += [falls_as_n_grows(
            f"{mode.upper()}, {method}: the misclassified fraction falls as N grows", grids,
            [(T, [_row(rows, mode, method, n, T)["misclassified_pct"] for n in grids])
             for T in ts], ".2f") for method in METHODS]
        out.append(smaller_everywhere(
            f"{mode.upper()}: min-time misclassifies fewer nodes than time-dependent at every N "
            "and T", [(n, T, _row(rows, mode, "min-time", n, T)["misclassified_pct"],
                       _row(rows, mode, "time-dependent", n, T)["misclassified_pct"])
                      for n in grids for T in ts], ".2f"))
    td = [r for r in rows if r["method"] == "time-dependent"]
    under = [r for r in td if r["missed_pct"] > r["extra_pct"]]
    out.append({"claim": "time-dependent: the error is mostly underestimation (missed nodes "
                "exceed extra nodes)", "held": len(under) == len(td),
                "detail": f"{len(under)} of {len(td)} cases; largest extra "
                f"{max(r['extra_pct'] for r in td):.2f} %"})
    seeds = [r for r in rows if r["seed_nodes_wrong"] is not None and r["method"] == "min-time"
             and r["T_s"] == ts[0]]
    out.append({"claim": "the BRS seed hull holds the nodes of the exact {t* <= eps} but for "
                "at most one in a hundred", "held": all(
                    r["seed_nodes_wrong"] <= 0.01 * r["nodes_reference"] for r in seeds),
                "detail": ", ".join(f"N = {r['N']}: {r['seed_nodes_wrong']} nodes differ"
                                    for r in seeds)})
    out.append({"claim": "the MC reference's hull and the extremal states' hull (the same "
                "two-switch family on a lattice) agree in volume within 0.5 %",
                "held": all(abs(v["ratio"] - 1.0) <= 0.005 for v in mc_volume),
                "detail": ", ".join(f"T = {v['T_s']:g} s: MC / lattice {v['ratio']:.4f}"
                                    for v in mc_volume)})
    return out


def figure(shapes, refs, cfg):
    """The a = 0 sections at the largest N: reference, both solvers; BRS and FRS by T."""
    from verification.plots import plot_outline, plt  # the CLI has selected Agg

    n = max(cfg["grids"])
    ts = cfg["T"]
    fig, axes = plt.subplots(2, len(ts), figsize=(4.4 * len(ts), 7.6), squeeze=False)
    for i, mode in enumerate(SETS):
        for ax, T in zip(axes[i], ts):
            label = "exact t* <= T" if mode == "brs" else "MC switch sampler (hull)"
            plot_outline(ax, refs[mode]["sections"][(T, 0.0)], "k-", label=label, lw=1.6)
            for j, method in enumerate(METHODS):
                plot_outline(ax, shapes[(mode, n, method, T)], "--", label=method,
                             color=f"C{j}", lw=1.0)
            ax.legend(fontsize=7)
            ax.set_title(f"{mode.upper()} T = {T:g} s, a = 0, N = {n}", fontsize=9)
            ax.set_xlabel("theta [rad]")
            ax.set_ylabel("q [rad/s]")
    fig.tight_layout()
    return fig


TABLE = [("set", "set"), ("method", "method"), ("N", "N"), ("T_s", "T [s]"),
         ("nodes_reference", "reference nodes"), ("nodes_estimate", "solver nodes"),
         ("missed_pct", "missed [%]"), ("extra_pct", "extra [%]"),
         ("misclassified_pct", "misclassified [%]")] + [
    (f"slice_{slice_label(f)}_area_error_pct", f"slice {slice_label(f)} area error [%]")
    for f in SLICE_FRACTIONS] + [("wall_s", "wall [s]")]


def write_report(out, result, shapes, refs, probs, cfg, opts) -> None:
    """CSV, JSON, figure and Markdown report into ``out`` (a staging directory)."""
    from verification import io
    from verification.report import check_lines

    rows, st = result["rows"], result["settings"]
    io.write_csv(out / "levelset_lumped.csv", rows)
    io.write_json(out / "levelset_lumped.json", result)
    io.write_figure(out / "levelset_lumped.png", figure(shapes, refs, cfg))
    act = f" --actuator {opts.actuator}" if opts.actuator else ""
    halves = "; ".join(f"{m.upper()} theta +-{h[0]:.3g} rad, q +-{h[1]:.3g} rad/s, a +-"
                       f"{h[2]:.4g} rad/s^2" for m, h in st["half_widths"].items())
    lines = ["# Level-set baseline of the lumped lag model (3-D)", "",
             f"Rerun: `sfe verify levelset --system lumped --model {opts.model}{act}"
             + (" --quick" if opts.quick else "")
             + f" --grids {' '.join(map(str, cfg['grids']))} --seed {opts.seed} --out DIR`.",
             "", levelset_lumped.__doc__.split("\n\n", 1)[1].strip(), "",
             f"This run: {st['model']} (actuators {st['actuator']}), u in "
             f"[{st['u_lo']:.4g}, {st['u_hi']:.4g}] rad/s^2, tau = {st['tau_s']:.4g} s; seed "
             f"sets at eps = {st['seed_time_s']:g} s ({st['extremal_lattice']} lattice points "
             f"per edge); T = {', '.join(f'{t:g}' for t in st['T_s'])} s; N = "
             f"{', '.join(map(str, st['grids']))}; domains {halves}; time-dependent numerics "
             f"{st['time_dependent']}; slices a = "
             + ", ".join(f"{v:.4g} ({k})" for k, v in st["slices_a"].items())
             + f" rad/s^2, exact BRS sections on {st['slice_nodes']}^2 nodes; MC "
             f"{st['mc_trajectories']} trajectories, dt = {st['mc_dt_s']:g} s, seed "
             f"{st['seed']}.", "", "## Checks", ""]
    lines += check_lines(result["checks"])
    lines += ["", "![a = 0 sections](levelset_lumped.png)", "",
              "| " + " | ".join(h for _, h in TABLE) + " |",
              "|" + "---|" * len(TABLE)]
    for r in rows:
        cells = []
        for k, _ in TABLE:
            v = r[k]
            cells.append(f"{v:.2f}" if isinstance(v, float) else str(v))
        lines.append("| " + " | ".join(cells) + " |")
    io.write_text(out / "levelset_lumped.md", "\n".join(lines) + "\n")
