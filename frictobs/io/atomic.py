"""File output that never destroys: every output is written whole, and all outputs of one
command are committed together at its end, or none.

Every file frictobs writes (``--out``, ``--csv``, ``--plot``, exports) goes through
:func:`atomic_path`. What it does depends on the target:

* a regular file (or a new name): the content is written to a temporary file in the same
  folder, flushed to disk and renamed over the target, so that a failed write (a full disk, a
  file-size limit, an interrupt) never leaves a truncated file and two writers never
  interleave. A symbolic link is followed: the file it points to is replaced and the link is
  kept. A read-only file (no write permission bit, or one this process may not write) is
  refused with an :class:`~frictobs.errors.InputError`, whoever runs the command (root too);
* a character device (``/dev/null``, a terminal) or a FIFO: the content is written through
  to it (opened for writing, without truncation or replacement; a FIFO waits for its reader,
  as a shell redirection does); it is staged in the system's temporary folder first;
* anything else (a directory, a socket, a block device) is refused.

:func:`output_transaction` groups the outputs of one command: inside it, :func:`atomic_path`
stages each output to its temporary file and :meth:`OutputTransaction.commit` (called by the
command once everything is computed, or by the transaction at the end of its block) puts them
all in place: first the write-through targets, which can fail (a full device, a closed FIFO),
then the renames, with SIGINT and SIGTERM held back until the last rename is done. If the
block raises (an error, a KeyboardInterrupt, a SIGTERM unwinding as one), every temporary file
is removed and no target is touched. The CLI runs every command inside one transaction.
Outside a transaction each :func:`atomic_path` is a transaction of its own.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import signal
import stat
import threading
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from frictobs.errors import InputError

__all__ = [
    "OutputTransaction",
    "atomic_path",
    "check_target",
    "commit_outputs",
    "output_transaction",
    "own_transaction",
    "write_bytes",
    "write_text",
]

_STREAM_CHUNK = 1 << 16


@dataclass(frozen=True)
class _Target:
    """Where an output goes: ``path`` (symbolic links resolved) and how (``"replace"`` a
    regular file or create a new one, ``"stream"`` into a character device or a FIFO)."""

    given: str
    path: Path
    how: str


def _cannot(what: str, given: str, why: str) -> InputError:
    return InputError(f"cannot write {what} {given!r}: {why}")


def check_target(path: str | Path, *, what: str = "file") -> _Target:
    """How ``path`` can be written (module docstring), or an InputError saying why not.

    Parameters
    ----------
    path : str or Path
        The output's name as given.
    what : str
        What the file is, for the message ("design file", "figure", ...).
    """
    given = str(path)
    if not given:
        raise InputError(f"cannot write {what}: the path is empty")
    target = Path(given)
    try:
        st = os.stat(target)  # follows symbolic links
    except FileNotFoundError:
        # a new file; a dangling symbolic link is followed to the name it points to
        real = Path(os.path.realpath(target)) if os.path.islink(target) else target
        return _Target(given, real, "replace")
    except OSError as exc:
        raise _cannot(what, given, exc.strerror or str(exc)) from None
    mode = st.st_mode
    if stat.S_ISREG(mode):
        if not mode & 0o222 or not os.access(target, os.W_OK):
            raise _cannot(
                what, given, "the file is read-only (no write permission); it is left as it is: "
                "make it writable (chmod u+w) or write to another name",
            )  # fmt: skip
        return _Target(given, Path(os.path.realpath(target)), "replace")
    if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
        return _Target(given, target, "stream")
    kind = (
        "a directory" if stat.S_ISDIR(mode)
        else "a block device" if stat.S_ISBLK(mode)
        else "a socket" if stat.S_ISSOCK(mode)
        else "not a regular file"
    )  # fmt: skip
    raise _cannot(
        what, given, f"it is {kind}; frictobs writes regular files (replaced whole), character "
        "devices and FIFOs (written through), and refuses to replace anything else",
    )  # fmt: skip


@dataclass
class _Staged:
    target: _Target
    tmp: Path
    what: str


class OutputTransaction:
    """The outputs of one command, staged to temporary files and committed together.

    Use :func:`output_transaction`; :func:`atomic_path` stages into the active transaction.
    """

    def __init__(self) -> None:
        self._staged: dict[Path, _Staged] = {}
        self.committed: list[str] = []

    def stage(self, target: _Target, *, what: str) -> Path:
        """A new temporary file for ``target`` (next to it, or in the temporary folder for a
        write-through target); a previous staging of the same target is discarded."""
        import tempfile

        folder = (
            None if target.how == "stream" else (target.path.parent if str(target.path.parent) else Path("."))
        )
        try:
            fd, tmp_name = tempfile.mkstemp(prefix=f".{target.path.name}.", suffix=".tmp", dir=folder)
        except OSError as exc:
            raise _cannot(what, target.given, exc.strerror or str(exc)) from None
        os.close(fd)
        tmp = Path(tmp_name)
        if target.how == "replace":
            _set_mode(tmp, target.path)
        old = self._staged.pop(target.path, None)
        if old is not None:
            _remove(old.tmp)
        self._staged[target.path] = _Staged(target, tmp, what)
        return tmp

    def discard(self, tmp: Path) -> None:
        """Forget the staged output whose temporary file is ``tmp`` and remove the file."""
        for key, s in list(self._staged.items()):
            if s.tmp == tmp:
                del self._staged[key]
        _remove(tmp)

    def rollback(self) -> None:
        """Remove every staged temporary file; no target is touched."""
        staged, self._staged = self._staged, {}
        for s in staged.values():
            _remove(s.tmp)

    def commit(self) -> list[str]:
        """Put every staged output in place (module docstring); returns the names written.

        On an error the outputs not yet in place keep their previous content and every
        temporary file is removed; the error (an InputError naming the file) is raised.
        """
        staged = list(self._staged.values())
        try:
            for s in staged:  # the targets may have changed since they were staged
                now = check_target(s.target.given, what=s.what)
                if now.how != s.target.how:
                    raise _cannot(s.what, s.target.given, "the file changed kind while the command ran")
            for s in staged:
                if s.target.how == "stream":
                    _write_through(s)
                    self._staged.pop(s.target.path, None)
                    _remove(s.tmp)
                    self.committed.append(s.target.given)
            with _signals_held():
                for s in staged:
                    if s.target.how == "replace":
                        try:
                            os.replace(s.tmp, s.target.path)
                        except OSError as exc:
                            raise _cannot(s.what, s.target.given, exc.strerror or str(exc)) from None
                        self._staged.pop(s.target.path, None)
                        self.committed.append(s.target.given)
        finally:
            self.rollback()
        return list(self.committed)


_ACTIVE: contextvars.ContextVar[OutputTransaction | None] = contextvars.ContextVar(
    "frictobs_output_transaction", default=None
)


@contextlib.contextmanager
def output_transaction() -> Iterator[OutputTransaction]:
    """A block whose outputs are committed together when it ends normally (or earlier by
    :meth:`OutputTransaction.commit`) and none of them when it raises (module docstring).

    Nested blocks join the outer transaction.
    """
    outer = _ACTIVE.get()
    if outer is not None:
        yield outer
        return
    txn = OutputTransaction()
    token = _ACTIVE.set(txn)
    try:
        yield txn
        txn.commit()
    finally:
        txn.rollback()
        _ACTIVE.reset(token)


@contextlib.contextmanager
def own_transaction() -> Iterator[OutputTransaction]:
    """A transaction of its own, apart from the active one: for files that are no output of
    the command (a cache), committed when the block ends whether or not the command succeeds."""
    token = _ACTIVE.set(None)
    try:
        with output_transaction() as txn:
            yield txn
    finally:
        _ACTIVE.reset(token)


def commit_outputs() -> list[str]:
    """Commit the outputs staged so far in the active transaction (a command calls it once
    everything is computed, before it says what it wrote); [] outside a transaction."""
    txn = _ACTIVE.get()
    return [] if txn is None else txn.commit()


@contextlib.contextmanager
def atomic_path(path: str | Path, *, what: str = "file") -> Iterator[Path]:
    """Yield a temporary path to write the output ``path`` to (module docstring).

    The caller writes the temporary file (``savefig``, ``write_text``...). When the block
    ends normally the file is flushed and staged in the active :func:`output_transaction`, or,
    outside one, put in place at once. If the block raises, or the file cannot be flushed or
    put in place, the temporary file is removed, the target keeps its previous content, and an
    :class:`~frictobs.errors.InputError` names the file (a ``KeyboardInterrupt`` is re-raised
    as is, after the clean-up).

    Parameters
    ----------
    path : str or Path
        The output: a regular file (replaced whole; a symbolic link is followed), a new name,
        a character device or a FIFO (written through).
    what : str
        What the file is, for messages.
    """
    target = check_target(path, what=what)
    with output_transaction() as txn:
        tmp = txn.stage(target, what=what)
        try:
            yield tmp
            with open(tmp, "rb+") as fh:
                os.fsync(fh.fileno())
        except OSError as exc:
            txn.discard(tmp)
            raise _cannot(what, target.given, exc.strerror or str(exc)) from None
        except BaseException:
            txn.discard(tmp)
            raise


def _write_through(s: _Staged) -> None:
    """Copy the staged content into the character device or FIFO (no truncation, no
    creation; a FIFO's open waits for a reader)."""
    try:
        fd = os.open(s.target.path, os.O_WRONLY | os.O_NOCTTY)
    except OSError as exc:
        raise _cannot(s.what, s.target.given, exc.strerror or str(exc)) from None
    try:
        mode = os.fstat(fd).st_mode
        if not (stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)):
            raise _cannot(s.what, s.target.given, "the file changed kind while the command ran")
        with open(s.tmp, "rb") as src:
            while chunk := src.read(_STREAM_CHUNK):
                view = memoryview(chunk)
                while view:
                    view = view[os.write(fd, view) :]
    except OSError as exc:
        raise _cannot(s.what, s.target.given, exc.strerror or str(exc)) from None
    finally:
        os.close(fd)


