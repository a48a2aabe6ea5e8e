"""Every file the command writes is written whole or not at all: under a file-size limit
(RLIMIT_FSIZE) the write fails with one line and exit 2, the previous file is left as it was
and no temporary file remains. Special targets (devices, FIFOs, symbolic links, read-only
files) are written through, followed or refused, never replaced (issue 18, item 9), and all
outputs of one command are committed together or none (item 10)."""

from __future__ import annotations

import json
import os
import pty
import stat
import subprocess
import sys
import threading
import time
import tty
from pathlib import Path

import pytest

from frictobs.errors import InputError
from frictobs.io.atomic import output_transaction, write_text

from .cli_runner import run
from .friction_cases import frictobs_subprocess
from .sim_designs import arm_design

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


# --- issue 18, item 9: outputs onto special files ---------------------------------------------


REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def design_file(arm, tmp_path_factory):
    path = tmp_path_factory.mktemp("special") / "design.json"
    path.write_text(arm_design(arm, 98.0, (100.0, 80.0)).to_json())
    return path


def _export(capsys, design_file, out) -> tuple[int, str, str]:
    return run(
        capsys, "export", "--design", str(design_file), "--rate", "5000", "--format", "c", "--out", str(out)
    )


@pytest.fixture(scope="module")
def header_text(design_file):
    """The header on stdout (no --out): what every write-through must deliver byte for byte."""
    res = subprocess.run(
        [sys.executable, "-m", "frictobs.cli", "export", "--design", str(design_file), "--rate", "5000",
         "--format", "c"], capture_output=True, check=True,
    )  # fmt: skip
    assert res.stdout.startswith(b"/* frictobs") and len(res.stdout) > 4000
    return res.stdout


def _drain(fd_or_path, sink: list[bytes]) -> threading.Thread:
    def reader() -> None:
        if isinstance(fd_or_path, int):
            while True:
                try:
                    chunk = os.read(fd_or_path, 65536)
                except OSError:  # the pty's other side closed
                    return
                if not chunk:
                    return
                sink.append(chunk)
        else:
            with open(fd_or_path, "rb") as fh:
                sink.append(fh.read())

    t = threading.Thread(target=reader, daemon=True)
    t.start()
    return t


def test_item9_out_onto_a_character_device_node_keeps_the_device(capsys, tmp_path, design_file):
    """`mknod x c 1 3` (a /dev/null node): export writes through it; it stays a device."""
    if os.geteuid() != 0:
        pytest.skip("mknod of a character device needs root")
    node = tmp_path / "x"
    os.mknod(node, stat.S_IFCHR | 0o666, os.makedev(1, 3))
    code, out, err = _export(capsys, design_file, node)
    assert code == 0, err
    st = os.lstat(node)
    assert stat.S_ISCHR(st.st_mode) and st.st_rdev == os.makedev(1, 3)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x"]
    assert f"wrote {node}" in out


def test_item9_out_onto_a_terminal_writes_the_bytes_through(capsys, tmp_path, design_file, header_text):
    """A pseudo-terminal (a character device) receives exactly the header's bytes."""
    master, slave = pty.openpty()
    try:
        tty.setraw(slave)  # no newline translation: the bytes as written
        name = os.ttyname(slave)
        got: list[bytes] = []
        reader = _drain(master, got)
        code, _, err = _export(capsys, design_file, name)
        assert code == 0, err
        deadline = time.monotonic() + 30
        while sum(map(len, got)) < len(header_text) and time.monotonic() < deadline:
            time.sleep(0.01)
        assert b"".join(got) == header_text
        assert stat.S_ISCHR(os.stat(name).st_mode)
    finally:
        os.close(slave)
        os.close(master)
    reader.join(timeout=5)


def test_item9_out_onto_a_fifo_writes_through_to_its_reader(capsys, tmp_path, design_file, header_text):
    fifo = tmp_path / "ctl.h"
    os.mkfifo(fifo)
    got: list[bytes] = []
    reader = _drain(fifo, got)
    code, _, err = _export(capsys, design_file, fifo)
    assert code == 0, err
    reader.join(timeout=30)
    assert b"".join(got) == header_text
    assert stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ctl.h"]


