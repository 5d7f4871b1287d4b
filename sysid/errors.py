"""The workbench's exceptions: one base class, one subclass per kind of bad input.

The ``sfe`` command turns a :class:`WorkbenchError` into exit status 2 and one line on stderr;
any other exception is a bug and keeps its traceback (status 1). Every subclass is also a
:class:`ValueError`, so code that catches ``ValueError`` keeps working.
"""

from __future__ import annotations

__all__ = ["WorkbenchWarning", "WorkbenchError", "ModelError", "LogError", "InputError",
           "WorkSizeError"]


class WorkbenchError(Exception):
    """Base of every error the workbench raises for bad input; the message names the problem."""


class ModelError(WorkbenchError, ValueError):
    """A model file or model parameter is invalid; the message names field, value and rule."""


class LogError(WorkbenchError, ValueError):
    """A flight log cannot be read or holds nothing usable; the message says why."""


class InputError(WorkbenchError, ValueError):
    """An argument, option or file given by the user is invalid."""


class WorkSizeError(InputError):
    """The requested work exceeds a stated memory or step limit (an option raises the limit)."""


class WorkbenchWarning(UserWarning):
    """Base of the workbench's warnings: a result is usable but the input was doubtful. The
    ``sfe`` command prints each as one line after a successful run."""
