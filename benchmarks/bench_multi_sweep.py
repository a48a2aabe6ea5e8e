"""Cost of a Monte Carlo sweep of the two-mass drive (p = 2): the check of every draw against one
run, and the chunk size and scheduler against one run per chunk in this process.

``sweep_multi(monte_carlo=N, spreads=[Fs[2]=0.05, vs[1]=0.1])`` at R = 50, |K_ij| <= 100, T = 1 s
from the docs' start. Printed (ratios only): the CPU time of checking that a draw makes a valid
plant (done for every draw before any run; measured over 1000 draws) over the wall time of one run
(a synthesis and a simulation); and the wall time of N = 8 runs inline with chunk 4, and on 2
threads with chunk 1, over inline with chunk 1 (the tables are equal bit for bit, checked here).
A benchmark, not a test: nothing here asserts a time.

Usage: python benchmarks/bench_multi_sweep.py [--runs N] [--quick]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from frictobs.model.multi import load_multi_plant
from frictobs.sweep.multi import _check_plants, parse_element_spread, sweep_multi
from frictobs.sweep.multi_draws import monte_carlo_draws

PLANT = Path(__file__).resolve().parent.parent / "examples" / "two_mass.toml"
OPTIONS = dict(x0=[-1.57, 0.0, -1.2, 0.0], xh0=[-1.5, 0.0, -1.25, 0.0], T=1.0, max_pole_radius=50.0,
               max_k=100.0)  # fmt: skip
SPREADS = ("Fs[2]=0.05", "vs[1]=0.1")


def _sweep(runs: int, **extra):
    spreads = [parse_element_spread(s) for s in SPREADS]
    t0 = time.perf_counter()
    result = sweep_multi(load_multi_plant(PLANT), monte_carlo=runs, spreads=spreads, **OPTIONS, **extra)
    return result, time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=8)
    parser.add_argument("--quick", action="store_true", help="4 runs")
    args = parser.parse_args()
    if args.quick:
        args.runs = 4
    plant = load_multi_plant(PLANT)
    _sweep(1)  # compile the simulation kernel, warm the solver
    draws = monte_carlo_draws(plant, [parse_element_spread(s) for s in SPREADS], runs=1000, seed=0)
    t0 = time.process_time()
    _check_plants(plant, (), draws, draws.labels)
    check = (time.process_time() - t0) / draws.runs
    _, one = _sweep(1)
    print(f"check of one draw / one run (design + simulation): {check / one:.2e}")
    base, t_base = _sweep(args.runs)
    for label, extra in (("inline, chunk 4", {"chunk": 4}),
                         ("threads x2, chunk 1", {"scheduler": "threads", "workers": 2})):  # fmt: skip
        result, t = _sweep(args.runs, **extra)
        same = all(np.array_equal(c, result.columns[n], equal_nan=c.dtype.kind == "f")
                   for n, c in base.columns.items())  # fmt: skip
        print(f"{args.runs} runs {label:<20s} / inline, chunk 1: {t / t_base:.2f}   table equal: {same}")


if __name__ == "__main__":
    main()
