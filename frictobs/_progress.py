"""Progress on stderr: a tqdm bar on a terminal, or plain lines for logs.

``mode`` is one of :data:`MODES`: ``"auto"`` shows a bar when stderr is a terminal and nothing
otherwise, ``"bar"`` always a bar (when tqdm is installed), ``"lines"`` one line
``<desc>: <done> of <total> <unit>s (<percent> %)`` at the first update and then at most one every
:data:`LINE_INTERVAL` seconds (for logs and for programs that watch a run), ``"off"`` nothing.
"""

from __future__ import annotations

import contextlib
import logging
import sys
import time
from collections.abc import Iterator
from typing import Any

from frictobs.errors import InputError

__all__ = ["LINE_INTERVAL", "MODES", "bar", "counted", "notices", "shows", "step_progress"]

MODES = ("auto", "bar", "lines", "off")

#: Seconds between two progress lines (the first is printed at the first update).
LINE_INTERVAL = 2.0


class _Lines:
    """The part of tqdm's interface the commands use, printing plain lines on stderr."""

    def __init__(self, total: float, *, unit: str, desc: str | None) -> None:
        self.total, self.n, self.unit, self.desc = total, 0, unit, desc or "progress"
        self._last: float | None = None
        self._postfix = ""

    def update(self, k: float = 1) -> None:
        self.n += k
        now = time.monotonic()
        if self._last is None or now - self._last >= LINE_INTERVAL or self.n >= self.total:
            self._last = now
            self._print()

    def set_postfix_str(self, s: str, refresh: bool = True) -> None:
        self._postfix = s

    def close(self) -> None:
        return None

    def _print(self) -> None:
        pct = f" ({100.0 * self.n / self.total:.1f} %)" if self.total else ""
        tail = f" [{self._postfix}]" if self._postfix else ""
        print(
            f"{self.desc}: {self.n:g} of {self.total:g} {self.unit}s{pct}{tail}", file=sys.stderr, flush=True
        )


def _check_mode(mode: str) -> str:
    if mode not in MODES:
        raise InputError(f"progress must be one of {', '.join(MODES)}, received {mode!r}")
    return mode


def shows(mode: str) -> bool:
    """Whether ``mode`` shows progress on this process's stderr."""
    mode = _check_mode(mode)
    return mode == "lines" or (mode != "off" and sys.stderr.isatty())


@contextlib.contextmanager
def notices(mode: str, *, prefix: str) -> Iterator[None]:
    """While the block runs, the INFO messages of the ``frictobs`` logger (e.g. that the
    simulation kernel is being compiled) are printed on stderr as ``<prefix>: <message>`` when
    ``mode`` shows progress; nothing changes otherwise. The logger is put back afterwards."""
    if not shows(mode):
        yield
        return
    logger = logging.getLogger("frictobs")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(f"{prefix}: %(message)s"))
    level = logger.level
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(level)


def bar(total: float, *, unit: str, mode: str = "auto", desc: str | None = None) -> Any | None:
    """A progress object on stderr for ``total`` units (tqdm's ``update``/``close`` interface),
    or None when ``mode`` shows nothing (``"off"``, or ``"auto"`` when stderr is not a terminal,
    or a bar without tqdm installed)."""
    mode = _check_mode(mode)
    if mode == "off" or (mode == "auto" and not sys.stderr.isatty()):
        return None
    if mode == "lines":
        return _Lines(total, unit=unit, desc=desc)
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=total, unit=unit, desc=desc, file=sys.stderr, leave=False, dynamic_ncols=True)


def step_progress(desc: str, *, mode: str = "auto") -> tuple[Any, Any]:
    """``(callback, bar)``: ``callback(done, total)`` drives a bar of integration steps (the
    ``progress`` of the simulation functions); both None when no bar is shown. Close the bar."""
    b = bar(0, unit="step", desc=desc, mode=mode)
    if b is None:
        return None, None

    def callback(done: int, total: int) -> None:
        if b.total != total:
            b.total = total
        b.update(done - b.n)

    return callback, b


def counted(total: int, *, unit: str, desc: str, mode: str = "auto") -> tuple[Any, Any]:
    """``(callback, bar)``: ``callback(name)``, called before each of ``total`` items, advances a
    bar past the previous item and shows ``name``; both None when no bar is shown."""
    b = bar(total, unit=unit, desc=desc, mode=mode)
    if b is None:
        return None, None
    started = []

    def callback(name: str) -> None:
        if started:
            b.update(1)
        started.append(name)
        b.set_postfix_str(name, refresh=True)

    return callback, b
