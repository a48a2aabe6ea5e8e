"""Choosing and running cases: the built-in registry, selection by name, and :func:`run_cases`."""

from __future__ import annotations

import fnmatch
import math
import platform
import time
from collections.abc import Callable, Iterable, Sequence
from datetime import UTC, datetime
from importlib import metadata
from typing import Any

from frictobs.bench._accuracy import identification_cases, paper_cases, supremum_cases, synthesis_cases
from frictobs.bench._model import (
    AccuracyCase,
    Case,
    Context,
    Mode,
    SpeedCase,
    check_mode,
    duplicate_names,
    within,
)
from frictobs.bench._noise_cases import noise_cases
from frictobs.bench._results import AccuracyResult, BenchReport, SpeedResult
from frictobs.bench._speed import speed_cases
from frictobs.bench._timing import single_threaded_blas, time_interleaved
from frictobs.errors import InputError

__all__ = ["all_case_names", "cases", "run_cases", "select_cases"]


# -- the built-in cases ------------------------------------------------------------------------
def _registry() -> list[Case]:
    """Every built-in case, in the order of the report."""
    return [
        *paper_cases(), *synthesis_cases(), *supremum_cases(), *noise_cases(), *identification_cases(),
        *speed_cases(),
    ]  # fmt: skip


def all_case_names() -> tuple[str, ...]:
    """Names of every built-in case (both modes)."""
    return tuple(c.name for c in _registry())


def cases(mode: Mode = "quick", *, select: Sequence[str] | None = None) -> tuple[Case, ...]:
    """The built-in cases of a mode, optionally only those matching ``select`` (shell patterns).

    Raises
    ------
    InputError
        Unknown mode, or a pattern that matches no case of the mode.
    """
    check_mode(mode)
    chosen = [c for c in _registry() if mode == "full" or c.quick]
    return select_cases(chosen, select)


def select_cases(chosen: Sequence[Case], select: Sequence[str] | None) -> tuple[Case, ...]:
    """The cases of ``chosen`` whose names match any of the shell patterns ``select`` (None: all).

    Raises
    ------
    InputError
        A pattern that matches none of ``chosen``.
    """
    if select is None:
        return tuple(chosen)
    out = []
    for pattern in select:
        hits = [c for c in chosen if fnmatch.fnmatchcase(c.name, pattern)]
        if not hits:
            raise InputError(
                f"no case matches {pattern!r}; all_case_names() has the names (frictobs bench `list`)"
            )
        out.extend(c for c in hits if c not in out)
    return tuple(c for c in chosen if c in out)


# -- running -----------------------------------------------------------------------------------
def _error_text(exc: BaseException) -> str:
    msg = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {msg}" if msg else type(exc).__name__


def _run_accuracy(case: AccuracyCase, ctx: Context) -> AccuracyResult:
    t = time.perf_counter()
    value: float | None = None
    error = None
    try:
        value = float(case.compute(ctx))
    except Exception as exc:
        error = _error_text(exc)
    passed = None
    if error is None and case.reference is not None:
        passed = within(value, case.reference, case.check, case.atol, case.rtol)
    return AccuracyResult(
        name=case.name,
        value=value,
        reference=case.reference,
        check=case.check,
        atol=case.atol,
        rtol=case.rtol,
        unit=case.unit,
        source=case.source,
        passed=passed,
        error=error,
        seconds=time.perf_counter() - t,
    )


class _DisagreementError(Exception):
    """Path and baseline of a speed case gave different answers."""


def _run_speed(case: SpeedCase, ctx: Context, repeats: int | None) -> SpeedResult:
    t = time.perf_counter()
    reps = repeats if repeats is not None else case.repeats[0 if ctx.mode == "quick" else 1]
    base = {"name": case.name, "path": case.path, "baseline": case.baseline, "repeats": reps}
    try:
        units = list(case.units(ctx))
        timings = time_interleaved([{"path": u.path, "baseline": u.baseline} for u in units], repeats=reps)
        if case.agree is not None:
            for i, u in enumerate(units):
                for a, b in zip(timings.outputs["path"], timings.outputs["baseline"], strict=True):
                    msg = case.agree(a[i], b[i])
                    if msg:
                        raise _DisagreementError(f"{u.label}: {msg}")
        p, b = timings.median_total("path"), timings.median_total("baseline")
    except Exception as exc:
        return SpeedResult(
            **base, ratio=None, path_seconds=None, baseline_seconds=None, units=0,
            error=_error_text(exc), seconds=time.perf_counter() - t,
        )  # fmt: skip
    return SpeedResult(
        **base, ratio=b / p if p > 0 else math.inf, path_seconds=p, baseline_seconds=b, units=len(units),
        error=None, seconds=time.perf_counter() - t,
    )  # fmt: skip


def _environment() -> dict[str, Any]:
    import os

    env: dict[str, Any] = {"python": platform.python_version(), "machine": platform.machine()}
    env["system"] = platform.system()
    env["cpus"] = os.cpu_count()
    for pkg in ("frictobs", "numpy", "scipy", "cvxpy", "clarabel", "scs", "numba"):
        try:
            env[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            env[pkg] = None
    return env


def run_cases(
    selection: Iterable[Case] | None = None,
    *,
    mode: Mode = "quick",
    repeats: int | None = None,
    progress: Callable[[str], None] | None = None,
) -> BenchReport:
    """Run cases into a :class:`BenchReport`; a case that raises is reported, never raised.

    Parameters
    ----------
    selection : iterable of AccuracyCase / SpeedCase, optional
        Default: :func:`cases` of ``mode``. Add :func:`plant_cases` for user plants.
    mode : {"quick", "full"}
        Sets the speed workloads and repeats (and the default selection).
    repeats : int, optional
        Override the timed repeats of every speed case (at least 1).
    progress : callable, optional
        Called with each case's name before it runs.
    """
    check_mode(mode)
    if repeats is not None and (not isinstance(repeats, int) or repeats < 1):
        raise InputError(f"repeats must be a positive integer, received {repeats!r}")
    chosen = list(cases(mode) if selection is None else selection)
    dup = duplicate_names(c.name for c in chosen)
    if dup:
        raise InputError(f"duplicate case names {dup}")
    ctx = Context(mode)
    start = time.perf_counter()
    acc: list[AccuracyResult] = []
    spd: list[SpeedResult] = []
    pinned = 0
    for c in chosen:
        if progress is not None:
            progress(c.name)
        if isinstance(c, AccuracyCase):
            acc.append(_run_accuracy(c, ctx))
        elif isinstance(c, SpeedCase):
            with single_threaded_blas() as pinned:
                spd.append(_run_speed(c, ctx, repeats))
        else:
            raise InputError(f"not a bench case: {c!r}")
    env = _environment()
    env["blas_libraries_on_one_thread"] = pinned
    return BenchReport(
        mode=mode,
        accuracy=tuple(acc),
        speed=tuple(spd),
        seconds=time.perf_counter() - start,
        environment=env,
        created=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
    )
