"""The verification parts of `sfe study`: `sfe verify ocp` with its optimality check, and the
closed-form experiments (MC FRS, grid BRS, level sets), run at the study's sizes."""

from __future__ import annotations

from verification.experiment_config import ExperimentResult
from verification.study_config import PartResult, StudyConfig
from verification.study_verify_report import render_ocp, render_verification

__all__ = ["VERIFY_PIECES", "merge_verification", "part_ocp", "part_verification",
           "verification_piece", "verification_pieces"]

#: the headline numbers of the OCP part
OCP_STATS = ("success_rate_warm", "success_rate_naive", "max_rel_error", "median_rel_error",
             "switch_agreement_rate", "max_switch_error_intervals", "median_solve_s_warm",
             "median_solve_s_naive", "median_at_bound_fraction", "build_s")
#: the model of the verification section's 3-D level-set baseline (with its default lags)
LUMPED_MODEL = "neutral"

def _verify(name: str, cfg: StudyConfig, executor=None, **settings) -> ExperimentResult:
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
    stats = {k: res.fields.get(k) for k in OCP_STATS}
    pm = res.fields.get("per_motor") or []
    summary_rows = [{k: r.get(k) for k in ("theta_deg", "q_deg_s", "a_rad_s2", "t_ocp_s",
                                           "t_analytic_s", "rel_error", "status", "solve_s")}
                    for r in res.rows]
    return PartResult({"ocp": {"stats": stats, "rows": summary_rows, "per_motor": pm}},
                      {"ocp_rows": summary_rows, "ocp_per_motor": pm},
                      render_ocp(cfg, res, stats))


#: the verification part's experiments, each a piece the study can run on its own:
#: piece -> (experiment, its settings beside the study's sizes and seed)
VERIFY_PIECES = {"frs_mc": ("frs-mc", {}), "brs_grid": ("brs-grid", {}),
                 "levelset": ("levelset", {}),
                 "levelset_lumped": ("levelset", {"system": "lumped", "model": LUMPED_MODEL})}


def verification_pieces(cfg: StudyConfig) -> tuple[str, ...]:
    """The pieces of the verification part: the experiments of :data:`VERIFY_PIECES` that
    this installation has (the level sets need their solver)."""
    from verification.commands.verify import experiments

    have = experiments()
    return tuple(p for p, (name, _) in VERIFY_PIECES.items() if name in have)


def verification_piece(cfg: StudyConfig, piece: str, executor=None) -> ExperimentResult:
    """One piece (:data:`VERIFY_PIECES`) of the verification part."""
    name, settings = VERIFY_PIECES[piece]
    return _verify(name, cfg, executor=executor, **settings)


def merge_verification(cfg: StudyConfig, res: dict[str, ExperimentResult]) -> PartResult:
    """The verification part's result from its pieces' results (piece -> result)."""
    out = {k: res[k].rows for k in VERIFY_PIECES if k in res}
    return PartResult({"verification": out},
                      {f"verify_{k}": v for k, v in out.items()},
                      render_verification(cfg, res, LUMPED_MODEL))


def part_verification(cfg: StudyConfig, executor=None) -> PartResult:
    """The double-integrator experiments (`sfe verify frs-mc/brs-grid/levelset`) and the 3-D
    level set of the lumped model, one after the other."""
    return merge_verification(cfg, {p: verification_piece(cfg, p, executor)
                                    for p in verification_pieces(cfg)})
