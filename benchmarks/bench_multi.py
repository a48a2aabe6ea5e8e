"""Synthesis cost for p friction elements (p = 1, 2, 3 at n = 4 and 8, relative to one solve) and
the simulation step cost p = 2 against p = 1.

For each size a seeded random plant (A shifted to be Hurwitz with margin 0.5, random B and E
with E_i B_i > 0, two outputs, lambda_i in [-1, -0.1]; the first seed whose design is
certified), the CPU seconds of ``synthesize_multi`` with ``formulation="multi"`` (the
p-element LMI also for p = 1, whose default is the p = 1 path; posing the LMI, the bisection, the
re-checks) and of one solve of its margin LMI (posed once, then solved again at half the
certified rate: the cost of one bisection step), and their ratio. p = 1 also runs
``frictobs.synthesize`` on the same plant (its compiled-store path) for comparison. A
benchmark, not a test: nothing here asserts a time.

Simulation (``--sim``, the default part too): CPU seconds per step of
``frictobs.simulation.multi.simulate_multi`` (numba, compiled before timing) for the two-mass drive
(p = 2, n = 4) and for the arm through the same module (p = 1, n = 2), both from a paper-style
start with compensation, 10 s at dt = 1e-4 s; and the existing p = 1 kernel's step for the arm
(``frictobs.simulate``, continuous time, the implicit friction step, no recording) as the reference.
Printed: seconds per step and the ratios p = 2 / p = 1 (multi), p = 1 multi / p = 1 kernel.

Trade-off curve (``--only tradeoff``, the default part too): CPU seconds of
``frictobs.analysis.tradeoff_multi.tradeoff_multi`` on the two-mass drive (8 radii from 2 to 100
rad/s: 8 syntheses, 8 noise gains) against one ``synthesize_multi`` at the default limits, and
their ratio (8 would be 8 syntheses of the cost of the default one; radii below it stop their
bisection at other points).


Sampled (``--only sampled``, the default part too): CPU seconds per plant step of the two-mass
drive with the controller sampled at 1 and 5 kHz (``rate``, 2^14 counts per revolution) against the
continuous run (the controller at every dt), dt = 2e-5 s, and their ratios.

Usage: python benchmarks/bench_multi.py [--repeats N] [--only synthesis|simulation|sampled|tradeoff]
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
            synthesize_multi(plant, formulation="multi")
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


def _cpu(fn, reps: int) -> float:
    """Median CPU seconds of ``fn()`` over ``reps`` calls."""
    t = []
    for _ in range(reps):
        start = time.process_time()
        fn()
        t.append(time.process_time() - start)
    return statistics.median(t)


def simulation_costs(reps: int, T: float = 10.0, dt: float = 1e-4) -> None:
    """Print the per-step cost of the multi-friction simulation, p = 2 and p = 1, and of the
    existing p = 1 kernel (module docstring)."""
    from frictobs.model.multi import two_mass_drive
    from frictobs.model.paper import FIG4_X0, FIG4_XHAT0
    from frictobs.model.plant import rotating_arm
    from frictobs.model.problem import Gains
    from frictobs.simulation import Integrator, Recording, simulate
    from frictobs.simulation.multi import simulate_multi
    from frictobs.synthesis.multi_feedback import place_multi

    steps = round(T / dt)
    drive = two_mass_drive()
    d2 = synthesize_multi(drive, decay_fraction=0.5)
    fb = place_multi(drive, [-10.0, -12.0, -14.0, -16.0])
    arm = rotating_arm()
    d1 = synthesize_multi(MultiPlant.from_plant(arm), decay_fraction=0.5)
    N1 = np.array([[-8.0, -0.9]])  # Table II
    x0, xh0 = list(FIG4_X0), list(FIG4_XHAT0)
    x2, xh2 = [-1.57, 0.0, -1.2, 0.0], [-1.5, 0.0, -1.25, 0.0]
    gains = Gains(L=d1.L, k=d1.K[0], N=N1)
    integ = Integrator(dt=dt, backend="numba")

    def runs(t_end: float) -> tuple:
        k = round(t_end / dt)
        rec = Recording(every=k)
        return (
            lambda: simulate_multi(d2, fb, x0=x2, xh0=xh2, t_end=t_end, dt=dt, record_every=k),
            lambda: simulate_multi(d1, N1, x0=x0, xh0=xh0, t_end=t_end, dt=dt, record_every=k),
            lambda: simulate(arm, gains=gains, x0=x0, xhat0=xh0, T=t_end, integrator=integ, recording=rec),
        )

    long, short = runs(T), runs(T / 10)
    for fn in long:
        fn()  # compile (or load from numba's cache) before timing
    # per step with the set-up (checks, matrices) removed: the difference of a run and its tenth
    t2, t1, t0 = ((_cpu(a, reps) - _cpu(b, reps)) / (0.9 * steps) for a, b in zip(long, short, strict=True))
    print(f"simulation CPU per step (runs of {steps} and {steps // 10} steps of dt = {dt:g} s, "
          f"difference, medians of {reps}):")  # fmt: skip
    print(f"  p = 2 two-mass drive (multi)       {1e9 * t2:8.1f} ns")
    print(f"  p = 1 arm (multi)                  {1e9 * t1:8.1f} ns")
    print(f"  p = 1 arm (existing kernel)        {1e9 * t0:8.1f} ns")
    print(f"  ratios: p = 2 / p = 1 (multi) = {t2 / t1:.2f}, p = 1 multi / p = 1 kernel = {t1 / t0:.2f}")


def tradeoff_cost(reps: int, points: int = 8) -> None:
    """Print the CPU cost of the two-mass trade-off curve relative to one synthesis (module docs)."""
    from frictobs.analysis.tradeoff_multi import tradeoff_multi
    from frictobs.model.multi import two_mass_drive

    drive = two_mass_drive()
    synthesize_multi(drive)  # cvxpy and the solver loaded before timing
    one = _cpu(lambda: synthesize_multi(drive), reps)
    curve = _cpu(lambda: tradeoff_multi(drive, points=points), reps)
    print(f"tradeoff_multi, two-mass drive, {points} radii: {curve:.3f} s CPU / one synthesize_multi "
          f"{one:.3f} s = {curve / one:.1f} (medians of {reps})")  # fmt: skip


def sampled_costs(reps: int, T: float = 10.0, dt: float = 2e-5) -> None:
    """Print the per-plant-step cost of the sampled p = 2 run (the controller of
    ``frictobs.controller.multi`` at 1 and 5 kHz, 2^14 counts per revolution on both angles)
    against the continuous run (the controller at every step dt), the two-mass drive, the same
    start, both compiled before timing; the ratio sampled / continuous."""
    from frictobs.model.multi import two_mass_drive
    from frictobs.simulation.multi import simulate_multi
    from frictobs.synthesis.multi_feedback import place_multi

    steps = round(T / dt)
    drive = two_mass_drive()
    design = synthesize_multi(drive, decay_fraction=0.5)
    fb = place_multi(drive, [-10.0, -12.0, -14.0, -16.0])
    x0, xh0 = [-1.57, 0.0, -1.2, 0.0], [-1.5, 0.0, -1.25, 0.0]

    def run(t: float, rate: float | None):
        q = None if rate is None else 2.0**14
        rec = round(t / dt)
        return lambda: simulate_multi(design, fb, x0=x0, xh0=xh0, t_end=t, dt=dt, rate=rate, quantize=q,
                                      record_every=rec)  # fmt: skip

    def pair(t_end: float, rate: float | None) -> tuple:
        return run(t_end, rate), run(t_end / 10, rate)

    cost = {}
    for rate in (None, 1000.0, 5000.0):
        long, short = pair(T, rate)
        long()  # compile (or load from numba's cache) before timing
        cost[rate] = (_cpu(long, reps) - _cpu(short, reps)) / (0.9 * steps)
    print(f"sampled p = 2 simulation, CPU per plant step (dt = {dt:g} s, {steps} steps, difference of a run "
          f"and its tenth, medians of {reps}):")  # fmt: skip
    c0 = cost[None]
    print(f"  continuous (controller every dt)   {1e9 * c0:8.1f} ns")
    for rate in (1000.0, 5000.0):
        sub = round(1 / (rate * dt))
        print(f"  sampled {rate:6g} Hz, 2^14 counts   {1e9 * cost[rate]:8.1f} ns  ({sub} plant steps/sample; "
              f"ratio to continuous {cost[rate] / c0:.2f})")  # fmt: skip


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3, help="repeats, the median printed (default 3)")
    parser.add_argument("--only", choices=("synthesis", "simulation", "sampled", "tradeoff"), default=None,
                        help="one part only")  # fmt: skip
    args = parser.parse_args()
    reps = max(args.repeats, 1)
    if args.only in (None, "tradeoff"):
        tradeoff_cost(reps)
    if args.only == "tradeoff":
        return 0
    if args.only in (None, "simulation"):
        simulation_costs(reps)
    if args.only in (None, "sampled"):
        sampled_costs(reps)
    if args.only in ("simulation", "sampled"):
        return 0
    print("synthesis CPU [s] / one solve of its margin LMI [s] = ratio (solves of the bisection)")
    for n in (4, 8):
        for p in (1, 2, 3):
            plant, seed = first_certified(n, p)
            synth, solves, single = [], 0, []
            for _ in range(reps):
                start = time.process_time()
                design = synthesize_multi(plant, formulation="multi")  # the p-element LMI, also for p = 1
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
