"""Synthesis with a torque limit against synthesis without it, as a ratio (issue 20, item 2).

For the paper's arm (default limits, lambda = -2.572) and a small servo (J = 4e-4 kg m^2, a
0.3 N m drive), each timed ``--repeats`` times in the same run:

1. ``frictobs.synthesize`` alone (the KYP search for L and k, N by pole placement);
2. the same followed by :func:`frictobs.analysis.torque.design_for_limit` (N chosen by the
   invariant-ellipsoid LMIs and the bisection on the decay rate, re-checked in numpy);
3. the region of the design's own N (:func:`frictobs.analysis.torque.torque_report`, one SDP).

For p friction elements (issue 22 item 4), the two-mass drive (``two_mass_drive()``, the design
at half the maximal rate, limits 5 and 10 N m, the paper-style start of examples/two_mass.py) in
the same way: ``synthesize_multi`` alone, the same followed by
:func:`frictobs.analysis.torque_multi.feedback_for_limit_multi` (N p x n for the per-element
limits), and the region of the default N (one SDP).

The first repeat of each also compiles (cvxpy, the LMI store); the median over the repeats is
reported. Times depend on the machine and its load; the ratios are the result.

Usage: python benchmarks/bench_torque.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

from frictobs import rotating_arm, synthesize
from frictobs.analysis.torque import design_for_limit, torque_report
from frictobs.model.friction import FrictionModel, StribeckBranch
from frictobs.model.plant import Plant


def servo() -> Plant:
    J = 4e-4
    br = StribeckBranch(Fs=0.012, Fc=0.008, vs=0.05, delta=2.0, Fv=0.0)
    return Plant(A=[[0.0, 1.0], [0.0, -1e-4 / J]], B=[[0.0], [1.0 / J]], C=[[1.0, 0.0]], E=[[0.0, 1.0]],
                 friction=FrictionModel(br, br), name="small servo", max_torque=0.3)  # fmt: skip


def arm() -> Plant:
    return rotating_arm().with_max_torque(20.0)


CASES = {
    "arm, 20 N m, R = 20": (arm, {"lam": -2.572, "max_pole_radius": 20.0},
                            {"x0": [-1.57, 0.0], "xhat0": [-1.5, 0.0]}),
    "servo, 0.3 N m, R = 200": (servo, {"max_pole_radius": 200.0}, {"x0": [0.5, 0.0], "xhat0": [0.5, 0.0]}),
}  # fmt: skip


def _median(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def _case(plant: Plant, opts: dict, start: dict, repeats: int) -> tuple[float, float, float, object]:
    t_plain, d = _median(lambda: synthesize(plant, **opts), repeats)
    t_lim, (_, rep) = _median(lambda: design_for_limit(synthesize(plant, **opts), **start), repeats)
    t_reg, _ = _median(lambda: torque_report(d, **start), repeats)
    return t_plain, t_lim, t_reg, rep


MULTI_START = {"x0": [-1.57, 0.0, -1.2, 0.0], "xhat0": [-1.5, 0.0, -1.25, 0.0]}


def _multi_case(repeats: int) -> tuple[float, float, float, object]:
    """synthesize_multi alone, with N for the limits, and the region of the default N (p = 2)."""
    from frictobs.analysis.torque_multi import feedback_for_limit_multi
    from frictobs.model.multi import two_mass_drive
    from frictobs.synthesis.multi import synthesize_multi
    from frictobs.synthesis.multi_feedback import default_poles_multi, place_multi

    plant = two_mass_drive()
    limits = [5.0, 10.0]
    t_plain, d = _median(lambda: synthesize_multi(plant, decay_fraction=0.5), repeats)
    t_lim, rep = _median(
        lambda: feedback_for_limit_multi(synthesize_multi(plant, decay_fraction=0.5), max_torque=limits,
                                         **MULTI_START),
        repeats,
    )  # fmt: skip
    N = place_multi(plant, default_poles_multi(plant.n, d.max_pole_radius / 5.0)).N
    t_reg, _ = _median(lambda: feedback_for_limit_multi(d, max_torque=limits, N=N, **MULTI_START), repeats)
    return t_plain, t_lim, t_reg, rep


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"{'case':<26} {'synthesize':>11} {'+ N for limit':>14} {'ratio':>7} {'region of N':>12} "
          f"{'solves':>7} {'decay limited / unlimited':>26}")  # fmt: skip
    for label, (make, opts, start) in CASES.items():
        t_plain, t_lim, t_reg, rep = _case(make(), opts, start, args.repeats)
        print(f"{label:<26} {t_plain * 1e3:>9.0f}ms {t_lim * 1e3:>12.0f}ms {t_lim / t_plain:>7.2f} "
              f"{t_reg * 1e3:>10.0f}ms {rep.solves:>7d} "
              f"{rep.feedback_decay:>11.4g} / {rep.unlimited_decay:<.4g} 1/s")  # fmt: skip
    t_plain, t_lim, t_reg, rep = _multi_case(args.repeats)
    print(f"{'two-mass, 5 / 10 N m, p=2':<26} {t_plain * 1e3:>9.0f}ms {t_lim * 1e3:>12.0f}ms "
          f"{t_lim / t_plain:>7.2f} {t_reg * 1e3:>10.0f}ms {rep.solves:>7d} "
          f"{rep.feedback_decay:>11.4g} / {rep.unlimited_decay:<.4g} 1/s")  # fmt: skip


if __name__ == "__main__":
    main()
