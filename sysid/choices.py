"""The choices of the identification, as names: a leaf module, so that the command line can
offer them without importing the estimators (and scipy.signal with them)."""

from __future__ import annotations

__all__ = ["METHODS", "STRUCTURE_CHOICES"]

#: estimator choices of :func:`sysid.identify.fit_log` (``auto``: :func:`sysid.selection.choose`)
METHODS: tuple[str, ...] = ("auto", "ols", "iv", "oe")
#: structure choices of :func:`sysid.identify.fit_log` (``auto``:
#: :func:`sysid.selection.choose_structure`)
STRUCTURE_CHOICES: tuple[str, ...] = ("auto", "linear", "thrust")
