"""The per-node return-time part of `sfe verify brs-grid`'s report
(:mod:`verification.experiments.brs_grid`): a table and sentences, every number from the
run."""

from __future__ import annotations

from verification.report import verdict

__all__ = ["error_lines"]


def error_lines(result: dict) -> list[str]:
    """Markdown lines: the per-node error table, the claims, where the thesis law errs most."""
    rows = result["rows"]
    out = ["## Return time at every node", "",
           "Each node's return time under each law against the closed-form minimum time: to the "
           "origin for the event-based exact law (for the double integrator the exact solver "
           "is the closed form itself, so its row is no check), and for the sampled laws to "
           "the box "
           "|x1|, |x2| < dt where they stop (the optimal path's first entry into that box: a "
           "path may cross the box before its end). Nodes with a reference time within the "
           "largest set, 2.5 s.", "",
           "| law | spacing | dt [s] | margin [dt] | median [s] | p95 [s] | max [s] | max [dt] "
           "| > 10 dt [%] | unrecovered |", "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['law']} | {r['spacing']:g} | {r['dt_s']:g} | "
                   f"{r['margin_dt'] if r['margin_dt'] is not None else '-'} | "
                   f"{r['err_median_s']:.3g} | {r['err_p95_s']:.3g} | {r['err_max_s']:.3g} | "
                   f"{r['err_max_dt']:.3g} | {r['pct_err_above_10dt']:.2f} | "
                   f"{r['n_unrecovered']} |")
    for r in result.get("levelset_rows", []):
        out.append(f"| levelset-min-time (disk r = {r['target_radius']:g}) | {r['spacing']:g} | "
                   f"- | - | {r['err_median_s']:.3g} | {r['err_p95_s']:.3g} | "
                   f"{r['err_max_s']:.3g} | - | - | {r['n_unrecovered']} |")
    out.append("")
    if result.get("levelset_rows"):
        out.append("The min-time level set targets a disk of radius 2 h (it needs grid nodes "
                   "inside); its reference is the closed-form time into that disk "
                   "(`verification.references.disk_min_time`, to 10 ms).")
        out.append("")
    out += [f"- {c['claim']}: {verdict(c['held'])} ({c['detail']})" for c in result["checks"]]
    thesis = [r for r in rows if r["law"] == "thesis"]
    if thesis:
        w = max(thesis, key=lambda r: r["err_max_dt"])
        x1, x2 = w["err_max_at"]
        out.append(f"- The thesis law errs most at h = {w['spacing']:g}, dt = {w['dt_s']:g} s, "
                   f"margin {w['margin_dt']} dt: {w['err_max_dt']:.0f} dt at (x1, x2) = "
                   f"({x1:.2f}, {x2:.2f}); {w['pct_err_above_10dt']:.1f} % of its nodes are off "
                   "by more than 10 dt (the error map shows where).")
    return out
