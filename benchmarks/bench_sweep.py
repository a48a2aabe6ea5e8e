"""Benchmark of robustness sweeps (frictobs.sweep): in-process against a Dask LocalCluster.

Prints, in one run:

1. the throughput of one Monte Carlo sweep (runs of 10 s at 5 kHz with the 2e4-count encoder,
   +-20 % on Fs, Fc, vs) run inline (the batch kernel on numba threads over all cores), on the
   ``threads`` scheduler and on a LocalCluster of one single-threaded worker process per core,
   timed interleaved; the ratios, runs per second per core, and a check that the three tables
   are identical;
2. the per-chunk overhead of each scheduler: a sweep of runs that take almost no time
   (T = 1 ms), one run per chunk;
3. the LocalCluster's start-up time, and a projection of the time of 10^6 runs on N workers
   from the measured per-core throughput and per-chunk overhead.

Usage: python benchmarks/bench_sweep.py [--quick] [--runs N] [--chunk C] [--workers W]
(--quick: 256 runs, under a minute; without it 10^5 runs, half an hour per path or more on
two cores: give --runs to measure a smaller size, the projection says how the time scales).
"""

from __future__ import annotations

import argparse
import logging
import os
import statistics
import time

from frictobs import rotating_arm
from frictobs.bench._timing import time_interleaved
from frictobs.model.paper import NOMINAL_K, NOMINAL_L, NOMINAL_N
from frictobs.model.problem import Gains
from frictobs.simulation import Sampling
from frictobs.sweep import SweepSpec, sweep
from frictobs.sweep.table import table_csv

GAINS = Gains(L=NOMINAL_L, k=NOMINAL_K, N=NOMINAL_N)
LAB = Sampling(rate=5000, quantize=20000)


def _cores() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="256 runs (under a minute)")
    ap.add_argument("--runs", type=int, default=None, help="runs of the throughput sweep (default 1e5)")
    ap.add_argument("--chunk", type=int, default=32, help="runs per chunk (default 32)")
    ap.add_argument("--workers", type=int, default=_cores(), help="threads or worker processes")
    ap.add_argument("--repeats", type=int, default=None, help="interleaved repeats (default 2 quick, 1 else)")
    ap.add_argument("--paths", default="inline,threads,cluster", help="comma-separated subset of the paths")
    args = ap.parse_args()
    runs = args.runs or (256 if args.quick else 100_000)
    repeats = args.repeats or (2 if args.quick else 1)
    W, C = args.workers, args.chunk
    arm = rotating_arm()
    spec = SweepSpec(monte_carlo=runs, spread=0.2, seed=0)
    print(f"frictobs sweep benchmark: {runs} runs of 10 s at 5 kHz (2e4 counts), chunk {C}, {W} workers, "
          f"{_cores()} cores")  # fmt: skip

    from dask.distributed import Client, LocalCluster

    t = time.perf_counter()
    cluster = LocalCluster(
        n_workers=W, threads_per_worker=1, processes=True, dashboard_address=":0", silence_logs=logging.ERROR
    )
    Client(cluster).close()
    startup = time.perf_counter() - t
    address = cluster.scheduler_address
    try:
        paths = {
            "inline": lambda s, c: sweep(arm, s, gains=GAINS, sampling=LAB, chunk=c, scheduler="inline"),
            "threads": lambda s, c: sweep(arm, s, gains=GAINS, sampling=LAB, chunk=c, scheduler="threads",
                                          workers=W),
            "cluster": lambda s, c: sweep(arm, s, gains=GAINS, sampling=LAB, chunk=c, scheduler=address),
        }  # fmt: skip
        chosen = args.paths.split(",")
        unknown = set(chosen) - set(paths)
        if unknown or "inline" not in chosen or "cluster" not in chosen:
            raise SystemExit(f"--paths: {list(paths)} with inline and cluster, received {args.paths}")
        paths = {n: paths[n] for n in chosen}
        warm = SweepSpec(monte_carlo=2 * W, spread=0.2, seed=1)
        for fn in paths.values():  # compile / load the kernel everywhere
            fn(warm, 1)
        timings = time_interleaved(
            [{n: (lambda fn=fn: fn(spec, C)) for n, fn in paths.items()}], repeats=repeats, warmup=0
        )
        tables = {n: table_csv(timings.outputs[n][0][0].columns) for n in paths}
        same = len(set(tables.values())) == 1
        med = {n: timings.median_total(n) for n in paths}
        print("\n1. throughput (median of interleaved repeats)")
        for n in paths:
            rate = runs / med[n]
            print(f"   {n:8s} {med[n]:8.2f} s   {rate:8.1f} runs/s   {rate / W:7.1f} runs/s/core")
        others = [n for n in paths if n != "inline"]
        ratios = "   ".join(f"{n} / inline time = {med[n] / med['inline']:.3f}" for n in others)
        print(f"   {ratios}   tables identical: {same}")

        tiny = SweepSpec(monte_carlo=max(64, 8 * W), spread=0.2, seed=2)
        over = {}
        for n in paths:
            ts = []
            for _ in range(3):
                t = time.perf_counter()
                sweep(arm, tiny, gains=GAINS, sampling=LAB, T=1e-3, chunk=1,
                      scheduler=address if n == "cluster" else n,
                      workers=W if n == "threads" else None)  # fmt: skip
                ts.append(time.perf_counter() - t)
            over[n] = statistics.median(ts) / tiny.size
        print(f"\n2. per-chunk overhead ({tiny.size} chunks of one 1 ms run, median of 3)")
        for n in paths:
            print(f"   {n:8s} {1e3 * over[n]:8.2f} ms per chunk (wall, {W} workers)")

        # projection: o = wall time per chunk measured with W workers. Worker-side overhead:
        # o W per chunk, shared by the N workers; at worst all of o is serial work of the
        # scheduler, a floor of (chunks x o) whatever N.
        per_core = runs / med["cluster"] / W
        o = over["cluster"]
        print(f"\n3. LocalCluster start-up {startup:.1f} s; projection of 10^6 runs (10 s at 5 kHz) "
              f"with {per_core:.1f} runs/s per worker core, {1e3 * o:.1f} ms per chunk")  # fmt: skip
        for chunk in (C, 256):
            n_chunks = -(-1_000_000 // chunk)
            floor = n_chunks * o
            print(f"   chunk {chunk}: {n_chunks} chunks; serial-scheduler floor {floor / 60:.1f} min")
            for N in (2, 16, 64, 256, 1024):
                compute = 1_000_000 / (per_core * N)
                total = max(compute + n_chunks * o * W / N, floor)
                print(f"     N = {N:5d} workers: {total / 3600:7.2f} h (compute {compute / 3600:.2f} h)")
    finally:
        cluster.close()


if __name__ == "__main__":
    main()
