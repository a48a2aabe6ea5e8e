"""What a run produces: accuracy and speed results, the report, and their JSON form."""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from frictobs.bench._model import CHECKS, FORMAT_VERSION, Grouped, duplicate_names, tolerance_text
from frictobs.errors import InputError

__all__ = ["AccuracyResult", "BenchReport", "SpeedResult", "finite_or_none", "load_report"]


def finite_or_none(x: float | None) -> float | None:
    """``x`` as a float, None when it is None or not finite (JSON has no inf or nan)."""
    return None if x is None or not math.isfinite(x) else float(x)


def _optional(d: Mapping[str, Any], key: str, kind: Callable[[Any], Any] = float) -> Any:
    """``kind(d[key])``, None when the key is absent or null."""
    return None if d.get(key) is None else kind(d[key])


def _check_name(x: Any) -> str:
    if x not in CHECKS:
        raise ValueError(f"check must be one of {CHECKS}, received {x!r}")
    return str(x)


@dataclass(frozen=True)
class AccuracyResult(Grouped):
    """Outcome of an :class:`~frictobs.bench.AccuracyCase`.

    ``passed`` is None when the case has no reference of its own (judged by
    :func:`~frictobs.bench.compare` against a baseline) or when it raised (``error`` then says
    what happened).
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
    def status(self) -> str:
        """``ok``, ``FAIL``, ``error`` or ``recorded`` (no reference of its own)."""
        if self.error is not None:
            return "error"
        if self.passed is None:
            return "recorded"
        return "ok" if self.passed else "FAIL"

    @property
    def tolerance(self) -> str:
        return tolerance_text(self.check, self.atol, self.rtol)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "value": finite_or_none(self.value),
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
            value=_optional(d, "value"),
            reference=_optional(d, "reference"),
            check=_check_name(d.get("check", "close")),
            atol=float(d.get("atol", 0.0)),
            rtol=float(d.get("rtol", 0.0)),
            unit=str(d.get("unit", "")),
            source=str(d.get("source", "")),
            passed=_optional(d, "passed", bool),
            error=_optional(d, "error", str),
            seconds=float(d.get("seconds", 0.0)),
        )


@dataclass(frozen=True)
class SpeedResult(Grouped):
    """Outcome of a :class:`~frictobs.bench.SpeedCase`: medians over the repeats and their ratio.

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
    def status(self) -> str:
        """``measured`` or ``error`` (a ratio is judged only against a baseline)."""
        return "error" if self.error is not None else "measured"

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "path": self.path,
            "baseline": self.baseline,
            "ratio": finite_or_none(self.ratio),
            "path_seconds": finite_or_none(self.path_seconds),
            "baseline_seconds": finite_or_none(self.baseline_seconds),
            "repeats": self.repeats,
            "units": self.units,
            "status": self.status,
            "error": self.error,
            "seconds": self.seconds,
        }

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SpeedResult:
        return cls(
            name=str(d["name"]),
            path=str(d.get("path", "")),
            baseline=str(d.get("baseline", "")),
            ratio=_optional(d, "ratio"),
            path_seconds=_optional(d, "path_seconds"),
            baseline_seconds=_optional(d, "baseline_seconds"),
            repeats=int(d.get("repeats", 0)),
            units=int(d.get("units", 0)),
            error=_optional(d, "error", str),
            seconds=float(d.get("seconds", 0.0)),
        )


@dataclass(frozen=True)
class BenchReport:
    """All results of one run of :func:`~frictobs.bench.run_cases`."""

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
                f"(format = {data.get('format')!r}); write one with frictobs bench `out` = FILE.json"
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
        for r in acc:
            if r.value is None and r.error is None:
                raise InputError(
                    f"{source}: accuracy case {r.name!r} has value null and no error, so nothing could be "
                    "compared with it; write the baseline again with frictobs bench `out` = FILE.json"
                )
        for r in spd:
            if r.ratio is None and r.error is None:
                raise InputError(
                    f"{source}: speed case {r.name!r} has ratio null and no error, so nothing could be "
                    "compared with it; write the baseline again with frictobs bench `out` = FILE.json"
                )
        dup = duplicate_names([r.name for r in acc] + [r.name for r in spd])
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
    from frictobs.io.jsonio import read_json

    data = read_json(path, what="baseline file")
    return BenchReport.from_dict(data, source=f"baseline file {str(path)!r}")
