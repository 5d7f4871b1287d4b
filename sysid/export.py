"""Export of an identified moment model as a :class:`~sysid.models.PitchModel`: hover trim,
rotor limits, covariance and the model-file text with its provenance."""

from __future__ import annotations

import numpy as np

from sysid.errors import ModelError
from sysid.flight_log import FlightLog
from sysid.model_types import toml_array
from sysid.models import FRONT, PitchModel
from sysid.moment_fit import MomentFit
from sysid.preprocess import Prepared, concat

__all__ = ["hover_trim", "identified_model", "model_coefficients", "model_toml", "rotor_limits"]


def hover_trim(fit: MomentFit, prep: Prepared, limits: tuple[float, float]
               ) -> tuple[tuple[float, float, float, float], dict]:
    """Hover trim of the identified model: the ``Uq`` with ``M_y(Uq) = 0``.

    The collective level is the median of the mean rotor signal over the training segments; the
    front/aft split solves ``M0 + M1 Uq_plus + M2 Uq_minus = 0`` (``Uq = -M0/M1`` if ``M0 < 0``,
    else ``-M0/M2``), or for the rotor-thrust structure ``M_y(c + Uq/4, c - Uq/4) = 0`` by a
    bracketed root, so hover is an exact equilibrium of the exported model. The data's own
    median ``Uq`` is returned for comparison.

    Returns
    -------
    hover : 4-tuple
        Trim of motors 1-4 (front ``c + Uq/4``, aft ``c - Uq/4``).
    info : dict
        ``{"uq_trim", "uq_median_data", "collective"}``.
    """
    c = model_coefficients(fit)
    w_train, uq_train = concat(prep.train, prep.w, prep.uq)
    coll = float(np.median(w_train.mean(axis=1)))
    lo, hi = limits
    if fit.structure == "thrust":
        uq0 = _thrust_trim(c, coll, lo, hi)
    else:
        m0, m1, m2 = c["M0"], c["M1"], c["M2"]
        uq0 = -m0 / m1 if m0 < 0 else -m0 / m2
    hover = tuple(float(coll + uq0 / 4 if f else coll - uq0 / 4) for f in FRONT)
    if not all(lo <= h <= hi for h in hover):
        raise ModelError(f"hover trim {np.round(hover, 1).tolist()} (Uq = {uq0:.1f}) lies outside "
                         f"the rotor limits [{lo:g}, {hi:g}]: the fit does not give a usable "
                         "trimmed model")
    return hover, {"uq_trim": float(uq0), "uq_median_data": float(np.median(uq_train)),
                   "collective": coll}


def _thrust_trim(c: dict[str, float], coll: float, lo: float, hi: float) -> float:
    """The ``Uq`` with zero rotor-thrust moment at the collective ``coll``, front ``coll + Uq/4``
    and aft ``coll - Uq/4`` (the moment rises with ``Uq``: kF, kA > 0)."""
    from scipy.optimize import brentq

    def moment(uq: float) -> float:
        f, a = coll + uq / 4, coll - uq / 4
        return c["M0"] + 2 * c["kF"] * f * f - 2 * c["kA"] * a * a

    span = 4 * min(coll - lo, hi - coll)
    if not moment(-span) < 0 < moment(span):
        raise ModelError(f"the rotor-thrust fit has no trim within the rotor limits at the "
                         f"collective {coll:.1f}: not a usable trimmed model")
    return float(brentq(moment, -span, span, xtol=1e-9))


def model_coefficients(fit: MomentFit) -> dict[str, float]:
    """The model-file coefficients of a fit: ``M0, M1, M2`` (``M1 = M2 = M`` for a symmetric
    fit) or ``M0, kF, kA`` for the rotor-thrust structure."""
    c = fit.coefficients
    if fit.structure == "symmetric":
        return {"M0": c["M0"], "M1": c["M"], "M2": c["M"]}
    return c


