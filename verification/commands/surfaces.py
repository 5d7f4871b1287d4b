"""`sfe surfaces`: figures of the switching curves and surfaces (science §3.1-3.3)."""

from __future__ import annotations

from pathlib import Path

from verification.cli_common import add_output_args, emit
from verification.commands.models import LAG_SETS


def register(sub) -> None:
    p = sub.add_parser("surfaces", help="figures: switching curves and surface slices",
                       description="Switching curves of the five models (no lag) and slices "
                       "of the thesis surface against the exact switching surface.")
    p.add_argument("--model", default="neutral", help="model for the slices (neutral)")
    p.add_argument("--actuator", choices=LAG_SETS, default="default",
                   help="tau set for the slices (default)")
    add_output_args(p)
    p.set_defaults(func=run)


def run(args) -> None:
    from sysid.models import CONFIG_NAMES, load_model
    from verification import io
    from verification.plots import surface_slices_figure, switching_curves_figure

    lumped = load_model(args.model, args.actuator).lumped()
    out = args.out if args.out is not None else "."     # staged refuses an empty --out
    names = ["switching_curves.png", io.safe_name(f"surface_slices_{lumped.name}.png")]
    with io.staged(out) as d:
        io.write_figure(d / names[0], switching_curves_figure(
            [load_model(n, "none") for n in CONFIG_NAMES]))
        io.write_figure(d / names[1], surface_slices_figure(
            lumped, [0.5 * lumped.u_lo, 0.0, 0.5 * lumped.u_hi]))
    paths = [str(Path(out) / n) for n in names]
    emit(args, {"figures": paths}, f"wrote {paths[0]} and {paths[1]}")
