"""Regression benchmarks: accuracy against the paper and speed against baselines.

Accuracy cases compare a figure (lambda, the Table II bounds, the verification of the nominal
gains, the Fig. 4 steady-state errors, decay rates synthesised for named problems, friction
identified from seeded data) with its reference and tolerance; speed cases time a path and
its baseline interleaved in the same run and report the ratio (> 1: the path is faster).
With --compare BASELINE.json the run fails when an accuracy figure leaves its tolerance or
a speed ratio falls below the baseline's ratio divided by --ratio-factor (default 3).
--plant FILE adds accuracy cases for your own plant (its lambda, the synthesised decay rate,
the exact re-verification of the designed gains); record them once with --out.

Exit code 0 when every case passes (and the comparison, if asked), 1 on a regression or a
failing case, 2 on bad input (an unreadable or malformed baseline, an unknown case, a bad
plant file).
"""

from __future__ import annotations

import argparse

from frictobs.cli._common import finite_float, print_json
from frictobs.io.atomic import commit_outputs

__all__ = ["add_arguments", "run"]


def _ratio_factor(text: str) -> float:
    x = finite_float(text)
    if x < 1:
        raise argparse.ArgumentTypeError(f"expected a factor >= 1, received {text!r}")
    return x


def _positive_int(text: str) -> int:
    try:
        x = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, received {text!r}") from None
    if x < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, received {text!r}")
    return x


def _limit(text: str) -> float | None:
    if text.lower() == "none":
        return None
    x = finite_float(text)
    if x <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number or 'none', received {text!r}")
    return x


def add_arguments(parser: argparse.ArgumentParser) -> None:
    mode = parser.add_mutually_exclusive_group()
    mode.add_argument(
        "--quick",
        dest="mode",
        action="store_const",
        const="quick",
        help="the CI selection, under a minute (default)",
    )
    mode.add_argument(
        "--full",
        dest="mode",
        action="store_const",
        const="full",
        help="every case, larger workloads and more repeats (a few minutes)",
    )
    parser.set_defaults(mode="quick")
    parser.add_argument(
        "--compare",
        metavar="BASELINE.json",
        default=None,
        help="judge the run against a baseline written by --out; exit 1 on a regression",
    )
    parser.add_argument(
        "--ratio-factor",
        type=_ratio_factor,
        metavar="F",
        default=None,
        help="a speed ratio fails when below the baseline's ratio / F (default 3)",
    )
    parser.add_argument(
        "--out", metavar="FILE.json", default=None, help="write the report (a baseline) to FILE"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    parser.add_argument(
        "--plant",
        metavar="FILE",
        nargs="+",
        action="extend",
        default=[],
        help="plant file(s) (TOML with a [friction] table) to add as accuracy cases",
    )
    parser.add_argument(
        "--max-pole-radius",
        type=_limit,
        metavar="R",
        default=100.0,
        help="observer pole radius limit of the --plant syntheses [rad/s] (default 100; 'none')",
    )
    parser.add_argument(
        "--max-k",
        type=_limit,
        metavar="K",
        default=1000.0,
        help="bound |k| <= K of the --plant syntheses (default 1000; 'none')",
    )
    parser.add_argument(
        "--case",
        metavar="PATTERN",
        nargs="+",
        action="extend",
        default=None,
        help="run only the cases whose names match these shell patterns (e.g. 'paper.*')",
    )
    parser.add_argument(
        "--repeats",
        type=_positive_int,
        metavar="N",
        default=None,
        help="timed repeats of every speed case (default: per case and mode)",
    )
    parser.add_argument("--list", action="store_true", help="list the selected cases and exit")


def _plant_cases(args: argparse.Namespace) -> list:
    from frictobs.bench import plant_cases
    from frictobs.errors import InputError

    if args.max_pole_radius is None and args.max_k is None:
        raise InputError("--max-pole-radius none and --max-k none leave the decay rate unbounded; keep one")
    out: list = []
    for path in args.plant:
        out.extend(plant_cases(path, max_pole_radius=args.max_pole_radius, max_k=args.max_k))
    names = [c.name for c in out]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"two --plant files give the same case names {dup}; rename one of the files")
    return out


def _list(selection) -> str:
    from frictobs.bench import AccuracyCase

    lines = []
    for c in selection:
        if isinstance(c, AccuracyCase):
            ref = "baseline" if c.reference is None else f"{c.reference:.6g}"
            lines.append(f"accuracy {c.name}  ref {ref}  ({c.source})")
        else:
            lines.append(f"speed    {c.name}  {c.path} | {c.baseline}")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from frictobs.bench import (
        DEFAULT_RATIO_FACTOR,
        all_case_names,
        cases,
        compare,
        format_report,
        load_report,
        select_cases,
    )

    factor = DEFAULT_RATIO_FACTOR if args.ratio_factor is None else args.ratio_factor
    baseline = load_report(args.compare) if args.compare is not None else None  # bad file: exit 2 first
    extra = _plant_cases(args)
    every = [*cases(args.mode), *extra]
    selection = select_cases(every, args.case)
    if args.list:
        print(_list(selection))
        return 0
    from frictobs._progress import counted
    from frictobs.bench import run_cases

    mode = "off" if args.json else "auto"
    tick, shown = counted(len(selection), unit="case", desc="frictobs bench", mode=mode)
    try:
        report = run_cases(selection, mode=args.mode, repeats=args.repeats, progress=tick)
    finally:
        if shown is not None:
            shown.close()
    if args.out is not None:
        from frictobs.io.atomic import write_text

        write_text(args.out, report.to_json(), what="bench report")
    comparison = None
    if baseline is not None:
        ran = set(report.names)
        if args.case is not None:  # a chosen subset: every other baseline case is skipped
            skipped = set(baseline.names) - ran
        else:  # the mode's cases: a baseline case that exists no more (or a missing --plant) fails
            skipped = (set(all_case_names()) | {c.name for c in extra}) - ran
        comparison = compare(report, baseline, ratio_factor=factor, skipped=skipped)
    commit_outputs()  # --out in place before the report says anything
    if args.json:
        out = report.to_dict()
        if comparison is not None:
            out["comparison"] = comparison.to_dict()
        print_json(out)
    else:
        print(format_report(report, comparison))
    ok = report.passed if comparison is None else comparison.passed
    return 0 if ok else 1
