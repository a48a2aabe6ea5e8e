"""A reference synthesis of the p-element observer (issue 22), written from the LMIs of the
issue with cvxpy alone, sharing no code with frictobs: the diagonal-multiplier KYP conditions

    He{P Abar - Y C} + 2 beta P <= 0,   B'P = Theta E - W C,   Theta = diag(theta) >= 0,

the pole disk |s| < R as the LMI [[-R P, X'], [X, -R P]] < 0 and |K_ij| <= K as
|W_ij| <= K theta_i, and the largest feasible beta by bisection."""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np

__all__ = ["reference_beta"]


def reference_beta(A, B, C, E, lambdas, radius, kmax, *, steps=14, eps=1e-7):
    """Largest beta at which the reference LMI is feasible: feasibility at radius 2^-k first
    (k = 0 .. 19), then a bisection of ``steps`` steps between the last infeasible and the
    first feasible; 0 when none is feasible."""
    n, p = B.shape
    m = C.shape[0]
    Ab = A - B @ np.diag(lambdas) @ E

    def feasible(beta):
        P = cp.Variable((n, n), symmetric=True)
        th = cp.Variable(p)
        W = cp.Variable((p, m))
        Y = cp.Variable((n, m))
        X = P @ Ab - Y @ C
        cons = [
            P >> np.eye(n),
            th >= 0,
            cp.diag(th) @ E - W @ C == B.T @ P,
            X + X.T + 2 * beta * P << -eps * np.eye(n),
            cp.bmat([[-radius * P, X.T], [X, -radius * P]]) << -eps * np.eye(2 * n),
            cp.abs(W) <= kmax * cp.reshape(th, (p, 1), order="C") @ np.ones((1, m)),
        ]
        prob = cp.Problem(cp.Minimize(0), cons)
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                prob.solve(solver="CLARABEL")
        except cp.error.SolverError:
            return False
        return prob.status == "optimal"

    hi = radius
    for _ in range(20):
        if feasible(hi / 2):
            break
        hi /= 2
    else:
        return 0.0
    lo = hi / 2
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if feasible(mid) else (lo, mid)
    return lo
