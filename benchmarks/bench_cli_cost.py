"""Whole-process CPU cost of the main command against importing its two big dependencies.

Issue 18, item 18: ``frictobs synthesize --lambda -2.572`` (with the knee of the trade-off, and
with ``--no-knee``) against ``python -c "import cvxpy, scipy.linalg"``, the floor every
synthesis pays. The processes are run in alternation (base, command, base, command, ...), so
that a change of the machine's load hits both of a pair alike; the CPU time of each (user +
system, the process and its children) is the delta of ``resource.getrusage(RUSAGE_CHILDREN)``
around it. Printed: per variant, the median of the per-pair ratios command / base, and the
median CPU seconds of each. The goal is a ratio <= 1.1 with the knee. A benchmark, not a test:
nothing here asserts a time.

Usage: python benchmarks/bench_cli_cost.py [--pairs N] [--json] [-- extra synthesize arguments]
"""

from __future__ import annotations

import argparse
import json
import resource
import statistics
import subprocess
import sys

BASE = [sys.executable, "-c", "import cvxpy, scipy.linalg"]
COMMAND = [sys.executable, "-m", "frictobs.cli", "synthesize", "--lambda", "-2.572"]
VARIANTS = {"with the knee": [], "--no-knee": ["--no-knee"]}


def cpu_of(cmd: list[str]) -> float:
    """CPU seconds (user + system) of one run of ``cmd`` to completion."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def paired(cmd: list[str], pairs: int) -> dict:
    """Alternate base and command ``pairs`` times (one warm-up pair first, not counted: it
    fills the OS file cache and numba's cache for both)."""
    cpu_of(BASE)
    cpu_of(cmd)
    base, mine = [], []
    for _ in range(pairs):
        base.append(cpu_of(BASE))
        mine.append(cpu_of(cmd))
    ratios = [m / b for m, b in zip(mine, base, strict=True)]
    return {
        "median_ratio": statistics.median(ratios),
        "ratios": ratios,
        "median_cpu_command": statistics.median(mine),
        "median_cpu_base": statistics.median(base),
        "pairs": pairs,
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--pairs", type=int, default=5, help="paired runs per variant (default 5, at least 5)"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("extra", nargs="*", help="more synthesize arguments (after --)")
    args = parser.parse_args()
    if args.pairs < 5:
        parser.error("--pairs must be at least 5")
    results = {name: paired(COMMAND + flags + args.extra, args.pairs) for name, flags in VARIANTS.items()}
    if args.json:
        print(json.dumps({"base": " ".join(BASE[1:]), "command": " ".join(COMMAND[1:]), "results": results}))
        return 0
    print(f'CPU of `{" ".join(COMMAND[1:] + args.extra)}` / CPU of `python -c "import cvxpy, scipy.linalg"`')
    print("(median of per-pair ratios; alternate runs; getrusage(RUSAGE_CHILDREN) deltas)")
    for name, r in results.items():
        spread = ", ".join(f"{x:.2f}" for x in r["ratios"])
        print(
            f"  {name:14s} {r['median_ratio']:.2f}x   (command {r['median_cpu_command']:.2f} s, "
            f"base {r['median_cpu_base']:.2f} s; ratios {spread})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
