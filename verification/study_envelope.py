"""The envelope part of `sfe study`: SFE(T, T_B) per configuration, and the double integrator
against its closed form."""

from __future__ import annotations

from ocp.target import DEFAULT_WRAPS
from sysid.models import load_model
from verification.report import Report
from verification.study_brs import rotor_state_sentence
from verification.study_config import PartResult, StudyConfig, lag_set, model_names

__all__ = ["part_envelope", "SFE_BACK", "SFE_NODES"]

#: backward windows of the study's safe flight envelopes [s]
SFE_BACK = (0.15, 0.2, 0.3)
#: return-time map nodes per axis of the study's envelopes
SFE_NODES = 121


def part_envelope(cfg: StudyConfig) -> PartResult:
    """SFE(T, T_B) per configuration, and the double integrator against its closed form."""
    from reach.envelope import safe_envelope, safe_envelopes
    from reach.geometry import compare_sets
    from sysid.models import DoubleIntegrator
    from verification.plots import envelope_figure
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
                         "states_returning": d["states_returning"]})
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
    rep = Report("")
    rep.text(f"SFE(T_F, T_B) = FRS(T_F) intersected with BRS(T_B) = {{t* <= T_B}}: the FRS from "
             f"hover at T_F = {cfg.T:g} s ({cfg.n_traj} trajectories, {act} actuator set, convex "
             "hull) and the exact law's return times to hover (wraps "
             f"{DEFAULT_WRAPS}) on a {SFE_NODES} x {SFE_NODES} grid over the FRS, slice a = 0, "
             "its T_B level line interpolated linearly. 'returning' is the share of the FRS end "
             "states that the exact law returns within T_B from their own state (their rotor "
             "state included); 'inside' the share inside the plane set. Rerun with `sfe "
             "envelope sfe --model M --T-forward T_F --T-back T_B`.")
    rep.table(rows, [("model", "model"), ("T_back_s", "T_B [s]"),
                     ("area_rad2_s", "SFE area [rad^2/s]"), ("area_fraction", "of FRS"),
                     ("theta_min_deg", "theta min"), ("theta_max_deg", "theta max"),
                     ("q_min_deg_s", "q min"), ("q_max_deg_s", "q max"),
                     ("states_inside", "inside"), ("states_returning", "returning")], ".4g")
    full = [r for r in rows if r["area_fraction"] > 1 - 1e-9]
    gap = max(abs(r["states_inside"] - r["states_returning"]) for r in rows)
    rep.text(f"The SFE is the whole FRS in {len(full)} of {len(rows)} rows. "
             + rotor_state_sentence(gap))
    worst = max(di_rows, key=lambda r: r["area_error_pct"])
    rep.text(f"Double integrator (u in [-1, 1]) against the closed-form sets: largest area error "
             f"{worst['area_error_pct']:.3f} % (T_F = {worst['T_forward']:g}, T_B = "
             f"{worst['T_back']:g}).")
    rep.table(di_rows, None, ".4g")
    show = "neutral" if "neutral" in panels else next(iter(panels))
    rep.add_figure("sfe.png", envelope_figure(panels[show]), f"Safe flight envelopes, {show}")
    return PartResult({"envelope": rows, "envelope_double_integrator": di_rows},
                      {"envelope": rows, "envelope_double_integrator": di_rows}, rep)
