"""No import cycles between the workbench's modules, function-local and TYPE_CHECKING imports
included (issue 28): the import graph is built from every module's syntax tree."""

import ast
from pathlib import Path

ROOT = Path(__file__).parents[1]
PACKAGES = ("sysid", "ocp", "reach", "verification")


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for f in (ROOT / pkg).rglob("*.py"):
            parts = f.relative_to(ROOT).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out[name] = f
    return out


def _imports(path: Path, modules: dict[str, Path]) -> set[str]:
    """The project modules ``path`` imports anywhere in its body."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names = [f"{node.module}.{a.name}" if f"{node.module}.{a.name}" in modules
                     else node.module for a in node.names]
        else:
            continue
        found |= {n for n in names if n in modules}
    return found


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_no_import_cycles():
    modules = _modules()
    graph = {name: _imports(path, modules) - {name} for name, path in modules.items()}
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


# --- sizes: no module over 400 lines, no function over 80 (docstring and decorators included)
MAX_FILE_LINES, MAX_FUNCTION_LINES = 400, 80


def _function_lengths(tree: ast.AST) -> list[tuple[str, int, int]]:
    """(name, first line, lines) of every function, nested ones too, decorators counted."""
    return [(n.name, n.lineno, n.end_lineno - n.lineno + 1 + len(n.decorator_list))
            for n in ast.walk(tree) if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef))]


def test_no_module_or_function_over_its_size_limit():
    big_files, big_functions = [], []
    for path in _modules().values():
        text = path.read_text()
        rel = path.relative_to(ROOT)
        if len(text.splitlines()) > MAX_FILE_LINES:
            big_files.append((str(rel), len(text.splitlines())))
        big_functions += [(f"{rel}:{line} {name}", n)
                          for name, line, n in _function_lengths(ast.parse(text))
                          if n > MAX_FUNCTION_LINES]
    assert big_files == [] and big_functions == []


def test_the_size_rule_counts_docstrings_and_decorators():
    body = "\n".join(f"    x{i} = {i}" for i in range(5))
    src = f'@staticmethod\ndef f():\n    """doc\n\n    more.\n    """\n{body}\n'
    assert _function_lengths(ast.parse(src)) == [("f", 2, 1 + 5 + 5)]


# --- one integration-scheme default (reach.plant.DEFAULT_SCHEME) ----------------------------
#: modules where ``scheme`` names another concept: the level set's finite-difference scheme,
#: the OCP's collocation points
OTHER_SCHEMES = ("reach/levelset/", "verification/commands/levelset.py", "ocp/")


def _scheme_defaults(tree: ast.AST) -> list[tuple[int, str]]:
    """(line, default as source) of every ``scheme`` parameter, field and ``--scheme`` option."""
    out = []
    for n in ast.walk(tree):
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
            a = n.args
            pos = a.posonlyargs + a.args
            pairs = list(zip(pos[len(pos) - len(a.defaults):], a.defaults))
            pairs += [(k, d) for k, d in zip(a.kwonlyargs, a.kw_defaults) if d is not None]
            out += [(n.lineno, ast.unparse(d)) for k, d in pairs if k.arg == "scheme"]
        elif isinstance(n, ast.AnnAssign) and getattr(n.target, "id", None) == "scheme" \
                and n.value is not None:
            out.append((n.lineno, ast.unparse(n.value)))
        elif isinstance(n, ast.Call) and getattr(n.func, "attr", None) == "add_argument" \
                and n.args and getattr(n.args[0], "value", None) == "--scheme":
            out += [(n.lineno, ast.unparse(k.value)) for k in n.keywords if k.arg == "default"]
    return out


def test_every_scheme_default_is_the_one_default():
    found, wrong = 0, []
    for path in _modules().values():
        rel = str(path.relative_to(ROOT))
        if rel.startswith(OTHER_SCHEMES):
            continue
        for line, default in _scheme_defaults(ast.parse(path.read_text())):
            found += 1
            if default != "DEFAULT_SCHEME":
                wrong.append(f"{rel}:{line} scheme default {default}")
    assert wrong == [] and found >= 10


def test_the_default_scheme_is_exact_and_named_in_results():
    from reach.frs import sample
    from reach.plant import DEFAULT_SCHEME
    from sysid.models import load_model

    assert DEFAULT_SCHEME == "exact"
    assert sample(load_model("neutral"), 0.05, 10).params["scheme"] == "exact"
    assert _scheme_defaults(ast.parse('def f(scheme="euler"):\n    pass\n')) == [(1, "'euler'")]
