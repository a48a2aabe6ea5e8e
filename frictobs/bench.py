"""Regression benchmarks: accuracy against the paper and speed against baselines (``frictobs bench``).

Two kinds of cases, each with a dotted name whose first part is its group:

* **Accuracy cases** compute one figure and judge it against a reference with a tolerance
  (:class:`AccuracyCase`). The reference is either known in the run (a number of the paper,
  a closed form, an independent exact test), or, for figures that have no closed form (the
  decay rates of the seeded random plants, a user's plant), the value recorded in a
  baseline file: such a figure is ``recorded`` by a run and judged by :func:`compare`.
  A check is ``close`` (``|value - ref| <= atol + rtol |ref|``), ``at_most``
  (``value <= ref + tol``) or ``at_least`` (``value >= ref - tol``).
* **Speed cases** time a path and its baseline on the same workload in the same process,
  interleaved (unit by unit, alternating which of the two goes first), after one warm-up
  call of each (:class:`SpeedCase`). The figure is the ratio ``median baseline time / median
  path time`` over the repeats: a speed-up, larger is faster, never an absolute time. Both
  sides must give the same answer (checked on every unit); a disagreement is an error.

:func:`run_cases` runs a selection (:func:`cases`, ``mode="quick"`` for CI or ``"full"``)
into a :class:`BenchReport`; :func:`compare` judges a report against a baseline report
(a JSON file written by ``frictobs bench --out``): it fails when an accuracy figure leaves its
tolerance, when a speed ratio falls below the baseline's ratio divided by ``ratio_factor``
(default :data:`DEFAULT_RATIO_FACTOR` = 3, wide enough for the noise of a shared two-core
machine, where same-run ratios scatter by tens of per cent, and narrow enough to catch a path
that lost its advantage), when a case errs, or when a baseline case did not run.

:func:`plant_cases` turns a user's plant file into accuracy cases (its lambda, the decay rate
synthesised under fixed limits, and the exact re-verification of the designed gains), so a
lab can keep its design under regression in its own CI.

Adding a case: write a function ``ctx -> float`` (accuracy; use ``ctx.memo`` to share an
expensive computation between figures) or ``ctx -> list[SpeedUnit]`` (speed), wrap it in an
:class:`AccuracyCase` or :class:`SpeedCase` with a reference, a tolerance and the source of
the reference, and append it in :func:`_registry`. Then regenerate the baseline with
``frictobs bench --quick --out benchmarks/baseline.json``.
"""

from __future__ import annotations

import fnmatch
import json
import math
import platform
import re
import statistics
import time
from collections.abc import Callable, Collection, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any, Literal

import numpy as np

from .errors import InputError, PlantFileError
from .plant import ARM_INERTIA, Plant

__all__ = [
    "DEFAULT_RATIO_FACTOR",
    "FORMAT_VERSION",
    "MODES",
    "SYNTHESIS_PROBLEMS",
    "AccuracyCase",
    "AccuracyResult",
    "BenchReport",
    "Comparison",
    "ComparisonRow",
    "Context",
    "SpeedCase",
    "SpeedResult",
    "SpeedUnit",
    "SynthesisProblem",
    "Timings",
    "all_case_names",
    "cases",
    "compare",
    "format_report",
    "load_report",
    "plant_cases",
    "random_plant",
    "run_cases",
    "select_cases",
    "single_threaded_blas",
    "synthesis_problems",
    "time_interleaved",
    "within",
]

#: A speed ratio fails :func:`compare` when it is below the baseline's ratio divided by this.
DEFAULT_RATIO_FACTOR = 3.0
#: Version of the JSON layout of :meth:`BenchReport.to_dict`.
FORMAT_VERSION = 1
#: Run modes: "quick" (CI, about a minute) and "full" (more problems and repeats).
MODES: tuple[str, ...] = ("quick", "full")

Mode = Literal["quick", "full"]
Check = Literal["close", "at_most", "at_least"]
_CHECKS = ("close", "at_most", "at_least")

#: The paper's lambda for the arm (section V.A) [N m s/rad].
PAPER_LAMBDA = -2.572
#: Viscous coefficient the arm keeps in A, Fv- of Table I [N m s/rad].
ARM_FV = 0.079
#: Nominal gains of Table II.
NOMINAL_K = 98.0
NOMINAL_L = (100.0, 80.0)
NOMINAL_N = (-8.0, -0.9)


# -- execution context -----------------------------------------------------------------------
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
@dataclass(frozen=True)
class AccuracyCase:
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
        if self.check not in _CHECKS:
            raise InputError(f"check must be one of {_CHECKS}, received {self.check!r}")
        if not (self.atol >= 0 and self.rtol >= 0):
            raise InputError(f"tolerances must be >= 0, received atol={self.atol}, rtol={self.rtol}")

    @property
    def group(self) -> str:
        return self.name.split(".", 1)[0]


@dataclass(frozen=True)
class SpeedUnit:
    """One piece of a speed workload: the path and its baseline on the same input."""

    label: str
    path: Callable[[], Any] = field(repr=False)
    baseline: Callable[[], Any] = field(repr=False)


@dataclass(frozen=True)
class SpeedCase:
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

    @property
    def group(self) -> str:
        return self.name.split(".", 1)[0]


Case = AccuracyCase | SpeedCase


# -- results -----------------------------------------------------------------------------------
def _finite_or_none(x: float | None) -> float | None:
    return None if x is None or not math.isfinite(x) else float(x)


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


def _tolerance_text(check: str, atol: float, rtol: float) -> str:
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


@dataclass(frozen=True)
class AccuracyResult:
    """Outcome of an :class:`AccuracyCase`.

    ``passed`` is None when the case has no reference of its own (judged by :func:`compare`
    against a baseline) or when it raised (``error`` then says what happened).
    """

    name: str
    value: float | None
    reference: float | None
    check: str
    atol: float
    rtol: float
    unit: str
    source: str
    passed: bool | None
    error: str | None
    seconds: float

    @property
    def group(self) -> str:
        return self.name.split(".", 1)[0]

    @property
    def status(self) -> str:
        """``ok``, ``FAIL``, ``error`` or ``recorded`` (no reference of its own)."""
        if self.error is not None:
            return "error"
        if self.passed is None:
            return "recorded"
        return "ok" if self.passed else "FAIL"

    @property
    def tolerance(self) -> str:
        return _tolerance_text(self.check, self.atol, self.rtol)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "value": _finite_or_none(self.value),
            "reference": self.reference,
            "check": self.check,
            "atol": self.atol,
            "rtol": self.rtol,
            "unit": self.unit,
            "source": self.source,
            "passed": self.passed,
            "status": self.status,
            "error": self.error,
            "seconds": self.seconds,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> AccuracyResult:
        return cls(
            name=str(d["name"]),
            value=None if d.get("value") is None else float(d["value"]),
            reference=None if d.get("reference") is None else float(d["reference"]),
            check=_check_name(d.get("check", "close")),
            atol=float(d.get("atol", 0.0)),
            rtol=float(d.get("rtol", 0.0)),
            unit=str(d.get("unit", "")),
            source=str(d.get("source", "")),
            passed=None if d.get("passed") is None else bool(d["passed"]),
            error=None if d.get("error") is None else str(d["error"]),
            seconds=float(d.get("seconds", 0.0)),
        )


