"""Model types of the workbench and the loading of model files.

Three immutable systems (science §1):

* :class:`DoubleIntegrator` -- ``x1' = x2, x2' = u``, ``u in [u_lo, u_hi]``.
* :class:`PitchModel` -- the quadcopter pitch axis with four rotors, each an optional
  first-order lag, rotor limits and hover trim.
* :class:`LumpedModel` -- one lag on the angular acceleration (science §1.3), derived from a
  :class:`PitchModel` by :meth:`PitchModel.lumped`, never typed in by hand.

Motors are numbered as Betaflight quad-X: 1 rear-right, 2 front-right, 3 rear-left,
4 front-left, so ``Uq = w2 + w4 - w1 - w3`` (front minus aft).
Rotor speeds are in eRPM as logged; everything else is SI.
"""

from __future__ import annotations

import sys
import warnings
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path

import numpy as np

from sysid import checks
from sysid.errors import ModelError, WorkbenchWarning
from sysid.files import regular_input
from sysid.moment import COEFFICIENT_NAMES, MOMENT_STRUCTURES, moment_of

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

CONFIG_NAMES: tuple[str, ...] = ("aft", "half-aft", "neutral", "half-forward", "forward")
ACTUATOR_SETS: tuple[str, ...] = ("default", "updated", "none")
#: rotor-lag choices of identification: identify it from the gyro, or one of the tau sets
LAG_CHOICES: tuple[str, ...] = ("identify", *ACTUATOR_SETS)

#: sign of each motor in Uq (front +, aft -), motors 1-4
UQ_SIGNS = np.array([-1.0, 1.0, -1.0, 1.0])
FRONT = np.array([False, True, False, True])


#: plausible ranges of model parameters (SI); values outside are refused as typos or unit errors
PLAUSIBLE = {
    "I_yy": (1e-7, 100.0),            # kg m^2 (1 = per-unit-inertia convention)
    "tau_s": (1e-4, 10.0),            # s
    "rotor_max_eRPM": (1.0, 1e6),     # eRPM
    "accel": (1e-2, 1e6),             # |bang angular acceleration| [rad/s^2]
}
#: an untrimmed hover: |M_y(hover)| above this fraction of the smaller bang moment warns
TRIM_TOLERANCE = 0.01


class UntrimmedHoverWarning(WorkbenchWarning):
    """The hover speeds of a model leave a pitching moment: hover is not an equilibrium."""


def _check(cond: bool, name: str, value: object, rule: str) -> None:
    checks.require(cond, name, value, rule, ModelError)


def _finite(name: str, value: float) -> float:
    return checks.real(name, value, error=ModelError)


@dataclass(frozen=True)
class DoubleIntegrator:
    """``x1' = x2, x2' = u`` with ``u in [u_lo, u_hi]``, ``u_lo < 0 < u_hi``.

    Parameters
    ----------
    u_lo, u_hi : float
        Input bounds (units of x2 per second; rad/s^2 for the no-lag quadcopter).
    """

    u_lo: float = -1.0
    u_hi: float = 1.0

    def __post_init__(self) -> None:
        lo, hi = _finite("u_lo", self.u_lo), _finite("u_hi", self.u_hi)
        _check(lo < 0.0, "u_lo", lo, "must be < 0 (the origin must be an equilibrium)")
        _check(hi > 0.0, "u_hi", hi, "must be > 0 (the origin must be an equilibrium)")


@dataclass(frozen=True)
class LumpedModel:
    """Lumped lag model ``theta' = q, q' = a, a' = (u - a) / tau``, ``u in [u_lo, u_hi]``.

    Parameters
    ----------
    u_lo, u_hi : float
        Bounds of the commanded angular acceleration [rad/s^2].
    tau : float
        Lag time constant [s], > 0.
    name : str
        Name of the pitch model it was derived from.
    """

    u_lo: float
    u_hi: float
    tau: float
    name: str = ""

    def __post_init__(self) -> None:
        DoubleIntegrator(self.u_lo, self.u_hi)
        tau = _finite("tau", self.tau)
        _check(tau > 0.0, "tau", tau, "must be > 0 s (use the no-lag double integrator instead)")
        # the ranges of a PitchModel (a lag in ms is a unit error); no lower bound on tau:
        # tau -> 0 is the no-lag limit that the convergence checks approach
        t_hi = PLAUSIBLE["tau_s"][1]
        _check(tau <= t_hi, "tau", tau, f"implausible: expected at most {t_hi:g} s (a lag in "
               "ms?)")
        a_lo, a_hi = PLAUSIBLE["accel"]
        for k in ("u_lo", "u_hi"):
            v = abs(float(getattr(self, k)))
            _check(a_lo <= v <= a_hi, k, getattr(self, k),
                   f"implausible bang angular acceleration: expected |{k}| in {a_lo:g} to "
                   f"{a_hi:g} rad/s^2")


