"""Noise-aware design: what the trade-off curve and the noise limit cost, side by side.

Four comparisons, each timed interleaved in one run (ratios, not absolute times):

1. **Trade-off curve** of 20 radii (``frictobs.analysis.tradeoff``, one compiled LMI shared through an
   ``LMICache``) against 20 independent ``synthesize`` calls (each compiling its own problem),
   on the arm; the decay rates must agree.
2. **Noise-limited synthesis** (``synthesize_noise_limited``, G = 150: a search over the pole
   radius and the k limit with the exact noise gain deciding) against one plain synthesis.
3. **The bounded-real LMI** that a convex noise limit would need, sharing P with the KYP LMI
   (``[[P M + M'P, -P L2, H'], [-L2'P, -g I, -k'], [H, -k, -g I]] < 0``, affine in P,
   Yt = P L2, k): one solve of it against one solve of the plain margin LMI, and the decay
   rate it certifies at G = 150 by bisection, next to what the search finds (the reason the
   search exists: B'P = H pins the scale of P and makes it conservative).
4. **The exact noise gain** (Hamiltonian test) against a dense sweep of 10,000 frequencies.

Usage: python benchmarks/bench_noise.py [--quick]
"""

from __future__ import annotations

import argparse
import sys
import warnings

import numpy as np

from frictobs import rotating_arm
from frictobs.analysis.noise import noise_gain, noise_transfer
from frictobs.analysis.noise_limit import synthesize_noise_limited
from frictobs.analysis.tradeoff import tradeoff
from frictobs.bench import time_interleaved
from frictobs.model.paper import PAPER_LAMBDA
from frictobs.model.problem import Problem
from frictobs.synthesis.lmi import initial_coordinates
from frictobs.synthesis.observer import synthesize
from frictobs.synthesis.solve import LMISolver

G = 150.0


def _brl_feasible(arm, beta: float, gamma: float) -> bool:
    """KYP (B'P = H, decay beta, |s| < R = 100) and the bounded-real LMI of T_w with the same P."""
    import cvxpy as cp

    A, B, C, E, lam = arm.A, arm.B, arm.C, arm.E, PAPER_LAMBDA
    n = A.shape[0]
    Ab = A - lam * B @ E
    P = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, 1))  # Y = P L2
    k = cp.Variable((1, 1))
    H = E - k @ C
    PM = P @ Ab - Y @ C  # P M, with M = Abar - L2 C (L = L2 + lam B k)
    R = 100.0
    cons = [
        P >> 1e-6 * np.eye(n),
        B.T @ P == H,
        PM + PM.T + 2 * beta * P << 0,
        cp.bmat([[-R * P, PM.T], [PM, -R * P]]) << 0,
        cp.bmat([[PM + PM.T, -Y, H.T], [-Y.T, -gamma * np.eye(1), -k.T], [H, -k, -gamma * np.eye(1)]]) << 0,
    ]
    prob = cp.Problem(cp.Minimize(0), cons)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            prob.solve(solver="CLARABEL")
        except cp.error.SolverError:
            return False
    return prob.status == "optimal"


def _brl_beta(arm, gamma: float) -> float:
    lo, hi = 0.0, 100.0
    for _ in range(20):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _brl_feasible(arm, mid, gamma) else (lo, mid)
    return lo


def _dense_gamma(problem, gains) -> float:
    M, Bw, H, Dw = noise_transfer(problem, gains)
    w = np.geomspace(1e-3, 1e5, 10_000)
    n = M.shape[0]
    G_ = H @ np.linalg.solve(1j * w[:, None, None] * np.eye(n) - M, np.broadcast_to(Bw, (w.size, n, 1)))
    return float(max(np.max(np.abs(G_[:, 0, 0] + Dw[0, 0])), np.linalg.norm(Dw)))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats")
    args = ap.parse_args()
    reps = 1 if args.quick else 3
    arm = rotating_arm()
    radii = list(np.geomspace(2.0, 100.0, 20))

    def curve():
        return tradeoff(arm, lam=PAPER_LAMBDA, radii=radii)

    def independent():
        return [
            synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=R, binding=False, controller_bandwidth=20.0)
            for R in radii
        ]

    t = time_interleaved([{"tradeoff": curve, "20 syntheses": independent}], repeats=reps)
    a, b = t.outputs["tradeoff"][-1][0], t.outputs["20 syntheses"][-1][0]
    agree = all(abs(p.beta - d.beta) <= 2e-3 * d.beta for p, d in zip(a.points, b, strict=True))
    ta, tb = t.median_total("tradeoff"), t.median_total("20 syntheses")
    print("1. trade-off curve of 20 radii (shared compiled LMI) vs 20 independent syntheses")
    print(
        f"   {ta:.2f} s vs {tb:.2f} s: ratio {tb / ta:.2f} (> 1: the curve is faster); betas agree: {agree}"
    )

    def limited():
        return synthesize_noise_limited(arm, lam=PAPER_LAMBDA, max_noise_gain=G)

    def plain():
        return synthesize(arm, lam=PAPER_LAMBDA, binding=False)

    t = time_interleaved([{"noise-limited": limited, "plain": plain}], repeats=reps)
    r, d = t.outputs["noise-limited"][-1][0], t.outputs["plain"][-1][0]
    tl, tp = t.median_total("noise-limited"), t.median_total("plain")
    print(f"\n2. noise-limited synthesis (G = {G:g}) vs one plain synthesis (R = 100)")
    print(
        f"   {tl:.2f} s vs {tp:.2f} s: the limit costs {tl / tp:.1f} syntheses' time "
        f"({len(r.trials)} syntheses); beta {r.beta:.4g} at gamma {r.noise.gamma:.4g} "
        f"(plain: beta {d.beta:.4g} at gamma {noise_gain(d.problem, d.gains).gamma:.4g})"
    )

    problem = Problem.of(arm, lam=PAPER_LAMBDA, max_pole_radius=100.0, max_k=1000.0)
    coords = initial_coordinates(problem)
    one = LMISolver("margin", coords.structure)
    one.solve(coords, 10.0)
    t = time_interleaved(
        [
            {
                "bounded-real LMI": lambda: _brl_feasible(arm, 1.0, G),
                "margin LMI": lambda: one.solve(coords, 10.0),
            }
        ],
        repeats=max(reps, 3),
    )
    tb_, tm = t.median_total("bounded-real LMI"), t.median_total("margin LMI")
    beta_brl = _brl_beta(arm, G)
    print(f"\n3. the bounded-real LMI sharing P with the KYP LMI (G = {G:g}) vs the plain margin LMI")
    print(
        f"   one solve: {tb_ * 1e3:.1f} ms vs {tm * 1e3:.1f} ms (ratio {tb_ / tm:.1f}; the bounded-real "
        f"problem is built by cvxpy at every solve); certified beta {beta_brl:.4g} vs {r.beta:.4g} by "
        "the search with the exact noise gain"
    )

    pr, g = d.problem, d.gains
    t = time_interleaved(
        [{"hamiltonian": lambda: noise_gain(pr, g), "dense sweep": lambda: _dense_gamma(pr, g)}],
        repeats=max(reps, 5),
    )
    th, ts = t.median_total("hamiltonian"), t.median_total("dense sweep")
    gh, gs = t.outputs["hamiltonian"][-1][0].gamma, t.outputs["dense sweep"][-1][0]
    print("\n4. exact noise gain (Hamiltonian test) vs a dense sweep of 10,000 frequencies")
    print(f"   {th * 1e3:.2f} ms vs {ts * 1e3:.2f} ms: ratio {ts / th:.1f}; gamma {gh:.9g} vs {gs:.9g}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
