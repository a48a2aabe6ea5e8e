"""Per-sample cost of the implicit controller step against the ZOH step, as ratios (issue 19).

1. The controller steps as the simulator's kernel compiles them (numba: ``compensation`` with
   the ZOH update, and ``implicit_step``), each in a compiled loop over the same measurements
   (a 10 s run of the arm at 5 kHz with the 2e4-count encoder, Table II's gains, Fig. 4's start),
   ``--c-loops`` times: time per sample and the ratio.
2. The exported C header (``frictobs export --format c``) of each scheme, compiled with ``cc
   -std=c99 -O2``, stepping over the same measurements ``--c-loops`` times (timed in C with
   ``clock_gettime``), time per sample and the ratio.

The measurements are those of the ZOH run, which hunts: the implicit step meets sliding
arguments (its Newton iteration) at most samples, the costly case.

Times depend on the machine and its load; the ratios are the result.

Usage: python benchmarks/bench_implicit_step.py [--c-loops 200]
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from frictobs import rotating_arm
from frictobs.controller.discrete import discrete_controller
from frictobs.io.c_header import c_header
from frictobs.model.paper import FIG4_X0, FIG4_XHAT0
from frictobs.model.problem import Gains
from frictobs.simulation import Sampling, simulate

RATE = 5000.0
T = 10.0

_MAIN = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "ctl.h"
int main(int argc, char **argv)
{
    int loops = atoi(argv[1]), K = 0, cap = 1 << 17, i, l;
    double *y = malloc(sizeof(double) * cap), acc = 0.0, v;
    struct timespec t0, t1;
    while (scanf("%lf", &v) == 1) {
        if (K == cap) y = realloc(y, sizeof(double) * (cap *= 2));
        y[K++] = v;
    }
    clock_gettime(CLOCK_MONOTONIC, &t0);
    for (l = 0; l < loops; ++l) {
        frictobs_state s;
        frictobs_reset(&s);
        for (i = 0; i < K; ++i) acc += frictobs_step(&s, y[i]);
    }
    clock_gettime(CLOCK_MONOTONIC, &t1);
    v = (t1.tv_sec - t0.tv_sec) * 1e9 + (t1.tv_nsec - t0.tv_nsec);
    printf("%.6g %.17g\n", v / ((double)loops * K), acc);
    free(y);
    return 0;
}
"""


def kernel_times(loops: int) -> dict[str, float]:
    """The compiled controller steps (the functions the kernel compiles) over the same recorded
    measurements: a numba loop around ``compensation`` + the ZOH update, and one around
    ``implicit_step``; seconds per sample of each."""
    import numba

    from frictobs.controller.compensation import friction_rows
    from frictobs.simulation._kernel import kernels

    kern = kernels("numba")
    comp, istep = kern.compensation, kern.implicit_step

    @numba.njit(cache=False)
    def zoh_loop(Phi, Gam, E, C, kv, N, fc, ys, xh0, loops):  # pragma: no cover - compiled
        acc = 0.0
        xh = np.empty(2)
        xo = np.empty(2)
        for _ in range(loops):
            xh[:] = xh0
            for y in ys:
                ulin = N[0] * xh[0] + N[1] * xh[1]
                vh = E[0] * xh[0] + E[1] * xh[1] + kv[0] * (y - (C[0] * xh[0] + C[1] * xh[1]))
                acc += ulin + comp(fc, vh, ulin, 0.0, 1.0)
                for j in range(2):
                    xo[j] = Phi[j, 0] * xh[0] + Phi[j, 1] * xh[1] + Gam[j, 0] * y
                xh[:] = xo
        return acc

    @numba.njit(cache=False)
    def implicit_loop(G, GB, GL, H, kv, N, fc, c, ys, xh0, loops):  # pragma: no cover - compiled
        acc = 0.0
        xh = np.empty(2)
        xo = np.empty(2)
        yv = np.empty(1)
        for _ in range(loops):
            xh[:] = xh0
            u = 0.0
            for y in ys:
                yv[0] = y
                ulin, w, _ = istep(G, GB, GL, H, kv, N, fc, c[0], c[1], c[2], c[3], c[4], 1.0, xh, yv, u, xo)
                u = ulin + w
                xh[:] = xo
                acc += u
        return acc

    arm = rotating_arm()
    gains = Gains.for_plant(arm, k=[98.0], L=[100.0, 80.0], N=[-8.0, -0.9])
    r = simulate(arm, gains=gains, x0=FIG4_X0, xhat0=FIG4_XHAT0, T=T,
                 sampling=Sampling(rate=RATE, quantize=20000, scheme="zoh"))  # fmt: skip
    ys = np.ascontiguousarray(r.y_meas[:, 0])
    fc = friction_rows(arm.friction)
    xh0 = np.array(FIG4_XHAT0, dtype=float)
    z = _controller(arm, gains, "zoh")
    im = _controller(arm, gains, "implicit")
    G, GB, GL, H = (np.array(a) for a in im.implicit.flat())
    c = np.array([im.implicit.b, *im.implicit_constants, im.implicit.theta])
    args_z = (z.Phi, z.Gam, z.E.ravel(), z.C.ravel(), z.k, z.N.ravel(), fc, ys, xh0)
    args_i = (G, GB, GL, H, im.k, im.N.ravel(), fc, c, ys, xh0)
    out = {}
    for name, fn, a in (("zoh", zoh_loop, args_z), ("implicit", implicit_loop, args_i)):
        fn(*a, 1)  # compile
        t0 = time.perf_counter()
        fn(*a, loops)
        out[name] = (time.perf_counter() - t0) / (loops * ys.size)
    return out


