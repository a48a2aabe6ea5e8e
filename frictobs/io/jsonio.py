"""Strict JSON in and out: NaN becomes null and infinities strings on output; unreadable,
undecodable or malformed input files become one-line :class:`~frictobs.errors.InputError`s.

Every input file of frictobs (plant, design, fit, controller and data files) is read by
:func:`read_input_bytes`: only a regular file (a device such as ``/dev/zero`` would never end,
a FIFO without a writer would block forever), and at most :data:`MAX_INPUT_BYTES` of it."""

from __future__ import annotations

import json
import math
import os
import stat
from pathlib import Path
from typing import Any

from frictobs.errors import InputError

__all__ = ["MAX_INPUT_BYTES", "dumps", "jsonable", "read_input_bytes", "read_json"]

#: [bytes] the largest input file read (a design or plant file has a few kB; a data file of a
#: million rows about 40 MB).
MAX_INPUT_BYTES = 256 * 1024 * 1024


def jsonable(x: Any) -> Any:
    """``x`` with numpy arrays as lists, NaN as None and +-inf as "inf"/"-inf" (strict JSON)."""
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if hasattr(x, "tolist"):
        return jsonable(x.tolist())
    if hasattr(x, "value") and hasattr(type(x), "__members__"):  # an Enum
        return x.value
    return x


def dumps(obj: Any, **kwargs: Any) -> str:
    """Strict JSON text of ``obj`` (see :func:`jsonable`)."""
    kwargs.setdefault("indent", 2)
    return json.dumps(jsonable(obj), allow_nan=False, **kwargs)


def read_input_bytes(
    path: str | Path,
    *,
    what: str = "file",
    limit: int = MAX_INPUT_BYTES,
    error: type[InputError] = InputError,
) -> bytes:
    """The content of the regular file ``path``, at most ``limit`` bytes.

    The file is opened without blocking (a FIFO is refused, not waited on) and checked with
    ``fstat`` on the open descriptor, so what is read is what was checked.

    Raises
    ------
    InputError (or ``error``, a subclass)
        ``path`` is not a str or Path, cannot be opened or read, is not a regular file (a
        device, a FIFO, a socket, a folder), or is larger than ``limit`` bytes.
    """
    if not isinstance(path, (str, os.PathLike)):
        raise error(f"a {what} is named by a path (str or Path), received {path!r}")
    name = str(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise error(f"cannot read {what} {name!r}: {exc.strerror or exc}") from None
    except ValueError as exc:  # an embedded NUL character
        raise error(f"cannot read {what} {name!r}: {exc}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            kind = _kind(info.st_mode)
            raise error(f"{what} {name!r} is {kind}, not a regular file; give the path of a file")
        if info.st_size > limit:
            raise error(f"{what} {name!r} has {info.st_size} bytes, more than the {limit} a {what} may have")
        os.set_blocking(fd, True)
        chunks, total = [], 0
        while True:
            part = os.read(fd, min(1 << 20, limit + 1 - total))
            if not part:
                break
            chunks.append(part)
            total += len(part)
            if total > limit:  # the file grew while it was read
                raise error(f"{what} {name!r} has more than the {limit} bytes a {what} may have")
        return b"".join(chunks)
    except OSError as exc:
        raise error(f"cannot read {what} {name!r}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


def _kind(mode: int) -> str:
    for test, kind in ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISBLK, "a block device"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISSOCK, "a socket")):  # fmt: skip
        if test(mode):
            return kind
    return "a special file"


def read_json(path: str | Path, *, what: str = "JSON file") -> Any:
    """Parse a JSON file; any failure is an InputError that names the file and the cause."""
    name = str(path)
    raw = read_input_bytes(path, what=what)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{what} {name!r} is not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{what} {name!r} is not valid JSON: {exc}") from None
    except ValueError as exc:  # an integer of more than sys.get_int_max_str_digits() digits
        raise InputError(f"{what} {name!r} holds a number that cannot be read: {_first(exc)}") from None
    except RecursionError:
        raise InputError(f"{what} {name!r} is nested too deeply to be a frictobs file") from None


def _first(exc: BaseException) -> str:
    """The first sentence of an exception's message."""
    return str(exc).split(";")[0].strip()
