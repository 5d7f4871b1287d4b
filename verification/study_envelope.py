"""The envelope part of `sfe study`: SFE(T, T_B) per configuration, and the double integrator
against its closed form."""

from __future__ import annotations

from sysid.models import load_model
from verification.study_config import PartResult, StudyConfig, lag_set, model_names
from verification.study_envelope_report import SFE_BACK, SFE_NODES, render_envelope

__all__ = ["part_envelope", "SFE_BACK", "SFE_NODES"]



def part_envelope(cfg: StudyConfig) -> PartResult:
    """SFE(T, T_B) per configuration, and the double integrator against its closed form."""
    from reach.envelope import safe_envelope, safe_envelopes
    from reach.geometry import compare_sets
    from sysid.models import DoubleIntegrator
    from verification.references import brs_polygon, frs_polygon

    act = lag_set(cfg)
    rows, panels = [], {}
    for m, name in model_names(cfg).items():
        model = load_model(m, act)
        for env in safe_envelopes(model, cfg.T, SFE_BACK, n_traj=cfg.n_traj, dt=cfg.dt,
                                  seed=cfg.seed, nodes=SFE_NODES):
            T_B = env.T_back
            d = env.to_dict()
            sfe = d["sfe"] or {}
            rows.append({"model": name, "T_forward_s": cfg.T, "T_back_s": T_B,
                         "area_rad2_s": sfe.get("area_rad2_s", 0.0),
                         "area_fraction": d["area_fraction"],
                         "theta_min_deg": sfe.get("theta_min_deg"),
                         "theta_max_deg": sfe.get("theta_max_deg"),
                         "q_min_deg_s": sfe.get("q_min_deg_s"),
                         "q_max_deg_s": sfe.get("q_max_deg_s"),
                         "states_inside": d["states_inside"],
                         "states_returning": d["states_returning"], "scheme": d["scheme"]})
            panels.setdefault(name, []).append((f"{name}: T_F = {cfg.T:g} s, T_B = {T_B:g} s",
                                                env))
    di_rows = []
    for T_F, T_B in ((1.0, 1.0), (1.0, 2.0), (2.0, 1.0)):
        env = safe_envelope(DoubleIntegrator(), T_F, T_B, n_traj=cfg.n_traj, seed=cfg.seed,
                            nodes=2 * SFE_NODES - 1)
        c = compare_sets(env.region, frs_polygon(T_F).intersection(brs_polygon(T_B)))
        di_rows.append({"T_forward": T_F, "T_back": T_B, "area": c["area"],
                        "area_closed_form": c["area_true"], "area_error_pct": c["area_error_pct"],
                        "hausdorff_normalized": c["hausdorff_normalized"]})
    rep = render_envelope(cfg, act, rows, di_rows, panels)
    return PartResult({"envelope": rows, "envelope_double_integrator": di_rows},
                      {"envelope": rows, "envelope_double_integrator": di_rows}, rep)
