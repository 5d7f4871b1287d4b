"""Rendering of an OCP comparison (:func:`verification.ocp_compare.compare`): the Pareto and
convergence figures, the summary table and the Markdown report, every conclusion computed from
the result."""

from __future__ import annotations

from dataclasses import dataclass, field

from ocp.methods import parse_methods
from verification.ocp_compare import SOLVER_FLOOR, pareto
from verification.report import number

__all__ = ["conclusions", "convergence_conclusions", "convergence_figure", "markdown",
           "pareto_figure", "summary_table"]


def _pareto_points(res: dict) -> list[dict]:
    """(method, N, median solve time [s], median error) of every convergence grid point."""
    pts = []
    for c in res["convergence"]:
        for g in c["grid"]:
            if g.get("median_rel_error") and g.get("median_solve_s"):
                pts.append({"method": c["method"], "N": g["N"], "time": g["median_solve_s"],
                            "error": g["median_rel_error"]})
    return pts


def pareto_figure(res: dict):
    """Accuracy against solve time: every method at every N of the convergence study (warm
    start; medians over its states), the non-dominated points circled."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 5))
    pts = _pareto_points(res)
    for k, c in enumerate(res["convergence"]):
        mine = [p for p in pts if p["method"] == c["method"]]
        if mine:
            ax.loglog([p["time"] * 1e3 for p in mine], [p["error"] for p in mine], "o-",
                      color=f"C{k % 10}", ms=4, lw=1, label=c["method"])
            for p in mine:
                ax.annotate(str(p["N"]), (p["time"] * 1e3, p["error"]), fontsize=6,
                            xytext=(2, 2), textcoords="offset points")
    front = pareto(pts)
    ax.loglog([p["time"] * 1e3 for p in front], [p["error"] for p in front], "o", ms=10,
              mfc="none", mec="k", label="not dominated")
    ax.set_xlabel("median solve time [ms] (warm start)")
    ax.set_ylabel("median |t - t_exact| / t_exact")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    ax.set_title(f"{res['model']} ({res['actuator']}), {res['formulation']}: accuracy vs time "
                 "(labels: N)")
    return fig


def convergence_figure(res: dict):
    """Median time error and switch-time error against N, per method."""
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(11, 4.2))
    for k, c in enumerate(res["convergence"]):
        g = [x for x in c["grid"] if x.get("median_rel_error")]
        ax.loglog([x["N"] for x in g], [x["median_rel_error"] for x in g], "o-",
                  color=f"C{k % 10}", ms=4, label=c["method"])
        g = [x for x in c["grid"] if x.get("median_switch_error_s")]
        bx.loglog([x["N"] for x in g], [x["median_switch_error_s"] for x in g], "o-",
                  color=f"C{k % 10}", ms=4, label=c["method"])
    ax.set_ylabel("median |t - t_exact| / t_exact")
    bx.set_ylabel("median max |switch - exact switch| [s]")
    for a in (ax, bx):
        a.set_xlabel("N (intervals)")
        a.grid(alpha=0.3, which="both")
    ax.legend(fontsize=7)
    return fig


def _states(idx: list[int], limit: int = 12) -> str:
    if not idx:
        return "-"
    head = ", ".join(str(i) for i in idx[:limit])
    return head + (f" (+{len(idx) - limit})" if len(idx) > limit else "")


@dataclass
class _Lines:
    lines: list[str] = field(default_factory=list)

    def add(self, *text: str) -> None:
        self.lines.extend(text)


def summary_table(summary: list[dict]) -> list[str]:
    """Markdown lines of the per-method, per-start table (failing methods included)."""
    out = ["| method | start | converged | optimal | failed states | local minima | "
           "max rel. error | median rel. error | median switch error [ms] | "
           "median iterations | median solve [ms] | build [s] | statuses |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in summary:
        if not r["applicable"]:
            out.append(f"| {r['method']} | {r['start']} | not applicable: {r['reason']} |"
                       + " |" * 10)
            continue
        st = ", ".join(f"{k} {v}" for k, v in sorted(r["statuses"].items()))
        sw = r["median_switch_error_s"]
        out.append(
            f"| {r['method']} | {r['start']} | {r['converged_rate']:.0%} | "
            f"{r['success_rate']:.0%} | {_states(r['failed_states'])} | "
            f"{_states(r['local_min_states'])} | {number(r['max_rel_error'], '.2e')} | "
            f"{number(r['median_rel_error'], '.2e')} | "
            f"{number(None if sw is None else 1e3 * sw)} | "
            f"{number(r['median_iterations'], '.0f')} | "
            f"{number(1e3 * r['median_solve_s'], '.2f')} | "
            f"{number(r['build_s'], '.3f')} | {st} |")
    return out


def conclusions(res: dict) -> list[str]:
    """The report's conclusions on the main table (paragraphs), computed from ``res``."""
    cfg = res["config"]
    out: list[str] = []
    app = [r for r in res["summary"] if r["applicable"]]
    if app:
        full = [r for r in app if r["success_rate"] == 1.0]
        out.append(f"{len(full)} of {len(app)} (method, start) pairs reached the optimum on "
                   "every state" + (": " + ", ".join(f"{r['method']}/{r['start']}"
                                                      for r in full) if full else "") + ".")
        worst = min(app, key=lambda r: r["success_rate"])
        if worst["success_rate"] < 1.0:
            out.append(f"Lowest optimal rate: {worst['method']} from the {worst['start']} "
                       f"start, {worst['success_rate']:.0%} (failed on "
                       f"{len(worst['failed_states'])} states, local minima on "
                       f"{len(worst['local_min_states'])}).")
        for start in cfg["starts"]:
            rs = [r for r in app if r["start"] == start]
            if rs:
                out.append(f"From the {start} start: optimal rate "
                           f"{min(r['success_rate'] for r in rs):.0%}-"
                           f"{max(r['success_rate'] for r in rs):.0%} over the methods, "
                           f"median iterations {min(r['median_iterations'] for r in rs):.0f}-"
                           f"{max(r['median_iterations'] for r in rs):.0f}.")
    fw = res["fastest_within"]
    out.append("Fastest method that converged on every state with every time within "
               f"{res['accurate_rel']:.1%} of the exact one: "
               + (f"**{fw['method']}** from the {fw['start']} start, median solve "
                  f"{1e3 * fw['median_solve_s']:.2f} ms (max error {fw['max_rel_error']:.2e}; "
                  f"build {fw['build_s']:.3f} s, paid once)." if fw else "none."))
    return out


