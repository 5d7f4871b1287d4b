"""`sfe recover --axes pitch,roll`: the minimum time to bring pitch and roll back to level
together, the rotors shared (:func:`reach.coupled_brs.coupled_min_time`)."""

from __future__ import annotations

import numpy as np

from sysid.errors import InputError
from verification.cli_common import emit

__all__ = ["run_coupled"]


def run_coupled(args) -> None:
    from reach.coupled_brs import coupled_min_time, shared_lag
    from sysid.models import load_model

    if args.method != "analytic" or args.axis != "pitch":
        raise InputError("--axes pitch,roll takes --method analytic and no --axis")
    if args.wraps not in (None, 0):
        raise InputError("--axes pitch,roll targets theta = phi = 0 (no wraps)")
    pitch = load_model(args.model, args.actuator)
    roll = load_model(args.model, args.actuator, "roll")
    t = coupled_min_time(pitch, roll, np.radians(args.theta), np.radians(args.q),
                         np.radians(args.phi), np.radians(args.p), args.a, args.a_roll)
    out = {"axes": ["pitch", "roll"], "model": pitch.name, "lower_s": float(t.lower[0]),
           "upper_s": float(t.upper[0]), "uncoupled_s": float(t.uncoupled[0]),
           "split_pitch": float(t.split[0]), "exact": bool(t.exact()[0]),
           "shared_lag_s": shared_lag(pitch, roll),
           "state": {"theta_deg": args.theta, "q_deg_s": args.q, "phi_deg": args.phi,
                     "p_deg_s": args.p}}
    what = "exact" if out["exact"] else "the exact time lies between"
    emit(args, out, f"{pitch.name}, pitch and roll to level: {what} {out['lower_s']:.4f} and "
         f"{out['upper_s']:.4f} s (best fixed split: {100 * out['split_pitch']:.0f} % of the "
         f"rotor differential to pitch); the slower axis alone {out['uncoupled_s']:.4f} s")
