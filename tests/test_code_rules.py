"""The house rules of the code (docs/code-organisation.md), checked on the source: no function
over 100 lines, no import cycle, no private name used outside its module.

The package is ``src/covtsp`` with ``solvers/`` installed as ``covtsp.solvers``. Imports made at
call time (inside functions) count; imports under ``if TYPE_CHECKING:`` do not (they never run).
"""

from __future__ import annotations

import ast
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
#: (folder, the package it is imported as)
PACKAGES = ((ROOT / "src" / "covtsp", "covtsp"), (ROOT / "solvers", "covtsp.solvers"))
MAX_FUNCTION_LINES = 100


@cache
def modules() -> dict[str, Path]:
    """Dotted module name -> file, for every module of the package."""
    found: dict[str, Path] = {}
    for base, package in PACKAGES:
        for path in sorted(base.rglob("*.py")):
            parts = list(path.relative_to(base).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join([package, *parts])] = path
    return found


@cache
def tree(path: Path) -> ast.Module:
    return ast.parse(path.read_text(encoding="utf-8"), filename=str(path))


@cache
def nodes(path: Path) -> tuple[ast.AST, ...]:
    """Every node of the module, walked once (the rules below all read this list)."""
    return tuple(ast.walk(tree(path)))


def _type_checking_nodes(path: Path) -> set[int]:
    """ids of the nodes inside ``if TYPE_CHECKING:`` blocks."""
    inside: set[int] = set()
    for node in nodes(path):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            inside.update(id(n) for n in ast.walk(node))
    return inside


def _absolute(name: str, path: Path, node: ast.ImportFrom) -> str:
    """The absolute module a ``from ... import`` names (relative imports resolved)."""
    if not node.level:
        return node.module or ""
    package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
    package = package[: len(package) - (node.level - 1)]
    return ".".join(package + ([node.module] if node.module else []))


def imported_modules(name: str) -> set[str]:
    """The package's modules that module ``name`` imports (at import or at call time)."""
    path = modules()[name]
    skip = _type_checking_nodes(path)
    known = modules()
    out: set[str] = set()
    for node in nodes(path):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = _absolute(name, path, node)
            subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in known]
            out.update(subs)
            if len(subs) < len(node.names):
                out.add(base)  # some names come from the module itself
    return {m for m in out if m in known and m != name}


def import_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[v] = min(low[v], index[child])
                continue
            work.pop()
            if work:
                parent = work[-1][0]
                low[parent] = min(low[parent], low[v])
            if low[v] == index[v]:
                component = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.append(w)
                    if w == v:
                        break
                if len(component) > 1:
                    cycles.append(sorted(component))
    return cycles


def test_the_cycle_finder_finds_a_cycle_and_only_a_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert import_cycles(graph) == [["a", "b", "c"]]
    assert import_cycles({"a": {"b"}, "b": set()}) == []


def test_the_package_is_found():
    names = modules()
    assert "covtsp.harness" in names and "covtsp.solvers.ga" in names and "covtsp.compare.store" in names
    assert len(names) > 100
    assert "covtsp.solvers._ga_kernels" in imported_modules("covtsp.solvers.ga")  # a call-time import


def test_no_import_cycles():
    graph = {name: imported_modules(name) for name in modules()}
    assert import_cycles(graph) == []


def test_no_function_over_100_lines():
    long = []
    for name, path in modules().items():
        for node in nodes(path):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = (node.end_lineno or node.lineno) - node.lineno + 1
                if lines > MAX_FUNCTION_LINES:
                    long.append(f"{name}.{node.name} (line {node.lineno}): {lines} lines")
    assert long == []


def _private(attr: str) -> bool:
    return attr.startswith("_") and not (attr.startswith("__") and attr.endswith("__"))


def test_no_private_name_is_used_outside_its_module():
    """``from covtsp.x import _name`` and ``x._name`` on an imported package module are refused
    (private modules such as ``covtsp.solvers._ga_kernels`` are the package's own and may be
    imported; their private names may not)."""
    known = modules()
    used = []
    for name, path in known.items():
        aliases: dict[str, str] = {}  # local name -> package module it is bound to
        for node in nodes(path):
            if isinstance(node, ast.ImportFrom):
                base = _absolute(name, path, node)
                for a in node.names:
                    target = f"{base}.{a.name}"
                    if target in known:
                        aliases[a.asname or a.name] = target
                    elif base in known and base != name and _private(a.name):
                        used.append(f"{name}: from {base} import {a.name}")
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.asname and a.name in known:
                        aliases[a.asname] = a.name
        for node in nodes(path):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in aliases
                and _private(node.attr)
                and f"{aliases[node.value.id]}.{node.attr}" not in known
            ):
                used.append(f"{name} (line {node.lineno}): {aliases[node.value.id]}.{node.attr}")
    assert used == []