@dataclass(frozen=True)
class SpeedResult:
    """Outcome of a :class:`SpeedCase`: medians over the repeats and their ratio.

    ``ratio = baseline_seconds / path_seconds`` (larger is faster); None when the case erred.
    """

    name: str
    path: str
    baseline: str
    ratio: float | None
    path_seconds: float | None
    baseline_seconds: float | None
    repeats: int
    units: int
    error: str | None
    seconds: float

    @property
    def group(self) -> str:
        return self.name.split(".", 1)[0]

    @property
    def status(self) -> str:
        """``measured`` or ``error`` (a ratio is judged only against a baseline)."""
        return "error" if self.error is not None else "measured"

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "path": self.path,
            "baseline": self.baseline,
            "ratio": _finite_or_none(self.ratio),
            "path_seconds": _finite_or_none(self.path_seconds),
            "baseline_seconds": _finite_or_none(self.baseline_seconds),
            "repeats": self.repeats,
            "units": self.units,
            "status": self.status,
            "error": self.error,
            "seconds": self.seconds,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SpeedResult:
        def opt(key: str) -> float | None:
            return None if d.get(key) is None else float(d[key])

        return cls(
            name=str(d["name"]),
            path=str(d.get("path", "")),
            baseline=str(d.get("baseline", "")),
            ratio=opt("ratio"),
            path_seconds=opt("path_seconds"),
            baseline_seconds=opt("baseline_seconds"),
            repeats=int(d.get("repeats", 0)),
            units=int(d.get("units", 0)),
            error=None if d.get("error") is None else str(d["error"]),
            seconds=float(d.get("seconds", 0.0)),
        )


def _check_name(x: Any) -> str:
    if x not in _CHECKS:
        raise ValueError(f"check must be one of {_CHECKS}, received {x!r}")
    return str(x)


@dataclass(frozen=True)
class BenchReport:
    """All results of one run of :func:`run_cases`."""

    mode: str
    accuracy: tuple[AccuracyResult, ...]
    speed: tuple[SpeedResult, ...]
    seconds: float
    environment: Mapping[str, Any] = field(default_factory=dict)
    created: str = ""

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(r.name for r in self.accuracy) + tuple(r.name for r in self.speed)

    @property
    def passed(self) -> bool:
        """No accuracy figure failed its own reference and no case raised."""
        return all(r.status in ("ok", "recorded") for r in self.accuracy) and all(
            r.error is None for r in self.speed
        )

    @property
    def failures(self) -> list[str]:
        out = [
            f"{r.name}: {r.error or 'outside its tolerance'}"
            for r in self.accuracy
            if r.status in ("FAIL", "error")
        ]
        out += [f"{r.name}: {r.error}" for r in self.speed if r.error is not None]
        return out

    def to_dict(self) -> dict[str, Any]:
        return {
            "format": FORMAT_VERSION,
            "tool": "frictobs bench",
            "mode": self.mode,
            "created": self.created,
            "seconds": self.seconds,
            "environment": dict(self.environment),
            "accuracy": [r.to_dict() for r in self.accuracy],
            "speed": [r.to_dict() for r in self.speed],
        }

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2, allow_nan=False) + "\n"

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "report") -> BenchReport:
        """A report from :meth:`to_dict` output; :class:`InputError` names what is wrong."""
        if not isinstance(data, dict):
            raise InputError(f"{source}: expected a JSON object, received {type(data).__name__}")
        if data.get("format") != FORMAT_VERSION:
            raise InputError(
                f"{source}: not a frictobs bench report of format {FORMAT_VERSION} "
                f"(format = {data.get('format')!r}); write one with `frictobs bench --out FILE.json`"
            )
        for key in ("mode", "accuracy", "speed"):
            if key not in data:
                raise InputError(f"{source}: lacks {key!r}")
        if not isinstance(data["accuracy"], list) or not isinstance(data["speed"], list):
            raise InputError(f"{source}: 'accuracy' and 'speed' must be lists")
        try:
            acc = tuple(AccuracyResult.from_dict(d) for d in data["accuracy"])
            spd = tuple(SpeedResult.from_dict(d) for d in data["speed"])
            seconds = float(data.get("seconds", 0.0))
        except (KeyError, TypeError, ValueError) as exc:
            raise InputError(f"{source}: malformed entry ({type(exc).__name__}: {exc})") from None
        names = [r.name for r in acc] + [r.name for r in spd]
        dup = sorted({n for n in names if names.count(n) > 1})
        if dup:
            raise InputError(f"{source}: duplicate case names {dup}")
        env = data.get("environment", {})
        return cls(
            mode=str(data["mode"]),
            accuracy=acc,
            speed=spd,
            seconds=seconds,
            environment=env if isinstance(env, dict) else {},
            created=str(data.get("created", "")),
        )


