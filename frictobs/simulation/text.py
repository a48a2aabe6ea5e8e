"""Number formatting of bounded width for the simulation's text reports.

Only ``g`` and ``e`` formats are used (``f`` formats print every digit of 1e230); None is
printed as "-".
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import Any

__all__ = ["num", "nums"]


def num(x: Any, spec: str = ".4g") -> str:
    """``x`` in the format ``spec`` (a ``g`` or ``e`` format), "-" for None."""
    if x is None:
        return "-"
    x = float(x)
    if not math.isfinite(x):
        return str(x)
    if spec[-1] not in "geGE":
        raise ValueError(f"num() takes g or e formats only, received {spec!r}")
    return format(x, spec)


def nums(values: Iterable[Any], spec: str = ".6g") -> str:
    """``[a, b, ...]`` with every entry in the format ``spec``."""
    flat: list[Any] = []
    for v in values:
        if isinstance(v, (list, tuple)):
            flat.extend(v)
        else:
            flat.append(v)
    return "[" + ", ".join(num(v, spec) for v in flat) + "]"