def c_times(loops: int) -> dict[str, float] | None:
    cc = shutil.which("cc")
    if cc is None:
        return None
    arm = rotating_arm()
    gains = Gains.for_plant(arm, k=[98.0], L=[100.0, 80.0], N=[-8.0, -0.9])
    out = {}
    r = simulate(arm, gains=gains, x0=FIG4_X0, xhat0=FIG4_XHAT0, T=T,
                 sampling=Sampling(rate=RATE, quantize=20000, scheme="zoh"))  # fmt: skip
    for scheme in ("zoh", "implicit"):
        ctl = _controller(arm, gains, scheme)
        with tempfile.TemporaryDirectory() as tmp:
            d = Path(tmp)
            (d / "ctl.h").write_text(c_header(ctl))
            (d / "main.c").write_text(_MAIN)
            subprocess.run([cc, "-std=c99", "-O2", "main.c", "-o", "bench", "-lm"], cwd=d, check=True)
            feed = "\n".join(f"{v:.17g}" for v in r.y_meas[:, 0]) + "\n"
            res = subprocess.run([str(d / "bench"), str(loops)], input=feed, capture_output=True, text=True,
                                 check=True)  # fmt: skip
            out[scheme] = float(res.stdout.split()[0]) * 1e-9
    return out


def _controller(arm, gains, scheme):
    """The DiscreteController of the gains (a Design is not needed for the step)."""
    from frictobs.checks.certificate import Certificate
    from frictobs.model.problem import Problem
    from frictobs.synthesis.design import Design

    problem = Problem(arm, arm.sector_constant)
    design = Design(problem=problem, gains=gains, certificate=Certificate(P=np.eye(2), beta=1.0))
    return discrete_controller(design, RATE, xh0=FIG4_XHAT0, scheme=scheme)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--c-loops", type=int, default=200)
    args = ap.parse_args()
    k = kernel_times(args.c_loops)
    ratio = k["implicit"] / k["zoh"]
    print(f"kernel-compiled step (numba), per sample: zoh {k['zoh'] * 1e9:.1f} ns, "
          f"implicit {k['implicit'] * 1e9:.1f} ns, ratio implicit/zoh {ratio:.2f}")  # fmt: skip
    c = c_times(args.c_loops)
    if c is None:
        print("C: no compiler (cc) on this machine")
        return
    print(f"C header step, per sample: zoh {c['zoh'] * 1e9:.1f} ns, implicit {c['implicit'] * 1e9:.1f} ns, "
          f"ratio implicit/zoh {c['implicit'] / c['zoh']:.2f}")  # fmt: skip


if __name__ == "__main__":
    main()
