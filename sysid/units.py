"""Units at the edge of the API: the workbench computes in SI (rad, rad/s, rad/s^2, s).

:func:`state_from_deg` builds SI states from the degrees people think in, and
:func:`warn_if_not_si` warns when an input looks like degrees passed where radians are expected.
"""

from __future__ import annotations

import warnings

import numpy as np

from sysid.errors import WorkbenchWarning

__all__ = ["ImplausibleInputWarning", "PLAUSIBLE_STATE", "state_from_deg", "warn_if_not_si"]

#: largest plausible magnitudes of a pitch state in SI; beyond them an input is likely in degrees
PLAUSIBLE_STATE = {"theta": 8 * np.pi, "q": 200.0, "a": 1e5}  # rad, rad/s, rad/s^2


class ImplausibleInputWarning(WorkbenchWarning):
    """An input is implausible in SI units (for example degrees given as radians)."""


def state_from_deg(theta_deg, q_deg_s, a_rad_s2=0.0) -> np.ndarray:
    """SI states ``(theta [rad], q [rad/s], a [rad/s^2])`` from degrees, shape (n, 3).

    Arguments broadcast against each other; scalars give one row.

    Examples
    --------
    >>> state_from_deg(30.0, 500.0).round(4)
    array([[0.5236, 8.7266, 0.    ]])
    """
    th, q, a = np.broadcast_arrays(np.radians(np.asarray(theta_deg, float)),
                                   np.radians(np.asarray(q_deg_s, float)),
                                   np.asarray(a_rad_s2, float))
    return np.column_stack([th.ravel(), q.ravel(), a.ravel()])


def warn_if_not_si(where: str, theta=None, q=None, a=None) -> None:
    """Warn (:class:`ImplausibleInputWarning`) if a state is implausibly large in SI.

    Parameters
    ----------
    where : str
        The function the inputs were given to, for the message.
    theta, q, a : array_like or None
        Pitch angle [rad], rate [rad/s], angular acceleration [rad/s^2]; None skips one.
    """
    for name, v in (("theta", theta), ("q", q), ("a", a)):
        if v is None:
            continue
        big = np.nanmax(np.abs(np.asarray(v, float)), initial=0.0)
        if big > PLAUSIBLE_STATE[name]:
            unit = {"theta": "rad", "q": "rad/s", "a": "rad/s^2"}[name]
            warnings.warn(f"{where}: |{name}| up to {big:.4g} {unit} is implausible in SI "
                          f"(limit {PLAUSIBLE_STATE[name]:.4g} {unit}); the API takes radians "
                          "(see sysid.units.state_from_deg)", ImplausibleInputWarning,
                          stacklevel=3)
