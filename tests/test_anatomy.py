"""The package's anatomy: small modules, short functions, no import cycles.

Limits (checked over every module of ``ppl_publicself``): at most 500 lines per module and 80
lines per function or method. Imports count wherever they are written (a function-level import
still ties two modules together), resolved to modules of the package; none may lead back to the
module it starts from."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1] / "ppl_publicself"
MAX_MODULE, MAX_FUNCTION = 500, 80
#: exceptions to the limits, each with its reason (none at present)
EXCEPTIONS: dict[str, str] = {}


def _modules() -> dict[str, Path]:
    out = {}
    for p in sorted(ROOT.rglob("*.py")):
        parts = list(p.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


MODULES = _modules()


def _imports(name: str, path: Path) -> set[str]:
    """The package modules ``name`` imports, anywhere in its body."""
    tree = ast.parse(path.read_text())
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        else:
            continue
        for t in targets:
            if t in MODULES and t != name:
                found.add(t)
    return found


def test_no_module_is_longer_than_the_limit():
    long = {n: p.read_text().count("\n") for n, p in MODULES.items()}
    over = {n: k for n, k in long.items() if k > MAX_MODULE and n not in EXCEPTIONS}
    assert not over, f"modules over {MAX_MODULE} lines: {over}"


def test_no_function_is_longer_than_the_limit():
    over = []
    for n, p in MODULES.items():
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION and f"{n}.{node.name}" not in EXCEPTIONS:
                    over.append(f"{n}.{node.name} ({length} lines)")
    assert not over, f"functions over {MAX_FUNCTION} lines: {over}"


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index, low, stack, on, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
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


def _without_packages(graph: dict[str, set[str]]) -> dict[str, set[str]]:
    """Edges to a package's ``__init__`` that only re-exports its own modules are the usual
    Python idiom (``from . import x``), not a cycle of logic: a package is dropped from the edges
    of its own submodules."""
    return {v: {w for w in ws if not v.startswith(w + ".")} for v, ws in graph.items()}


def test_no_import_cycles():
    graph = _without_packages({n: _imports(n, p) for n, p in MODULES.items()})
    assert _cycles(graph) == []


def test_the_cycle_finder_finds_a_cycle():
    """The check above can fail: a made-up graph with a loop through three modules."""
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


@pytest.mark.parametrize("lower,upper", [("ppl_publicself.models", "ppl_publicself.inference"),
                                          ("ppl_publicself.world", "ppl_publicself.models"),
                                          ("ppl_publicself.world", "ppl_publicself.inference")])
def test_lower_layers_never_import_upper_ones(lower, upper):
    """Models declare generative stories and never import inference; the world imports neither."""
    bad = sorted(f"{n} -> {m}" for n, p in MODULES.items() if n == lower or n.startswith(lower + ".")
                 for m in _imports(n, p) if m == upper or m.startswith(upper + "."))
    assert not bad, bad
