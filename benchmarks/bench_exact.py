"""Exact certificate checks: how often float64 decides, and what the exact judge costs.

On seeded random plants (``frictobs.bench.random_plant``, n = 2..8, m = 1, 2) and seeded
collocated flexible arms (n = 4, 6, 8), each design that ``synthesize`` returns (limits R = 100,
K = 1000) is checked three ways, interleaved:

* ``float``: :func:`frictobs.check_certificate` with ``exact="never"`` (numpy; the margins must
  clear five times their rounding bounds, Q formed in extended precision);
* ``exact``: ``exact="always"`` (the certificate repaired to B'P = H exactly and judged in
  rationals, SPR by Routh and Sturm: :mod:`frictobs.checks.exact`);
* and the design's pole-radius check (float, or exact Moebius/Routh where float cannot decide).

It prints how many designs floating point could decide (every margin beyond +-5 times its
bound and the SPR margin above ``SPR_FLOAT_MARGIN``), how many needed exact arithmetic, how
many a *pure float64* bound (eps n |P| |M|, no extended precision) could decide, that every
exact verdict is "passed", and the cost of the exact check relative to the float one (median
and max of the per-design ratio of median times).

Usage: python benchmarks/bench_exact.py [--designs N] [--repeats R]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import warnings

import numpy as np

from frictobs.bench import time_interleaved
from frictobs.bench._plants import flexible_arm, random_plant
from frictobs.checks.certificate import SAFETY, SPR_FLOAT_MARGIN, check_certificate, lyapunov_checks
from frictobs.checks.stability import poles_within
from frictobs.errors import FrictobsError
from frictobs.synthesis.observer import synthesize


def _problems():
    """Seeded problems, n = 2..8, m = 1, 2, then flexible arms; an endless generator."""
    seed = 0
    while True:
        for n in range(2, 9):
            for m in (1, 2):
                yield random_plant(n, seed, m=m)
        for modes in (1, 2, 3):
            yield flexible_arm(modes, seed)
        seed += 1


def _pure_float64_decides(problem, gains, cert) -> bool:
    """lambda_min(Q) clears 5 eps n |P| |M| with Q formed and decomposed in double only."""
    M, _ = problem.error_matrices(gains)
    P = 0.5 * (cert.P + cert.P.T)
    d = np.exp2(np.round(-0.5 * np.log2(np.abs(np.diag(P)).clip(1e-300))))
    Pe = P * d[:, None] * d[None, :]
    Me = M / d[:, None] * d[None, :]
    Q = -(Pe @ Me + Me.T @ Pe + 2 * cert.beta * Pe)
    eps, n = np.finfo(float).eps, M.shape[0]
    bound = eps * n * np.linalg.norm(Pe, 2) * np.linalg.norm(Me, 2)
    evp = np.linalg.eigvalsh(Pe)[0] / (eps * n * np.linalg.norm(Pe, 2))
    return bool(np.linalg.eigvalsh(0.5 * (Q + Q.T))[0] > SAFETY * bound and evp > SAFETY)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--designs", type=int, default=64, help="number of designs (default 64)")
    ap.add_argument("--repeats", type=int, default=5, help="timed repeats per design (default 5)")
    args = ap.parse_args(argv)
    designs, tried = [], 0
    gen = _problems()
    while len(designs) < args.designs:
        pr = next(gen)
        tried += 1
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                d = synthesize(pr.plant, lam=pr.lam, max_pole_radius=100.0, max_k=1000.0, binding=False)
            except FrictobsError:
                continue
        designs.append(d)
    ns = [d.plant.n for d in designs]
    print(
        f"{len(designs)} designs from {tried} seeded plants (n = {min(ns)}..{max(ns)}, "
        f"m <= {max(d.plant.m for d in designs)})"
    )
    float_decided = pure = radius_exact = 0
    exact_pass = float_pass = 0
    ratios, t_float, t_exact = [], [], []
    for d in designs:
        pr, g, c = d.problem, d.gains, d.certificate
        lyap = {x.name: x for x in lyapunov_checks(pr, g, c)}
        fl = check_certificate(pr, g, c, exact="never")
        spr_margin = next(x for x in fl.checks if x.name.startswith("T(s - beta) SPR")).value
        margins = [v.value for k, v in lyap.items() if k.startswith("lambda_min")]
        decided = all(abs(v) > SAFETY for v in margins) and fl.passed and spr_margin > SPR_FLOAT_MARGIN
        float_decided += decided
        float_pass += fl.passed
        pure += _pure_float64_decides(pr, g, c)
        ex = check_certificate(pr, g, c, exact="always")
        exact_pass += ex.passed
        M = pr.error_matrices(g)[0]
        radius_exact += poles_within(M, d.limits.max_pole_radius)[2]
        tm = time_interleaved(
            [
                {
                    "float": lambda pr=pr, g=g, c=c: check_certificate(pr, g, c, exact="never"),
                    "exact": lambda pr=pr, g=g, c=c: check_certificate(pr, g, c, exact="always"),
                }
            ],
            repeats=args.repeats,
        )
        tf = statistics.median(r[0] for r in tm.seconds["float"])
        te = statistics.median(r[0] for r in tm.seconds["exact"])
        t_float.append(tf)
        t_exact.append(te)
        ratios.append(te / tf)
    k = len(designs)
    print(
        f"  decided by floating point (margins beyond +-{SAFETY:g} x bound, SPR margin): {float_decided}/{k}"
    )
    print(f"  needed exact arithmetic:                                          {k - float_decided}/{k}")
    print(f"  decidable by a pure float64 bound (5 eps n |P| |M|, no longdouble): {pure}/{k}")
    print(f"  pole-radius check needed exact arithmetic:                        {radius_exact}/{k}")
    print(f"  exact judge passed: {exact_pass}/{k}; float check passed: {float_pass}/{k}")
    print(
        f"  cost exact / float check: median {statistics.median(ratios):.2f}x, max {max(ratios):.2f}x "
        f"(float median {1e3 * statistics.median(t_float):.2f} ms, exact median "
        f"{1e3 * statistics.median(t_exact):.2f} ms, max {1e3 * max(t_exact):.2f} ms)"
    )
    return 0 if exact_pass == k else 1


if __name__ == "__main__":
    sys.exit(main())
