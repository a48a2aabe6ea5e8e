"""Synthesis cost for p friction elements: p = 1, 2, 3 at n = 4 and 8, relative to one solve.

For each size a seeded random plant (A shifted to be Hurwitz with margin 0.5, random B and E
with E_i B_i > 0, two outputs, lambda_i in [-1, -0.1]; the first seed whose design is
certified), the CPU seconds of ``synthesize_multi`` (posing the LMI, the bisection, the
re-checks) and of one solve of its margin LMI (posed once, then solved again at half the
certified rate: the cost of one bisection step), and their ratio. p = 1 also runs
``frictobs.synthesize`` on the same plant (its compiled-store path) for comparison. A
benchmark, not a test: nothing here asserts a time.

Usage: python benchmarks/bench_multi.py [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from frictobs.errors import FrictobsError
from frictobs.model.multi import MultiPlant
from frictobs.model.plant import Plant
from frictobs.synthesis.multi import LIMIT_MARGIN, _solve, margin_problem, scaling, synthesize_multi
from frictobs.synthesis.observer import synthesize


def random_plant(n: int, p: int, seed: int) -> MultiPlant | None:
    rng = np.random.default_rng(seed)
    G = rng.standard_normal((n, n))
    A = G - (np.max(np.linalg.eigvals(G).real) + 0.5) * np.eye(n)
    B = rng.standard_normal((n, p))
    E = rng.standard_normal((p, n))
    eb = np.einsum("ij,ji->i", E, B)
    if np.min(np.abs(eb)) < 0.2:
        return None
    E = E * np.sign(eb)[:, None]
    try:
        return MultiPlant(A=A, B=B, C=rng.standard_normal((2, n)), E=E, lambdas=-rng.uniform(0.1, 1.0, p))
    except FrictobsError:
        return None


def first_certified(n: int, p: int) -> tuple[MultiPlant, int]:
    for seed in range(200):
        plant = random_plant(n, p, seed)
        if plant is None:
            continue
        try:
            synthesize_multi(plant)
        except FrictobsError:
            continue
        return plant, seed
    raise SystemExit(f"no certified random plant with n = {n}, p = {p} in 200 seeds")


def one_solve(plant: MultiPlant, beta: float) -> float:
    """CPU seconds of one warm solve of the plant's margin LMI at ``beta`` (posed and solved once first)."""
    R, K = 100.0, 1000.0
    w0 = min(max(float(np.max(np.abs(np.linalg.eigvals(plant.Abar)))), 1e-12), R)
    sc = scaling(plant.Abar, plant.B, plant.C, plant.E, w0=w0)
    kb = K * (1 - LIMIT_MARGIN) * sc.dc[None, :] / sc.dg[:, None]
    mp = margin_problem(sc, radius=R * (1 - LIMIT_MARGIN) / w0, kbound=kb)
    _solve(mp, beta / w0, "CLARABEL")
    start = time.process_time()
    _solve(mp, beta / w0, "CLARABEL")
    return time.process_time() - start


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="repeats, the median printed (default 3)")
    args = parser.parse_args()
    reps = max(args.repeats, 1)
    print("synthesis CPU [s] / one solve of its margin LMI [s] = ratio (solves of the bisection)")
    for n in (4, 8):
        for p in (1, 2, 3):
            plant, seed = first_certified(n, p)
            synth, solves, single = [], 0, []
            for _ in range(reps):
                start = time.process_time()
                design = synthesize_multi(plant)
                synth.append(time.process_time() - start)
                solves = design.solves
                single.append(one_solve(plant, 0.5 * design.beta))
            s, o = statistics.median(synth), statistics.median(single)
            line = (
                f"  n = {n} p = {p} (seed {seed:3d}): {s:7.3f} / {o:6.4f} = {s / o:6.1f}  ({solves} solves)"
            )
            if p == 1:
                one = Plant(A=plant.A, B=plant.B, C=plant.C, E=plant.E)
                t = []
                for _ in range(reps):
                    start = time.process_time()
                    synthesize(one, lam=float(plant.lambdas[0]))
                    t.append(time.process_time() - start)
                line += f"; frictobs.synthesize (p = 1 path) {statistics.median(t):.3f} s"
            print(line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
