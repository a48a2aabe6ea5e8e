"""Running the `frictobs` command in-process for tests: exit code, stdout, stderr."""

from __future__ import annotations

import os
import subprocess
import time
from pathlib import Path

import pytest

from frictobs.cli import main


def run(capsys, *argv: str) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``frictobs *argv`` (library errors return a code)."""
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def run_usage(capsys, *argv: str) -> tuple[int, str, str]:
    """The same for usage errors, which argparse ends with SystemExit."""
    with pytest.raises(SystemExit) as info:
        main(list(argv))
    out = capsys.readouterr()
    return info.value.code, out.out, out.err


def _stat(pid: int) -> list[str]:
    """The fields of /proc/PID/stat after the command name, [] when it cannot be read."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return []


def cpu_seconds(pid: int, *, children: bool = False) -> float:
    """User plus system CPU time of a process, or of its child processes (Linux /proc); 0 when
    it cannot be read. Tests wait on it before interrupting a command, so that the command is
    past its start-up whatever the machine's load."""
    pids = [pid]
    if children:
        procs = [int(d) for d in os.listdir("/proc") if d.isdigit()]
        pids = [p for p in procs if (f := _stat(p)) and int(f[1]) == pid]
    ticks = os.sysconf("SC_CLK_TCK")
    return sum((int(f[11]) + int(f[12])) / ticks for p in pids if (f := _stat(p)))


def signal_when_busy(
    proc: subprocess.Popen, sig: int, *, cpu: float, children: bool = False, wait: float = 60.0
) -> tuple[str, str, float]:
    """Send ``sig`` to ``proc`` once it (or, with ``children``, its child processes) has used
    ``cpu`` seconds of CPU time - past its start-up whatever the load - and return (stdout,
    stderr, seconds from the signal to its exit)."""
    deadline = time.monotonic() + wait
    while cpu_seconds(proc.pid, children=children) < cpu and time.monotonic() < deadline:
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()
    sent = time.monotonic()
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=30)
    return out, err, time.monotonic() - sent
