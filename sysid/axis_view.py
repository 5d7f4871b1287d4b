"""A log and a model seen along one axis, so that the pitch-axis code serves every axis.

Swapping motors 2 and 3 of the quad-X frame maps the roll differential onto the pitch one
(``w3 + w4 - w1 - w2`` becomes ``w2 + w4 - w1 - w3``) and keeps the collective and the yaw
differential (``w1 + w4 - w2 - w3``). So the identification, the manoeuvre detector and the
validation read a roll axis as a pitch axis of the *view*: the roll rate in the pitch rate's
slot, the roll stick in the pitch stick's, motors 2 and 3 swapped. A model fitted in the view
is carried back with :func:`axis_model`; a roll model goes into the view with
:func:`view_model`. The permutation is its own inverse.

The view of the pitch axis is the log or model itself.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from sysid.axes import check_axis
from sysid.errors import LogError
from sysid.flight_log import FlightLog
from sysid.model_types import PitchModel

__all__ = ["VIEW_ORDER", "axis_view", "axis_model", "view_model"]

#: motor order of an axis's view: the view's motor ``i`` is motor ``VIEW_ORDER[axis][i]``
VIEW_ORDER: dict[str, np.ndarray] = {"pitch": np.array([0, 1, 2, 3]),
                                     "roll": np.array([0, 2, 1, 3])}


def axis_view(log: FlightLog, axis: str) -> FlightLog:
    """``log`` with ``axis`` in the pitch slots (module docstring).

    For ``"roll"``: ``q`` is the roll rate, ``p`` the pitch rate, ``stick`` the roll stick,
    ``roll_stick`` the pitch stick, ``theta`` None (no roll attitude is read), and motors 2
    and 3 are swapped in ``w`` and ``cmd``; ``meta["axis"]`` says which axis the view is of.

    Raises
    ------
    LogError
        The log has no roll rate (``gyroADC[0]``, or a CSV ``p`` column).

    Examples
    --------
    >>> t = np.arange(20) * 0.002
    >>> w = np.tile([1.0, 2.0, 3.0, 4.0], (20, 1))
    >>> log = FlightLog(t=t, q=np.zeros(20), p=np.ones(20), w=w)
    >>> v = axis_view(log, "roll")
    >>> float(v.q[0]), v.w[0].tolist(), float(v.uq[0]) == float(w[0] @ [-1, -1, 1, 1])
    (1.0, [1.0, 3.0, 2.0, 4.0], True)
    """
    check_axis(axis)
    if axis == "pitch":
        return log
    if log.p is None:
        raise LogError(f"{log.source or 'log'}: the log has no roll rate (gyroADC[0], or a CSV "
                       "p column): it has no roll axis")
    order = VIEW_ORDER[axis]
    return replace(log, q=log.p, p=log.q, w=log.w[:, order],
                   cmd=None if log.cmd is None else log.cmd[:, order],
                   stick=log.roll_stick, roll_stick=log.stick, theta=None,
                   meta={**log.meta, "axis": axis})


def _reordered(model: PitchModel, axis: str, order: np.ndarray) -> PitchModel:
    tau = None if model.tau_s is None else tuple(float(model.tau_s[i]) for i in order)
    return replace(model, axis=axis, tau_s=tau,
                   hover_eRPM=tuple(float(model.hover_eRPM[i]) for i in order))


def axis_model(model: PitchModel, axis: str) -> PitchModel:
    """The model fitted in ``axis``'s view (a pitch-signed model) as a model of ``axis``.

    >>> from sysid.models import load_model
    >>> m = load_model("neutral")
    >>> r = axis_model(m, "roll")
    >>> r.axis, view_model(r) == m
    ('roll', True)
    """
    check_axis(axis)
    return model if axis == "pitch" else _reordered(model, axis, VIEW_ORDER[axis])


def view_model(model: PitchModel) -> PitchModel:
    """A model of any axis as the pitch-signed model of its view (inverse of
    :func:`axis_model`)."""
    if model.axis == "pitch":
        return model
    return _reordered(model, "pitch", VIEW_ORDER[model.axis])
