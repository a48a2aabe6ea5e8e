"""Strict JSON in and out: NaN becomes null and infinities strings on output; unreadable,
undecodable or malformed input files become one-line :class:`~frictobs.errors.InputError`s."""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

from frictobs.errors import InputError

__all__ = ["dumps", "jsonable", "read_json"]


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


def read_json(path: str | Path, *, what: str = "JSON file") -> Any:
    """Parse a JSON file; any failure is an InputError that names the file and the cause."""
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"a {what} is named by a path (str or Path), received {path!r}")
    name = str(path)
    try:
        raw = Path(path).read_bytes()
    except OSError as exc:
        raise InputError(f"cannot read {what} {name!r}: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InputError(f"{what} {name!r} is not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"{what} {name!r} is not valid JSON: {exc}") from None
    except RecursionError:
        raise InputError(f"{what} {name!r} is nested too deeply to be a frictobs file") from None
