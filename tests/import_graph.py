"""The package's import graph read from the source (every ``import``, at module level and inside
functions), for the layering tests: written with ``ast`` only, sharing nothing with frictobs."""

from __future__ import annotations

import ast
from pathlib import Path


def module_name(package_dir: Path, path: Path) -> tuple[str, bool]:
    """(dotted name, is a package's __init__) of a file of the package."""
    rel = path.relative_to(package_dir.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        return ".".join(parts[:-1]), True
    return ".".join(parts), False


def _resolve(node: ast.ImportFrom, name: str, is_pkg: bool) -> str:
    if node.level == 0:
        return node.module or ""
    base = name.split(".") if is_pkg else name.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _runtime_nodes(tree: ast.AST):
    """Every node except those under ``if TYPE_CHECKING:`` (annotations only, never run)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and "TYPE_CHECKING" in ast.unparse(child.test):
                stack.extend(child.orelse)
                continue
            stack.append(child)


def _outer_packages(target: str, importer: str) -> set[str]:
    """The packages whose ``__init__`` Python runs to import ``target`` (its ancestors), except
    the packages the importer itself belongs to (already being imported)."""
    parts = target.split(".")
    out = set()
    for i in range(1, len(parts)):
        pkg = ".".join(parts[:i])
        if not (importer == pkg or importer.startswith(pkg + ".")):
            out.add(pkg)
    return out


def imports(package_dir: Path) -> dict[str, set[str]]:
    """``{module: {modules of the package it imports}}``; ``from P import x`` counts as an
    import of ``P.x`` when that is a module, else of ``P``; importing ``P.x`` also imports the
    packages around it (their ``__init__`` runs first)."""
    files = sorted(package_dir.rglob("*.py"))
    names = {module_name(package_dir, f)[0] for f in files}
    top = package_dir.name
    graph: dict[str, set[str]] = {}
    for f in files:
        name, is_pkg = module_name(package_dir, f)
        edges: set[str] = set()
        for node in _runtime_nodes(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(node, name, is_pkg)
                targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in names else base for a in node.names]
            else:
                continue
            for t in targets:
                if t == top or t.startswith(top + "."):
                    edges.add(t)
                    edges |= _outer_packages(t, name)
        edges.discard(name)
        graph[name] = edges
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in graph:
                continue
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

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def private_imports(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    """(importer, imported) where the imported module is private (its name starts with ``_``) and
    belongs to another subpackage than the importer (the top level's helpers are shared)."""
    bad = []
    for src, targets in graph.items():
        for t in targets:
            parts = t.split(".")
            if not parts[-1].startswith("_") or parts[-1].startswith("__") or len(parts) <= 2:
                continue
            owner = ".".join(parts[:-1])
            if not (src == owner or src.startswith(owner + ".")):
                bad.append((src, t))
    return sorted(bad)
