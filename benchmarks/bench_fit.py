"""The fit's model choice and the raw-log path, as ratios of paths timed in one run (issue 21).

On the paper's example data (80 constant-velocity points, examples/arm_friction.csv) and on a
seeded per-sample log shaped like a worm drive's (46 runs of 500 rows), each timed
``--repeats`` times in the same run:

1. ``fit_friction(delta=1)``: one fit per branch (the paper's eq. 31);
2. ``fit_friction(delta="auto")``: the fits with delta fixed and free and the F-test between
   them (the default of ``frictobs fit``), plus the soft_l1 refit when the residuals have
   outliers;
3. for the log: finding the runs and their batch-means standard errors (``run_means``), and
   the naive fit of all moving samples as independent points, against the fit of the run means.

The median over the repeats is reported. Times depend on the machine and its load; the ratios
are the result.

Usage: python benchmarks/bench_fit.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import math
import statistics
import time
from pathlib import Path

import numpy as np

from frictobs.identification import RawLog, fit_friction, read_friction_csv, run_means

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "arm_friction.csv"


def _log(seed: int = 0) -> RawLog:
    """46 runs of 500 rows (10 at standstill), rpm quantised to whole rpm, AR(1) torque ripple."""
    rng = np.random.default_rng(seed)
    rpm_step = 2 * math.pi / 60
    v, t = [], []
    for rpm in np.concatenate([-np.geomspace(5, 3000, 23)[::-1], np.geomspace(5, 3000, 23)]):
        w = abs(rpm) * rpm_step
        tau = np.sign(rpm) * (2.0e-3 + 1.0e-3 * np.exp(-w / 5.0) + 1.0e-5 * w)
        e = np.zeros(490)
        for j in range(1, 490):
            e[j] = 0.9 * e[j - 1] + rng.normal(0, 0.3e-3 * math.sqrt(1 - 0.81))
        v += [np.zeros(10), np.round(rpm + rng.normal(0, 0.7, 490)) * rpm_step]
        t += [rng.normal(0, 2e-4, 10), tau + e]
    return RawLog(velocity=np.concatenate(v), torque=np.concatenate(t))


def _median(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    data = read_friction_csv(EXAMPLE)
    fixed = _median(lambda: fit_friction(data.velocity, data.torque, delta=1.0), args.repeats)
    auto = _median(lambda: fit_friction(data.velocity, data.torque, delta="auto"), args.repeats)
    print(f"example (80 points): delta = 1 {1e3 * fixed:.1f} ms, auto {1e3 * auto:.1f} ms "
          f"(ratio {auto / fixed:.2f})")  # fmt: skip
    log = _log()
    table = run_means(log)
    keep = log.velocity != 0
    t_means = _median(lambda: run_means(log), args.repeats)
    t_runs = _median(lambda: fit_friction(table.velocity, table.torque, delta=1.0), args.repeats)
    t_naive = _median(lambda: fit_friction(log.velocity[keep], log.torque[keep], delta=1.0), args.repeats)
    print(f"log ({log.n} rows, {table.n} runs): run_means {1e3 * t_means:.1f} ms, fit of the run means "
          f"{1e3 * t_runs:.1f} ms, naive fit of {int(keep.sum())} samples {1e3 * t_naive:.1f} ms "
          f"(naive / (run_means + fit) {t_naive / (t_means + t_runs):.1f})")  # fmt: skip


if __name__ == "__main__":
    main()
