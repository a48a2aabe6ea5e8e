"""Simulation with reference tracking against regulation, as a ratio (issue 20, item 3).

The arm with Table II's observer and the feedback poles -24, -20 (N = [-12.48, -1.065]), 10 s at
5 kHz with 2e4 counts, each scheme: a regulation run from the Fig. 4 start against tracking runs
of a 0.5 rad S-curve and a +-0.1 rad, 0.2 rad/s triangle (what tracking adds: sampling the
reference into arrays, the reference torque per sample, the tracking metrics), and the regulation
run again through the tracking path with the reference ``step:0`` (the same trajectory bit for
bit, rho = 0: the overhead alone; the other references also change the dynamics, more sliding
and fewer exact stuck steps). The paths are
timed interleaved, ``--repeats`` times each after one warm-up run (the kernel compiled or loaded
from numba's cache), and the median is reported; the times depend on the machine and its load,
the ratios are the result. ``sample`` is the cost of sampling the reference alone
(:func:`frictobs.controller.tracking.sample_reference`).

Usage: python benchmarks/bench_tracking.py [--repeats 5] [--T 10]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from frictobs import rotating_arm
from frictobs.controller.reference import Reference
from frictobs.controller.tracking import sample_reference
from frictobs.model.paper import NOMINAL_K, NOMINAL_L
from frictobs.model.problem import Gains
from frictobs.simulation import Sampling, simulate

N = [[-12.48, -1.065]]
REFERENCES = {
    "scurve:0.5,0.5,2": Reference.scurve(0.5, 0.5, 2.0),
    "triangle:0.1,0.2": Reference.triangle(0.1, 0.2),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--T", type=float, default=10.0)
    args = ap.parse_args()
    arm = rotating_arm()
    gains = Gains(L=NOMINAL_L, k=NOMINAL_K, N=N)
    print(f"{'scheme':<9} {'reference':<18} {'regulation':>11} {'tracking':>10} {'ratio':>7} {'sample':>9}")
    for scheme in ("zoh", "implicit"):
        samp = Sampling(rate=5000.0, quantize=20000.0, scheme=scheme)
        paths = {
            "regulation": lambda s=samp: simulate(arm, gains=gains, T=args.T, sampling=s),
            # the same trajectory bit for bit (rho = 0) through the tracking path: its overhead alone
            "step:0 from Fig. 4": lambda s=samp: simulate(arm, gains=gains, T=args.T, sampling=s,
                                                          reference="step:0", x0=[-1.57, 0.0],
                                                          xhat0=[-1.5, 0.0]),
        }  # fmt: skip
        for name, ref in REFERENCES.items():
            paths[name] = lambda s=samp, r=ref: simulate(arm, gains=gains, T=args.T, sampling=s, reference=r)
        times: dict[str, list[float]] = {k: [] for k in paths}
        for fn in paths.values():
            fn()  # warm-up
        for _ in range(args.repeats):
            for key, fn in paths.items():  # interleaved: the load affects every path alike
                t0 = time.perf_counter()
                fn()
                times[key].append(time.perf_counter() - t0)
        t_reg = statistics.median(times["regulation"])
        t = np.arange(round(args.T * 5000.0) + 1) / 5000.0
        t_ovh = statistics.median(times["step:0 from Fig. 4"])
        print(f"{scheme:<9} {'step:0 (overhead)':<18} {t_reg * 1e3:>9.0f}ms {t_ovh * 1e3:>8.0f}ms "
              f"{t_ovh / t_reg:>7.3f}")  # fmt: skip
        for name, ref in REFERENCES.items():
            t0 = time.perf_counter()
            sample_reference(ref, arm, N[0], t)
            t_smp = time.perf_counter() - t0
            t_tr = statistics.median(times[name])
            print(f"{scheme:<9} {name:<18} {t_reg * 1e3:>9.0f}ms {t_tr * 1e3:>8.0f}ms {t_tr / t_reg:>7.3f} "
                  f"{t_smp * 1e3:>7.1f}ms")  # fmt: skip


if __name__ == "__main__":
    main()