@dataclass(frozen=True)
class PitchModel:
    """Quadcopter pitch axis (science §1.2).

    Parameters
    ----------
    name : str
    I_yy : float
        Pitch inertia [kg m^2], > 0.
    M0, M1, M2 : float
        Moment model ``M_y = M0 + M1 * max(Uq, 0) + M2 * min(Uq, 0)`` [N m, N m/eRPM]; M1 and
        M2 are None for the rotor-thrust structure.
    hover_eRPM : tuple of 4 floats
        Hover trim speeds of motors 1-4 [eRPM].
    tau_s : tuple of 4 floats or None
        Rotor lag time constants of motors 1-4 [s]; ``None`` means no actuator dynamics.
    rotor_min_eRPM, rotor_max_eRPM : float
        Rotor speed and command limits [eRPM].
    covariance : 3x3 tuple or None
        Parameter covariance of (M0, M1, M2) [N^2 m^2, ...], if known; symmetric positive
        semidefinite.
    actuator : str or None
        Provenance of ``tau_s``: ``"default"`` or ``"updated"`` (the thesis sets), ``"file"``
        (a model file's own), ``"none"`` (no lag) or ``"custom"`` (given in code). ``None``
        (the default) derives it: ``"none"`` without ``tau_s``, else ``"custom"``.
    structure : {"linear", "thrust"}
        Moment structure (:mod:`sysid.moment`); ``"thrust"`` is ``M0 + kF (w2^2 + w4^2) -
        kA (w1^2 + w3^2)`` and its covariance is that of ``(M0, kF, kA)``.
    kF, kA : float or None
        Coefficients of the rotor-thrust structure [N m/eRPM^2] (None for the linear one).

    Sequences are stored as tuples (the model is hashable). A hover whose moment exceeds
    :data:`TRIM_TOLERANCE` of the smaller bang moment warns with :class:`UntrimmedHoverWarning`.
    Values outside :data:`PLAUSIBLE` raise :class:`ModelError`.

    Examples
    --------
    >>> m = PitchModel("demo", I_yy=0.001, M0=0.0, M1=1e-4, M2=1e-4,
    ...                hover_eRPM=[1000, 1000, 1000, 1000], tau_s=[0.03] * 4)
    >>> m.actuator, m.hover_eRPM
    ('custom', (1000.0, 1000.0, 1000.0, 1000.0))
    """

    name: str
    I_yy: float
    M0: float
    M1: float | None
    M2: float | None
    hover_eRPM: tuple[float, float, float, float]
    tau_s: tuple[float, float, float, float] | None = None
    rotor_min_eRPM: float = 200.0
    rotor_max_eRPM: float = 2100.0
    covariance: tuple[tuple[float, ...], ...] | None = field(default=None, compare=False)
    actuator: str | None = None
    structure: str = "linear"
    kF: float | None = None
    kA: float | None = None

    def __post_init__(self) -> None:
        _check(self.structure in MOMENT_STRUCTURES, "structure", self.structure,
               f"choose one of {', '.join(MOMENT_STRUCTURES)}")
        own, other = ((("M1", "M2"), ("kF", "kA")) if self.structure == "linear"
                      else (("kF", "kA"), ("M1", "M2")))
        for k in other:
            _check(getattr(self, k) is None, k, getattr(self, k),
                   f"must be None for the {self.structure} structure")
        for k in ("I_yy", "M0", *own, "rotor_min_eRPM", "rotor_max_eRPM"):
            object.__setattr__(self, k, _finite(k, getattr(self, k)))
        _check(self.I_yy > 0, "I_yy", self.I_yy, "must be > 0 kg m^2")
        lo_i, hi_i = PLAUSIBLE["I_yy"]
        _check(lo_i <= self.I_yy <= hi_i, "I_yy", self.I_yy,
               f"implausible: expected {lo_i:g} to {hi_i:g} kg m^2")
        _check(isinstance(self.hover_eRPM, (list, tuple, np.ndarray)), "hover_eRPM",
               self.hover_eRPM, "needs a sequence of 4 values")
        object.__setattr__(self, "hover_eRPM", tuple(
            _finite(f"hover_eRPM[{i}]", w) for i, w in enumerate(self.hover_eRPM)))
        if self.tau_s is not None:
            _check(isinstance(self.tau_s, (list, tuple, np.ndarray)), "tau_s", self.tau_s,
                   "needs a sequence of 4 values (motors 1-4)")
            object.__setattr__(self, "tau_s", tuple(
                _finite(f"tau_s[{i}]", t) for i, t in enumerate(self.tau_s)))
        if self.actuator is None:
            object.__setattr__(self, "actuator", "none" if self.tau_s is None else "custom")
        _check((self.actuator == "none") == (self.tau_s is None), "actuator", self.actuator,
               "must be 'none' exactly when tau_s is None")
        if self.covariance is not None:
            object.__setattr__(self, "covariance", _covariance(self.covariance, "covariance"))
        for k in own:
            _check(getattr(self, k) > 0, k, getattr(self, k),
                   "must be > 0 (pitch up must raise the moment, pitch down lower it)")
        lo = _finite("rotor_min_eRPM", self.rotor_min_eRPM)
        hi = _finite("rotor_max_eRPM", self.rotor_max_eRPM)
        _check(0 <= lo < hi, "rotor_min_eRPM/rotor_max_eRPM", (lo, hi), "need 0 <= min < max")
        _check(len(self.hover_eRPM) == 4, "hover_eRPM", self.hover_eRPM, "needs 4 values")
        for i, w in enumerate(self.hover_eRPM):
            w = _finite(f"hover_eRPM[{i}]", w)
            _check(lo <= w <= hi, f"hover_eRPM[{i}]", w, f"must lie in [{lo}, {hi}] eRPM")
        _check(hi <= PLAUSIBLE["rotor_max_eRPM"][1], "rotor_max_eRPM", hi,
               f"implausible: expected at most {PLAUSIBLE['rotor_max_eRPM'][1]:g} eRPM")
        if self.tau_s is not None:
            _check(len(self.tau_s) == 4, "tau_s", self.tau_s, "needs 4 values (motors 1-4)")
            t_lo, t_hi = PLAUSIBLE["tau_s"]
            for i, t in enumerate(self.tau_s):
                _check(t > 0, f"tau_s[{i}]", t, "must be > 0 s")
                _check(t_lo <= t <= t_hi, f"tau_s[{i}]", t,
                       f"implausible: expected {t_lo:g} to {t_hi:g} s")
        _check(self.u_lo < 0 < self.u_hi, "M0", self.M0,
               f"too large for the moment model: bang accelerations [{self.u_lo:.3g}, "
               f"{self.u_hi:.3g}] rad/s^2 must bracket 0")
        a_lo, a_hi = PLAUSIBLE["accel"]
        for k in ("u_lo", "u_hi"):
            v = abs(getattr(self, k))
            _check(a_lo <= v <= a_hi, k, getattr(self, k),
                   f"implausible bang angular acceleration: expected |{k}| in {a_lo:g} to "
                   f"{a_hi:g} rad/s^2 (check the units of I_yy, M0, M1, M2)")
        bang = self.I_yy * min(self.u_hi, -self.u_lo)
        if abs(self.hover_moment) > TRIM_TOLERANCE * bang:
            warnings.warn(f"model {self.name!r}: hover_eRPM leaves M_y = {self.hover_moment:.3g} "
                          f"N m, above {TRIM_TOLERANCE:g} of the bang moment {bang:.3g} N m: "
                          "hover is not an equilibrium", UntrimmedHoverWarning, stacklevel=3)

    # --- derived quantities -----------------------------------------------------------
    @property
    def has_lag(self) -> bool:
        return self.tau_s is not None

    @property
    def uq_max(self) -> float:
        """Largest |Uq| [eRPM]: front rotors at max, aft at min (``2 (max - min)``)."""
        return 2.0 * (self.rotor_max_eRPM - self.rotor_min_eRPM)

    @property
    def hover(self) -> np.ndarray:
        """Hover trim speeds, shape (4,) [eRPM]."""
        return np.asarray(self.hover_eRPM, dtype=float)

    def bang_commands(self, sign: float) -> np.ndarray:
        """Rotor commands of a bang input, shape (4,) [eRPM].

        ``sign = +1`` (pitch up) sets the front rotors to the maximum and the aft rotors to the
        minimum; ``-1`` the reverse; ``0`` commands hover trim.
        """
        if sign == 0:
            return self.hover
        front_hi = sign > 0
        hi, lo = self.rotor_max_eRPM, self.rotor_min_eRPM
        return np.where(FRONT == front_hi, hi, lo).astype(float)

    @property
    def coefficients(self) -> np.ndarray:
        """The structure's coefficients, shape (3,): ``(M0, M1, M2)`` or ``(M0, kF, kA)``."""
        names = COEFFICIENT_NAMES[self.structure]
        return np.array([getattr(self, k) for k in names], dtype=float)

    def with_coefficients(self, coefficients, **changes) -> PitchModel:
        """A copy with the structure's coefficients (3,) replaced (and any other ``changes``)."""
        names = COEFFICIENT_NAMES[self.structure]
        return replace(self, **{k: float(v) for k, v in zip(names, coefficients, strict=True)},
                       **changes)

    def moment(self, w: np.ndarray) -> np.ndarray:
        """Pitching moment ``M_y`` [N m] of rotor speeds ``w`` [eRPM], shape (..., 4) -> (...)."""
        return moment_of(w, self.coefficients, self.structure)

    def moment_of_uq(self, uq: np.ndarray) -> np.ndarray:
        """``M0 + M1 max(Uq, 0) + M2 min(Uq, 0)`` [N m] for ``Uq`` [eRPM] (linear structure)."""
        if self.structure != "linear":
            raise ModelError(f"model {self.name!r} has the {self.structure} structure: its "
                             "moment depends on each rotor, not on Uq alone")
        uq = np.asarray(uq, dtype=float)
        return self.M0 + self.M1 * np.maximum(uq, 0.0) + self.M2 * np.minimum(uq, 0.0)

    @property
    def hover_moment(self) -> float:
        """Moment at hover trim [N m]; close to zero for a trimmed model."""
        return float(self.moment(self.hover))

    @property
    def u_hi(self) -> float:
        """Pitch-up angular acceleration [rad/s^2] (science §1.3)."""
        return float(self.moment(self.bang_commands(1.0))) / self.I_yy

    @property
    def u_lo(self) -> float:
        """Pitch-down angular acceleration [rad/s^2] (science §1.3), < 0."""
        return float(self.moment(self.bang_commands(-1.0))) / self.I_yy

    @property
    def tau_mean(self) -> float | None:
        return None if self.tau_s is None else float(np.mean(self.tau_s))

    def lumped(self) -> LumpedModel | DoubleIntegrator:
        """The lumped model of science §1.3 (a :class:`DoubleIntegrator` without actuator lag)."""
        if self.tau_s is None:
            return DoubleIntegrator(self.u_lo, self.u_hi)
        return LumpedModel(self.u_lo, self.u_hi, self.tau_mean, name=self.name)

    def with_actuator(self, actuator: str) -> PitchModel:
        """A copy with the tau set ``"default"``, ``"updated"`` or ``"none"``."""
        return replace(self, tau_s=load_tau_set(actuator), actuator=actuator)

    def to_toml(self) -> str:
        """The model in the model-file schema (loads back with :func:`load_model`)."""
        def arr(v):
            return "[" + ", ".join(repr(float(x)) for x in v) + "]"
        lines = [
            f'name = "{self.name}"',
            f"I_yy = {self.I_yy!r}",
            f"M0 = {self.M0!r}",
            *(f"{k} = {getattr(self, k)!r}" for k in COEFFICIENT_NAMES[self.structure][1:]),
            f"hover_eRPM = {arr(self.hover_eRPM)}",
            f"rotor_min_eRPM = {self.rotor_min_eRPM!r}",
            f"rotor_max_eRPM = {self.rotor_max_eRPM!r}",
        ]
        if self.tau_s is not None:
            lines.append(f"tau_s = {arr(self.tau_s)}")
        if self.structure != "linear":
            lines.insert(1, f'structure = "{self.structure}"')
        if self.covariance is not None:
            lines += ["", "[covariance]", "matrix = ["]
            lines += [f"    {arr(row)}," for row in self.covariance]
            lines.append("]")
        return "\n".join(lines) + "\n"


