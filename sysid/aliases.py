"""Managed aliases: old names of renamed keywords and classes keep working for one release,
each use with a :class:`DeprecationWarning` that names the new one."""

from __future__ import annotations

import functools
import warnings
from collections.abc import Callable
from typing import Any

__all__ = ["renamed_keywords", "deprecated_class"]


def renamed_keywords(**old_to_new: str) -> Callable:
    """Decorator: accept each old keyword for its new name, with a DeprecationWarning.

    Giving both the old and the new name is a TypeError, as any duplicate argument.

    >>> @renamed_keywords(horizon="T")
    ... def solve(T):
    ...     return T
    >>> with warnings.catch_warnings(record=True) as w:
    ...     warnings.simplefilter("always")
    ...     solve(horizon=2.0), w[0].category.__name__, str(w[0].message)
    (2.0, 'DeprecationWarning', 'solve(horizon=...) is deprecated: use T=...')
    """
    def wrap(fn: Callable) -> Callable:
        # a constructor is named by its class
        name = fn.__qualname__.removesuffix(".__init__")

        @functools.wraps(fn)
        def inner(*args: Any, **kwargs: Any) -> Any:
            for old, new in old_to_new.items():
                if old in kwargs:
                    if new in kwargs:
                        raise TypeError(f"{name}() got both {old}= and {new}=")
                    warnings.warn(f"{name}({old}=...) is deprecated: use {new}=...",
                                  DeprecationWarning, stacklevel=2)
                    kwargs[new] = kwargs.pop(old)
            return fn(*args, **kwargs)

        return inner

    return wrap


def deprecated_class(cls: type, old_name: str) -> type:
    """A subclass of ``cls`` called ``old_name`` whose construction warns, for one release."""
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        warnings.warn(f"{old_name} is deprecated: use {cls.__name__}", DeprecationWarning,
                      stacklevel=2)
        cls.__init__(self, *args, **kwargs)

    return type(old_name, (cls,), {"__init__": __init__, "__doc__": f"Deprecated name of "
                                   f":class:`{cls.__module__}.{cls.__qualname__}`.",
                                   "__module__": cls.__module__})
