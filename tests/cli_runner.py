"""Running the `frictobs` command in-process for tests: exit code, stdout, stderr."""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time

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


def command(*argv: str) -> list[str]:
    """The argument list that runs ``frictobs *argv`` in a new interpreter, with faulthandler on
    (so that a hung child can be made to print its threads' stacks, see :func:`signal_when_running`)."""
    return [sys.executable, "-X", "faulthandler", "-m", "frictobs.cli", *argv]


def signal_when_running(
    proc: subprocess.Popen,
    sig: int,
    *,
    unit: str | None = None,
    marker: str | None = None,
    wait: float = 900.0,
) -> tuple[str, str, float]:
    """Send ``sig`` to ``proc`` once it reports, on stderr, progress of its run (a line of
    ``--progress lines`` counting ``unit`` s: the command is inside the run, past its imports and
    numba's compilation, however fast or loaded the machine), and return (stdout, stderr, seconds
    from the signal to its exit). ``wait`` bounds the wait for that line (a cold numba cache on a
    loaded machine takes minutes); the command must be given a run that cannot finish first.
    With ``marker`` instead of ``unit``, the signal goes once a line contains ``marker``."""
    marker = f" {unit}s (" if marker is None else marker
    lines: list[str] = []
    started = threading.Event()

    def read_stderr() -> None:
        for line in proc.stderr:
            lines.append(line)
            if marker in line:
                started.set()
        started.set()  # stderr closed: the command exited

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    out_chunks: list[str] = []
    out_reader = threading.Thread(target=lambda: out_chunks.append(proc.stdout.read()), daemon=True)
    out_reader.start()
    started.wait(wait)
    assert proc.poll() is None, (proc.poll(), "".join(lines))
    assert any(marker in line for line in lines), "".join(lines)
    sent = time.monotonic()
    proc.send_signal(sig)
    try:
        proc.wait(timeout=120)
    except subprocess.TimeoutExpired:
        # a command started by `command` prints every thread's stack on SIGABRT (faulthandler)
        proc.send_signal(signal.SIGABRT)
        try:
            proc.wait(timeout=30)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=30)
        reader.join(timeout=10)
        stacks = "".join(lines[-200:])
        pytest.fail(f"no exit within 120 s of the signal; stderr (with the threads' stacks):\n{stacks}")
    latency = time.monotonic() - sent
    reader.join(timeout=30)
    out_reader.join(timeout=30)
    return "".join(out_chunks), "".join(lines), latency


def last_line(err: str) -> str:
    """The last line of a command's stderr (the progress lines come before it)."""
    return err.rstrip("\n").rsplit("\n", 1)[-1] + "\n"
