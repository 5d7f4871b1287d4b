"""Build the API reference with pdoc; any warning, or a docstring reference that names nothing,
fails the build.

Usage: ``python .ci/apidoc.py OUTDIR [MODULE ...]`` (modules default to the four packages).

pdoc itself only warns about what it cannot import or parse, and silently leaves an unknown
cross-reference as plain text. So every docstring of the documented tree is also scanned for
Sphinx roles (``:func:`ocp.lumped.min_time```, ``:class:`~sysid.models.PitchModel```, ...) and
for literal dotted names of the workbench's packages (````reach.simulate.simulate````); each must
resolve, relative to the module that holds the docstring or as an absolute name.
"""

from __future__ import annotations

import importlib
import re
import sys
import warnings
from pathlib import Path

import pdoc
import pdoc.doc
import pdoc.extract
import pdoc.render

PACKAGES = ("sysid", "ocp", "reach", "verification")
ROLES = "mod|func|class|meth|attr|data|obj|exc|const"
ROLE = re.compile(rf":(?:py:)?(?:{ROLES}):`~?([^`<>]+?)(?:\(\))?`")
LITERAL = re.compile(rf"``?((?:{'|'.join(PACKAGES)})(?:\.\w+)+)(?:\(\))?``?")


def _lookup(name: str, scopes: list) -> bool:
    """True if the dotted ``name`` is an attribute path in one of ``scopes`` (the docstring's
    module and enclosing classes) or an importable object."""
    parts = name.split(".")
    if any(_walk(scope, parts) for scope in scopes):
        return True
    for cut in range(len(parts), 0, -1):
        try:
            base = importlib.import_module(".".join(parts[:cut]))
        except ImportError:
            continue
        return _walk(base, parts[cut:])
    return False


def _walk(obj, attrs: list[str]) -> bool:
    for i, attr in enumerate(attrs):
        if hasattr(obj, attr):
            obj = getattr(obj, attr)
        else:
            # a dataclass field without a default is an annotation, not a class attribute
            annotated = isinstance(obj, type) and any(
                attr in getattr(c, "__annotations__", {}) for c in obj.__mro__)
            return annotated and i == len(attrs) - 1
    return True


def broken_references(doc: pdoc.doc.Module) -> list[str]:
    """Unresolvable references in the docstrings of a pdoc module and all its members."""
    found = []
    stack: list[tuple[pdoc.doc.Doc, list]] = [(doc, [])]
    while stack:
        item, classes = stack.pop()
        # Resolve in the module that defines the object (a package re-exports it) and in the
        # enclosing classes, innermost first, as Sphinx does.
        scopes = [*classes, importlib.import_module(item.taken_from[0])]
        if isinstance(item, pdoc.doc.Class):
            scopes.insert(0, item.obj)
        for name in ROLE.findall(item.docstring) + LITERAL.findall(item.docstring):
            if not _lookup(name.strip(), scopes):
                found.append(f"{item.fullname}: reference {name!r} names nothing")
        if isinstance(item, pdoc.doc.Namespace):
            inner = scopes[:-1]
            stack.extend((member, inner) for member in item.own_members)
    return found


def main(argv: list[str]) -> int:
    out = Path(argv[0])
    modules = argv[1:] or list(PACKAGES)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # pdoc reports import and parse problems as warnings
        pdoc.render.configure(docformat="numpy", show_source=False)
        pdoc.pdoc(*modules, output_directory=out)
        problems = []
        for name in pdoc.extract.walk_specs(modules):
            problems += broken_references(pdoc.doc.Module(importlib.import_module(name)))
    for line in problems:
        print(line, file=sys.stderr)
    if problems:
        return 1
    print(f"API reference of {', '.join(modules)} in {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
