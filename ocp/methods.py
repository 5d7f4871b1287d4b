"""Names of the OCP methods: one short string per setting of :class:`ocp.ShootingProblem`.

A method is ``TRANSCRIPTION-SCHEME[:free][@SOLVER]`` (numpy only, no CasADi):

* ``ms-`` (multiple shooting) or ``ss-`` (single shooting) with an interval integrator:
  ``rk4`` (one RK4 step per interval), ``rk4xK`` (K steps), ``exact`` (the closed-form flow of
  the no-lag and lumped models), or a CasADi integrator plugin ``cvodes``, ``rk``,
  ``collocation``;
* ``col-`` (direct collocation) with its points: ``legendreD`` or ``radauD``, D = 1..9
  collocation points per interval;
* ``:free``: free interval lengths (default the uniform grid ``t_f / N``);
* ``@ipopt`` (default, left out of the canonical name), ``@sqp`` (CasADi's ``sqpmethod`` with
  the ``daqp`` QP solver), ``@sqp-qrqp`` or ``@sqp-osqp`` (other QP solvers of the wheel).

Examples
--------
>>> m = parse_method("col-radau3@sqp")
>>> m.transcription, m.scheme, m.degree, m.solver, m.qpsol
('collocation', 'radau', 3, 'sqpmethod', 'daqp')
>>> parse_method("ms-rk4x1").name                 # canonical: default parts dropped
'ms-rk4'
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ocp.settings import COLLOCATION_SCHEMES, INTEGRATORS

__all__ = ["ALLOWED_METHODS", "OcpMethod", "parse_method", "parse_methods"]

#: one line naming every accepted method form (the message of a bad method name)
ALLOWED_METHODS = ("ms-|ss- + rk4, rk4xK (K sub-steps), exact, cvodes, rk or collocation; "
                   "col- + legendreD or radauD (D = 1..9); optional @ipopt, @sqp (daqp), "
                   "@sqp-qrqp or @sqp-osqp; :free for a free grid; "
                   "e.g. ms-rk4, ss-exact, col-radau3@sqp, ms-exact:free")
_PREFIX = {"ms": "multiple-shooting", "ss": "single-shooting", "col": "collocation"}
_SOLVER = {"ipopt": ("ipopt", None), "sqp": ("sqpmethod", "daqp"),
           "sqp-daqp": ("sqpmethod", "daqp"), "sqp-qrqp": ("sqpmethod", "qrqp"),
           "sqp-osqp": ("sqpmethod", "osqp")}
#: largest collocation degree (casadi tabulates its points up to 9)
MAX_DEGREE = 9


@dataclass(frozen=True)
class OcpMethod:
    """One OCP method: the transcription and its scheme, and the NLP solver.

    Attributes
    ----------
    transcription : {"multiple-shooting", "single-shooting", "collocation"}
    integrator : str or None
        Interval integrator (shooting only).
    steps : int or None
        RK4 steps per interval (``"rk4"`` only).
    scheme : {"legendre", "radau"} or None
        Collocation points (collocation only).
    degree : int or None
        Collocation points per interval (collocation only).
    solver : {"ipopt", "sqpmethod"}
    qpsol : str or None
        QP solver of the SQP method (``"daqp"``, ``"qrqp"`` or ``"osqp"``).
    grid : {"uniform", "free"}
    """

    transcription: str
    integrator: str | None = None
    steps: int | None = None
    scheme: str | None = None
    degree: int | None = None
    solver: str = "ipopt"
    qpsol: str | None = None
    grid: str = "uniform"

    @property
    def name(self) -> str:
        """The canonical name (``"ms-rk4"``, ``"ms-rk4x4"``, ``"col-radau3@sqp"``, ...)."""
        prefix = {v: k for k, v in _PREFIX.items()}[self.transcription]
        if self.transcription == "collocation":
            body = f"{self.scheme}{self.degree}"
        else:
            body = self.integrator + (f"x{self.steps}" if (self.steps or 1) > 1 else "")
        tail = "" if self.solver == "ipopt" else ("@sqp" if self.qpsol in (None, "daqp")
                                                   else f"@sqp-{self.qpsol}")
        return f"{prefix}-{body}{':free' if self.grid == 'free' else ''}{tail}"

    def describe(self) -> str:
        """The method in words (``"multiple shooting, RK4 x 4 sub-steps, IPOPT"``)."""
        integ = {"rk4": "RK4", "exact": "the exact lag flow", "cvodes": "CVODES",
                 "rk": "CasADi's RK"}
        if self.transcription == "collocation":
            body = f"{self.scheme.capitalize()} collocation of degree {self.degree}"
        else:
            body = (self.transcription.replace("-", " ") + ", "
                    + integ.get(self.integrator, str(self.integrator))
                    + (f" x {self.steps} sub-steps" if (self.steps or 1) > 1 else ""))
        solver = ("IPOPT" if self.solver == "ipopt"
                  else f"CasADi's SQP method ({self.qpsol or 'daqp'})")
        return f"{body}, {solver}" + (", free grid" if self.grid == "free" else "")

    def problem_options(self) -> dict:
        """Keyword arguments of :class:`ocp.ShootingProblem` for this method (the SQP
        method's QP solver goes into its :class:`ocp.SqpSettings`)."""
        opts: dict = {"transcription": self.transcription, "solver": self.solver,
                      "grid": self.grid}
        if self.transcription == "collocation":
            opts.update(collocation=self.scheme, degree=self.degree)
        else:
            opts.update(integrator=self.integrator, steps=self.steps or 1)
        if self.solver == "sqpmethod":
            from ocp.settings import SqpSettings

            opts["settings"] = SqpSettings(qpsol=self.qpsol or "daqp")
        return opts


#: most RK4 sub-steps per interval (``rk4xK``): beyond this the integration error is far
#: below the solver's tolerance and the NLP only grows
MAX_SUBSTEPS = 64


def parse_method(text: str) -> OcpMethod:
    """The :class:`OcpMethod` named by ``text`` (see the module docstring for the forms).

    Raises
    ------
    InputError
        One line naming the problem and what is allowed: an unknown name, or an invalid
        combination (an integrator with collocation, collocation points with shooting).
    """
    from sysid.errors import InputError

    raw = str(text).strip().lower()
    body, at, solver = raw.partition("@")
    if at and not solver:
        raise InputError(f"method {text!r}: nothing after '@' (give @sqp, @sqp-QPSOL or "
                         f"leave it out); allowed: {ALLOWED_METHODS}")
    solver = solver or "ipopt"
    body, colon, grid = body.partition(":")
    if colon and not grid:
        raise InputError(f"method {text!r}: nothing after ':' (give :free or :uniform); "
                         f"allowed: {ALLOWED_METHODS}")
    if grid not in ("", "free", "uniform"):
        raise InputError(f"method {text!r}: unknown grid {grid!r} (:free or :uniform); "
                         f"allowed: {ALLOWED_METHODS}")
    grid = grid or "uniform"
    if solver not in _SOLVER:
        raise InputError(f"method {text!r}: unknown solver {solver!r}; allowed: "
                         f"{ALLOWED_METHODS}")
    solver_name, qpsol = _SOLVER[solver]
    prefix, _, scheme = body.partition("-")
    if prefix not in _PREFIX or not scheme:
        raise InputError(f"method {text!r} is unknown; allowed: {ALLOWED_METHODS}")
    transcription = _PREFIX[prefix]
    col = re.fullmatch(r"([a-z]+)(\d+)", scheme)
    rk = re.fullmatch(r"rk4(?:x(\d+))?", scheme)
    if transcription == "collocation":
        if col is None or col.group(1) not in COLLOCATION_SCHEMES:
            what = ("an integrator" if rk or scheme in INTEGRATORS else "unknown")
            raise InputError(f"method {text!r}: collocation takes legendreD or radauD "
                             f"(D = 1..{MAX_DEGREE}), not {scheme!r} ({what})")
        degree = int(col.group(2))
        if not 1 <= degree <= MAX_DEGREE:
            raise InputError(f"method {text!r}: collocation degree {degree} is invalid: "
                             f"need 1..{MAX_DEGREE}")
        return OcpMethod(transcription, scheme=col.group(1), degree=degree, solver=solver_name,
                         qpsol=qpsol, grid=grid)
    if rk is not None:
        steps = int(rk.group(1) or 1)
        if not 1 <= steps <= MAX_SUBSTEPS:
            raise InputError(f"method {text!r}: rk4xK needs 1 <= K <= {MAX_SUBSTEPS} "
                             "sub-steps")
        return OcpMethod(transcription, integrator="rk4", steps=steps, solver=solver_name,
                         qpsol=qpsol, grid=grid)
    if scheme in INTEGRATORS:
        return OcpMethod(transcription, integrator=scheme, solver=solver_name, qpsol=qpsol,
                         grid=grid)
    what = ("collocation points belong to col-" if col and col.group(1) in COLLOCATION_SCHEMES
            else "unknown integrator")
    raise InputError(f"method {text!r}: {what} ({scheme!r}); shooting takes rk4, rk4xK, "
                     f"{', '.join(i for i in INTEGRATORS if i != 'rk4')}; allowed: "
                     f"{ALLOWED_METHODS}")


def parse_methods(texts) -> list[OcpMethod]:
    """Methods from names (a list, or one comma-separated string), duplicates dropped.

    Examples
    --------
    >>> [m.name for m in parse_methods("ms-rk4, col-legendre3,ms-rk4")]
    ['ms-rk4', 'col-legendre3']
    """
    from sysid.errors import InputError

    items = texts.split(",") if isinstance(texts, str) else [
        p for t in texts for p in str(t).split(",")]
    if len(items) > 1 and not all(t.strip() for t in items):
        raise InputError(f"methods {texts!r}: an empty name between commas; allowed: "
                         f"{ALLOWED_METHODS}")
    methods = [parse_method(t) for t in items if t.strip()]
    if not methods:
        raise InputError(f"no method given; allowed: {ALLOWED_METHODS}")
    return list({m.name: m for m in methods}.values())
