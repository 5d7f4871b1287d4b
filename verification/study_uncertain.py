"""The study's probabilistic-envelope part: ``P_FRS`` of every studied model with a parameter
covariance, and for one the return-time quantiles, ``P_BRS`` and ``P_SFE``
(:mod:`verification.uncertainty`); its text is :mod:`verification.study_uncertain_report`."""

from __future__ import annotations

from verification.study_config import PartResult, lag_set
from verification.study_uncertain_report import render_uncertain
from verification.uncertainty import UncertainRun, brs_summary, frs_summary, run_uncertain

__all__ = ["part_uncertain", "study_uncertain_work", "FULL_SCALE", "STUDY_DRAWS",
           "STUDY_RETURN_DRAWS", "STUDY_T_BACK", "STUDY_NODES", "STUDY_RETURN_NODES"]

#: study sizes (quick study; the full study takes FULL_SCALE times the draws): draws and grid
#: nodes per axis of the FRS maps, of the return-time maps, and the back horizon T_B [s] of
#: the BRS and SFE maps
STUDY_DRAWS, STUDY_NODES = 200, 101
STUDY_RETURN_DRAWS, STUDY_RETURN_NODES = 60, 41
STUDY_T_BACK = 0.2
FULL_SCALE = 5



def part_uncertain(cfg) -> object:
    """Study part "Probabilistic envelopes": ``P_FRS`` of every studied model at ``cfg.T``
    with the lagged parts' actuator set, and for one model (neutral if studied) the
    exact-law return-time quantiles, ``P_BRS`` and ``P_SFE`` at :data:`STUDY_T_BACK`.

    Depends on the StudyConfig fields ``models``, ``actuators``, ``T``, ``n_traj``, ``dt``,
    ``seed`` and ``mode`` (the full study takes :data:`FULL_SCALE` times the draws).
    """
    from sysid.models import load_model

    act = lag_set(cfg)
    scale = FULL_SCALE if cfg.mode == "full" else 1
    n_draws = scale * STUDY_DRAWS
    rows, runs = [], {}
    for spec in cfg.models:
        model = load_model(spec, act)
        if model.covariance is None:
            continue
        run = run_uncertain(model, n_draws, cfg.T, cfg.n_traj, nodes=STUDY_NODES,
                            seed=cfg.seed, dt=cfg.dt)
        runs[model.name] = run
        s = frs_summary(run)
        row = {"model": model.name, "actuator": act, "n_draws": n_draws,
               "n_rejected": s["draws"]["n_rejected"],
               "nominal_area_rad2_s": s["nominal"]["area_rad2_s"]}
        for lv in s["levels"]:
            pct = round(100 * lv["level"])
            row[f"area_{pct}pct_rad2_s"] = lv["area_rad2_s"]
            row[f"hausdorff_{pct}pct"] = lv["hausdorff_to_nominal"]
        rows.append(row)
    skipped = [m for m in cfg.models if load_model(m, act).name not in runs]
    if not runs:
        return PartResult({"uncertain": {"frs": [], "skipped": skipped}}, {},
                          render_uncertain(cfg, act, n_draws, rows, runs, skipped, None))
    show = "neutral" if "neutral" in runs else next(iter(runs))
    back = _study_returns(runs[show], cfg, scale * STUDY_RETURN_DRAWS)
    return PartResult({"uncertain": {"frs": rows, "returns": back["summary"],
                                     "skipped": skipped}},
                      {"uncertain_frs": rows},
                      render_uncertain(cfg, act, n_draws, rows, runs, skipped, back))


def study_uncertain_work(cfg, n_models: int) -> tuple[float, float]:
    """Size of :func:`part_uncertain`: ``(peak memory [bytes], steps)`` for ``n_models``
    models (each drawn, as if every one had a covariance) and the return-time run of one."""
    from reach.grid_brs import map_work
    from reach.probabilistic import uncertain_work

    scale = FULL_SCALE if cfg.mode == "full" else 1
    m_frs, s_frs = uncertain_work(scale * STUDY_DRAWS, cfg.n_traj, cfg.T, cfg.dt,
                                  float(STUDY_NODES) ** 2)
    n_back = scale * STUDY_RETURN_DRAWS
    m_back, s_back = uncertain_work(n_back, cfg.n_traj, cfg.T, cfg.dt,
                                    float(STUDY_RETURN_NODES) ** 2)
    m_map, s_map = map_work(STUDY_RETURN_NODES, STUDY_RETURN_NODES, exact=True)
    nodes = float(STUDY_RETURN_NODES) ** 2
    return (max(m_frs, m_back + m_map + 8.0 * n_back * nodes),   # one map at a time
            n_models * s_frs + s_back + n_back * s_map)


def _study_returns(run: UncertainRun, cfg, n_draws: int) -> dict:
    """Return times, P_BRS and P_SFE of a smaller run of the shown model (study sizes)."""
    small = run_uncertain(run.model, n_draws, cfg.T, cfg.n_traj,
                          nodes=STUDY_RETURN_NODES, seed=cfg.seed, dt=cfg.dt)
    small.add_return_times(STUDY_T_BACK)
    return {"run": small, "summary": brs_summary(small), "n_draws": n_draws,
            "nodes": STUDY_RETURN_NODES, "T_back": STUDY_T_BACK}
