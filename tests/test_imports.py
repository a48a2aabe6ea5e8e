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

PACKAGE = Path(frictobs.__file__).resolve().parent
MODULES = sorted(m.name for m in pkgutil.walk_packages([str(PACKAGE)], prefix="frictobs."))
HEAVY = ("scipy", "cvxpy", "numba", "matplotlib", "control", "clarabel")


@pytest.mark.parametrize("module", MODULES)
def test_every_module_imports_in_a_fresh_interpreter(module):
    """A cycle shows up as an ImportError when the module is the first one imported."""
    res = subprocess.run([sys.executable, "-c", f"import {module}"], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr[-2000:]


def test_the_library_does_not_import_the_command_line():
    """Layers: only frictobs.cli and frictobs.commands import the command line, and no module
    imports it at module level (a function may, lazily)."""
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE).parts
        if rel[0] in ("cli.py", "commands"):
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in tree.body:
            if isinstance(node, ast.ImportFrom):
                target = (node.module or "").split(".")
                assert "commands" not in target and "cli" not in target, f"{path}: imports {node.module}"


@pytest.mark.parametrize("argv", [["--help"], ["synthesize", "--help"], ["simulate", "--help"]])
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
