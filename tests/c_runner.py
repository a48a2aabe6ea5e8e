"""Compile an exported C header with a small ``main.c`` and run it on a feed of numbers (the
tests that compare the C step with the Python step and the simulator bit for bit)."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

BASE_FLAGS = ("-std=c99", "-Wall", "-Werror", "-O2")


def compile_and_run(
    tmp_path, header: str, main: str, feed: str, *, extra: tuple[str, ...] = ()
) -> np.ndarray:
    """Write ``ctl.h`` and ``main.c`` in ``tmp_path``, compile with ``cc`` (:data:`BASE_FLAGS` and
    ``extra``), feed ``feed`` on stdin and return the numbers printed; skips without ``cc``."""
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine: the header cannot be compiled here")
    (tmp_path / "ctl.h").write_text(header)
    (tmp_path / "main.c").write_text(main)
    cmd = [cc, *BASE_FLAGS, *extra, "main.c", "-o", "ctl", "-lm"]
    res = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    res = subprocess.run([str(tmp_path / "ctl")], input=feed, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    return np.array([float(v) for v in res.stdout.split()])
