"""The study's compact OCP comparison (a part of `sfe study`; :mod:`verification.ocp_compare`).

:func:`part_ocp_compare` runs :func:`verification.ocp_compare.compare` at small sizes (quick:
3 states, N = 40, convergence over N = 10, 40; full: N = 80 over 10 .. 160) on one model, the lumped
model only; :func:`verification.study_verify_report.render_ocp_compare` reports the table,
the conclusions and the Pareto figure, every sentence computed from the run.
"""

from __future__ import annotations

from verification.ocp_compare import CompareConfig, compare
from verification.study_config import PartResult, StudyConfig, lag_set
from verification.study_verify_report import render_ocp_compare

__all__ = ["STUDY_METHODS", "part_ocp_compare"]

#: methods of the study's comparison: multiple and single shooting, collocation, the exact
#: flow, the SQP method and the free grid
STUDY_METHODS = ("ms-rk4", "ms-exact", "col-radau3", "ss-rk4@sqp", "ms-exact:free")
#: states of the quick study (the full study uses ``StudyConfig.ocp_n``)
QUICK_STATES = 3


def part_ocp_compare(cfg: StudyConfig) -> PartResult:
    """OCP methods side by side against the exact minimum time, at the study's sizes.

    Depends on ``models``, ``actuators``, ``ocp_n``, ``seed``, ``dt`` and ``mode``.
    """
    from sysid.models import load_model

    # neutral if studied (else the first model), with the lagged parts' set
    name, act = ("neutral" if "neutral" in cfg.models else cfg.models[0]), lag_set(cfg)
    full = cfg.mode == "full"
    cc = CompareConfig(methods=STUDY_METHODS, n=cfg.ocp_n if full else QUICK_STATES,
                       N=80 if full else 40,
                       N_list=(10, 20, 40, 80, 160) if full else (10, 40),
                       n_convergence=5 if full else 2, per_motor_n=0, seed=cfg.seed,
                       dt=cfg.dt)
    res = compare(load_model(name, act), cc)
    f = res.fields
    summary = {"ocp_compare": {"model": f["model"], "actuator": f["actuator"],
                               "N": cc.N, "n": cc.n, "scheme": f["scheme"],
                               "fastest_within": f["fastest_within"],
                               "summary": f["summary"], "convergence": f["convergence"]}}
    return PartResult(summary, {"ocp_compare": f["summary"]},
                      render_ocp_compare(cc, res.to_json(), name))
