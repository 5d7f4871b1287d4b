"""The verification parts of `sfe study`: `sfe verify ocp` with its optimality check, and the
closed-form experiments (MC FRS, grid BRS, level sets), run at the study's sizes."""

from __future__ import annotations

from verification.report import Report, verdict
from verification.study_config import PartResult, StudyConfig

__all__ = ["part_ocp", "part_verification"]

#: an OCP time below the exact one by more than this (relative) would contradict optimality;
#: smaller differences are the transcription's and IPOPT's tolerances
OCP_REL_TOL = 1e-6
#: the model of the verification section's 3-D level-set baseline (with its default lags)
LUMPED_MODEL = "neutral"

def _verify(name: str, cfg: StudyConfig, executor=None, **settings) -> dict:
    """Run experiment NAME (as `sfe verify NAME`) with the study's sizes and seed and no
    output files, on the executor's scheduler when it has one and the experiment uses one."""
    from verification.commands.verify import experiments

    mod = experiments()[name]
    if executor is not None and executor.backend != "serial" and \
            getattr(mod, "USES_EXECUTOR", False):
        settings["scheduler"] = executor.address
    return mod.run(mod.Config(seed=cfg.seed, quick=cfg.verify_quick, **settings))


def part_ocp(cfg: StudyConfig) -> PartResult:
    """`sfe verify ocp` at the study's sizes, with its optimality check."""
    res = _verify("ocp", cfg, n=cfg.ocp_n)
    rep = Report("")
    rep.text(f"CasADi direct multiple shooting (N = {res['N_intervals']} intervals) against the "
             f"exact two-switch solution, on {res['n']} states of the T = {res['T_frs_s']:g} s "
             f"FRS of {res['model']} ({res['actuator']}). Rerun with `sfe verify ocp --n "
             f"{cfg.ocp_n} --seed {cfg.seed} --out DIR`.")
    keys = ["success_rate_warm", "success_rate_naive", "max_rel_error", "median_rel_error",
            "switch_agreement_rate", "max_switch_error_intervals", "median_solve_s_warm",
            "median_solve_s_naive", "median_at_bound_fraction", "build_s"]
    stats = {k: res.get(k) for k in keys}
    rep.table([stats], [(k, k) for k in keys], ".4g")
    rel = [(r["t_ocp_s"] - r["t_analytic_s"]) / r["t_analytic_s"] for r in res["rows"]
           if r.get("t_ocp_s") is not None and r.get("t_analytic_s")]
    if rel:
        below = sum(e < -OCP_REL_TOL for e in rel)
        rep.text(f"'The OCP time is never below the exact time' (by more than {OCP_REL_TOL:g}"
                 f" relative) {verdict(below == 0)}: {below} of {len(rel)} solved states are "
                 f"below it; (t_ocp - t_exact) / t_exact ranges from {min(rel):+.2e} to "
                 f"{max(rel):+.2e}.")
    pm = res.get("per_motor") or []
    ratios = [r["ratio"] for r in pm if r.get("ratio") is not None]
    if pm:
        text = ("Per-motor 6-state problem (four rotor commands, the four lags, the piecewise "
                "moment) at the FRS corners of every configuration, beside the lumped analytic "
                "time (ratio = per-motor / lumped).")
        if ratios:
            text += (f" Ratios from {min(ratios):.4f} to {max(ratios):.4f}: the per-motor "
                     f"optimum is faster at {sum(x < 1 for x in ratios)} and slower at "
                     f"{sum(x > 1 for x in ratios)} of {len(ratios)} corners.")
        rep.text(text)
        rep.table(pm, [("config", "config"), ("corner", "corner"), ("theta_deg", "theta [deg]"),
                       ("q_deg_s", "q [deg/s]"), ("t_per_motor_s", "per-motor t_f [s]"),
                       ("t_lumped_analytic_s", "lumped analytic [s]"), ("ratio", "ratio"),
                       ("status", "status")], ".4g")
    summary_rows = [{k: r.get(k) for k in ("theta_deg", "q_deg_s", "a_rad_s2", "t_ocp_s",
                                           "t_analytic_s", "rel_error", "status", "solve_s")}
                    for r in res["rows"]]
    return PartResult({"ocp": {"stats": stats, "rows": summary_rows, "per_motor": pm}},
                      {"ocp_rows": summary_rows, "ocp_per_motor": pm}, rep)


