"""Moment structures of the pitch model: ``M_y = c . basis(w)``, linear in its coefficients.

``"linear"`` (science §1.2, the thesis)
    ``M_y = M0 + M1 max(Uq, 0) + M2 min(Uq, 0)``, ``Uq = w2 + w4 - w1 - w3``; coefficients
    ``(M0, M1, M2)`` [N m, N m per rotor unit].
``"thrust"`` (science §10: thrust grows with the square of the rotor speed)
    ``M_y = M0 + kF (w2^2 + w4^2) - kA (w1^2 + w3^2)``; coefficients ``(M0, kF, kA)`` [N m,
    N m per rotor unit^2], the front and aft arms times the thrust coefficient. The
    effectiveness of a differential grows with the collective: with ``kF = kA = k`` and the
    front at ``C + d``, the aft at ``C - d``, ``M_y = M0 + 2 k C Uq``.

Both are linear in the coefficients, so everything that draws or interpolates coefficients
(parameter uncertainty, the probabilistic sets) works for both through :func:`moment_basis`.
"""

from __future__ import annotations

import numpy as np

from sysid.axes import POSITIVE, SIGNS

__all__ = ["COEFFICIENT_NAMES", "MOMENT_STRUCTURES", "moment_basis", "moment_of"]

#: the moment structures a model may have
MOMENT_STRUCTURES: tuple[str, ...] = ("linear", "thrust")
#: coefficient names of each structure, in the order of :func:`moment_basis`
COEFFICIENT_NAMES: dict[str, tuple[str, str, str]] = {"linear": ("M0", "M1", "M2"),
                                                      "thrust": ("M0", "kF", "kA")}


def _terms(w: np.ndarray, structure: str, axis: str) -> tuple[np.ndarray, np.ndarray]:
    """The basis' two non-constant terms ``f1(w), f2(w)``, each of shape (...)."""
    w = np.asarray(w, float)
    if structure == "linear":
        uq = w @ SIGNS[axis]
        return np.maximum(uq, 0.0), np.minimum(uq, 0.0)
    if structure == "thrust":
        sq = w * w
        (p1, p2), (n1, n2) = np.flatnonzero(POSITIVE[axis]), np.flatnonzero(~POSITIVE[axis])
        return sq[..., p1] + sq[..., p2], -(sq[..., n1] + sq[..., n2])
    raise ValueError(f"structure = {structure!r} is invalid: choose one of "
                     f"{', '.join(MOMENT_STRUCTURES)}")


def moment_basis(w: np.ndarray, structure: str = "linear", axis: str = "pitch") -> np.ndarray:
    """The basis ``[1, f1(w), f2(w)]`` of a structure, shape (..., 3), for rotor signals
    ``w`` (..., 4), motors 1-4; the moment is ``basis @ coefficients``. On the roll axis the
    differential is ``Up`` and the positive side the left rotors (:mod:`sysid.axes`).

    Examples
    --------
    >>> moment_basis(np.array([1.0, 2.0, 3.0, 4.0])).tolist()
    [1.0, 2.0, 0.0]
    >>> moment_basis(np.array([[1.0, 2.0, 3.0, 4.0]]), "thrust").tolist()
    [[1.0, 20.0, -10.0]]
    """
    f1, f2 = _terms(w, structure, axis)
    return np.stack([np.ones(np.shape(f1)), f1, f2], axis=-1)


def moment_of(w: np.ndarray, coefficients: np.ndarray, structure: str = "linear",
              axis: str = "pitch") -> np.ndarray:
    """The moment [N m] of rotor signals ``w`` (..., 4) with ``coefficients`` (3,) or
    (..., 3), term by term (``M0 + M1 max(Uq, 0) + M2 min(Uq, 0)`` in this order, so that a
    model and per-trajectory copies of its coefficients round alike).

    >>> float(moment_of(np.array([1.0, 2.0, 3.0, 4.0]), np.array([0.5, 2.0, 3.0])))
    4.5
    """
    c = np.asarray(coefficients, float)
    f1, f2 = _terms(w, structure, axis)        # the basis without its stacked copy
    return c[..., 0] + c[..., 1] * f1 + c[..., 2] * f2