def load_report(path: str | Path) -> BenchReport:
    """Read a report or baseline written by ``frictobs bench --out`` (:class:`InputError` if unusable)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as exc:
        raise InputError(f"cannot read baseline file {str(path)!r}: {exc.strerror}") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise InputError(f"baseline file {str(path)!r} is not valid JSON: {exc}") from None
    return BenchReport.from_dict(data, source=f"baseline file {str(path)!r}")


# -- timing ------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Timings:
    """Wall times and outputs of :func:`time_interleaved`.

    ``seconds[name][r][i]`` and ``outputs[name][r][i]``: repeat r, unit i, path ``name``.
    """

    names: tuple[str, ...]
    seconds: Mapping[str, list[list[float]]]
    outputs: Mapping[str, list[list[Any]]]

    def totals(self, name: str) -> list[float]:
        """Time of the whole workload of ``name`` in each repeat [s]."""
        return [sum(r) for r in self.seconds[name]]

    def median_total(self, name: str) -> float:
        """Median over the repeats of the workload time of ``name`` [s]."""
        return statistics.median(self.totals(name))


def time_interleaved(
    units: Sequence[Mapping[str, Callable[[], Any]]], *, repeats: int, warmup: int = 1
) -> Timings:
    """Time several paths on the same units, interleaved.

    Every unit maps path names to calls. In each repeat the units run one after the other,
    and for each unit all paths run back to back, in an order rotated by one every repeat, so
    that every path sees the same machine load. ``warmup`` untimed rounds come first (imports,
    JIT compilation, caches).
    """
    if not units:
        raise InputError("a speed case needs at least one unit")
    if repeats < 1:
        raise InputError(f"repeats must be >= 1, received {repeats}")
    names = tuple(units[0])
    for u in units:
        if tuple(u) != names:
            raise InputError(f"every unit needs the paths {names}, received {tuple(u)}")
    seconds: dict[str, list[list[float]]] = {n: [] for n in names}
    outputs: dict[str, list[list[Any]]] = {n: [] for n in names}
    for _ in range(warmup):
        for u in units:
            for n in names:
                u[n]()
    for r in range(repeats):
        order = names[r % len(names) :] + names[: r % len(names)]
        for n in names:
            seconds[n].append([])
            outputs[n].append([])
        for u in units:
            for n in order:
                t = time.perf_counter()
                out = u[n]()
                seconds[n][-1].append(time.perf_counter() - t)
                outputs[n][-1].append(out)
    return Timings(names=names, seconds=seconds, outputs=outputs)


# -- BLAS threads -------------------------------------------------------------------------------
_BLAS_THREAD_API = (
    ("openblas_set_num_threads", "openblas_get_num_threads"),
    ("openblas_set_num_threads64_", "openblas_get_num_threads64_"),
    ("scipy_openblas_set_num_threads64_", "scipy_openblas_get_num_threads64_"),
    ("scipy_openblas_set_num_threads", "scipy_openblas_get_num_threads"),
)


def _loaded_openblas() -> list[str]:
    """Files of the OpenBLAS libraries loaded in this process (Linux; empty elsewhere)."""
    try:
        with open("/proc/self/maps", encoding="utf-8") as f:
            names = {line.split()[-1] for line in f if len(line.split()) >= 6}
    except OSError:  # not Linux: nothing to pin, the speed cases run with the default threads
        return []
    return sorted(n for n in names if "openblas" in Path(n).name.lower())


@contextmanager
def single_threaded_blas() -> Iterator[int]:
    """Run with OpenBLAS (numpy's and scipy's) on one thread; yields how many were pinned.

    The matrices of frictobs are tiny, so BLAS threads bring nothing but waiting: when other
    processes load the cores, a 5x5 matrix exponential can take 10 ms instead of 0.1 ms,
    which made same-run ratios scatter by 5x. The previous thread counts are restored.
    """
    import ctypes

    restore = []
    for name in _loaded_openblas():
        try:
            lib = ctypes.CDLL(name)
        except OSError:  # a mapped file that cannot be opened again: leave it alone
            continue
        for set_name, get_name in _BLAS_THREAD_API:
            if hasattr(lib, set_name) and hasattr(lib, get_name):
                setter, before = getattr(lib, set_name), int(getattr(lib, get_name)())
                setter(1)
                restore.append((setter, before))
                break
    try:
        yield len(restore)
    finally:
        for setter, before in restore:
            setter(before)


# -- named synthesis problems ------------------------------------------------------------------
def random_plant(n: int, seed: int) -> tuple[Plant, float]:
    """A seeded random plant of the paper's class with n states, one output, and its lambda.

    A, B, C, E have standard normal entries and lambda is uniform on [-2, 2], all drawn from
    ``numpy.random.default_rng([n, seed])``.
    """
    rng = np.random.default_rng([n, seed])
    plant = Plant(
        A=rng.normal(size=(n, n)),
        B=rng.normal(size=(n, 1)),
        C=rng.normal(size=(1, n)),
        E=rng.normal(size=(1, n)),
        name=f"random n={n} seed={seed}",
    )
    return plant, float(rng.uniform(-2.0, 2.0))


@dataclass(frozen=True)
class SynthesisProblem:
    """A named synthesis problem: a plant, lambda, the limits and the known supremum if any.

    Attributes
    ----------
    name : str
        ``arm.r100``, ``random.n3s9``, ...
    seed : int or None
        None: the paper's arm; else the seed of :func:`random_plant` with ``n`` states.
    n : int
    max_pole_radius, max_k : float or None
        Limits of :func:`frictobs.synthesis.synthesize`.
    reference : float or None
        Supremum of the decay rate when known in closed form [1/s].
    source : str
        Where the reference comes from.
    quick : bool
        Part of the quick mode.
    speed : bool
        Part of the quick speed workload.
    """

    name: str
    seed: int | None
    n: int
    max_pole_radius: float | None
    max_k: float | None
    reference: float | None
    source: str
    quick: bool
    speed: bool = False

    def build(self) -> tuple[Plant, float]:
        """(plant, lambda)."""
        if self.seed is None:
            from .plant import rotating_arm

            return rotating_arm(), PAPER_LAMBDA
        return random_plant(self.n, self.seed)

    @property
    def limits(self) -> dict[str, float | None]:
        return {"max_pole_radius": self.max_pole_radius, "max_k": self.max_k}


def _arm_k(K: float, *, quick: bool, speed: bool = False) -> SynthesisProblem:
    ref = K + (PAPER_LAMBDA + ARM_FV) / ARM_INERTIA
    return SynthesisProblem(
        name=f"arm.k{K:g}",
        seed=None,
        n=2,
        max_pole_radius=None,
        max_k=K,
        reference=ref,
        source=f"|k| <= K only: supremum K + (lambda + Fv)/J = {ref:.6g} (closed form of the arm)",
        quick=quick,
        speed=speed,
    )


def _arm_r(r: float, *, quick: bool, speed: bool = False) -> SynthesisProblem:
    return SynthesisProblem(
        name=f"arm.r{r:g}",
        seed=None,
        n=2,
        max_pole_radius=r,
        max_k=1000.0,
        reference=r,
        source=f"pole disk |s| < {r:g}, loose k: supremum = the radius",
        quick=quick,
        speed=speed,
    )


def _random(n: int, seed: int, *, quick: bool, speed: bool = False) -> SynthesisProblem:
    return SynthesisProblem(
        name=f"random.n{n}s{seed}",
        seed=seed,
        n=n,
        max_pole_radius=10.0,
        max_k=100.0,
        reference=None,
        source="no closed form: the baseline's value",
        quick=quick,
        speed=speed,
    )


#: The fixed problem set. The random plants are the first seeds of :func:`random_plant` (two per n)
#: whose synthesis under |s| < 10, |k| <= 100 is feasible, has no solver failure, and gives the
#: same beta on the direct, dpp and rebuild paths. (Many random plants, most of those with
#: n = 6, make Clarabel fail near the feasibility boundary; their beta then depends on the path
#: and on the machine, which makes it no regression reference.)
SYNTHESIS_PROBLEMS: tuple[SynthesisProblem, ...] = (
    _arm_r(100.0, quick=True, speed=True),
    _arm_k(200.0, quick=True, speed=True),
    _arm_r(50.0, quick=False),
    _arm_k(150.0, quick=False),
    _random(2, 2, quick=True),
    _random(3, 9, quick=True),
    _random(4, 4, quick=True, speed=True),
    _random(5, 0, quick=True),
    _random(6, 57, quick=True, speed=True),
    _random(2, 7, quick=False),
    _random(3, 14, quick=False),
    _random(4, 5, quick=False),
    _random(5, 12, quick=False),
)


def synthesis_problems(mode: Mode = "full", *, speed: bool = False) -> tuple[SynthesisProblem, ...]:
    """The named problems of a mode; ``speed=True``: the quick speed workload in quick mode."""
    _check_mode(mode)
    if mode == "full":
        return SYNTHESIS_PROBLEMS
    return tuple(p for p in SYNTHESIS_PROBLEMS if (p.speed if speed else p.quick))


def _check_mode(mode: str) -> None:
    if mode not in MODES:
        raise InputError(f"mode must be one of {MODES}, received {mode!r}")


# -- accuracy case functions -------------------------------------------------------------------
def _stribeck_part(side: str) -> float:
    """lambda of the Stribeck part (no viscous term) of one branch of Table I."""
    from .friction import TABLE_I, FrictionModel, StribeckBranch

    b = getattr(TABLE_I, side)
    return FrictionModel(
        StribeckBranch(Fs=b.Fs, Fc=b.Fc, vs=b.vs, delta=b.delta, form=b.form)
    ).sector_constant()


def _table_ii(i: int) -> float:
    from .rules import table_ii_bounds

    return table_ii_bounds()[i]


def _lambda_numeric(ctx: Context) -> float:
    from .friction import TABLE_I

    return TABLE_I.sector_constant(method="numeric")


def _nominal(ctx: Context, l1: float = NOMINAL_L[0]):
    from .plant import rotating_arm
    from .verification import verify

    def run():
        return verify(
            rotating_arm(),
            k=[NOMINAL_K],
            L=[[l1], [NOMINAL_L[1]]],
            N=[list(NOMINAL_N)],
            lam=PAPER_LAMBDA,
            certificate=False,
        )

    return ctx.memo(("nominal", l1), run)


def _fig4(ctx: Context, compensation: bool):
    def run():
        from .simulate import fig4

        return fig4(compensation=compensation).metrics

    return ctx.memo(("fig4", compensation), run)


def _design(ctx: Context, p: SynthesisProblem):
    def run():
        from .synthesis import synthesize

        plant, lam = p.build()
        return synthesize(plant, lam=lam, binding=False, **p.limits)

    return ctx.memo(("design", p.name), run)


def _certified_ratio(plant: Plant, lam: float, design) -> float:
    """Exact decay rate the designed gains certify (frequency domain, no solver) / design beta.

    0 when the design fails its own re-check or the gains fail Theorem 1.
    """
    from .verification import verify

    if not design.verify().passed:
        return 0.0
    v = verify(plant, k=design.k, L=design.L, lam=lam, certificate=False)
    return v.beta_sup / design.beta if v.passed else 0.0


def _identification(ctx: Context, robust: bool):
    def run():
        from .friction import TABLE_I
        from .identify import fit_friction, synthetic_experiment

        if robust:
            v, tau = synthetic_experiment(TABLE_I, n_per_side=40, noise=0.005, outliers=4, seed=0)
            return fit_friction(v, tau, loss="soft_l1")
        v, tau = synthetic_experiment(TABLE_I, n_per_side=40, noise=0.005, seed=0)
        return fit_friction(v, tau)

    return ctx.memo(("fit", robust), run)


#: Tolerances of the identification cases, about four standard deviations of the estimators
#: on this experiment (see :func:`frictobs.identify.fit_friction`, Notes).
_FIT_TOL = {"Fs": 0.012, "Fc": 0.012, "vs": 0.02, "Fv": 0.015}
_FIT_UNIT = {"Fs": "N m", "Fc": "N m", "vs": "rad/s", "Fv": "N m s/rad"}


def _paper_cases() -> list[AccuracyCase]:
    from .friction import TABLE_I

    L1 = NOMINAL_L[0]
    lam_rob = -(ARM_FV + NOMINAL_K * ARM_INERTIA)
    out = [
        AccuracyCase(
            "paper.lambda_plus",
            lambda ctx: _stribeck_part("positive"),
            -2.572,
            atol=1e-3,
            unit="N m s/rad",
            source="section V.A, lambda+ = -2.572 (three printed decimals)",
        ),
        AccuracyCase(
            "paper.lambda_minus",
            lambda ctx: _stribeck_part("negative"),
            -1.625,
            atol=1e-3,
            unit="N m s/rad",
            source="section V.A, lambda- = -1.625",
        ),
        AccuracyCase(
            "paper.table_i.lambda_numeric",
            _lambda_numeric,
            TABLE_I.sector_constant(),
            rtol=1e-4,
            unit="N m s/rad",
            source="closed form eq. (6) of Table I, full viscous terms (numeric: model-agnostic minimum)",
        ),
        AccuracyCase(
            "paper.table_ii.bound_plus",
            lambda ctx: _table_ii(0),
            95.75,
            atol=0.01,
            unit="1/s",
            source="Table II, k and l1 > 95.75 for x2 > 0 (two printed decimals)",
        ),
        AccuracyCase(
            "paper.table_ii.bound_minus",
            lambda ctx: _table_ii(1),
            59.47,
            atol=0.01,
            unit="1/s",
            source="Table II, k and l1 > 59.47 for x2 < 0 (two printed decimals)",
        ),
        AccuracyCase(
            "paper.nominal.theorems_1_2",
            lambda ctx: float(_nominal(ctx).passed),
            1.0,
            unit="pass",
            source="section V.B: k = 98, L = [100, 80]', N = [-8, -0.9] satisfy Theorems 1 and 2",
        ),
        AccuracyCase(
            "paper.nominal.beta_sup",
            lambda ctx: _nominal(ctx).beta_sup,
            L1 - NOMINAL_K,
            rtol=1e-5,
            unit="1/s",
            source="T(s) has its zero at -(l1 - k): T(s - beta) is SPR iff beta < l1 - k = 2",
        ),
        AccuracyCase(
            "paper.nominal.lambda_robust",
            lambda ctx: _nominal(ctx).lambda_robust,
            lam_rob,
            rtol=1e-5,
            unit="N m s/rad",
            source=f"k > -(lambda + Fv)/J solved for lambda: -(Fv + k J) = {lam_rob:.4g}",
        ),
        AccuracyCase(
            "paper.nominal.l1_97_rejected",
            lambda ctx: float(_nominal(ctx, l1=97.0).passed),
            0.0,
            unit="pass",
            source="k = 98, l1 = 97 meets the printed rule l1 > 95.75 but not l1 > k: not SPR",
        ),
        AccuracyCase(
            "paper.fig4.uncompensated",
            lambda ctx: _fig4(ctx, False).steady_state_error,
            0.29,
            check="at_least",
            unit="rad",
            source="Fig. 4: without compensation the arm sticks with an error > 0.29 rad",
        ),
        AccuracyCase(
            "paper.fig4.uncompensated.value",
            lambda ctx: _fig4(ctx, False).steady_state_error,
            None,
            rtol=1e-3,
            unit="rad",
            source="simulation of Fig. 4 (set-valued friction, dt = 1e-4 s): the baseline's value",
        ),
        AccuracyCase(
            "paper.fig4.compensated",
            lambda ctx: _fig4(ctx, True).steady_state_error,
            1e-3,
            check="at_most",
            unit="rad",
            source="Fig. 4: with compensation the error is below 1e-3 rad on the hardware",
        ),
        AccuracyCase(
            "paper.fig4.compensated.exact_model",
            lambda ctx: _fig4(ctx, True).steady_state_error,
            1e-9,
            check="at_most",
            unit="rad",
            source="the compensator cancels the friction exactly as modelled: zero error up to rounding",
        ),
    ]
    return out


def _synthesis_cases() -> list[AccuracyCase]:
    out = []
    for p in SYNTHESIS_PROBLEMS:
        out.append(
            AccuracyCase(
                f"synthesis.{p.name}.beta",
                lambda ctx, p=p: _design(ctx, p).beta,
                p.reference,
                # bisection to rtol 1e-3: the certified beta lies within 1e-3 below the supremum
                rtol=2e-3 if p.reference is not None else 3e-3,
                unit="1/s",
                source=p.source,
                quick=p.quick,
            )
        )
        out.append(
            AccuracyCase(
                f"synthesis.{p.name}.certified",
                lambda ctx, p=p: _certified_ratio(*p.build(), _design(ctx, p)),
                1.0,
                check="at_least",
                atol=1e-6,
                unit="ratio",
                source="exact decay rate of the designed gains (frequency domain, no solver) / beta >= 1",
                quick=p.quick,
            )
        )
    return out


def _identification_cases() -> list[AccuracyCase]:
    from .friction import TABLE_I

    out = []
    for robust in (False, True):
        tag = "table_i_outliers" if robust else "table_i"
        what = "soft_l1 loss, 4 outliers of 0.3 N m" if robust else "linear loss (eq. 31)"
        for side, sign in (("positive", "+"), ("negative", "-")):
            for par, tol in _FIT_TOL.items():
                out.append(
                    AccuracyCase(
                        f"identification.{tag}.{par}{sign}",
                        lambda ctx, r=robust, s=side, q=par: getattr(
                            getattr(_identification(ctx, r), s).branch, q
                        ),
                        float(getattr(getattr(TABLE_I, side), par)),
                        atol=tol,
                        unit=_FIT_UNIT[par],
                        source=f"Table I; seeded data, {what}; tolerance about 4 standard deviations",
                        quick=not robust,
                    )
                )
        out.append(
            AccuracyCase(
                f"identification.{tag}.lambda",
                lambda ctx, r=robust: _identification(ctx, r).sector_constant,
                TABLE_I.sector_constant(),
                atol=0.5,
                unit="N m s/rad",
                source=f"lambda of Table I; seeded data, {what}; about 4 standard deviations",
                quick=not robust,
            )
        )
        out.append(
            AccuracyCase(
                f"identification.{tag}.lambda.value",
                lambda ctx, r=robust: _identification(ctx, r).sector_constant,
                None,
                atol=1e-4,
                unit="N m s/rad",
                source="the same seeded fit: the baseline's value",
                quick=not robust,
            )
        )
    return out


# -- speed case functions ----------------------------------------------------------------------
def _beta_agree(a, b) -> str | None:
    if abs(a.beta - b.beta) > 1e-2 * max(a.beta, b.beta):
        return f"beta {a.beta:.6g} (path) and {b.beta:.6g} (baseline) differ by more than 1 %"
    return None


def _synthesis_units(path: str, baseline: str) -> Callable[[Context], list[SpeedUnit]]:
    def units(ctx: Context) -> list[SpeedUnit]:
        from .solve import LMICache
        from .synthesis import synthesize

        cache = LMICache()

        def call(which: str, plant: Plant, lam: float, limits: dict) -> Callable[[], Any]:
            kw: dict[str, Any] = (
                {"path": "direct", "cache": cache} if which == "direct+cache" else {"path": which}
            )
            return lambda: synthesize(plant, lam=lam, binding=False, **kw, **limits)

        out = []
        for p in synthesis_problems(ctx.mode, speed=True):
            plant, lam = p.build()
            out.append(
                SpeedUnit(p.name, call(path, plant, lam, p.limits), call(baseline, plant, lam, p.limits))
            )
        return out

    return units


def _solver_units(ctx: Context) -> list[SpeedUnit]:
    """One LMI feasibility solve at half the maximal decay rate, Clarabel and SCS, same data."""
    from .lmi import equilibrating_scale, scale_problem
    from .solve import LMISolver

    names = ("arm.r100", "random.n4s4")
    if ctx.full:
        names += ("arm.k200", "random.n2s2", "random.n5s0")
    out = []
    for p in (q for q in SYNTHESIS_PROBLEMS if q.name in names):
        plant, lam = p.build()
        d = _design(ctx, p)
        data = scale_problem(
            plant.A,
            plant.B,
            plant.C,
            plant.E,
            lam,
            radius=p.max_pole_radius,
            k_max=p.max_k,
            state_scale=equilibrating_scale(d.certificate.P),
        )
        beta = 0.5 * d.beta / data.w0
        solvers = {s: LMISolver(data, path="direct", solver=s) for s in ("CLARABEL", "SCS")}

        def solve(s: str, solvers=solvers, beta=beta) -> str:
            solvers[s].solve(beta)
            return solvers[s].last_status

        out.append(SpeedUnit(p.name, lambda solve=solve: solve("CLARABEL"), lambda solve=solve: solve("SCS")))
    return out


def _solver_agree(a: str, b: str) -> str | None:
    ok = ("optimal", "optimal_inaccurate")
    if a not in ok:
        return f"Clarabel returned {a!r} at half the maximal decay rate"
    if b not in ok:
        return f"SCS returned {b!r} at half the maximal decay rate"
    return None


def _verification_gains() -> list[tuple[str, Plant, np.ndarray, np.ndarray]]:
    from .plant import rotating_arm

    arm = rotating_arm()
    return [
        ("nominal", arm, np.array([[NOMINAL_L[0]], [NOMINAL_L[1]]]), np.array([NOMINAL_K])),
        ("l1=97", arm, np.array([[97.0], [NOMINAL_L[1]]]), np.array([NOMINAL_K])),
    ]


def _grid_theorem1(plant: Plant, lam: float, L: np.ndarray, k: np.ndarray, *, points: int = 100_000) -> bool:
    """Theorem 1 by sampling: PBH, Hurwitz M, H B > 0, -H M B > 0, Re T(jw) > 0 on a dense grid.

    Not exact (a dip of Re T between grid points is missed); the baseline of the exact test.
    """
    from .certificate import observer_matrices
    from .plant import is_controllable, is_observable
    from .spr import re_transfer

    M, H = observer_matrices(plant.A, plant.B, plant.C, plant.E, lam, L, k)
    B = plant.B
    if not (is_controllable(M, B) and is_observable(H, M)):
        return False
    eig = np.linalg.eigvals(M)
    if np.max(eig.real) >= 0:
        return False
    w0 = float(np.max(np.abs(eig)))
    omega = np.concatenate(([0.0], np.geomspace(1e-4 * w0, 1e4 * w0, points)))
    hb = (H @ B).item()
    tail = -(H @ M @ B).item()
    return bool(hb > 0 and tail > 0 and np.all(re_transfer(M, B, H, omega) > 0))


def _sdp_theorem1(plant: Plant, lam: float, L: np.ndarray, k: np.ndarray) -> bool:
    """Theorem 1 by an SDP: PBH and a KYP matrix P (cvxpy + Clarabel, built at each call)."""
    from .certificate import observer_matrices
    from .plant import is_controllable, is_observable
    from .verification import kyp_certificate

    M, H = observer_matrices(plant.A, plant.B, plant.C, plant.E, lam, L, k)
    if not (is_controllable(M, plant.B) and is_observable(H, M)):
        return False
    return kyp_certificate(M, plant.B, H, 0.0) is not None


def _verification_units(baseline: Callable[..., bool]) -> Callable[[Context], list[SpeedUnit]]:
    def units(ctx: Context) -> list[SpeedUnit]:
        from .verification import theorem1_holds

        return [
            SpeedUnit(
                label,
                lambda p=p, L=L, k=k: theorem1_holds(p, PAPER_LAMBDA, L, k),
                lambda p=p, L=L, k=k: baseline(p, PAPER_LAMBDA, L, k),
            )
            for label, p, L, k in _verification_gains()
        ]

    return units


def _same_decision(a: bool, b: bool) -> str | None:
    return None if a == b else f"the decisions differ: {a} (path) and {b} (baseline)"


def _simulation_one_units(ctx: Context) -> list[SpeedUnit]:
    from .simulate import fig4

    T = 10.0

    def run(backend: str):
        m = fig4(compensation=True, T=T, backend=backend, record_every=100).metrics
        return (m.steady_state_error, m.steps)

    return [SpeedUnit(f"fig4 T={T:g}", lambda: run("numba"), lambda: run("python"))]


def _same_metrics(a, b) -> str | None:
    a, b = np.atleast_2d(np.asarray(a, dtype=float)), np.atleast_2d(np.asarray(b, dtype=float))
    if a.shape != b.shape or not np.allclose(a, b, rtol=1e-9, atol=1e-12):
        return "path and baseline simulations differ (steady-state errors or step counts)"
    return None


def _simulation_batch_units(baseline: str) -> Callable[[Context], list[SpeedUnit]]:
    """A batch of perturbed frictions (seeded) against ``baseline``: "loop" or "one thread".

    The loop pays the set-up of :func:`frictobs.simulate.simulate` (matrix exponentials) once
    per member and runs the members one after the other; one thread isolates the gain of the
    parallel threads (about 1 when other processes load the cores, so full mode only).
    """

    def units(ctx: Context) -> list[SpeedUnit]:
        from .plant import rotating_arm
        from .simulate import FIG4_X0, FIG4_XHAT0, perturbed_frictions, simulate, simulate_batch

        arm = rotating_arm()
        count, T = (32, 5.0) if ctx.full else (16, 5.0)
        frictions = perturbed_frictions(arm.friction, count, spread=0.1, seed=0)
        plants = [Plant(A=arm.A, B=arm.B, C=arm.C, E=arm.E, friction=f, name=arm.name) for f in frictions]
        gains = {"L": [[NOMINAL_L[0]], [NOMINAL_L[1]]], "k": [NOMINAL_K], "N": [list(NOMINAL_N)]}
        common = {"x0": FIG4_X0, "xhat0": FIG4_XHAT0, "T": T, **gains}

        def batch(threads: int | None = None):
            b = simulate_batch(arm, frictions, threads=threads, **common)
            return [(m.steady_state_error, m.steps) for m in b.metrics]

        def loop():
            out = []
            for p in plants:
                m = simulate(p, compensator=arm.friction, record_every=1000, **common).metrics
                out.append((m.steady_state_error, m.steps))
            return out

        other = loop if baseline == "loop" else (lambda: batch(1))
        return [SpeedUnit(f"{count} members T={T:g}", batch, other)]

    return units


def _speed_cases() -> list[SpeedCase]:
    return [
        SpeedCase(
            "synthesis.compile_once",
            path="direct: compiled once, conic data to Clarabel",
            baseline="rebuild: cvxpy problem built at every bisection step",
            units=_synthesis_units("direct", "rebuild"),
            repeats=(5, 7),
            agree=_beta_agree,
        ),
        SpeedCase(
            "synthesis.dpp",
            path="dpp: compiled once, problem.solve with a Parameter",
            baseline="rebuild",
            units=_synthesis_units("dpp", "rebuild"),
            repeats=(3, 5),
            agree=_beta_agree,
            quick=False,
        ),
        SpeedCase(
            "synthesis.cache",
            path="direct with an LMICache across syntheses",
            baseline="direct, compiled per synthesis",
            units=_synthesis_units("direct+cache", "direct"),
            repeats=(3, 5),
            agree=_beta_agree,
            quick=False,
        ),
        SpeedCase(
            "synthesis.solver",
            path="Clarabel, one LMI solve at beta/2",
            baseline="SCS (eps 1e-9), same compiled data",
            units=_solver_units,
            repeats=(5, 9),
            agree=_solver_agree,
        ),
        SpeedCase(
            "verification.exact_vs_sdp",
            path="exact decision: PBH + frequency-domain SPR",
            baseline="PBH + KYP LMI feasibility (cvxpy + Clarabel)",
            units=_verification_units(_sdp_theorem1),
            repeats=(15, 41),
            agree=_same_decision,
        ),
        SpeedCase(
            "verification.exact_vs_grid",
            path="exact decision: PBH + frequency-domain SPR",
            baseline="PBH + Re T(jw) > 0 on 1e5 log-spaced frequencies",
            units=_verification_units(_grid_theorem1),
            repeats=(15, 41),
            agree=_same_decision,
        ),
        SpeedCase(
            "simulation.one",
            path="numba kernel",
            baseline="the same algorithm in pure Python",
            units=_simulation_one_units,
            repeats=(3, 5),
            agree=_same_metrics,
        ),
        SpeedCase(
            "simulation.batch",
            path="simulate_batch: members in parallel threads",
            baseline="a loop of simulate() calls (same kernel)",
            units=_simulation_batch_units("loop"),
            repeats=(5, 7),
            agree=_same_metrics,
        ),
        SpeedCase(
            "simulation.batch_threads",
            path="simulate_batch: members in parallel threads",
            baseline="the same batch in one thread",
            units=_simulation_batch_units("one thread"),
            repeats=(5, 7),
            agree=_same_metrics,
            quick=False,
        ),
    ]


def _registry() -> list[Case]:
    """Every built-in case, in the order of the report."""
    return [*_paper_cases(), *_synthesis_cases(), *_identification_cases(), *_speed_cases()]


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
    _check_mode(mode)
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
            raise InputError(f"no case matches {pattern!r}; `frictobs bench --list` shows the names")
        out.extend(c for c in hits if c not in out)
    return tuple(c for c in chosen if c in out)


# -- user plants -------------------------------------------------------------------------------
_STEM = re.compile(r"[^A-Za-z0-9_-]+")


def plant_cases(
    plant: str | Path | Plant,
    *,
    label: str | None = None,
    max_pole_radius: float | None = 100.0,
    max_k: float | None = 1000.0,
) -> tuple[AccuracyCase, ...]:
    """Accuracy cases for a user's plant: ``plant:<label>.{lambda, lambda_numeric, beta, certified}``.

    * ``lambda``: the closed-form sector constant of the plant's friction model, judged
      against the baseline's value (rtol 1e-6);
    * ``lambda_numeric``: the model-agnostic numeric sector constant, against the closed form;
    * ``beta``: the decay rate synthesised under the limits (defaults of ``frictobs
      synthesize``), against the baseline's value (rtol 3e-3, three bisection tolerances);
    * ``certified``: the exact decay rate of the designed gains (frequency-domain test of
      :func:`frictobs.verification.verify`, no solver) divided by beta, at least 1.

    Parameters
    ----------
    plant : path or Plant
        A plant file (TOML with a friction model) or a :class:`~frictobs.Plant`.
    label : str, optional
        Name in the case names; default the file's stem (or the plant's name).
    max_pole_radius, max_k : float or None
        Limits of the synthesis.

    Raises
    ------
    PlantFileError
        An unreadable plant file, or a plant without a friction model.
    """
    if isinstance(plant, Plant):
        p = plant
        default = p.name
    else:
        from .plant import load_plant

        p = load_plant(plant)
        default = Path(plant).stem
    if p.friction is None:
        raise PlantFileError(
            f"plant {default!r} has no friction model; `frictobs bench --plant` needs its [friction] table"
        )
    tag = _STEM.sub("_", label if label is not None else default).strip("_") or "plant"
    lam = p.sector_constant
    limits = {"max_pole_radius": max_pole_radius, "max_k": max_k}
    where = "|s| < " + ("none" if max_pole_radius is None else f"{max_pole_radius:g}")
    where += ", |k| <= " + ("none" if max_k is None else f"{max_k:g}")

    def design(ctx: Context):
        from .synthesis import synthesize

        return ctx.memo(("plant", tag), lambda: synthesize(p, lam=lam, binding=False, **limits))

    return (
        AccuracyCase(
            f"plant:{tag}.lambda",
            lambda ctx: p.sector_constant,
            None,
            rtol=1e-6,
            unit="N m s/rad",
            source="closed form of the plant's friction model: the baseline's value",
        ),
        AccuracyCase(
            f"plant:{tag}.lambda_numeric",
            lambda ctx: p.friction.sector_constant(method="numeric"),
            lam,
            rtol=1e-4,
            unit="N m s/rad",
            source="closed form eq. (6, 7) of the same model",
        ),
        AccuracyCase(
            f"plant:{tag}.beta",
            lambda ctx: design(ctx).beta,
            None,
            rtol=3e-3,
            unit="1/s",
            source=f"synthesis under {where}: the baseline's value",
        ),
        AccuracyCase(
            f"plant:{tag}.certified",
            lambda ctx: _certified_ratio(p, lam, design(ctx)),
            1.0,
            check="at_least",
            atol=1e-6,
            unit="ratio",
            source="exact decay rate of the designed gains (frequency domain, no solver) / beta >= 1",
        ),
    )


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
    _check_mode(mode)
    if repeats is not None and (not isinstance(repeats, int) or repeats < 1):
        raise InputError(f"repeats must be a positive integer, received {repeats!r}")
    chosen = list(cases(mode) if selection is None else selection)
    names = [c.name for c in chosen]
    dup = sorted({n for n in names if names.count(n) > 1})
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


# -- comparison with a baseline ------------------------------------------------------------------
@dataclass(frozen=True)
class ComparisonRow:
    """One case judged against the baseline.

    ``status``: ``ok``, ``FAIL``, ``new`` (no baseline value, not judged), ``skipped``
    (in the baseline, deliberately not run) or ``missing`` (in the baseline, not run: fails).
    """

    name: str
    kind: str
    current: float | None
    baseline: float | None
    limit: str
    status: str
    message: str = ""

    @property
    def passed(self) -> bool:
        return self.status not in ("FAIL", "missing")

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "kind": self.kind,
            "current": _finite_or_none(self.current),
            "baseline": _finite_or_none(self.baseline),
            "limit": self.limit,
            "status": self.status,
            "passed": self.passed,
            "message": self.message,
        }


@dataclass(frozen=True)
class Comparison:
    """Outcome of :func:`compare`."""

    rows: tuple[ComparisonRow, ...]
    ratio_factor: float
    notes: tuple[str, ...] = ()

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.rows)

    @property
    def failures(self) -> list[str]:
        return [f"{r.name}: {r.message}" for r in self.rows if not r.passed]

    def row(self, name: str) -> ComparisonRow:
        for r in self.rows:
            if r.name == name:
                return r
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        return {
            "passed": self.passed,
            "ratio_factor": self.ratio_factor,
            "failures": self.failures,
            "notes": list(self.notes),
            "rows": [r.to_dict() for r in self.rows],
        }


def _compare_accuracy(r: AccuracyResult, b: AccuracyResult | None) -> ComparisonRow:
    bval = None if b is None else b.value
    if r.error is not None:
        return ComparisonRow(r.name, "accuracy", None, bval, r.tolerance, "FAIL", r.error)
    if r.reference is not None:
        limit = f"ref {r.reference:.6g} {r.tolerance}"
        if r.passed:
            return ComparisonRow(r.name, "accuracy", r.value, bval, limit, "ok")
        return ComparisonRow(
            r.name, "accuracy", r.value, bval, limit, "FAIL",
            f"{r.value:.6g} {r.unit} is outside {limit} ({r.source})",
        )  # fmt: skip
    if bval is None:
        return ComparisonRow(r.name, "accuracy", r.value, None, r.tolerance, "new", "no baseline value")
    limit = f"baseline {bval:.6g} {r.tolerance}"
    if within(r.value, bval, r.check, r.atol, r.rtol):
        return ComparisonRow(r.name, "accuracy", r.value, bval, limit, "ok")
    return ComparisonRow(
        r.name, "accuracy", r.value, bval, limit, "FAIL", f"{r.value:.6g} {r.unit} drifted outside {limit}"
    )


def _compare_speed(r: SpeedResult, b: SpeedResult | None, factor: float) -> ComparisonRow:
    bratio = None if b is None else b.ratio
    if r.error is not None:
        return ComparisonRow(r.name, "speed", None, bratio, "", "FAIL", r.error)
    if bratio is None:
        return ComparisonRow(r.name, "speed", r.ratio, None, "", "new", "no baseline ratio")
    floor = bratio / factor
    limit = f">= {floor:.3g} (baseline {bratio:.3g} / {factor:g})"
    if r.ratio >= floor:
        return ComparisonRow(r.name, "speed", r.ratio, bratio, limit, "ok")
    return ComparisonRow(
        r.name, "speed", r.ratio, bratio, limit, "FAIL",
        f"speed-up {r.ratio:.3g}x of {r.path!r} over {r.baseline!r} fell below {limit}",
    )  # fmt: skip


def compare(
    report: BenchReport,
    baseline: BenchReport,
    *,
    ratio_factor: float = DEFAULT_RATIO_FACTOR,
    skipped: Collection[str] = (),
) -> Comparison:
    """Judge ``report`` against ``baseline``.

    Fails (``passed`` False) when an accuracy figure leaves its tolerance (around its own
    reference, or around the baseline's value when it has none), when a speed ratio is below
    ``baseline ratio / ratio_factor``, when a case raised, or when a baseline case did not
    run and is not listed in ``skipped`` (the names deliberately left out by the mode or a
    selection). Cases without a baseline entry are ``new`` and judged on their own.
    """
    if not (isinstance(ratio_factor, (int, float)) and math.isfinite(ratio_factor) and ratio_factor >= 1):
        raise InputError(f"ratio_factor must be a finite number >= 1, received {ratio_factor!r}")
    b_acc = {r.name: r for r in baseline.accuracy}
    b_spd = {r.name: r for r in baseline.speed}
    rows = [_compare_accuracy(r, b_acc.get(r.name)) for r in report.accuracy]
    rows += [_compare_speed(r, b_spd.get(r.name), ratio_factor) for r in report.speed]
    ran = set(report.names)
    skip = set(skipped)
    for name in [*b_acc, *b_spd]:
        if name in ran:
            continue
        kind = "accuracy" if name in b_acc else "speed"
        bval = b_acc[name].value if name in b_acc else b_spd[name].ratio
        if name in skip:
            rows.append(ComparisonRow(name, kind, None, bval, "", "skipped", "not selected in this run"))
        else:
            rows.append(
                ComparisonRow(
                    name, kind, None, bval, "", "missing",
                    "in the baseline but not run (renamed or removed? a --plant missing? "
                    "regenerate the baseline with --out)",
                )
            )  # fmt: skip
    notes = []
    if report.mode != baseline.mode:
        notes.append(f"mode {report.mode} compared with a {baseline.mode} baseline: speed workloads differ")
    for key in ("numpy", "scipy", "cvxpy", "clarabel", "scs", "numba", "python"):
        a, b = report.environment.get(key), baseline.environment.get(key)
        if a != b and b is not None:
            notes.append(f"{key} {a} here, {b} in the baseline")
    for r in report.accuracy:
        br = b_acc.get(r.name)
        if br is not None and r.reference is not None and br.reference != r.reference:
            notes.append(f"{r.name}: reference {r.reference:.6g} here, {br.reference} in the baseline")
    return Comparison(rows=tuple(rows), ratio_factor=float(ratio_factor), notes=tuple(notes))


# -- table -------------------------------------------------------------------------------------
def _num(x: float | None, fmt: str = ".6g") -> str:
    return "-" if x is None else format(x, fmt)


def format_report(report: BenchReport, comparison: Comparison | None = None) -> str:
    """The readable table of a report, with the baseline columns when ``comparison`` is given."""
    rows = {} if comparison is None else {r.name: r for r in comparison.rows}
    w = max([len(r.name) for r in (*report.accuracy, *report.speed)] + [24])
    lines = [
        f"frictobs bench ({report.mode}): {len(report.accuracy)} accuracy figures, "
        f"{len(report.speed)} speed ratios, {report.seconds:.1f} s",
        "",
        "accuracy: value against its reference (the baseline's value where the reference is 'baseline')",
        f"  {'case':{w}s} {'value':>13s} {'reference':>13s} {'tolerance':>16s} {'unit':>10s}  status",
    ]
    group = None
    for r in report.accuracy:
        if r.group != group:
            group = r.group
            lines.append(f"  [{group}]")
        c = rows.get(r.name)
        if r.reference is not None:
            ref = _num(r.reference)
        elif c is not None and c.baseline is not None:
            ref = _num(c.baseline)
        else:
            ref = "baseline"
        status = c.status if c is not None else r.status
        val = "-" if r.value is None else _num(r.value)
        lines.append(f"  {r.name:{w}s} {val:>13s} {ref:>13s} {r.tolerance:>16s} {r.unit:>10s}  {status}")
        if r.error:
            lines.append(f"  {'':{w}s} error: {r.error}")
    if report.speed:
        lines += [
            "",
            "speed: ratio = median baseline time / median path time, interleaved in one run"
            " (> 1: path faster)",
            f"  {'case':{w}s} {'path [ms]':>10s} {'base [ms]':>10s} {'ratio':>8s} "
            + (f"{'baseline':>9s} {'min':>7s}  " if comparison is not None else "")
            + "status",
        ]
        for r in report.speed:
            c = rows.get(r.name)
            ps = _num(None if r.path_seconds is None else 1e3 * r.path_seconds, ".2f")
            bs = _num(None if r.baseline_seconds is None else 1e3 * r.baseline_seconds, ".2f")
            line = f"  {r.name:{w}s} {ps:>10s} {bs:>10s} {_num(r.ratio, '.2f'):>8s} "
            if comparison is not None:
                floor = None if c is None or c.baseline is None else c.baseline / comparison.ratio_factor
                line += f"{_num(None if c is None else c.baseline, '.2f'):>9s} {_num(floor, '.2f'):>7s}  "
            line += c.status if c is not None else r.status
            lines.append(line)
            if r.error:
                lines.append(f"  {'':{w}s} error: {r.error}")
        lines.append("  where (path | baseline):")
        for r in report.speed:
            lines.append(f"    {r.name}: {r.path} | {r.baseline}")
    if comparison is not None:
        lines.append("")
        for r in comparison.rows:
            if r.status == "missing":
                lines.append(f"missing: {r.name}: {r.message}")
        skipped = sum(r.status == "skipped" for r in comparison.rows)
        if skipped:
            lines.append(f"skipped: {skipped} baseline case(s) not selected in this run")
        for note in comparison.notes:
            lines.append(f"note: {note}")
        if comparison.passed:
            lines.append(
                f"PASSED against the baseline (speed ratios may fall by a factor {comparison.ratio_factor:g})"
            )
        else:
            lines.append(f"FAILED against the baseline: {len(comparison.failures)} regression(s)")
            lines += [f"  {f}" for f in comparison.failures]
    elif not report.passed:
        lines += ["", f"FAILED: {len(report.failures)} case(s)"] + [f"  {f}" for f in report.failures]
    return "\n".join(lines)
