"""`sfe surfaces`: figures of the switching curves and surfaces (SPEC 3.1-3.3)."""

from __future__ import annotations

from pathlib import Path

from sysid.models import ACTUATOR_SETS, CONFIG_NAMES, load_model
from verification import io
from verification.cli_common import add_output_args, emit


def register(sub) -> None:
    p = sub.add_parser("surfaces", help="figures: switching curves and surface slices",
                       description="Switching curves of the five models (no lag) and slices "
                       "of the thesis surface against the exact switching surface.")
    p.add_argument("--model", default="neutral", help="model for the slices (neutral)")
    p.add_argument("--actuator", choices=[a for a in ACTUATOR_SETS if a != "none"],
                   default="default", help="tau set for the slices (default)")
    add_output_args(p)
    p.set_defaults(func=run)


def run(args) -> None:
    from verification.plots import surface_slices_figure, switching_curves_figure

    out = Path(args.out or ".")
    curves = io.write_figure(out / "switching_curves.png", switching_curves_figure(
        [load_model(n, "none") for n in CONFIG_NAMES]))
    lumped = load_model(args.model, args.actuator).lumped()
    slices = io.write_figure(out / f"surface_slices_{lumped.name}.png", surface_slices_figure(
        lumped, [0.5 * lumped.u_lo, 0.0, 0.5 * lumped.u_hi]))
    emit(args, {"figures": [str(curves), str(slices)]}, f"wrote {curves} and {slices}")
