"""Synthesis speed: solves per synthesis against n, compile-once against rebuilding, the CLI.

Three measurements, each printed as figures and ratios measured in the same run:

1. **Solves and time per synthesis against n** (2, 4, 8, 12, 16): for the arm with 0, 1, 3, 5
   and 7 collocated flexible modes (``frictobs.bench.flexible_arm``, two seeds each; dense
   random plants with many states are almost never of the class), under the default limits
   |s| < 100, |k| <= 1000: the number of SDP solves of one synthesis, its wall time, and the
   time of one Clarabel solve of the same margin LMI (the floor, timed interleaved with the
   syntheses); the ratio synthesis / one solve says how many solves' worth of time a
   synthesis costs (the goal: <= 10 at n >= 8).
2. **Solve paths** on the named problems of ``frictobs.bench`` (the arm under several limits and
   random plants, n = 2..6): ``rebuild`` (problem built and compiled at every solve), ``dpp``
   (compiled once, ``problem.solve``), ``direct`` (compiled once, conic data to Clarabel) and
   ``direct+cache`` (compiled once across syntheses, ``LMICache``), interleaved.
3. The wall time of ``frictobs synthesize --lambda -2.572`` (imports included) and
   ``frictobs --help``.

Usage: python benchmarks/bench_synthesis.py [--quick] [--json]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time

from frictobs.bench import flexible_arm, synthesis_problems, time_interleaved
from frictobs.model.problem import Problem
from frictobs.synthesis.lmi import initial_coordinates
from frictobs.synthesis.observer import synthesize
from frictobs.synthesis.solve import LMICache, LMISolver

PATHS = ("rebuild", "dpp", "direct", "direct+cache")
#: Flexible modes of the scaling plants (n = 2 + 2 modes) and their seeds.
SCALING_MODES = {2: 0, 4: 1, 8: 3, 12: 5, 16: 7}
SCALING_SEEDS = (0, 1)


def _problem(n: int, seed: int) -> Problem:
    pr = flexible_arm(SCALING_MODES[n], seed)
    return Problem.of(pr.plant, lam=pr.lam, max_pole_radius=100.0, max_k=1000.0)


def scaling(quick: bool, repeats: int) -> list[dict]:
    """Solves, synthesis time and one-solve time per n (medians over plants and repeats)."""
    rows = []
    for n in SCALING_MODES:
        if quick and n > 8:
            continue
        for seed in SCALING_SEEDS[: 1 if quick else None]:
            if n == 2 and seed > 0:  # no modes: the arm itself, once
                continue
            pr = _problem(n, seed)
            lim = pr.limits
            coords = initial_coordinates(pr)
            one = LMISolver("margin", coords.structure)
            one.solve(coords, 0.01)  # compile and warm up
            design = None

            cache = LMICache()
            synthesize(pr.plant, lam=pr.lam, binding=False, cache=cache, **lim.to_dict())  # compile

            def synth(pr=pr, lim=lim):
                return synthesize(pr.plant, lam=pr.lam, binding=False, **lim.to_dict())

            def cached(pr=pr, lim=lim, cache=cache):
                return synthesize(pr.plant, lam=pr.lam, binding=False, cache=cache, **lim.to_dict())

            def solve(one=one, coords=coords):
                return one.solve(coords, 0.01)

            units = [{"synthesis": synth, "cached": cached, "one solve": solve}]
            t = time_interleaved(units, repeats=repeats)
            design = t.outputs["synthesis"][-1][0]
            ts, tc, t1 = t.median_total("synthesis"), t.median_total("cached"), t.median_total("one solve")
            st = design.stats
            rows.append({
                "n": n, "seed": seed, "solves": st.solves, "search_solves": st.search_solves,
                "synthesis_s": ts, "cached_s": tc, "one_solve_s": t1, "ratio": ts / t1,
                "ratio_cached": tc / t1, "beta": design.beta, "upper_bound": design.beta_sup,
            })  # fmt: skip
    return rows


def time_paths(problems, repeats: int):
    """Whole-synthesis times, per-solve times and the betas of every path, interleaved."""
    cache = LMICache()

    def call(path: str, pr: Problem):
        kw = {"path": "direct", "cache": cache} if path == "direct+cache" else {"path": path}
        lim = pr.limits.to_dict()
        return lambda: synthesize(pr.plant, lam=pr.lam, binding=False, **kw, **lim)

    units = [{path: call(path, p.build()) for path in PATHS} for p in problems]
    timings = time_interleaved(units, repeats=repeats)
    times = {p: [t for rep in timings.seconds[p] for t in rep] for p in PATHS}
    designs = {p: [d for rep in timings.outputs[p] for d in rep] for p in PATHS}
    betas = {p: [d.beta for d in designs[p]] for p in PATHS}
    per_solve = {p: [d.stats.solve_seconds / d.stats.solves for d in designs[p]] for p in PATHS}
    return times, betas, per_solve


def wall(cmd: list[str], repeats: int) -> float:
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        subprocess.run(cmd, check=True, capture_output=True)
        out.append(time.perf_counter() - t)
    return statistics.median(out)


def _bound(value: float | None) -> str:
    return "none" if value is None else format(value, ".4g")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="n <= 8, fewer problems and repeats")
    ap.add_argument("--json", action="store_true", help="print one JSON object")
    args = ap.parse_args()
    reps = 2 if args.quick else 3
    rows = scaling(args.quick, reps)
    problems = synthesis_problems("quick" if args.quick else "full")
    times, betas, per_solve = time_paths(problems, reps)
    med = {p: statistics.median(times[p]) for p in PATHS}
    med_solve = {p: statistics.median(per_solve[p]) for p in PATHS}
    cli = wall([sys.executable, "-m", "frictobs.cli", "synthesize", "--lambda", "-2.572"], reps)
    helptime = wall([sys.executable, "-m", "frictobs.cli", "--help"], reps)
    paths = {
        p: {"median_synthesis_s": med[p], "median_per_solve_s": med_solve[p],
            "speedup_vs_rebuild": med["rebuild"] / med[p]}
        for p in PATHS
    }  # fmt: skip
    agree = all(
        abs(a - b) <= 1e-2 * max(a, b) for p in PATHS for a, b in zip(betas[p], betas["rebuild"], strict=True)
    )
    report = {"scaling": rows, "paths": paths, "betas_agree_within_1pc": agree, "cli_synthesize_s": cli,
              "cli_help_s": helptime}  # fmt: skip
    if args.json:
        print(json.dumps(report, indent=2))
        return 0
    print("solves and time per synthesis (flexible arms, |s| < 100, |k| <= 1000; medians, interleaved)")
    print("  ratio: synthesis / one solve; cached: the LMIs compiled once across syntheses (LMICache)")
    print(
        f"  {'n':>3} {'seed':>5} {'solves':>7} {'search':>7} {'synthesis':>11} {'cached':>11}"
        f" {'one solve':>11} {'ratio':>7} {'cached':>7} {'beta':>10} {'proven bound':>13}"
    )
    for r in rows:
        print(
            f"  {r['n']:>3} {r['seed']:>5} {r['solves']:>7} {r['search_solves']:>7} "
            f"{r['synthesis_s'] * 1e3:>9.1f}ms {r['cached_s'] * 1e3:>9.1f}ms {r['one_solve_s'] * 1e3:>9.2f}ms"
            f" {r['ratio']:>7.1f} {r['ratio_cached']:>7.1f} {r['beta']:>10.4g} {_bound(r['upper_bound']):>13}"
        )
    print("\nsolve paths on the named problems (median per synthesis, per solve, speed-up over rebuild)")
    for p in PATHS:
        d = report["paths"][p]
        ms, per = d["median_synthesis_s"] * 1e3, d["median_per_solve_s"] * 1e3
        print(f"  {p:>13}: {ms:8.1f} ms  {per:6.2f} ms/solve  {d['speedup_vs_rebuild']:5.2f}x")
    print(f"  decay rates agree within 1 % across paths: {report['betas_agree_within_1pc']}")
    print(f"\nCLI: frictobs synthesize --lambda -2.572 {cli:.2f} s (imports included), ", end="")
    print(f"frictobs --help {helptime:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
