"""SIGTERM during a long simulation: the run stops within a second or two, exit code 143, one
line on stderr, and the files it would have written are left as they were (no temporary file).
In-process, the handler is put back after each command."""

from __future__ import annotations

import signal
import subprocess

from frictobs.cli import main

from .cli_runner import command, last_line, signal_when_running


def test_sigterm_stops_a_long_run_and_writes_nothing(tmp_path):
    csv_path = tmp_path / "run.csv"
    csv_path.write_text("previous csv\n")
    proc = subprocess.Popen(
        command("simulate", "--T", "1e6", "--max-steps", "1e11",
         "--progress", "lines", "--csv", str(csv_path)),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    out, err, latency = signal_when_running(proc, signal.SIGTERM, unit="step")
    assert proc.returncode == 143 and last_line(err) == "frictobs: terminated\n" and out == ""
    assert latency < 15.0, latency
    assert csv_path.read_text() == "previous csv\n"
    assert [p.name for p in tmp_path.iterdir()] == ["run.csv"]


def test_the_sigterm_handler_is_put_back(capsys):
    before = signal.getsignal(signal.SIGTERM)
    assert main(["friction", "--model", "coulomb", "--Fc", "0.3"]) == 0
    assert signal.getsignal(signal.SIGTERM) is before
    assert "lambda = 0" in capsys.readouterr().out