def part_verification(cfg: StudyConfig, executor=None) -> PartResult:
    """The double-integrator experiments (`sfe verify frs-mc/brs-grid/levelset`)."""
    from verification.commands.verify import experiments

    rep = Report("")
    mode = "--quick" if cfg.verify_quick else "default sizes"
    rep.text(f"Double-integrator verification, `sfe verify NAME --seed {cfg.seed}` at {mode}.")
    out: dict = {}
    from verification.experiments.frs_mc import findings

    fm = _verify("frs-mc", cfg, executor=executor)
    rep.heading("MC FRS against the closed form", 3)
    rep.text(" ".join(findings(fm)))
    rep.table(fm["rows"], [("sampler", "sampler"), ("scheme", "scheme"), ("n_traj", "n_traj"),
                           ("T_s", "T [s]"), ("dt_s", "dt [s]"),
                           ("area_error_pct_mean", "area error [%]"),
                           ("area_error_pct_std", "std [%]"),
                           ("hausdorff_norm_mean", "Hausdorff / area")], ".3g")
    out["frs_mc"] = fm["rows"]
    bg = _verify("brs-grid", cfg, executor=executor)
    rep.heading("Grid BRS against the closed form", 3)
    rows = bg["rows"]
    sets = sorted({T for r in rows for T in r.get("n_wrong_by_T", {})}, key=float)
    opt = [r for r in rows if r["law"] == "optimal"]
    thesis = [r for r in rows if r["law"] == "thesis"]
    text = f"Wrongly classified grid states over the sets T = {', '.join(sets)} s."
    if opt:
        text += f" Exact law (event-based): {sum(r['n_wrong'] for r in opt)} wrong in all."
    if thesis:
        best = min(thesis, key=lambda r: r["n_wrong"])
        text += (f" Thesis law: fewest wrong ({best['n_wrong']}) at margin "
                 f"{best['margin_dt']:g} dt (spacing {best['spacing']:g}, dt {best['dt_s']:g}).")
    rep.text(text)
    rep.table(rows, [("law", "law"), ("spacing", "spacing"), ("dt_s", "dt [s]"),
                     ("margin_dt", "margin [dt]"), ("n_wrong", "wrong"),
                     ("n_total", "total"), ("pct_wrong", "% wrong")], ".3g")
    out["brs_grid"] = rows
    if "levelset" in experiments():
        ls = _verify("levelset", cfg, executor=executor)
        rep.heading("Level-set baseline against the closed form", 3)
        rows = ls.get("rows", [])
        if rows:
            rep.table(rows, [(k, k) for k in rows[0] if not isinstance(rows[0][k], (dict,
                                                                                     list))],
                      ".3g")
        out["levelset"] = rows
        lumped = _verify("levelset", cfg, executor=executor, system="lumped",
                         model=LUMPED_MODEL)
        rep.heading(f"3-D level-set baseline: lumped lag model ({LUMPED_MODEL}, default "
                    "lags)", 3)
        rep.text("BRS against the exact two-switch solver (`t* <= T`) and FRS from hover "
                 "against the MC switch sampler, on (theta, q, a) grids of N^3 nodes: nodes "
                 "misclassified (% of the reference's) and the a = 0 slice's area error. "
                 f"Rerun with `sfe verify levelset --system lumped --model {LUMPED_MODEL}"
                 + (" --quick" if cfg.verify_quick else "") + " --out DIR`.")
        rep.text(" ".join(f"{c['claim']}: {verdict(c['held'])} ({c['detail']})."
                          for c in lumped["checks"]))
        rep.table(lumped["rows"], [("set", "set"), ("method", "method"), ("N", "N"),
                                   ("T_s", "T [s]"), ("missed_pct", "missed [%]"),
                                   ("extra_pct", "extra [%]"),
                                   ("misclassified_pct", "misclassified [%]"),
                                   ("slice_0_area_error_pct", "a = 0 area error [%]"),
                                   ("wall_s", "wall [s]")], ".3g")
        out["levelset_lumped"] = lumped["rows"]
    return PartResult({"verification": out},
                      {f"verify_{k}": v for k, v in out.items()}, rep)
