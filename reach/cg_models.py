"""Models across the CG axis of the envelope database: the five configurations as nodes, and
models between them with every parameter interpolated linearly in ``x_c`` (science §9)."""

from __future__ import annotations

import math
import warnings
from dataclasses import replace

import numpy as np

from sysid.errors import InputError
from sysid.models import CONFIG_NAMES, PitchModel, UntrimmedHoverWarning, load_model, load_tau_set

__all__ = ["node_models", "model_at", "blend_models", "bracket"]


def node_models() -> dict[float, PitchModel]:
    """The five configurations by CG position ``x_c`` [cm] (their files' ``x_c_cm``), with the
    default lags."""
    from importlib import resources

    from sysid.tau_sets import read_toml

    out = {}
    for n in CONFIG_NAMES:
        text = resources.files("sysid").joinpath(f"data/configs/{n}.toml").read_text()
        out[float(read_toml(text, n)["x_c_cm"])] = load_model(n, "default")
    return dict(sorted(out.items()))


def bracket(axis: np.ndarray, x: np.ndarray, name: str, unit: str
             ) -> tuple[np.ndarray, np.ndarray]:
    """Lower node index and weight of the upper node for each ``x``, or InputError outside."""
    x = np.asarray(x, float)
    lo, hi = float(axis[0]), float(axis[-1])
    if np.any(~np.isfinite(x)) or np.any((x < lo - 1e-12) | (x > hi + 1e-12)):
        bad = x[~((x >= lo - 1e-12) & (x <= hi + 1e-12))].ravel()[0]
        raise InputError(f"{name} = {bad:g}{unit} is outside the database's {name} axis "
                         f"[{lo:g}, {hi:g}]{unit} (no extrapolation)")
    if axis.size == 1:
        return np.zeros(x.shape, int), np.zeros(x.shape)
    i = np.clip(np.searchsorted(axis, x, side="right") - 1, 0, axis.size - 2)
    w = (x - axis[i]) / (axis[i + 1] - axis[i])
    return i, np.clip(w, 0.0, 1.0)


def model_at(x_c: float, s: float = 1.0) -> PitchModel:
    """The pitch model at CG position ``x_c`` [cm] with lags ``s`` x the default set's.

    Between two configurations every parameter is interpolated linearly in ``x_c``; the
    hover speeds then leave a small moment (the trim is not re-solved), so the untrimmed-hover
    warning is silenced here.

    Raises
    ------
    InputError
        ``x_c`` outside the configurations' range, or ``s`` not > 0.

    Examples
    --------
    >>> model_at(-0.2).M0 == load_model("neutral").M0
    True
    >>> round(model_at(0.25, 0.5).tau_s[0] / load_model("neutral").tau_s[0], 3)
    0.5
    """
    if not (math.isfinite(s) and s > 0):
        raise InputError(f"s = {s!r} is invalid: the lag scale must be a finite number > 0")
    nodes = node_models()
    xs = np.array(list(nodes))
    (i,), (w,) = bracket(xs, np.array([x_c]), "x_c", " cm")
    a, b = nodes[xs[i]], nodes[xs[min(i + 1, xs.size - 1)]]
    name = a.name if w == 0 else b.name if w == 1 else f"x_c={x_c:g}cm"
    return blend_models(a, b, float(w), s, name)


def blend_models(a: PitchModel, b: PitchModel, w: float, s: float, name: str
                 ) -> PitchModel:
    """``(1 - w) a + w b`` parameter by parameter (``I_yy``, ``M0``, ``M1``, ``M2``, hover
    speeds; ``a``'s rotor limits), with lags ``s`` x the default set's."""
    def mix(u, v):
        return (1 - w) * np.asarray(u, float) + w * np.asarray(v, float)

    tau = tuple(float(s * t) for t in load_tau_set("default"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UntrimmedHoverWarning)
        return replace(a, name=name, I_yy=float(mix(a.I_yy, b.I_yy)),
                       M0=float(mix(a.M0, b.M0)), M1=float(mix(a.M1, b.M1)),
                       M2=float(mix(a.M2, b.M2)), hover_eRPM=tuple(mix(a.hover_eRPM,
                                                                      b.hover_eRPM)),
                       tau_s=tau, actuator="custom", covariance=None)
