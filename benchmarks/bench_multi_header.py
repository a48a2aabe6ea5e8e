"""Per-sample cost of the exported p = 2 C header against the p = 1 implicit header (issue 22).

Each header (``frictobs export``: the p = 1 implicit scheme's ``c_header``, the p-element
``multi_c_header``) is compiled with ``cc -std=c99 -O2 -ffp-contract=off`` (the flags of the
bit-for-bit tests) and steps over a recorded sequence of measurements ``--loops`` times, timed
in C with ``clock_gettime``, side by side in one run:

* p = 1: the arm at 5 kHz with the 2e4-count encoder (the measurements of
  ``bench_implicit_step.py``: the ZOH run, which hunts, so the implicit step meets sliding
  arguments at most samples);
* p = 2: the two-mass drive (``two_mass_drive()``, synthesised at half its maximal decay rate,
  poles -10 ... -16) at 5 kHz with 2^14 counts per revolution, 10 s from the start of
  ``tests/test_multi_export.py`` (it settles: stuck and sliding samples of both elements);
* p = 2, strongly coupled: the two-joint stage (``examples/two_joint_stage.toml``, E B far from
  diagonal: kappa = 0.99 unweighted, 0.49 in the sweep's weighted norm at 5 kHz; more Gauss-Seidel
  sweeps per sample than the drive), the same start and encoder.

Each header's torques are summed in C and compared with the Python controller's
(``MultiDiscreteController.run``; for p = 1 ``DiscreteController.step``): the sums must be equal
to the last bit, or the run is reported as not matching. Times depend on the machine and its
load; the ratios to the p = 1 header are the result.

Usage: python benchmarks/bench_multi_header.py [--loops 50]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from frictobs.controller.multi import multi_discrete_controller
from frictobs.io.c_header import c_header
from frictobs.io.c_header_multi import multi_c_header
from frictobs.model.multi import load_multi_plant, two_mass_drive
from frictobs.simulation.multi import simulate_multi
from frictobs.synthesis.multi import synthesize_multi
from frictobs.synthesis.multi_feedback import place_multi

ROOT = Path(__file__).resolve().parents[1]
RATE = 5000.0
T = 10.0
X0 = [-1.57, 0.0, -1.2, 0.0]
XH0 = [-1.5, 0.0, -1.25, 0.0]

_MAIN = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "ctl.h"
#ifndef FROBS_P
#define FROBS_P 1
#endif
int main(int argc, char **argv)
{
    int loops = atoi(argv[1]), K = 0, cap = 1 << 17, i, l, j;
    double *y = malloc(sizeof(double) * cap), acc = 0.0, v, first = 0.0;
    struct timespec t0, t1;
    while (scanf("%lf", &v) == 1) {
        if (K == cap) y = realloc(y, sizeof(double) * (cap *= 2));
        y[K++] = v;
    }
    K /= FROBS_M;
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (l = 0; l < loops; ++l) {
        frictobs_state s;
        frictobs_reset(&s);
        acc = 0.0;
        for (i = 0; i < K; ++i) {
#if FROBS_P > 1
            double u[FROBS_P];
            frictobs_step(&s, y + (size_t)i * FROBS_M, u);
            for (j = 0; j < FROBS_P; ++j) acc += u[j];
#else
            acc += frictobs_step(&s, y[i]);
            (void)j;
#endif
        }
        if (l == 0) first = acc;
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    v = (t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec);
    printf("%.6g %.17g %d\n", v / ((double)loops * K), first, K);
    free(y);
    return 0;
}
"""


def _time_header(cc: str, header: str, ys: np.ndarray, loops: int) -> tuple[float, float, int]:
    """(seconds per sample, sum of the torques of one pass, samples) of the compiled header."""
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        (d / "ctl.h").write_text(header)
        (d / "main.c").write_text(_MAIN)
        subprocess.run([cc, "-std=c99", "-O2", "-ffp-contract=off", "main.c", "-o", "bench", "-lm"], cwd=d,
                       check=True)  # fmt: skip
        feed = "\n".join(f"{v:.17g}" for v in np.ravel(ys)) + "\n"
        res = subprocess.run([str(d / "bench"), str(loops)], input=feed, capture_output=True, text=True,
                             check=True)  # fmt: skip
        per, acc, K = res.stdout.split()
        return float(per) * 1e-9, float(acc), int(K)


def _p1_case():
    """(header, measurements, the Python torques' sum) of the arm's implicit controller."""
    import bench_implicit_step as p1

    from frictobs import rotating_arm
    from frictobs.model.paper import FIG4_X0, FIG4_XHAT0
    from frictobs.model.problem import Gains
    from frictobs.simulation import Sampling, simulate

    arm = rotating_arm()
    gains = Gains.for_plant(arm, k=[98.0], L=[100.0, 80.0], N=[-8.0, -0.9])
    r = simulate(arm, gains=gains, x0=FIG4_X0, xhat0=FIG4_XHAT0, T=T,
                 sampling=Sampling(rate=RATE, quantize=20000, scheme="zoh"))  # fmt: skip
    ys = r.y_meas[:, 0]
    ctl = p1._controller(arm, gains, "implicit")
    ctl.reset()
    acc = 0.0
    for y in ys:
        acc += ctl.step(float(y))
    return c_header(ctl), ys, acc


def _p2_case(plant, *, decay_fraction: float = 0.5):
    """(header, measurements (K, m), the Python torques' sum, kappa) of a p-element plant."""
    design = synthesize_multi(plant, decay_fraction=decay_fraction)
    fb = place_multi(plant, [-10.0, -12.0, -14.0, -16.0])
    r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=T, dt=1.0 / RATE, rate=RATE, quantize=2**14)
    ctl = multi_discrete_controller(design, fb, RATE, xh0=XH0)
    us = ctl.run(r.sample_y)
    acc = 0.0
    for row in us:  # the C loop's order of summation
        for u in row:
            acc += u
    return multi_c_header(ctl), r.sample_y, acc, ctl.kappa


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--loops", type=int, default=50)
    args = ap.parse_args()
    cc = shutil.which("cc")
    if cc is None:
        print("no C compiler (cc) on this machine")
        return
    h1, y1, s1 = _p1_case()
    cases = [("p = 1 arm (implicit header)", h1, y1, s1, None)]
    stage = load_multi_plant(ROOT / "examples" / "two_joint_stage.toml")
    for label, plant in (("p = 2 two-mass drive", two_mass_drive()), ("p = 2 two-joint stage", stage)):
        h, ys, s, kappa = _p2_case(plant)
        cases.append((label, h, ys, s, kappa))
    base = None
    for label, header, ys, want, kappa in cases:
        per, got, K = _time_header(cc, header, ys, args.loops)
        base = per if base is None else base
        same = (
            "torques' sum = Python's to the last bit"
            if got == want
            else f"NOT MATCHING ({got!r} vs {want!r})"
        )
        extra = "" if kappa is None else f", kappa = {kappa:.3g}"
        print(f"{label}: header {len(header.encode())} bytes, {K} samples x {args.loops}, {per * 1e9:.1f} ns "
              f"per sample, ratio to p = 1 {per / base:.2f}{extra}; {same}")  # fmt: skip


if __name__ == "__main__":
    main()