def test_item9_out_onto_a_symlink_replaces_the_file_it_points_to(capsys, tmp_path, design_file, header_text):
    real = tmp_path / "real.h"
    real.write_text("previous\n")
    link = tmp_path / "link.h"
    link.symlink_to("real.h")
    code, _, err = _export(capsys, design_file, link)
    assert code == 0, err
    assert link.is_symlink() and os.readlink(link) == "real.h"
    assert real.read_bytes() == header_text
    dangling = tmp_path / "dangling.h"
    dangling.symlink_to("made.h")  # a link to a name that does not exist yet: followed, created
    code, _, err = _export(capsys, design_file, dangling)
    assert code == 0, err
    assert dangling.is_symlink() and (tmp_path / "made.h").read_bytes() == header_text
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dangling.h", "link.h", "made.h", "real.h"]


def test_item9_out_onto_a_read_only_file_is_refused(capsys, tmp_path, design_file):
    """chmod 0444: refused (for root too, whom the permission bits do not stop), left as it was."""
    target = tmp_path / "ro.h"
    target.write_text("previous\n")
    target.chmod(0o444)
    code, _, err = _export(capsys, design_file, target)
    assert code == 2 and err.count("\n") == 1 and "read-only" in err and str(target) in err
    assert target.read_text() == "previous\n" and stat.S_IMODE(target.stat().st_mode) == 0o444
    link = tmp_path / "to_ro.h"
    link.symlink_to(target)  # through a link as well
    code, _, err = _export(capsys, design_file, link)
    assert code == 2 and "read-only" in err and target.read_text() == "previous\n"
    with pytest.raises(InputError, match="read-only"):
        write_text(target, "x", what="file")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ro.h", "to_ro.h"]


def test_item9_out_onto_a_directory_or_a_socket_is_refused(capsys, tmp_path, design_file):
    import socket

    folder = tmp_path / "dir"
    folder.mkdir()
    code, _, err = _export(capsys, design_file, folder)
    assert code == 2 and err.count("\n") == 1 and "directory" in err and folder.is_dir()
    sock_path = tmp_path / "s.sock"
    with socket.socket(socket.AF_UNIX) as sock:
        sock.bind(str(sock_path))
        code, _, err = _export(capsys, design_file, sock_path)
    assert code == 2 and "socket" in err and stat.S_ISSOCK(os.lstat(sock_path).st_mode)


# --- issue 18, item 10: one command's outputs are committed together, or none -------------------

ARM_CSV = REPO / "examples" / "arm_friction.csv"

#: (argv, the data option, its file name, the plot function the command calls: module, name)
COMMANDS = {
    "synthesize": (("synthesize", "--max-pole-radius", "20", "--no-knee"), "--out", "d.json",
                   ("frictobs.plotting.certificate", "plot_design")),
    "fit": (("fit", str(ARM_CSV), "--inertia", "0.026", "--name", "arm"), "--out", "plant.toml",
            ("frictobs.plotting.identification", "plot_fit")),
    "simulate": (("simulate", "--T", "0.5"), "--csv", "run.csv",
                 ("frictobs.plotting.simulation", "plot_response")),
    "sweep": (("sweep", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9", "--vary", "scale=0.9:1.1:2",
               "--T", "0.5", "--quiet"), "--out", "table.csv", ("frictobs.plotting.sweep", "plot_sweep")),
}  # fmt: skip

PREVIOUS = "previous content\n"


@pytest.mark.parametrize("name", list(COMMANDS))
def test_item10_a_failed_plot_leaves_the_other_outputs_as_they_were(capsys, tmp_path, name):
    argv, option, file_name, _ = COMMANDS[name]
    data = tmp_path / file_name
    data.write_text(PREVIOUS)
    code, _, err = run(capsys, *argv, option, str(data), "--plot", "/nonexistent/x.png")
    assert code == 2 and err.count("\n") == 1, err
    assert "cannot write figure '/nonexistent/x.png'" in err
    assert data.read_text() == PREVIOUS
    assert [p.name for p in tmp_path.iterdir()] == [file_name]  # no temporary file left
    # the same command with a writable figure replaces both
    figure = tmp_path / "f.png"
    code, _, err = run(capsys, *argv, option, str(data), "--plot", str(figure))
    assert code == 0, err
    assert data.read_text() != PREVIOUS and figure.read_bytes().startswith(b"\x89PNG")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([file_name, "f.png"])