# --- loading --------------------------------------------------------------------------
def _read_toml(text: str, origin: str) -> dict:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ModelError(f"{origin}: not valid TOML ({exc})") from None
    except RecursionError:
        raise ModelError(f"{origin}: not a model file (nested too deeply)") from None


def load_tau_set(actuator: str) -> tuple[float, float, float, float] | None:
    """Time constants [s] of motors 1-4 for ``"default"`` or ``"updated"``; None for ``"none"``."""
    if actuator == "none":
        return None
    if actuator not in ACTUATOR_SETS:
        raise ModelError(f"actuator = {actuator!r} is invalid: choose one of "
                         f"{', '.join(ACTUATOR_SETS)}")
    text = resources.files("sysid").joinpath(f"data/actuators/{actuator}.toml").read_text()
    return tuple(float(t) for t in _read_toml(text, actuator)["tau_s"])


#: keys a model file may hold (``x_c_cm`` and ``[variance]`` are informational)
MODEL_KEYS = ("name", "I_yy", "M0", "M1", "M2", "hover_eRPM", "tau_s", "rotor_min_eRPM",
              "rotor_max_eRPM", "covariance", "variance", "x_c_cm", "inertia_convention",
              "structure", "kF", "kA")


def _covariance(cov, origin: str) -> tuple[tuple[float, ...], ...]:
    """A 3x3 symmetric positive semidefinite covariance as nested tuples, else ModelError."""
    try:
        c = np.asarray(cov)
    except (TypeError, ValueError):
        c = np.asarray(None)
    if c.dtype.kind not in "iuf":                        # strings, booleans, ragged rows
        raise ModelError(f"{origin}: covariance matrix is invalid: needs a 3x3 matrix of "
                         "numbers")
    c = c.astype(float)
    if c.shape != (3, 3) or not np.all(np.isfinite(c)):
        raise ModelError(f"{origin}: covariance matrix is invalid: needs a finite 3x3 matrix "
                         f"(order M0, M1, M2), got shape {c.shape}")
    scale = np.max(np.abs(c)) or 1.0
    if not np.allclose(c, c.T, rtol=1e-9, atol=1e-12 * scale):
        raise ModelError(f"{origin}: covariance matrix is invalid: not symmetric")
    if np.linalg.eigvalsh(0.5 * (c / scale + c.T / scale)).min() < -1e-9:
        raise ModelError(f"{origin}: covariance matrix is invalid: not positive semidefinite")
    return tuple(tuple(float(x) for x in row) for row in c)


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


