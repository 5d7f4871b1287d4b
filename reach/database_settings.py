"""The settings an envelope database is computed with (:class:`DatabaseConfig`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ocp.target import DEFAULT_WRAPS
from reach.plant import DEFAULT_SCHEME
from sysid import checks
from sysid.aliases import deprecated_class
from sysid.errors import InputError

__all__ = ["DatabaseConfig", "DbSettings"]


@dataclass(frozen=True)
class DatabaseConfig:
    """What a database is computed with (stored in the store's attributes).

    Attributes
    ----------
    T_forward, T_back : windows [s]
    n_traj, dt, seed, scheme : the FRS sampler (:func:`reach.frs.sample`; ``dt`` [s])
    K : directions of the support function
    theta_deg, q_deg_s : half-widths of the return-time grid [deg, deg/s]; nodes : per axis
    wraps : angle wraps of the exact law
    """

    T_forward: tuple[float, ...] = (0.02, 0.05, 0.08, 0.1, 0.14, 0.18, 0.22, 0.3)
    T_back: tuple[float, ...] = (0.1, 0.15, 0.2, 0.3)
    n_traj: int = 1000
    dt: float = 0.001
    seed: int = 0
    scheme: str = DEFAULT_SCHEME
    K: int = 180
    theta_deg: float = 90.0
    q_deg_s: float = 2000.0
    nodes: int = 121
    wraps: int = DEFAULT_WRAPS

    def __post_init__(self) -> None:
        for name in ("T_forward", "T_back"):
            v = tuple(checks.real(name, x) for x in getattr(self, name))
            if not v or not all(math.isfinite(x) and x > 0 for x in v) or \
                    any(b <= a for a, b in zip(v, v[1:])):
                raise InputError(f"{name} = {v!r} is invalid: need increasing windows > 0 s")
            object.__setattr__(self, name, v)
        checks.integer("K", self.K, lo=8)
        checks.require(self.K % 4 == 0, "K", self.K,
                       "must be divisible by 4 (the axis directions)")
        checks.integer("nodes", self.nodes, lo=11)
        checks.integer("n_traj", self.n_traj, lo=3)
        checks.integer("seed", self.seed, lo=0)
        checks.integer("wraps", self.wraps, lo=0)
        checks.real("dt", self.dt, lo=0.0, lo_open=True, unit="s")
        checks.real("theta_deg", self.theta_deg, lo=0.0, lo_open=True, unit="deg")
        checks.real("q_deg_s", self.q_deg_s, lo=0.0, lo_open=True, unit="deg/s")

    @property
    def grid(self) -> tuple[np.ndarray, np.ndarray]:
        """Return-time grid axes (theta [rad], q [rad/s])."""
        return (np.radians(np.linspace(-self.theta_deg, self.theta_deg, self.nodes)),
                np.radians(np.linspace(-self.q_deg_s, self.q_deg_s, self.nodes)))

    @classmethod
    def from_attrs(cls, attrs: dict) -> DatabaseConfig:
        """Inverse of :meth:`to_attrs`; InputError for unknown, missing or invalid fields
        (a store whose settings were edited)."""
        if not isinstance(attrs, dict):
            raise InputError(f"settings = {attrs!r} is invalid: expected a table")
        names = set(cls.__dataclass_fields__)
        unknown = sorted(set(attrs) - names)
        if unknown:
            raise InputError(f"settings: unknown field(s) {', '.join(unknown)}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in attrs.items()})

    def to_attrs(self) -> dict:
        """JSON-ready form for the store's attributes."""
        return {k: (list(v) if isinstance(v, tuple) else v)
                for k, v in self.__dict__.items()}


#: the old name of :class:`DatabaseConfig` (deprecated: a config, not a solver's settings)
DbSettings = deprecated_class(DatabaseConfig, "DbSettings")
