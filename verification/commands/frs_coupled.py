"""`sfe frs --axes pitch,roll`: the coupled pitch-roll FRS of one model file (SPEC §11).

The computation is :func:`verification.coupled_envelope.coupled_envelope`; this module checks
the options and the size of the work, and writes the outputs atomically.
"""

from __future__ import annotations

import argparse

from sysid.errors import InputError
from verification import io
from verification.cli_common import check_work, emit

__all__ = ["axes_list", "run_coupled"]

#: bytes per trajectory-step of the coupled run: four float64 commands, the vertex index and
#: the temporaries of the two simulations
BYTES_PER_STEP = 4 * 8 * 2 + 8


def axes_list(text: str) -> tuple[str, ...]:
    """``--axes``: ``pitch,roll`` (either order); anything else is a usage error."""
    axes = tuple(a.strip() for a in text.split(","))
    if sorted(axes) != ["pitch", "roll"]:
        raise argparse.ArgumentTypeError(f"{text!r}: the coupled axes are pitch,roll")
    return ("pitch", "roll")


def _check(args) -> None:
    if len(args.model) != 1:
        raise InputError("--axes pitch,roll takes one model file (with a [roll] table)")
    if args.axis != "pitch":
        raise InputError("--axis and --axes exclude each other")
    if args.uncertain is not None or args.realizations != 1:
        raise InputError("--axes pitch,roll runs one set: --uncertain and --realizations do "
                         "not apply")
    if args.sampler != "switch" or args.boundary != "hull":
        raise InputError("--axes pitch,roll samples the rotor box's vertices with switch "
                         "times and uses the hull: --sampler thesis and --boundary alpha do "
                         "not apply")


def run_coupled(args) -> None:
    from reach.simulate import step_count
    from sysid.models import load_model
    from verification.coupled_envelope import coupled_envelope

    _check(args)
    k = step_count(args.T, args.dt)
    n_sets = 4                          # the 4-D set and the three roll demands
    check_work(args, f"{n_sets} coupled sets x {args.n_traj} trajectories x {k:.3g} steps",
               memory_bytes=float(args.n_traj) * k * BYTES_PER_STEP,
               steps=2.0 * n_sets * args.n_traj * k)
    pitch = load_model(args.model[0], args.actuator)
    roll = load_model(args.model[0], args.actuator, "roll")
    env = coupled_envelope(pitch, roll, args.T, args.n_traj, dt=args.dt, scheme=args.scheme,
                           seed=args.seed, switches=args.switches)
    out = env.summary
    if args.out is not None:
        from verification.plots_coupled import coupled_frs_figure

        out = {**out, "out": str(args.out)}
        with io.staged(args.out) as d:
            s = env.coupled
            io.write_npz(d / "frs_coupled.npz", theta=s.theta, q=s.q, phi=s.phi, p=s.p,
                         params=io.dumps(s.params))
            io.write_json(d / "frs_coupled.json", out)
            io.write_figure(d / "frs_coupled.png", coupled_frs_figure(
                env, f"coupled FRS of {pitch.name}, T = {args.T:g} s, n = {args.n_traj}"))
    emit(args, out, _text(out))


def _text(out: dict) -> str:
    pp, rp = out["pitch_projection"], out["roll_projection"]
    parts = [f"coupled FRS ({out['params']['n_traj']} trajectories, {out['wall_s']:.3f} s): "
             f"pitch theta [{pp['theta_min_deg']:.2f}, {pp['theta_max_deg']:.2f}] deg, "
             f"q [{pp['q_min_deg_s']:.1f}, {pp['q_max_deg_s']:.1f}] deg/s; roll phi "
             f"[{rp['theta_min_deg']:.2f}, {rp['theta_max_deg']:.2f}] deg, p "
             f"[{rp['q_min_deg_s']:.1f}, {rp['q_max_deg_s']:.1f}] deg/s"]
    parts += [f"roll held at {100 * r['roll_demand']:.0f} %: pitch area "
              f"{r['area_deg2_s']:.0f} deg^2/s, q [{r['q_min_deg_s']:.1f}, "
              f"{r['q_max_deg_s']:.1f}] deg/s" for r in out["pitch_under_roll"]]
    return "\n".join(parts)