def model_from_dict(d: dict, origin: str = "model") -> PitchModel:
    """Build a :class:`PitchModel` from a parsed model file (see the shipped TOML files).

    Unknown keys raise :class:`ModelError` naming the allowed ones (:data:`MODEL_KEYS`).
    """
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
        cov = _covariance(cov, origin)
    try:
        return PitchModel(
            name=str(d.get("name", origin)),
            I_yy=_finite("I_yy", d["I_yy"]),
            M0=_finite("M0", d["M0"]),
            M1=d.get("M1"), M2=d.get("M2"), kF=d.get("kF"), kA=d.get("kA"),
            structure=structure,
            hover_eRPM=tuple(_finite(f"hover_eRPM[{i}]", w) for i, w in enumerate(hover)),
            tau_s=None if tau is None else tuple(_finite(f"tau_s[{i}]", t)
                                                 for i, t in enumerate(tau)),
            rotor_min_eRPM=_finite("rotor_min_eRPM", d.get("rotor_min_eRPM", 200.0)),
            rotor_max_eRPM=_finite("rotor_max_eRPM", d.get("rotor_max_eRPM", 2100.0)),
            covariance=cov,
            actuator="file" if tau is not None else "none",
        )
    except ModelError as exc:
        raise ModelError(f"{origin}: {exc}") from None


def load_model(spec: str | Path, actuator: str | None = None) -> PitchModel:
    """Load a thesis configuration by name or a model TOML file by path.

    Parameters
    ----------
    spec : str or Path
        One of :data:`CONFIG_NAMES`, or a path to a model file in the same schema.
    actuator : {"default", "updated", "none", "own"} or None
        Tau set to use. ``None`` (the default, as in the CLI) keeps the file's own ``tau_s``
        (provenance ``"file"``), or uses ``"default"`` when the file has none; ``"own"``
        keeps the file's own ``tau_s`` and refuses a file without one.

    Raises
    ------
    ModelError
        Unknown name, unreadable or invalid file (the message names the field and the rule).

    Examples
    --------
    >>> m = load_model("neutral", "none")
    >>> round(m.u_hi, 1)
    408.4
    """
    spec_s = str(spec)
    if spec_s in CONFIG_NAMES:
        text = resources.files("sysid").joinpath(f"data/configs/{spec_s}.toml").read_text()
        model = model_from_dict(_read_toml(text, spec_s), spec_s)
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
        model = model_from_dict(_read_toml(text, spec_s), spec_s)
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
