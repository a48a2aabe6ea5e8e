"""Atomic file output: a file is either written whole or left as it was.

Every file frictobs writes (``--out``, ``--csv``, ``--plot``, exports) goes through
:func:`atomic_path`: the content is written to a temporary file in the same folder, flushed to
disk and then renamed over the target, so that a failed write (a full disk, a file-size limit,
an interrupt) never leaves a truncated file, and two concurrent writers never interleave.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

from frictobs.errors import InputError

__all__ = ["atomic_path", "write_bytes", "write_text"]


@contextlib.contextmanager
def atomic_path(path: str | Path, *, what: str = "file") -> Iterator[Path]:
    """Yield a temporary path next to ``path``; on success it replaces ``path``.

    The caller writes the temporary file (``savefig``, ``write_text``...). If the block
    raises, or the file cannot be flushed or renamed, the temporary file is removed, the
    target keeps its previous content, and an :class:`~frictobs.errors.InputError` names the
    file (a ``KeyboardInterrupt`` is re-raised as is, after the clean-up).
    """
    target = Path(path)
    folder = target.parent if str(target.parent) else Path(".")
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    except OSError as exc:
        raise InputError(f"cannot write {what} {str(target)!r}: {exc.strerror or exc}") from None
    os.close(fd)
    tmp = Path(tmp_name)
    _set_mode(tmp, target)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, target)
    except OSError as exc:
        _remove(tmp)
        raise InputError(f"cannot write {what} {str(target)!r}: {exc.strerror or exc}") from None
    except BaseException:
        _remove(tmp)
        raise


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
    """Write ``text`` (UTF-8) to ``path`` atomically; returns the path."""
    with atomic_path(path, what=what) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_bytes(path: str | Path, data: bytes, *, what: str = "file") -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_path(path, what=what) as tmp:
        tmp.write_bytes(data)
    return Path(path)
