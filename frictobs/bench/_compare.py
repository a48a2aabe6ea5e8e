"""Judging a report against a baseline (:func:`compare`) and the readable table of both."""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass
from functools import partial
from typing import Any

from frictobs.bench._model import DEFAULT_RATIO_FACTOR, within
from frictobs.bench._results import AccuracyResult, BenchReport, SpeedResult, finite_or_none
from frictobs.errors import InputError

__all__ = ["Comparison", "ComparisonRow", "compare", "format_report"]


# -- comparison with a baseline ----------------------------------------------------------------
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
            "current": finite_or_none(self.current),
            "baseline": finite_or_none(self.baseline),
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
    row = partial(ComparisonRow, r.name, "accuracy")
    bval = None if b is None else b.value
    if r.error is not None:
        return row(None, bval, r.tolerance, "FAIL", r.error)
    if r.reference is not None:
        limit = f"ref {r.reference:.6g} {r.tolerance}"
        if r.passed:
            return row(r.value, bval, limit, "ok")
        return row(r.value, bval, limit, "FAIL", f"{r.value:.6g} {r.unit} is outside {limit} ({r.source})")
    if bval is None:
        return row(r.value, None, r.tolerance, "new", "no baseline value")
    limit = f"baseline {bval:.6g} {r.tolerance}"
    if within(r.value, bval, r.check, r.atol, r.rtol):
        return row(r.value, bval, limit, "ok")
    return row(r.value, bval, limit, "FAIL", f"{r.value:.6g} {r.unit} drifted outside {limit}")


def _compare_speed(r: SpeedResult, b: SpeedResult | None, factor: float) -> ComparisonRow:
    row = partial(ComparisonRow, r.name, "speed")
    bratio = None if b is None else b.ratio
    if r.error is not None:
        return row(None, bratio, "", "FAIL", r.error)
    if bratio is None:
        return row(r.ratio, None, "", "new", "no baseline ratio")
    floor = bratio / factor
    limit = f">= {floor:.3g} (baseline {bratio:.3g} / {factor:g})"
    if r.ratio >= floor:
        return row(r.ratio, bratio, limit, "ok")
    message = f"speed-up {r.ratio:.3g}x of {r.path!r} over {r.baseline!r} fell below {limit}"
    return row(r.ratio, bratio, limit, "FAIL", message)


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
            status, message = "skipped", "not selected in this run"
        else:
            status = "missing"
            message = (
                "in the baseline but not run (renamed or removed? a `plant` missing? "
                "regenerate the baseline with `out`)"
            )
        rows.append(ComparisonRow(name, kind, None, bval, "", status, message))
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
