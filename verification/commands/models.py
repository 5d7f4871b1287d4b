"""`sfe models`: list the built-in thesis configurations."""

from __future__ import annotations

from sysid.models import ACTUATOR_SETS, CONFIG_NAMES, load_model
from verification.cli_common import add_output_args, emit

#: the thesis' tau sets (every actuator set but "none")
LAG_SETS: tuple[str, ...] = tuple(a for a in ACTUATOR_SETS if a != "none")


def register(sub) -> None:
    p = sub.add_parser("models", help="list the thesis configurations and their parameters",
                       description="List the five thesis configurations (science §1.4).")
    p.add_argument("--actuator", choices=LAG_SETS, default="default",
                   help="tau set to list (default: default)")
    add_output_args(p, out=False)
    p.set_defaults(func=run)


def run(args) -> None:
    rows = []
    for name in CONFIG_NAMES:
        m = load_model(name, args.actuator)
        rows.append({"name": m.name, "I_yy": m.I_yy, "M0": m.M0, "M1": m.M1, "M2": m.M2,
                     "tau": list(m.tau_s), "hover_eRPM": list(m.hover_eRPM),
                     "u_lo_rad_s2": m.u_lo, "u_hi_rad_s2": m.u_hi,
                     "hover_moment_Nm": m.hover_moment, "actuator": m.actuator})
    lines = [f"{'name':<13}{'I_yy':>10}{'M0':>11}{'M1':>10}{'M2':>10}  u_lo/u_hi [rad/s^2]"]
    for r in rows:
        lines.append(f"{r['name']:<13}{r['I_yy']:>10.6f}{r['M0']:>11.6f}{r['M1']:>10.6f}"
                     f"{r['M2']:>10.6f}  {r['u_lo_rad_s2']:.1f} / {r['u_hi_rad_s2']:.1f}")
    emit(args, {"models": rows}, "\n".join(lines))
