"""A separately written reference for the supremal decay rate: plain bisection on feasibility.

It shares no code with frictobs' synthesis: its own LMI (P >= I with a free scale t, no
margin variable, a constant margin on the strict inequalities), its own scaling (time by the
disk radius or the plant's spectral radius, states by the diagonal of the previous feasible P),
and 40 bisection steps on [0, hi]. A feasible point counts only if its gains pass
``frictobs.checks.verification.verify`` (the exact frequency-domain decision) with a decay rate at
least the bisected one, and satisfy the limits exactly. It is slow and simple on purpose.
"""

from __future__ import annotations

import warnings

import cvxpy as cp
import numpy as np


def _gains(A, B, C, E, lam, d, w, P, Y, t, kap):
    """(L, k) in the plant's units from a point in the scaled coordinates x = diag(d) z, tau = w t."""
    D = np.diag(d)
    L2 = w * D @ np.linalg.solve(P, Y)
    k = np.asarray(kap).ravel() / t
    return L2 + lam * B @ k[None, :], k


def _feasible(A, B, C, E, lam, R, K, beta, d, w, eps=1e-7):
    n, m = A.shape[0], C.shape[0]
    Ab = A - lam * B @ E
    Dinv = np.diag(1.0 / d)
    As = Dinv @ Ab @ np.diag(d) / w
    Bs = Dinv @ B
    Cs = C @ np.diag(d)
    Es = E @ np.diag(d)
    P = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, m))
    t = cp.Variable()
    kap = cp.Variable((1, m))
    PM = P @ As - Y @ Cs
    cons = [
        P >> np.eye(n),
        t * Es - kap @ Cs == Bs.T @ P,
        PM + PM.T + 2 * (beta / w) * P << -eps * np.eye(n),
        t >= 0,
    ]
    if R is not None:
        r = R / w
        cons.append(cp.bmat([[-r * P, PM.T], [PM, -r * P]]) << -eps * np.eye(2 * n))
    if K is not None:
        cons.append(cp.abs(kap) <= K * cp.reshape(t, (1, 1), order="C"))
    prob = cp.Problem(cp.Minimize(0), cons)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            prob.solve(solver="CLARABEL")
    except cp.error.SolverError:
        return None
    if prob.status not in ("optimal", "optimal_inaccurate") or t.value is None or t.value <= 0:
        return None
    return P.value, Y.value, float(t.value), kap.value


def reference_supremum(plant, lam, R, K, *, steps=40):
    """(beta, L, k) of the best design the reference bisection certifies, or None."""
    from frictobs.checks.verification import verify

    A, B, C, E = plant.A, plant.B, plant.C, plant.E
    n = A.shape[0]
    w = R if R is not None else max(float(np.max(np.abs(np.linalg.eigvals(A - lam * B @ E)))), 1.0)
    hi = R if R is not None else 1e3 * w
    d = np.ones(n)
    best = None
    lo = 0.0

    def certified(point, beta):
        L, k = _gains(A, B, C, E, lam, d, w, *point)
        if K is not None and np.max(np.abs(k)) > K:
            return None
        H = E - k[None, :] @ C
        M = A - L @ C - lam * B @ H
        if R is not None and np.max(np.abs(np.linalg.eigvals(M))) >= R:
            return None
        v = verify(plant, k=k, L=L, lam=lam, certificate=False)
        return (v.beta_sup, L, k) if v.passed and v.beta_sup >= beta * (1 - 1e-6) else None

    for beta in (1e-3 * hi, 1e-6 * hi):
        point = _feasible(A, B, C, E, lam, R, K, beta, d, w)
        got = None if point is None else certified(point, beta)
        if got is not None:
            lo, best = beta, (beta, got[1], got[2])
            d = d / np.sqrt(np.diag(point[0]))  # Jacobi scaling from this certificate
            break
    if best is None:
        return None
    for _ in range(steps):
        mid = 0.5 * (lo + hi)
        point = _feasible(A, B, C, E, lam, R, K, mid, d, w)
        got = None if point is None else certified(point, mid)
        if got is None:
            hi = mid
        else:
            lo, best = mid, (mid, got[1], got[2])
        if hi - lo <= 1e-4 * hi:
            break
    return best
