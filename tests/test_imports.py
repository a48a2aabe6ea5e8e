"""The import graph: every module imports on its own (no cycles), nothing imports upwards, and
`frictobs --help` loads none of the heavy libraries."""

from __future__ import annotations

import ast
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import frictobs

from .import_graph import cycles, imports, private_imports

PACKAGE = Path(frictobs.__file__).resolve().parent
MODULES = sorted(
    m.name
    for m in pkgutil.walk_packages([str(PACKAGE)], prefix="frictobs.")
    if not m.name.endswith("__main__")  # running it is the command itself
)
HEAVY = ("scipy", "cvxpy", "numba", "matplotlib", "control", "clarabel")


@pytest.mark.parametrize("module", MODULES)
def test_every_module_imports_in_a_fresh_interpreter(module):
    """A cycle shows up as an ImportError when the module is the first one imported."""
    res = subprocess.run([sys.executable, "-c", f"import {module}"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]


def test_the_import_graph_has_no_cycle_even_through_imports_inside_functions():
    graph = imports(PACKAGE)
    assert len(graph) == len(list(PACKAGE.rglob("*.py")))
    assert cycles(graph) == []


def test_no_module_imports_a_private_module_of_another_subpackage():
    assert private_imports(imports(PACKAGE)) == []


def test_the_graph_reader_finds_a_cycle_and_a_private_import(tmp_path):
    """The reader itself, on a small package with one cycle through a function-level import
    and one private import across subpackages (the tests above pass only if it can see them)."""
    pkg = tmp_path / "demo"
    (pkg / "a").mkdir(parents=True)
    (pkg / "b").mkdir()
    for init in (pkg, pkg / "a", pkg / "b"):
        (init / "__init__.py").write_text("")
    (pkg / "a" / "x.py").write_text("from demo.b import y\n")
    (pkg / "b" / "y.py").write_text("def f():\n    from ..a import x\n")
    (pkg / "b" / "_hidden.py").write_text("")
    (pkg / "a" / "z.py").write_text("from demo.b._hidden import *\nfrom typing import TYPE_CHECKING\n"
                                   "if TYPE_CHECKING:\n    from demo.a import x\n")  # fmt: skip
    graph = imports(pkg)
    assert cycles(graph) == [["demo.a.x", "demo.b.y"]]
    assert private_imports(graph) == [("demo.a.z", "demo.b._hidden")]
    assert "demo.a.x" not in graph["demo.a.z"]  # annotations only


def test_the_top_level_holds_only_the_front_door():
    top = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert top == ["__init__.py", "__main__.py", "_progress.py", "_validate.py", "errors.py"], top


def test_the_version_has_one_source():
    import tomllib
    from importlib.metadata import version

    project = tomllib.loads((PACKAGE.parent / "pyproject.toml").read_text())["project"]
    assert frictobs.__version__ == version("frictobs") == project["version"]


def test_the_library_does_not_import_the_command_line():
    """Layers: only frictobs.cli imports the command line (at any level), and ``python -m
    frictobs`` (frictobs.__main__), which is the command line."""
    graph = imports(PACKAGE)
    for src, targets in graph.items():
        if src in ("frictobs.cli", "frictobs.__main__") or src.startswith("frictobs.cli."):
            continue
        assert not any(t == "frictobs.cli" or t.startswith("frictobs.cli.") for t in targets), src


@pytest.mark.parametrize(
    "argv",
    [
        ["--help"],
        ["synthesize", "--help"],
        ["simulate", "--help"],
        ["tradeoff", "--help"],
        ["verify", "--help"],
        ["export", "--help"],
    ],
)
def test_help_loads_no_heavy_library(argv):
    code = (
        "import sys\nfrom frictobs.cli import main\n"
        f"try:\n    main({argv!r})\nexcept SystemExit:\n    pass\n"
        f"print(sorted(m for m in {HEAVY!r} if m in sys.modules), file=sys.stderr)"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert res.stderr.strip().splitlines()[-1] == "[]", res.stderr


def test_import_frictobs_is_cheap():
    code = (
        f"import sys, frictobs; print(sorted(m for m in sys.modules if m.startswith(('numpy',) + {HEAVY!r})))"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "[]"


def _module_level_imports(path: Path, name: str) -> set[str]:
    """The frictobs modules that ``name`` imports at module level (lazy imports inside
    functions excluded: they cannot form an import-time cycle)."""
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    out = set()
    for node in ast.parse(path.read_text(encoding="utf-8")).body:
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names if a.name.startswith("frictobs")}
        elif isinstance(node, ast.ImportFrom):
            base = package
            for _ in range(max(node.level - 1, 0)):
                base = base.rsplit(".", 1)[0]
            mod = node.module if node.level == 0 else ".".join(p for p in (base, node.module) if p)
            if not mod or not mod.startswith("frictobs"):
                continue
            for a in node.names:  # `from . import x` may name a submodule
                out.add(f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod)
    return out


def test_the_static_import_graph_has_no_cycle():
    """Depth-first search over the module-level imports of every module."""
    graph = {}
    for name in MODULES:
        rel = name.split(".")[1:]
        path = PACKAGE.joinpath(*rel)
        path = path / "__init__.py" if path.is_dir() else path.with_suffix(".py")
        graph[name] = {m for m in _module_level_imports(path, name) if m != name and m in MODULES}
    assert sum(len(v) for v in graph.values()) > 50  # the graph was really read
    state: dict[str, int] = {}

    def visit(node: str, stack: list[str]) -> None:
        state[node] = 1
        for nxt in sorted(graph[node]):
            if state.get(nxt) == 1:
                raise AssertionError("import cycle: " + " -> ".join([*stack, node, nxt]))
            if nxt not in state:
                visit(nxt, [*stack, node])
        state[node] = 2

    for name in MODULES:
        if name not in state:
            visit(name, [])


def test_item18_synthesize_does_not_import_scipy_signal(tmp_path):
    """scipy.signal pulls in scipy.stats (about 0.85 s of imports): the main command (with the
    knee) places poles without it."""
    code = (
        "import sys, contextlib, io\nfrom frictobs.cli import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    rc = main(['synthesize', '--lambda', '-2.572', '--max-pole-radius', '20'])\n"
        "print(rc, sorted(m for m in ('scipy.signal', 'scipy.stats') if m in sys.modules))"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert res.stdout.strip().splitlines()[-1] == "0 []", res.stderr[-2000:]