def _decreasing(c: dict) -> bool:
    """The median errors of a convergence entry fall strictly with N (where defined)."""
    errs = [g.get("median_rel_error") for g in c["grid"]]
    errs = [e for e in errs if e is not None]
    return len(errs) >= 2 and all(b < a for a, b in zip(errs, errs[1:]))


def _at_floor(c: dict) -> bool:
    """Every grid of a convergence entry has its median error below :data:`SOLVER_FLOOR`."""
    errs = [g.get("median_rel_error") for g in c["grid"]]
    return bool(errs) and all(e is not None and e < SOLVER_FLOOR for e in errs)


def convergence_conclusions(res: dict) -> list[str]:
    """The conclusions on the convergence with N (paragraphs), computed from ``res``: the
    uniform-grid methods among themselves, then the free-grid methods against them."""
    cfg = res["config"]
    Nm = cfg["N"] if cfg["N"] in cfg["N_list"] else cfg["N_list"][-1]
    out: list[str] = []
    groups = {"uniform": [], "free": []}
    for c in res["convergence"]:
        groups[parse_methods([c["method"]])[0].grid].append(c)

    def at(c):
        return next((g.get("median_rel_error") for g in c["grid"] if g["N"] == Nm), None)

    for grid, cs in groups.items():
        floor = [c for c in cs if _at_floor(c)]
        for c in floor:
            errs = [g["median_rel_error"] for g in c["grid"] if g.get("median_rel_error")]
            out.append(f"{c['method']}: median errors {min(errs):.1e}-{max(errs):.1e} at every "
                       f"N, below {SOLVER_FLOOR:.0e}: the solver's tolerance, no grid error, "
                       "so no order to measure.")
        cs = [c for c in cs if c not in floor]
        rough = [c for c in cs if not _decreasing(c)]
        for c in rough:
            out.append(f"{c['method']}: the median error does not decrease with N on this grid "
                       "list (a local minimum or failure at some N, see its row), so no order "
                       "is stated.")
        cs = [c for c in cs if c not in rough]
        orders = [c["order_time"] for c in cs if c["order_time"] is not None]
        sw = [c["order_switch"] for c in cs if c["order_switch"] is not None]
        if not orders:
            continue
        out.append(f"{grid.capitalize()} grid ({', '.join(c['method'] for c in cs)}): "
                   f"observed orders of the time error {min(orders):.2f}-{max(orders):.2f}, "
                   "of the switch-time error "
                   + (f"{min(sw):.2f}-{max(sw):.2f}." if sw else "n/a."))
        vals = [v for v in (at(c) for c in cs) if v]
        if grid == "uniform" and len(vals) > 1:
            spread = max(vals) / min(vals) - 1
            out.append(f"At N = {Nm} the median errors of the uniform-grid methods differ by "
                       f"{spread:.1%} of the smallest: "
                       + ("the grid (the switch inside an interval of a piecewise-constant "
                          "control), not the integrator or the transcription, sets the error."
                          if spread < 0.1 else
                          "the integrator or transcription adds error beyond the grid's."))
    uni = [v for v in (at(c) for c in groups["uniform"]) if v]
    for c in groups["free"]:
        v = at(c)
        if v and uni:
            out.append(f"{c['method']} at N = {Nm}: median error {v:.2e}, "
                       f"{min(uni) / v:.3g} times below the best uniform-grid method "
                       f"({min(uni):.2e}).")
    return out


