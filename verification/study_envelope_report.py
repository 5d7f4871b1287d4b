"""The report text of the study's envelope part (:mod:`verification.study_envelope`), rendered
from its rows."""

from __future__ import annotations

from ocp.target import DEFAULT_WRAPS
from verification.report import Report
from verification.study_brs_report import rotor_state_sentence
from verification.study_config import StudyConfig

__all__ = ["render_envelope", "SFE_BACK", "SFE_NODES"]

#: backward windows of the study's safe flight envelopes [s]
SFE_BACK = (0.15, 0.2, 0.3)
#: return-time map nodes per axis of the study's envelopes
SFE_NODES = 121


def render_envelope(cfg: StudyConfig, act: str, rows: list[dict], di_rows: list[dict],
                    panels: dict) -> Report:
    """The envelope part's report: the SFE rows, the double integrator against its closed
    form, and the envelopes of one configuration (``panels``: name -> (label, SafeEnvelope))."""
    from verification.plots import envelope_figure

    rep = Report("")
    rep.text(f"SFE(T_F, T_B) = FRS(T_F) intersected with BRS(T_B) = {{t* <= T_B}}: the FRS from "
             f"hover at T_F = {cfg.T:g} s ({cfg.n_traj} trajectories, {act} actuator set, convex "
             f"hull, {rows[0]['scheme']} integration) and the exact law's return times to hover "
             f"(wraps {DEFAULT_WRAPS}) on a {SFE_NODES} x {SFE_NODES} grid over the FRS, slice "
             "a = 0, its T_B level line interpolated linearly. 'returning' is the share of the "
             "FRS end states that the exact law returns within T_B from their own state (their "
             "rotor state included); 'inside' the share inside the plane set. Rerun with `sfe "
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
    return rep
