"""What a benchmark is made of: the run context, accuracy and speed cases, and how a figure is judged."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

from frictobs.errors import InputError

__all__ = [
    "CHECKS",
    "DEFAULT_RATIO_FACTOR",
    "FORMAT_VERSION",
    "MODES",
    "AccuracyCase",
    "Case",
    "Check",
    "Context",
    "Grouped",
    "Mode",
    "SpeedCase",
    "SpeedUnit",
    "check_mode",
    "duplicate_names",
    "tolerance_text",
    "within",
]

#: A speed ratio fails :func:`~frictobs.bench.compare` when it is below the baseline's ratio
#: divided by this.
DEFAULT_RATIO_FACTOR = 3.0
#: Version of the JSON layout of :meth:`~frictobs.bench.BenchReport.to_dict`.
FORMAT_VERSION = 1
#: Run modes: "quick" (CI, about a minute) and "full" (more problems and repeats).
MODES: tuple[str, ...] = ("quick", "full")

Mode = Literal["quick", "full"]
Check = Literal["close", "at_most", "at_least"]
#: The ways a figure is judged against its reference.
CHECKS = ("close", "at_most", "at_least")


def check_mode(mode: str) -> None:
    """Raise :class:`InputError` unless ``mode`` is one of :data:`MODES`."""
    if mode not in MODES:
        raise InputError(f"mode must be one of {MODES}, received {mode!r}")


def duplicate_names(names: Iterable[str]) -> list[str]:
    """The names that occur more than once, sorted."""
    names = list(names)
    return sorted({n for n in names if names.count(n) > 1})


# -- execution context -------------------------------------------------------------------------
class Context:
    """What a case function receives: the run mode and a memo shared by the cases of one run.

    ``ctx.memo(key, fn)`` computes ``fn()`` once per run (an exception too is remembered and
    raised again), so that several figures can come from one synthesis or simulation.
    """

    def __init__(self, mode: Mode) -> None:
        self.mode = mode
        self._memo: dict[Any, tuple[bool, Any]] = {}

    @property
    def full(self) -> bool:
        """True in full mode."""
        return self.mode == "full"

    def memo(self, key: Any, fn: Callable[[], Any]) -> Any:
        """``fn()``, computed at most once per run for ``key``."""
        if key not in self._memo:
            try:
                self._memo[key] = (True, fn())
            except Exception as exc:
                self._memo[key] = (False, exc)
        ok, value = self._memo[key]
        if not ok:
            raise value
        return value


# -- cases -------------------------------------------------------------------------------------
class Grouped:
    """Mixin of the cases and results: ``group``, the first part of the dotted ``name``."""

    __slots__ = ()
    name: str

    @property
    def group(self) -> str:
        return self.name.split(".", 1)[0]


@dataclass(frozen=True)
class AccuracyCase(Grouped):
    """One figure, its reference and tolerance.

    Attributes
    ----------
    name : str
        Dotted name; the first part is the group (``paper``, ``synthesis``, ...).
    compute : callable
        ``compute(ctx) -> float``.
    reference : float or None
        The value the figure must match; None: the baseline's value is the reference.
    check : {"close", "at_most", "at_least"}
        How the figure is judged against the reference.
    atol, rtol : float
        Tolerance ``atol + rtol |reference|``.
    unit : str
        Unit of the figure.
    source : str
        Where the reference comes from.
    quick : bool
        Part of the quick mode (every case is part of the full mode).
    """

    name: str
    compute: Callable[[Context], float] = field(repr=False)
    reference: float | None
    check: Check = "close"
    atol: float = 0.0
    rtol: float = 0.0
    unit: str = ""
    source: str = ""
    quick: bool = True

    def __post_init__(self) -> None:
        if self.check not in CHECKS:
            raise InputError(f"check must be one of {CHECKS}, received {self.check!r}")
        if not (self.atol >= 0 and self.rtol >= 0):
            raise InputError(f"tolerances must be >= 0, received atol={self.atol}, rtol={self.rtol}")


@dataclass(frozen=True)
class SpeedUnit:
    """One piece of a speed workload: the path and its baseline on the same input."""

    label: str
    path: Callable[[], Any] = field(repr=False)
    baseline: Callable[[], Any] = field(repr=False)


@dataclass(frozen=True)
class SpeedCase(Grouped):
    """A path timed against its baseline in the same run.

    Attributes
    ----------
    name : str
        Dotted name; the first part is the group.
    path, baseline : str
        What is measured and what it is measured against.
    units : callable
        ``units(ctx) -> list[SpeedUnit]`` (untimed set-up; the workload may depend on
        ``ctx.mode``).
    repeats : (int, int)
        Timed repeats in quick and in full mode.
    agree : callable, optional
        ``agree(path_output, baseline_output) -> str | None``: a message when the two
        disagree (then the case is an error), None when they agree.
    quick : bool
        Part of the quick mode.
    """

    name: str
    path: str
    baseline: str
    units: Callable[[Context], Sequence[SpeedUnit]] = field(repr=False)
    repeats: tuple[int, int] = (3, 7)
    agree: Callable[[Any, Any], str | None] | None = field(default=None, repr=False)
    quick: bool = True


Case = AccuracyCase | SpeedCase


# -- judging a figure --------------------------------------------------------------------------
def within(value: float, reference: float, check: str, atol: float, rtol: float) -> bool:
    """Whether ``value`` satisfies ``check`` against ``reference`` with tolerance ``atol + rtol |ref|``."""
    if not (math.isfinite(value) and math.isfinite(reference)):
        return False
    tol = atol + rtol * abs(reference)
    if check == "close":
        return abs(value - reference) <= tol
    if check == "at_most":
        return value <= reference + tol
    return value >= reference - tol


def tolerance_text(check: str, atol: float, rtol: float) -> str:
    """The tolerance as the table shows it: ``±1e-3``, ``<= ref + 0.1%``, ``>= ref``."""
    parts = []
    if atol:
        parts.append(f"{atol:.3g}")
    if rtol:
        parts.append(f"{100 * rtol:.3g}%")
    tol = " + ".join(parts) if parts else "0"
    if check == "close":
        return f"±{tol}"
    if check == "at_most":
        return "<= ref" + ("" if tol == "0" else f" + {tol}")
    return ">= ref" + ("" if tol == "0" else f" - {tol}")
