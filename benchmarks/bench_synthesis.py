"""Synthesis speed: rebuilding the cvxpy problem at every bisection step against compile-once.

Paths (see frictobs.solve): ``rebuild`` builds and compiles the LMI problem at every step;
``dpp`` compiles once with beta as a cvxpy Parameter and calls ``problem.solve``; ``direct``
compiles once and hands A(beta) = A0 + beta A1 to Clarabel through ``solve_via_data``;
``direct+cache`` re-uses the compiled problem across syntheses of the same size (LMICache).
All paths run the same bisection on the named problems of ``frictobs.bench`` (the arm under
several limits and seeded random plants, n = 2..6) in one process, interleaved, so the
printed ratios are comparable on a noisy machine. Also times the whole CLI
(``frictobs synthesize --lambda -2.572``, imports included) and ``frictobs --help``.
The same comparison, direct against rebuild, is the speed case ``synthesis.compile_once`` of
``frictobs bench``.

Usage: python benchmarks/bench_synthesis.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

from frictobs.bench import synthesis_problems, time_interleaved
from frictobs.solve import LMICache
from frictobs.synthesis import synthesize

PATHS = ("rebuild", "dpp", "direct", "direct+cache")


def time_paths(problems, repeats: int):
    """Whole-synthesis times, per-solve times and the betas of every path, interleaved."""
    cache = LMICache()

    def call(path, plant, lam, limits):
        kw = {"path": "direct", "cache": cache} if path == "direct+cache" else {"path": path}
        return lambda: synthesize(plant, lam=lam, binding=False, **kw, **limits)

    units = []
    for p in problems:
        plant, lam = p.build()
        units.append({path: call(path, plant, lam, p.limits) for path in PATHS})
    timings = time_interleaved(units, repeats=repeats)
    times = {p: [t for rep in timings.seconds[p] for t in rep] for p in PATHS}
    designs = {p: [d for rep in timings.outputs[p] for d in rep] for p in PATHS}
    betas = {p: [d.beta for d in designs[p]] for p in PATHS}
    per_solve = {p: [d.info["solve_seconds"] / d.info["solves"] for d in designs[p]] for p in PATHS}
    return times, betas, per_solve


def wall(cmd: list[str], repeats: int) -> float:
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer problems and repeats (CI)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()
    problems = synthesis_problems("quick", speed=True) if args.quick else synthesis_problems("full")
    repeats = 2 if args.quick else 5
    times, betas, per_solve = time_paths(problems, repeats)
    step = {p: statistics.median(v) for p, v in per_solve.items()}
    med = {p: statistics.median(v) for p, v in times.items()}
    tot = {p: sum(v) for p, v in times.items()}
    agree = max(abs(a - b) / b for a, b in zip(betas["rebuild"], betas["direct"], strict=True))
    exe = [sys.executable, "-m", "frictobs.cli"]
    cli = wall([*exe, "synthesize", "--lambda", "-2.572"], 3)
    helpt = wall([*exe, "--help"], 3)
    res = {
        "problems": [p.name for p in problems],
        "repeats": repeats,
        "median_seconds": med,
        "total_seconds": tot,
        "ratio_rebuild_over_dpp": tot["rebuild"] / tot["dpp"],
        "ratio_rebuild_over_direct": tot["rebuild"] / tot["direct"],
        "ratio_dpp_over_direct": tot["dpp"] / tot["direct"],
        "ratio_rebuild_over_direct_cached": tot["rebuild"] / tot["direct+cache"],
        "median_seconds_per_solve": step,
        "ratio_per_solve_rebuild_over_direct": step["rebuild"] / step["direct"],
        "max_relative_beta_difference_rebuild_vs_direct": agree,
        "cli_synthesize_wall_seconds": cli,
        "cli_help_wall_seconds": helpt,
    }
    if args.json:
        print(json.dumps(res, indent=2))
        return 0
    print(f"synthesis, {len(problems)} problems x {repeats} repeats, same bisection on every path")
    print("  problems: " + ", ".join(p.name for p in problems))
    print("(direct+cache re-uses the compiled problem across syntheses of the same size: LMICache)")
    head = f"{'path':13s} {'median [ms]':>12s} {'total [s]':>10s} {'rebuild/path':>13s}"
    print(head + f" {'per solve [ms]':>15s} {'rebuild/path':>13s}")
    for p in PATHS:
        print(
            f"{p:13s} {med[p] * 1e3:12.1f} {tot[p]:10.3f} {tot['rebuild'] / tot[p]:13.2f}"
            f" {step[p] * 1e3:15.2f} {step['rebuild'] / step[p]:13.2f}"
        )
    print(f"max relative difference of beta, rebuild vs direct: {agree:.2e}")
    print(f"frictobs synthesize --lambda -2.572 (wall, imports included): {cli:.3f} s")
    print(f"frictobs --help (wall): {helpt:.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
