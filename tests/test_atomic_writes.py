"""Every file the command writes is written whole or not at all: under a file-size limit
(RLIMIT_FSIZE) the write fails with one line and exit 2, the previous file is left as it was
and no temporary file remains."""

from __future__ import annotations

import json

import pytest

from .friction_cases import frictobs_subprocess

CASES = {
    # (argv before the target, option, file name, size limit [bytes], what the message names)
    "synthesize --out": (
        ("synthesize", "--max-pole-radius", "20", "--no-knee"), "--out", "d.json", 2000, "design file",
    ),
    "bench --out": (("bench", "--case", "paper.lambda_plus"), "--out", "b.json", 300, "bench report"),
    "friction --plot": (("friction", "--model", "coulomb", "--Fc", "0.3"), "--plot", "f.png", 4096, "figure"),
    "tradeoff --plot": (
        ("tradeoff", "--max-pole-radius", "10", "20", "--no-simulation"), "--plot", "t.png", 4096, "figure",
    ),
}  # fmt: skip


@pytest.mark.parametrize("name", list(CASES))
def test_a_failed_write_keeps_the_previous_file(tmp_path, name):
    argv, option, file_name, fsize, what = CASES[name]
    target = tmp_path / file_name
    previous = b"previous content of the file\n"
    target.write_bytes(previous)
    res = frictobs_subprocess(*argv, option, str(target), fsize=fsize)
    assert res.returncode == 2, res.stderr
    assert res.stderr.endswith(f"error: cannot write {what} {str(target)!r}: File too large\n"), res.stderr
    assert res.stderr.count("\n") == 1 and "Traceback" not in res.stderr
    assert target.read_bytes() == previous
    assert [p.name for p in tmp_path.iterdir()] == [file_name]  # no temporary file left


def test_synthesize_out_replaces_the_file_with_a_whole_design(tmp_path):
    """Without the limit the same command replaces the file by a design that re-checks."""
    from frictobs.synthesis.design import load_design

    target = tmp_path / "d.json"
    target.write_text("previous")
    res = frictobs_subprocess("synthesize", "--max-pole-radius", "20", "--no-knee", "--out", str(target))
    assert res.returncode == 0, res.stderr
    assert json.loads(target.read_text())["status"] == "ok"
    assert load_design(target).recheck(plant_friction=True).passed
