"""Model types of the workbench (the loading of model files is :mod:`sysid.models`).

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

import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from sysid import checks
from sysid.axes import AXES, POSITIVE, SIGNS
from sysid.errors import ModelError, WorkbenchWarning
from sysid.moment import COEFFICIENT_NAMES, MOMENT_STRUCTURES, moment_of
from sysid.tau_sets import load_tau_set

CONFIG_NAMES: tuple[str, ...] = ("aft", "half-aft", "neutral", "half-forward", "forward")

#: sign of each motor in Uq (front +, aft -), motors 1-4
UQ_SIGNS = SIGNS["pitch"]
FRONT = POSITIVE["pitch"]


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


def finite_field(name: str, value: float) -> float:
    """``value`` as a finite float; ModelError naming the field ``name`` otherwise."""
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
        lo, hi = finite_field("u_lo", self.u_lo), finite_field("u_hi", self.u_hi)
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
        tau = finite_field("tau", self.tau)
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
    axis : {"pitch", "roll"}
        The axis the model describes (:mod:`sysid.axes`). A roll model (from a model file's
        ``[roll]`` table, :func:`sysid.models.load_model` with ``axis="roll"``) holds its
        inertia I_xx in ``I_yy`` (read it as :attr:`inertia`), its moment coefficients
        ``L0, L1, L2`` in ``M0, M1, M2``, and acts through ``Up = w3 + w4 - w1 - w2``.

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
    axis: str = "pitch"

    def __post_init__(self) -> None:
        _check(self.axis in AXES, "axis", self.axis, f"choose one of {', '.join(AXES)}")
        _check(self.structure in MOMENT_STRUCTURES, "structure", self.structure,
               f"choose one of {', '.join(MOMENT_STRUCTURES)}")
        own, other = ((("M1", "M2"), ("kF", "kA")) if self.structure == "linear"
                      else (("kF", "kA"), ("M1", "M2")))
        for k in other:
            _check(getattr(self, k) is None, k, getattr(self, k),
                   f"must be None for the {self.structure} structure")
        for k in ("I_yy", "M0", *own, "rotor_min_eRPM", "rotor_max_eRPM"):
            object.__setattr__(self, k, finite_field(k, getattr(self, k)))
        _check(self.I_yy > 0, "I_yy", self.I_yy, "must be > 0 kg m^2")
        lo_i, hi_i = PLAUSIBLE["I_yy"]
        _check(lo_i <= self.I_yy <= hi_i, "I_yy", self.I_yy,
               f"implausible: expected {lo_i:g} to {hi_i:g} kg m^2")
        _check(isinstance(self.hover_eRPM, (list, tuple, np.ndarray)), "hover_eRPM",
               self.hover_eRPM, "needs a sequence of 4 values")
        object.__setattr__(self, "hover_eRPM", tuple(
            finite_field(f"hover_eRPM[{i}]", w) for i, w in enumerate(self.hover_eRPM)))
        if self.tau_s is not None:
            _check(isinstance(self.tau_s, (list, tuple, np.ndarray)), "tau_s", self.tau_s,
                   "needs a sequence of 4 values (motors 1-4)")
            object.__setattr__(self, "tau_s", tuple(
                finite_field(f"tau_s[{i}]", t) for i, t in enumerate(self.tau_s)))
        if self.actuator is None:
            object.__setattr__(self, "actuator", "none" if self.tau_s is None else "custom")
        _check((self.actuator == "none") == (self.tau_s is None), "actuator", self.actuator,
               "must be 'none' exactly when tau_s is None")
        if self.covariance is not None:
            object.__setattr__(self, "covariance", check_covariance(self.covariance, "covariance"))
        for k in own:
            _check(getattr(self, k) > 0, k, getattr(self, k),
                   "must be > 0 (pitch up must raise the moment, pitch down lower it)")
        lo = finite_field("rotor_min_eRPM", self.rotor_min_eRPM)
        hi = finite_field("rotor_max_eRPM", self.rotor_max_eRPM)
        _check(0 <= lo < hi, "rotor_min_eRPM/rotor_max_eRPM", (lo, hi), "need 0 <= min < max")
        _check(len(self.hover_eRPM) == 4, "hover_eRPM", self.hover_eRPM, "needs 4 values")
        for i, w in enumerate(self.hover_eRPM):
            w = finite_field(f"hover_eRPM[{i}]", w)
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
    def inertia(self) -> float:
        """Inertia about the model's axis [kg m^2]: I_yy (pitch) or I_xx (roll)."""
        return self.I_yy

    @property
    def signs(self) -> np.ndarray:
        """Sign of each motor in the axis's differential (``Uq`` or ``Up``), shape (4,)."""
        return SIGNS[self.axis]

    @property
    def positive(self) -> np.ndarray:
        """The motors on the axis's positive side (front for pitch, left for roll), (4,)."""
        return POSITIVE[self.axis]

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
        return np.where(self.positive == front_hi, hi, lo).astype(float)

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
        return moment_of(w, self.coefficients, self.structure, self.axis)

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
        """The model in the model-file schema (loads back with :func:`sysid.models.load_model`)."""
        arr = toml_array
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
        if self.axis != "pitch":
            lines.insert(1, f'axis = "{self.axis}"')
        if self.covariance is not None:
            lines += ["", "[covariance]", "matrix = ["]
            lines += [f"    {arr(row)}," for row in self.covariance]
            lines.append("]")
        return "\n".join(lines) + "\n"


def toml_array(values) -> str:
    """A TOML array of floats, each written exactly (``repr``).

    >>> toml_array([1, 0.5])
    '[1.0, 0.5]'
    """
    return "[" + ", ".join(repr(float(x)) for x in values) + "]"


def check_covariance(cov, origin: str) -> tuple[tuple[float, ...], ...]:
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
