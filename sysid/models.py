"""Model types of the workbench (:mod:`sysid.model_types`, re-exported here) and the loading
of model files: the five thesis configurations and files in the same TOML schema.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

from sysid import checks
from sysid.axes import AXES
from sysid.errors import ModelError
from sysid.files import regular_input
from sysid.model_types import (
    CONFIG_NAMES,
    FRONT,
    PLAUSIBLE,
    TRIM_TOLERANCE,
    UQ_SIGNS,
    DoubleIntegrator,
    LumpedModel,
    PitchModel,
    UntrimmedHoverWarning,
    check_covariance,
    finite_field,
)
from sysid.moment import COEFFICIENT_NAMES, MOMENT_STRUCTURES
from sysid.tau_sets import ACTUATOR_SETS, LAG_CHOICES, load_tau_set, read_toml

__all__ = ["ACTUATOR_SETS", "CONFIG_NAMES", "FRONT", "LAG_CHOICES", "MODEL_KEYS", "PLAUSIBLE",
           "TRIM_TOLERANCE", "UQ_SIGNS", "DoubleIntegrator", "LumpedModel", "PitchModel",
           "UntrimmedHoverWarning", "as_lumped", "builtin_models", "load_model", "load_tau_set",
           "model_from_dict", "require_pitch_model", "roll_dict", "ROLL_KEYS"]


#: keys a model file may hold (``x_c_cm`` and ``[variance]`` are informational)
MODEL_KEYS = ("name", "I_yy", "M0", "M1", "M2", "hover_eRPM", "tau_s", "rotor_min_eRPM",
              "rotor_max_eRPM", "covariance", "variance", "x_c_cm", "inertia_convention",
              "structure", "kF", "kA", "axis", "roll")
#: keys of a model file's ``[roll]`` table: the roll inertia [kg m^2], the roll moment
#: ``L = L0 + L1 max(Up, 0) + L2 min(Up, 0)`` [N m, N m/eRPM], optional own hover trim
#: (else the file's), lags and covariance
ROLL_KEYS = ("I_xx", "L0", "L1", "L2", "hover_eRPM", "tau_s", "covariance")



#: values of a model file's ``inertia_convention``
INERTIA_CONVENTIONS = ("given", "per-unit")


def _file_fields(d: dict, origin: str) -> None:
    """Types of the informational fields of a model file (ModelError naming the field)."""
    def bad(rule: str, key: str) -> None:
        raise ModelError(f"{origin}: {key} = {d[key]!r} is invalid: {rule}")

    if "name" in d and not isinstance(d["name"], str):
        bad("must be a string", "name")
    if "x_c_cm" in d:
        try:
            checks.real("x_c_cm", d["x_c_cm"], error=ModelError)
        except ModelError:
            bad("must be a number [cm]", "x_c_cm")
    if "inertia_convention" in d and d["inertia_convention"] not in INERTIA_CONVENTIONS:
        bad(f"choose one of {', '.join(INERTIA_CONVENTIONS)}", "inertia_convention")
    if "variance" in d:
        var = d["variance"]
        if not isinstance(var, dict) or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in var.values()):
            bad("needs a table [variance] of numbers", "variance")


def model_from_dict(d: dict, origin: str = "model", axis: str = "pitch") -> PitchModel:
    """Build a :class:`PitchModel` from a parsed model file (see the shipped TOML files):
    its pitch axis, or with ``axis="roll"`` its ``[roll]`` table (:func:`roll_dict`).

    Unknown keys raise :class:`ModelError` naming the allowed ones (:data:`MODEL_KEYS`).
    """
    if axis == "roll":
        d = roll_dict(d, origin)
    elif "roll" in d:                       # a roll table is checked with its pitch model
        model_from_dict(d, origin, "roll")
    unknown = sorted(set(d) - set(MODEL_KEYS))
    if unknown:
        raise ModelError(f"{origin}: unknown key(s) {', '.join(map(repr, unknown))}; allowed: "
                         f"{', '.join(MODEL_KEYS)}")
    structure = d.get("structure", "linear")
    if structure not in MOMENT_STRUCTURES:
        raise ModelError(f"{origin}: structure = {structure!r} is invalid: choose one of "
                         f"{', '.join(MOMENT_STRUCTURES)}")
    coeffs = COEFFICIENT_NAMES[structure]
    required = ("I_yy", *coeffs, "hover_eRPM")
    for k in required:
        if k not in d:
            raise ModelError(f"{origin}: missing field {k!r} (required: {', '.join(required)})")
    hover = d["hover_eRPM"]
    if not isinstance(hover, list) or len(hover) != 4:
        raise ModelError(f"{origin}: hover_eRPM = {hover!r} is invalid: needs a list of 4 values")
    tau = d.get("tau_s")
    if tau is not None and (not isinstance(tau, list) or len(tau) != 4):
        raise ModelError(f"{origin}: tau_s = {tau!r} is invalid: needs a list of 4 values")
    _file_fields(d, origin)
    cov_table = d.get("covariance", {})
    if not isinstance(cov_table, dict) or set(cov_table) - {"matrix"}:
        raise ModelError(f"{origin}: covariance = {cov_table!r} is invalid: needs a table "
                         "[covariance] with only matrix = [[...], [...], [...]]")
    cov = cov_table.get("matrix")
    if cov is not None:
        cov = check_covariance(cov, origin)
    try:
        return PitchModel(
            name=str(d.get("name", origin)),
            I_yy=finite_field("I_yy", d["I_yy"]),
            M0=finite_field("M0", d["M0"]),
            M1=d.get("M1"), M2=d.get("M2"), kF=d.get("kF"), kA=d.get("kA"),
            structure=structure,
            hover_eRPM=tuple(finite_field(f"hover_eRPM[{i}]", w) for i, w in enumerate(hover)),
            tau_s=None if tau is None else tuple(finite_field(f"tau_s[{i}]", t)
                                                 for i, t in enumerate(tau)),
            rotor_min_eRPM=finite_field("rotor_min_eRPM", d.get("rotor_min_eRPM", 200.0)),
            rotor_max_eRPM=finite_field("rotor_max_eRPM", d.get("rotor_max_eRPM", 2100.0)),
            covariance=cov,
            actuator="file" if tau is not None else "none",
            axis=str(d.get("axis", "pitch")),
        )
    except ModelError as exc:
        raise ModelError(f"{origin}: {exc}") from None


def roll_dict(d: dict, origin: str = "model") -> dict:
    """The roll axis of a parsed model file as a model dict of its own: the ``[roll]`` table's
    inertia and coefficients, its lags (else the file's), the file's hover and rotor limits.

    Raises
    ------
    ModelError
        No ``[roll]`` table, or one with unknown or missing keys.
    """
    roll = d.get("roll")
    if roll is None:
        raise ModelError(f"{origin}: no [roll] table (I_xx, L0, L1, L2): the model has no roll "
                         "axis")
    if not isinstance(roll, dict):
        raise ModelError(f"{origin}: roll = {roll!r} is invalid: needs a table [roll]")
    unknown = sorted(set(roll) - set(ROLL_KEYS))
    if unknown:
        raise ModelError(f"{origin}: unknown key(s) {', '.join(map(repr, unknown))} in [roll]; "
                         f"allowed: {', '.join(ROLL_KEYS)}")
    missing = [k for k in ("I_xx", "L0", "L1", "L2") if k not in roll]
    if missing:
        raise ModelError(f"{origin}: [roll] is missing {', '.join(missing)} (required: I_xx, "
                         "L0, L1, L2)")
    out = {k: d[k] for k in ("hover_eRPM", "rotor_min_eRPM", "rotor_max_eRPM", "tau_s")
           if k in d}
    out.update(name=f"{d.get('name', origin)} (roll)", I_yy=roll["I_xx"], M0=roll["L0"],
               M1=roll["L1"], M2=roll["L2"], axis="roll")
    out.update({k: roll[k] for k in ("hover_eRPM", "tau_s", "covariance") if k in roll})
    return out


def load_model(spec: str | Path, actuator: str | None = None, axis: str = "pitch"
               ) -> PitchModel:
    """Load a thesis configuration by name or a model TOML file by path.

    Parameters
    ----------
    spec : str or Path
        One of :data:`CONFIG_NAMES`, or a path to a model file in the same schema.
    actuator : {"default", "updated", "none", "own"} or None
        Tau set to use. ``None`` (the default, as in the CLI) keeps the file's own ``tau_s``
        (provenance ``"file"``), or uses ``"default"`` when the file has none; ``"own"``
        keeps the file's own ``tau_s`` and refuses a file without one.
    axis : {"pitch", "roll"}
        The axis: ``"roll"`` is the file's ``[roll]`` table (:func:`roll_dict`), a model with
        the same interface whose :attr:`~PitchModel.inertia` is I_xx.

    Raises
    ------
    ModelError
        Unknown name, unreadable or invalid file (the message names the field and the rule);
        a roll axis asked of a file without a ``[roll]`` table or of a thesis configuration
        (the thesis identified the pitch axis only).

    Examples
    --------
    >>> m = load_model("neutral", "none")
    >>> round(m.u_hi, 1)
    408.4
    """
    spec_s = str(spec)
    if axis not in AXES:
        raise ModelError(f"axis = {axis!r} is invalid: choose one of {', '.join(AXES)}")
    if spec_s in CONFIG_NAMES:
        if axis != "pitch":
            raise ModelError(f"{spec_s}: the built-in thesis configurations have no {axis} data "
                             "(the thesis identified the pitch axis only): give a model file "
                             f"with a [{axis}] table")
        text = resources.files("sysid").joinpath(f"data/configs/{spec_s}.toml").read_text()
        model = model_from_dict(read_toml(text, spec_s), spec_s)
    else:
        path = Path(spec_s)
        if not path.suffix == ".toml" and not path.exists():
            raise ModelError(f"unknown model {spec_s!r}: use one of {', '.join(CONFIG_NAMES)} "
                             "or a path to a model .toml file")
        try:
            regular_input(path, "model file")
        except ValueError as exc:
            raise ModelError(str(exc)) from None
        try:
            text = path.read_text()
        except OSError as exc:
            raise ModelError(f"cannot read model file {spec_s}: {exc.strerror}") from None
        except UnicodeDecodeError:
            raise ModelError(f"model file {spec_s} is not UTF-8 text (a binary file?)") from None
        model = model_from_dict(read_toml(text, spec_s), spec_s, axis)
    if actuator == "own":
        if model.tau_s is None:
            raise ModelError(f"{spec_s}: the model has no tau_s of its own (actuator 'own')")
        return model
    if actuator is None:
        return model if model.tau_s is not None else model.with_actuator("default")
    return model.with_actuator(actuator)


def builtin_models(actuator: str = "default") -> list[PitchModel]:
    """The five thesis configurations, aft to forward, with the tau set ``actuator``."""
    return [load_model(n, actuator) for n in CONFIG_NAMES]


def require_pitch_model(model, where: str) -> PitchModel:
    """``model`` if it is a :class:`PitchModel`; else TypeError naming ``where`` (a function
    that needs the per-motor model) and what to use instead."""
    if not isinstance(model, PitchModel):
        hint = {"DoubleIntegrator": "; for a double integrator use "
                                    "reach.simulate_double_integrator",
                "LumpedModel": "; for the lumped model use ocp.model_flow"}
        raise TypeError(f"{where} expects a PitchModel (per-motor rotors), got "
                        f"{type(model).__name__}{hint.get(type(model).__name__, '')}")
    return model


def as_lumped(model: PitchModel | LumpedModel | DoubleIntegrator) -> LumpedModel | DoubleIntegrator:
    """The model as the solvers of science §1.3 take it, converting a :class:`PitchModel`.

    A pitch model becomes its lumped model with its mean lag (:meth:`PitchModel.lumped`), or
    the asymmetric double integrator without a lag; a lumped model or double integrator is
    returned as it is.

    Raises
    ------
    TypeError
        For anything else, naming the accepted types.
    """
    if isinstance(model, PitchModel):
        return model.lumped()
    if isinstance(model, (LumpedModel, DoubleIntegrator)):
        return model
    raise TypeError(f"expected a PitchModel, LumpedModel or DoubleIntegrator, got "
                    f"{type(model).__name__}")
