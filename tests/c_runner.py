"""Compile an exported C header with a small ``main.c`` and run it on a feed of numbers (the
tests that compare the C step with the Python step and the simulator bit for bit)."""

from __future__ import annotations

import shutil
import subprocess

import numpy as np
import pytest

BASE_FLAGS = ("-std=c99", "-Wall", "-Werror", "-O2")

#: A ``main.c`` for a p-element header: reads m measurements per sample, prints the p torques.
MULTI_MAIN = r"""#include <stdio.h>
#include "ctl.h"
int main(void)
{
    frictobs_state s;
    double y[FROBS_M], u[FROBS_P];
    int i;
    frictobs_reset(&s);
    for (;;) {
        for (i = 0; i < FROBS_M; ++i)
            if (scanf("%lf", &y[i]) != 1) return 0;
        frictobs_step(&s, y, u);
        for (i = 0; i < FROBS_P; ++i) printf("%.17g\n", u[i]);
    }
}
"""

#: A ``main.c`` for a p-element header with ``tracking``: reads per sample the m measurements,
#: the n reference states and the p feedforward torques, prints the p torques.
MULTI_TRACKING_MAIN = r"""#include <stdio.h>
#include "ctl.h"
int main(void)
{
    frictobs_state s;
    double y[FROBS_M], xr[FROBS_N], uff[FROBS_P], u[FROBS_P];
    int i;
    frictobs_reset(&s);
    for (;;) {
        for (i = 0; i < FROBS_M; ++i)
            if (scanf("%lf", &y[i]) != 1) return 0;
        for (i = 0; i < FROBS_N; ++i)
            if (scanf("%lf", &xr[i]) != 1) return 1;
        for (i = 0; i < FROBS_P; ++i)
            if (scanf("%lf", &uff[i]) != 1) return 1;
        frictobs_step(&s, y, xr, uff, u);
        for (i = 0; i < FROBS_P; ++i) printf("%.17g\n", u[i]);
    }
}
"""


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
