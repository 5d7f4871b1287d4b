"""The public API: what each package exports in ``__all__`` exists, is documented and is unique.

Docstring rule (the same for every package): every exported module, class, function or other
callable carries its own non-empty docstring. A class's docstring must be written in the class
itself: one inherited from a base class (``ValueError``'s, say) or the signature text that
``dataclasses`` puts in when a class has none does not count. Exported constants that are plain
data (numbers, strings, booleans, None, tuples, lists, dicts, sets, numpy arrays, read-only
mappings) cannot carry a docstring of their own and are exempt; the module that defines them
documents them. Any other exported instance is documented by its class, which must follow the
class rule.

Uniqueness: a name exported by two packages must be the very same object (a re-export), so
``ocp.min_time`` and ``reach.min_time`` can never be two different functions.
"""

from __future__ import annotations

import dataclasses
import importlib
import importlib.metadata
import inspect
import types

import numpy as np
import pytest

PACKAGES = ["sysid", "ocp", "reach", "reach.levelset", "verification"]
PLAIN_DATA = (
    int, float, complex, str, bytes, bool, type(None),
    tuple, list, dict, set, frozenset, np.ndarray, np.generic, types.MappingProxyType,
)


def exports(package: str) -> list[str]:
    module = importlib.import_module(package)
    assert hasattr(module, "__all__"), f"{package} has no __all__"
    return list(module.__all__)


def own_docstring(obj: object) -> str | None:
    """The docstring ``obj`` carries itself, or None; see the module docstring for the rule."""
    if isinstance(obj, type):
        doc = obj.__dict__.get("__doc__")
        if doc and dataclasses.is_dataclass(obj):
            # dataclasses fills a missing docstring with "Name(field: type, ...)"
            try:
                generated = obj.__name__ + str(inspect.signature(obj)).replace(" -> None", "")
            except (TypeError, ValueError):
                generated = None
            if doc == generated:
                return None
        return doc
    if isinstance(obj, types.ModuleType) or callable(obj):
        return getattr(obj, "__doc__", None)
    return own_docstring(type(obj))


def all_exports() -> list[tuple[str, str]]:
    return [(package, name) for package in PACKAGES for name in exports(package)]


@pytest.mark.parametrize("package", PACKAGES)
def test_all_is_a_list_of_unique_names_that_resolve(package):
    names = exports(package)
    assert names, f"{package}.__all__ is empty"
    assert all(isinstance(name, str) for name in names)
    duplicated = sorted({name for name in names if names.count(name) > 1})
    assert not duplicated, f"{package}.__all__ lists {duplicated} twice"
    module = importlib.import_module(package)
    missing = [name for name in names if not hasattr(module, name)]
    assert not missing, f"{package}.__all__ names {missing}, which {package} does not define"
    assert (module.__doc__ or "").strip(), f"package {package} has no docstring"


@pytest.mark.parametrize("package", PACKAGES)
def test_every_export_has_its_own_docstring(package):
    module = importlib.import_module(package)
    undocumented = []
    for name in exports(package):
        obj = getattr(module, name, None)
        if name == "__version__" or isinstance(obj, PLAIN_DATA):
            continue
        if not (own_docstring(obj) or "").strip():
            undocumented.append(name)
    assert not undocumented, f"{package} exports {undocumented} without a docstring"


def test_a_name_exported_twice_is_the_same_object():
    owners: dict[str, list[tuple[str, object]]] = {}
    for package, name in all_exports():
        obj = getattr(importlib.import_module(package), name, None)
        owners.setdefault(name, []).append((package, obj))
    clashes = {
        name: [package for package, _ in found]
        for name, found in owners.items()
        if any(obj is not found[0][1] for _, obj in found[1:])
    }
    assert not clashes, f"different objects under the same public name: {clashes}"


def test_one_version_from_the_installed_distribution():
    import sysid

    assert "__version__" in sysid.__all__
    # the distribution's metadata is independent of the code that reads it
    assert sysid.__version__ == importlib.metadata.version("sfe-workbench")
    for package in PACKAGES:
        module = importlib.import_module(package)
        if hasattr(module, "__version__"):
            assert module.__version__ == sysid.__version__, f"{package} has its own version"


def test_the_docstring_rule_rejects_what_it_should():
    """The rule itself: inherited, generated and empty docstrings are rejected."""

    class Inherits(ValueError):
        pass

    @dataclasses.dataclass(frozen=True)
    class Generated:
        x: float

    @dataclasses.dataclass(frozen=True)
    class Written:
        """Written here."""

        x: float

    def bare():
        pass

    assert own_docstring(Inherits) is None
    assert own_docstring(Generated) is None
    assert own_docstring(bare) is None
    assert own_docstring(Written) == "Written here."
    assert own_docstring(Written(1.0)) == "Written here."
    assert own_docstring(np) and own_docstring(np.sum)