def _model_covariance(fit: MomentFit, covariance: str) -> np.ndarray:
    """The 3x3 covariance of the model's coefficients (a symmetric fit's slope counts for
    both M1 and M2)."""
    c = fit.ols.cov_hac if covariance == "hac" and fit.ols.cov_hac is not None else fit.ols.cov
    if fit.structure != "symmetric":
        return c
    J = np.array([[1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
    return J @ c @ J.T


def rotor_limits(log: FlightLog) -> tuple[float, float]:
    """Rotor limits for the model: the blackbox ``motorOutput`` range for motor-command proxies,
    else the science §1.2 eRPM limits [200, 2100]."""
    mo = log.meta.get("motor_output")
    if log.input == "motor" and isinstance(mo, list) and len(mo) == 2:
        return float(mo[0]), float(mo[1])
    return 200.0, 2100.0


def identified_model(fit: MomentFit, prep: Prepared, log: FlightLog, name: str = "identified",
                     tau_s: tuple[float, ...] | None = None, covariance: str = "hac"
                     ) -> tuple[PitchModel, dict]:
    """The :class:`PitchModel` of a fit (with its covariance and hover trim, :func:`hover_trim`).

    Parameters
    ----------
    fit : MomentFit
        A fit of the linear, symmetric or rotor-thrust structure.
    prep : Prepared
        Its data; ``I_yy`` comes from ``prep.config`` (1 for per-unit inertia).
    log : FlightLog
    name : str
    tau_s : 4 floats or None
        Rotor lags [s] for the model file.
    covariance : {"hac", "ols"}
        Which parameter covariance goes into the model file: Newey-West (robust to the
        correlated residuals that filtering and differentiation produce) or the science §7 OLS
        formula ``eps^T eps / (N - k) (A^T A)^-1``.

    Raises
    ------
    ModelError
        The fitted coefficients do not make a valid model (e.g. ``M1`` or ``M2`` not > 0).
    """
    lo, hi = rotor_limits(log)
    c = model_coefficients(fit)
    for k in list(c)[1:]:
        if not c[k] > 0:
            raise ModelError(f"fitted {k} = {c[k]:.4g} is not > 0: the log does not identify a "
                             "usable pitching-moment model (no model file written)")
    hover, info = hover_trim(fit, prep, (lo, hi))
    cov = tuple(tuple(float(x) for x in row) for row in _model_covariance(fit, covariance))
    model = PitchModel(name=name, I_yy=prep.config.inertia, M0=c["M0"], M1=c.get("M1"),
                       M2=c.get("M2"), kF=c.get("kF"), kA=c.get("kA"),
                       structure="thrust" if fit.structure == "thrust" else "linear",
                       hover_eRPM=hover, tau_s=None if tau_s is None else tuple(tau_s),
                       rotor_min_eRPM=lo, rotor_max_eRPM=hi, covariance=cov,
                       actuator="custom" if tau_s is not None else "none")
    return model, info


def model_toml(model: PitchModel, provenance: dict, inertia_convention: str = "given") -> str:
    """Model-file text: ``#`` comment lines with the provenance, then :meth:`PitchModel.to_toml`.

    ``inertia_convention = "per-unit"`` adds that key to the file (``I_yy = 1`` by convention,
    moments per unit inertia), so that no reader mistakes the coefficients for N m.
    """
    head = ["# Identified by `sfe sysid fit` (science §7)."]
    head += [f"# {k}: {v}" for k, v in provenance.items()]
    text = model.to_toml()
    if inertia_convention == "per-unit":
        text = ('inertia_convention = "per-unit"   # I_yy = 1: the coefficients are M_y / '
                f'I_yy\n{text}')
    return "\n".join(head) + "\n" + text


def roll_table(model: PitchModel, provenance: dict | None = None) -> str:
    """The ``[roll]`` table of a roll model: ``I_xx``, ``L0``, ``L1``, ``L2``, its hover trim,
    lags and covariance (it loads back with ``load_model(path, axis="roll")``), with the
    provenance as ``#`` lines inside the table."""
    if model.axis != "roll" or model.structure != "linear":
        raise ModelError(f"{model.name}: a [roll] table holds a linear roll model (axis "
                         f"{model.axis!r}, structure {model.structure!r})")

    arr = toml_array

    lines = ["[roll]", "# Identified by `sfe sysid fit --axis roll` (science §7, §11)."]
    lines += [f"# {k}: {v}" for k, v in (provenance or {}).items()]
    lines += [f"I_xx = {model.I_yy!r}", f"L0 = {model.M0!r}", f"L1 = {model.M1!r}",
             f"L2 = {model.M2!r}", f"hover_eRPM = {arr(model.hover_eRPM)}"]
    if model.tau_s is not None:
        lines.append(f"tau_s = {arr(model.tau_s)}")
    if model.covariance is not None:
        lines += ["", "[roll.covariance]",
                  "matrix = [" + ", ".join(arr(r) for r in model.covariance) + "]"]
    return "\n".join(lines) + "\n"


def with_roll_table(text: str, model: PitchModel, provenance: dict | None = None) -> str:
    """A model file's text with its ``[roll]`` table (if any) replaced by ``model``'s.

    The roll table goes last; every other line of the file is kept as it is.
    """
    keep, inside = [], False
    for line in text.splitlines():
        if line.startswith("["):
            head = line.strip()
            inside = head == "[roll]" or head.startswith("[roll.")
        if not inside:
            keep.append(line)
    return "\n".join(keep).rstrip("\n") + "\n\n" + roll_table(model, provenance)

