"""Progress bars on stderr (tqdm), shown only when stderr is a terminal."""

from __future__ import annotations

import sys
from typing import Any

__all__ = ["bar", "counted", "step_progress"]


def bar(total: float, *, unit: str, enabled: bool = True, desc: str | None = None) -> Any | None:
    """A tqdm bar on stderr, or None when not ``enabled``, stderr is not a terminal, or tqdm
    is not installed."""
    if not enabled or not sys.stderr.isatty():
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, unit=unit, desc=desc, file=sys.stderr, leave=False, dynamic_ncols=True)


def step_progress(desc: str) -> tuple[Any, Any]:
    """``(callback, bar)``: ``callback(done, total)`` drives a bar of integration steps (the
    ``progress`` of the simulation functions); both None when no bar is shown. Close the bar."""
    b = bar(0, unit="step", desc=desc, enabled=True)
    if b is None:
        return None, None

    def callback(done: int, total: int) -> None:
        if b.total != total:
            b.total = total
        b.update(done - b.n)

    return callback, b


def counted(total: int, *, unit: str, desc: str, enabled: bool = True) -> tuple[Any, Any]:
    """``(callback, bar)``: ``callback(name)``, called before each of ``total`` items, advances a
    bar past the previous item and shows ``name``; both None when no bar is shown."""
    b = bar(total, unit=unit, desc=desc, enabled=enabled)
    if b is None:
        return None, None
    started = []

    def callback(name: str) -> None:
        if started:
            b.update(1)
        started.append(name)
        b.set_postfix_str(name, refresh=True)

    return callback, b