@contextlib.contextmanager
def _signals_held() -> Iterator[None]:
    """SIGINT and SIGTERM are delivered after the block (the renames of a commit are not
    split by an interrupt); in a thread other than the main one nothing changes."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _set_mode(tmp: Path, target: Path) -> None:
    """Give the temporary file the permissions a plain ``open(target, "w")`` would give
    (mkstemp creates it 0600): the target's own mode, or 0666 minus the umask."""
    try:
        mode = target.stat().st_mode & 0o7777
    except OSError:
        umask = os.umask(0)
        os.umask(umask)
        mode = 0o666 & ~umask
    with contextlib.suppress(OSError):
        os.chmod(tmp, mode)


def _remove(tmp: Path) -> None:
    with contextlib.suppress(FileNotFoundError):
        tmp.unlink()


def write_text(path: str | Path, text: str, *, what: str = "file") -> Path:
    """Write ``text`` (UTF-8) to ``path`` through :func:`atomic_path`; returns the path."""
    with atomic_path(path, what=what) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_bytes(path: str | Path, data: bytes, *, what: str = "file") -> Path:
    """Write ``data`` to ``path`` through :func:`atomic_path`; returns the path."""
    with atomic_path(path, what=what) as tmp:
        tmp.write_bytes(data)
    return Path(path)
