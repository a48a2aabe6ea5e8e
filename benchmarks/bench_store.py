"""The store of compiled LMIs against cvxpy, in one run.

The arm's synthesis (``frictobs synthesize --lambda -2.572``: the design, then one synthesis
for each of the knee's 12 radii, each warm-started from the previous) through the stored conic
data (path "direct", Clarabel called directly; the store is built first if it is missing) and
through cvxpy (path "dpp": cvxpy's parameter cache and ``problem.solve``), alternated so that a
change of the machine's load hits both alike. Printed: the median of the per-repeat CPU ratios
store / cvxpy and the median CPU seconds of each. A benchmark, not a test: nothing here asserts
a time.

Usage: python benchmarks/bench_store.py [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from frictobs import rotating_arm
from frictobs.model.problem import Limits
from frictobs.synthesis.feedback import default_feedback
from frictobs.synthesis.observer import synthesize
from frictobs.synthesis.solve import LMICache


def run(path: str) -> float:
    """CPU seconds of the design and the knee's 12 syntheses through ``path``."""
    arm = rotating_arm()
    cache = LMICache()
    start = time.process_time()
    design = synthesize(arm, lam=-2.572, path=path, cache=cache)
    N, _ = default_feedback(arm.A, arm.B, 20.0)
    previous = None
    for R in np.geomspace(2.0, 100.0, 12):
        problem = design.problem.with_limits(Limits(float(R), 1000.0))
        previous = synthesize(problem, N=N, path=path, cache=cache, binding=False, warm_start=previous)
    return time.process_time() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5, help="alternated repeats (default 5)")
    args = parser.parse_args()
    run("direct")  # the store built (or read) and numba / BLAS warm before anything is counted
    run("dpp")
    store, cvx = [], []
    for _ in range(max(args.repeats, 1)):
        store.append(run("direct"))
        cvx.append(run("dpp"))
    ratios = [s / c for s, c in zip(store, cvx, strict=True)]
    print("arm: design + the knee's 12 syntheses, CPU through the store / through cvxpy (path dpp)")
    print(
        f"  {statistics.median(ratios):.2f}x   (store {statistics.median(store):.2f} s, "
        f"cvxpy {statistics.median(cvx):.2f} s; ratios {', '.join(f'{r:.2f}' for r in ratios)})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