def _signal_during_plot(monkeypatch, name: str, sig: int) -> None:
    """The command's plot function sends ``sig`` to this process once it has drawn (and
    staged) its figure: a real signal, delivered while the command is inside its plot."""
    import importlib

    _, _, _, (module_name, func) = COMMANDS[name]
    target = importlib.import_module(module_name)
    original = getattr(target, func)

    def plot_then_signal(*a, **k):
        original(*a, **k)
        os.kill(os.getpid(), sig)
        time.sleep(5)  # the handler raises here, at the latest
        raise AssertionError("the signal was not delivered")

    monkeypatch.setattr(target, func, plot_then_signal)


@pytest.mark.parametrize("sig", ["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("name", list(COMMANDS))
def test_item10_a_signal_during_the_plot_leaves_every_output_as_it_was(
    capsys, monkeypatch, tmp_path, name, sig
):
    import signal

    argv, option, file_name, _ = COMMANDS[name]
    data, figure = tmp_path / file_name, tmp_path / "f.png"
    data.write_text(PREVIOUS)
    figure.write_text(PREVIOUS)
    _signal_during_plot(monkeypatch, name, getattr(signal, sig))
    code, _, err = run(capsys, *argv, option, str(data), "--plot", str(figure))
    assert code == {"SIGINT": 130, "SIGTERM": 143}[sig], err
    assert data.read_text() == PREVIOUS and figure.read_text() == PREVIOUS
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([file_name, "f.png"])


def test_item10_sigterm_while_the_commit_waits_for_a_fifo_reader_commits_nothing(tmp_path):
    """A real process: `synthesize --out d.json --plot fifo.png` stages d.json, then waits in
    the commit for a reader of the FIFO that never comes; SIGTERM there leaves d.json as it was
    and removes both temporary files (the figure's is in TMPDIR)."""
    import signal

    data, fifo, tmp = tmp_path / "d.json", tmp_path / "fifo.png", tmp_path / "tmpdir"
    data.write_text(PREVIOUS)
    os.mkfifo(fifo)
    tmp.mkdir()
    proc = subprocess.Popen(
        [sys.executable, "-m", "frictobs.cli", "synthesize", "--max-pole-radius", "20", "--no-knee",
         "--out", str(data), "--plot", str(fifo)],
        env={**os.environ, "TMPDIR": str(tmp)}, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        staged = [p.name for p in tmp_path.iterdir() if p.name.startswith(".d.json.")]
        # the figure's own staged file (not any entry: tempfile probes TMPDIR with a file of its
        # own when first asked for it, and a signal then would leave that probe behind)
        figure = [p.name for p in tmp.iterdir() if p.name.startswith(".fifo.png.")]
        if staged and figure:  # both outputs staged: the command is committing
            break
        time.sleep(0.05)
    assert proc.poll() is None, proc.communicate()
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    assert err.endswith("frictobs: terminated\n") and "Traceback" not in err
    assert data.read_text() == PREVIOUS and stat.S_ISFIFO(os.lstat(fifo).st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.json", "fifo.png", "tmpdir"]
    assert list(tmp.iterdir()) == []


def test_item10_outside_a_command_each_write_is_its_own_transaction(tmp_path):
    """The library's writers put a file in place at once; inside ``output_transaction`` they
    wait for the end of the block, and an exception in it removes every staged file."""
    a, b = tmp_path / "a.txt", tmp_path / "b.txt"
    write_text(a, "one\n")
    assert a.read_text() == "one\n"
    with pytest.raises(RuntimeError), output_transaction():
        write_text(a, "two\n")
        write_text(b, "two\n")
        assert a.read_text() == "one\n" and not b.exists()
        raise RuntimeError("a later step fails")
    assert a.read_text() == "one\n" and not b.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]
    with output_transaction():
        write_text(a, "three\n")
        write_text(b, "three\n")
        assert a.read_text() == "one\n"
    assert a.read_text() == b.read_text() == "three\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.txt", "b.txt"]
