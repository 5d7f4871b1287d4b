"""Argument checks of shooting problems and their solves: one line naming what is allowed."""

from __future__ import annotations

import casadi as ca

from ocp.methods import MAX_DEGREE
from ocp.settings import (
    COLLOCATION_SCHEMES,
    GRIDS,
    INTEGRATORS,
    QP_SOLVERS,
    SOLVERS,
    TERMINALS,
    TRANSCRIPTIONS,
    WARM_STARTS,
    IpoptSettings,
    SqpSettings,
)
from sysid.errors import InputError

__all__ = ["check_method", "check_problem", "check_solve"]


def check_problem(N, grid: str, terminal: str, rotor_terminal: str) -> None:
    """Refuse an invalid interval count, grid, terminal or rotor terminal."""
    if isinstance(N, bool) or int(N) != N or N < 2:
        raise InputError(f"N = {N!r} is invalid: need an integer >= 2 intervals")
    if grid not in GRIDS:
        raise InputError(f"grid = {grid!r} is invalid: choose one of {', '.join(GRIDS)}")
    check_terminal(terminal)
    if rotor_terminal not in ("trim", "moment"):
        raise InputError(f"rotor_terminal = {rotor_terminal!r} is invalid: trim or moment")


def check_terminal(terminal: str) -> None:
    """Refuse a terminal condition outside :data:`ocp.settings.TERMINALS`."""
    if terminal not in TERMINALS:
        raise InputError(f"terminal = {terminal!r} is invalid: choose one of "
                         f"{', '.join(TERMINALS)}")


def check_solve(warm: str, terminal: str, wraps, guess) -> None:
    """Refuse an unknown warm start or terminal, a bad wrap count, or a guess with wraps."""
    if warm not in WARM_STARTS:
        raise InputError(f"warm = {warm!r} is invalid: choose one of {', '.join(WARM_STARTS)}")
    check_terminal(terminal)
    if isinstance(wraps, bool) or int(wraps) != wraps or wraps < 0:
        raise InputError(f"wraps = {wraps!r} is invalid: need an integer >= 0")
    if guess is not None and wraps != 0:
        raise InputError("an explicit guess fixes the target theta = 0: pass wraps=0")


def check_method(transcription: str, integrator: str | None, steps: int | None,
                  collocation: str | None, degree: int | None, solver: str,
                  settings) -> None:
    """Refuse unknown method settings and invalid combinations (one line naming the allowed)."""
    if transcription not in TRANSCRIPTIONS:
        raise InputError(f"transcription = {transcription!r} is invalid: choose one of "
                         f"{', '.join(TRANSCRIPTIONS)}")
    if transcription == "collocation":
        if integrator is not None or steps is not None:
            raise InputError("collocation takes collocation= (legendre, radau) and degree=, "
                             "not integrator= or steps= (those are for shooting)")
        if collocation is not None and collocation not in COLLOCATION_SCHEMES:
            raise InputError(f"collocation = {collocation!r} is invalid: choose one of "
                             f"{', '.join(COLLOCATION_SCHEMES)}")
        if degree is not None and (isinstance(degree, bool) or int(degree) != degree
                                   or not 1 <= degree <= MAX_DEGREE):
            raise InputError(f"degree = {degree!r} is invalid: need an integer 1..{MAX_DEGREE}")
    else:
        if collocation is not None or degree is not None:
            raise InputError(f"{transcription} takes integrator= and steps=, not collocation= "
                             "or degree= (those are for transcription='collocation')")
        if integrator is not None and integrator not in INTEGRATORS:
            raise InputError(f"integrator = {integrator!r} is invalid: choose one of "
                             f"{', '.join(INTEGRATORS)}")
        if steps is not None and (isinstance(steps, bool) or int(steps) != steps or steps < 1):
            raise InputError(f"steps = {steps!r} is invalid: need an integer >= 1")
        if steps not in (None, 1) and integrator not in (None, "rk4"):
            raise InputError(f"steps = {steps!r} applies to integrator='rk4' only")
    if solver not in SOLVERS:
        raise InputError(f"solver = {solver!r} is invalid: choose one of {', '.join(SOLVERS)}")
    want = IpoptSettings if solver == "ipopt" else SqpSettings
    if settings is not None and not isinstance(settings, want):
        raise InputError(f"solver {solver!r} takes {want.__name__}, not "
                         f"{type(settings).__name__}")
    if isinstance(settings, SqpSettings):
        if settings.qpsol not in QP_SOLVERS or not ca.has_conic(settings.qpsol):
            raise InputError(f"qpsol = {settings.qpsol!r} is invalid: choose one of "
                             f"{', '.join(q for q in QP_SOLVERS if ca.has_conic(q))}")
        if settings.hessian not in ("exact", "limited-memory"):
            raise InputError(f"hessian = {settings.hessian!r} is invalid: exact or "
                             "limited-memory")
