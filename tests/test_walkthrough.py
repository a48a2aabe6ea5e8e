"""examples/walkthrough.py runs end to end and prints what each step shows."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

from frictobs.model.paper import TABLE_I

SCRIPT = Path(__file__).resolve().parents[1] / "examples" / "walkthrough.py"


def test_walkthrough_runs_and_its_figures_hold(tmp_path):
    res = subprocess.run(
        [sys.executable, str(SCRIPT), "--out", str(tmp_path)], capture_output=True, text=True, timeout=300
    )
    assert res.returncode == 0, res.stderr[-3000:]
    out = res.stdout
    # the fit recovers Table I (the CSV is a seeded experiment of Table I's friction)
    fs_pos = float(re.search(r"g\+: Fs = ([\d.]+)", out).group(1))
    fs_neg = float(re.search(r"g-: Fs = ([\d.]+)", out).group(1))
    assert abs(fs_pos - TABLE_I.positive.Fs) < 0.02 and abs(fs_neg - TABLE_I.negative.Fs) < 0.02
    assert "identified: True" in out
    assert "numpy re-check of the certificate: passed" in out
    assert "Theorem 1: True, Theorem 2: True" in out
    # the arm under the pole disk R = 50: sup beta = R (closed form), the design at 0.9 of it
    beta = float(re.search(r"beta = ([\d.]+) 1/s, alpha", out).group(1))
    assert 0.9 * 50.0 * 0.99 < beta < 50.0
    assert "sampled-data check: ok" in out
    assert "bit for bit the simulator's torques: True" in out
    for name in (
        "arm_fitted.toml",
        "design.json",
        "controller.json",
        "frictobs_controller.h",
        "certificate.png",
    ):
        assert (tmp_path / name).is_file(), name
    if shutil.which("cc") is not None:
        rel = float(re.search(r"max relative difference to the simulator (\S+)", out).group(1))
        assert rel <= 1e-12