def markdown(res: dict) -> str:
    """The Markdown report of a :func:`compare` result; every number and conclusion in it is
    computed from ``res``."""
    cfg = res["config"]
    L = _Lines()
    L.add(f"# OCP comparison: {res['model']} ({res['actuator']}), {res['formulation']} model",
          "",
          f"{cfg['n']} end states of the T = {res['T_frs_s']:g} s FRS (switch sampler, dt = "
          f"{cfg['dt']:g} s, seed {cfg['seed']}; states 0 and 1 are the constant-input corners)"
          f", each solved by {len(cfg['methods'])} methods on N = {cfg['N']} uniform intervals "
          f"(free final time) from the starts {', '.join(cfg['starts'])}, towards the "
          f"attitudes within {cfg['wraps']} wrap(s), against the exact two-switch minimum time "
          "(`ocp.min_time`, same wraps).",
          "",
          "Columns: *converged* = the solver reported convergence and the constraint residual "
          "passed the check; *optimal* = converged and within "
          f"{res['local_min_rel']:.1%} of the exact time (a converged solve further above it "
          "is a *local minimum*); errors are over the optimal solves; switch error = the "
          "largest difference between the OCP's bang-equivalent switch times and the exact "
          "ones where their counts agree. Start *previous* = the last successful solution of "
          "the states before (in the order drawn; the first state from the naive start).",
          "")
    L.add(*summary_table(res["summary"]))
    for text in conclusions(res):
        L.add("", text)
    L.add("", "## Convergence with N", "",
          f"Warm-started solves of the first {min(cfg['n_convergence'], cfg['n'])} states for "
          f"N = {', '.join(str(k) for k in cfg['N_list'])}. Observed order p: least-squares "
          "slope of the median error against N on log axes (error ~ N^-p).", "",
          "| method | " + " | ".join(f"N = {k}" for k in cfg["N_list"])
          + " | order (time) | order (switch) |",
          "|---|" + "---|" * (len(cfg["N_list"]) + 2))
    for c in res["convergence"]:
        cells = []
        for g in c["grid"]:
            if "reason" in g:
                cells.append("n/a")
            else:
                cells.append(f"{number(g['median_rel_error'], '.2e')}"
                             + (f" ({g['converged']}/{g['n']})" if g["converged"] < g["n"]
                                else ""))
        L.add(f"| {c['method']} | " + " | ".join(cells)
              + f" | {number(c['order_time'], '.2f')} | {number(c['order_switch'], '.2f')} |")
    for text in convergence_conclusions(res):
        L.add("", text)
    L.add("", "![convergence](ocp_compare_convergence.png)", "",
          "![pareto](ocp_compare_pareto.png)", "")
    pm = res.get("per_motor")
    if pm:
        ref = pm["reference"]
        L.add("## Per-motor model", "",
              f"{pm['n']} FRS states with their rotor speeds, N = {cfg['N']}. The per-motor "
              "model has no closed form: errors are against a reference solve "
              f"({ref['method']} at N = {ref['N']}; statuses "
              f"{', '.join(sorted(set(ref['statuses'])))}), not against an exact time. "
              "Reference times [s]: " + ", ".join(number(t, '.4f') for t in ref["time_s"])
              + "; lumped exact times of the same states [s]: "
              + ", ".join(number(t, '.4f') for t in pm["lumped_exact_time_s"]) + ".", "")
        L.add(*summary_table(pm["summary"]))
        L.add("")
    return "\n".join(L.lines)
