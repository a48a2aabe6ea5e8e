"""An exact re-check of certificates in Python's own rationals (``fractions.Fraction``).

It shares no code with frictobs (nor with python-flint, which frictobs.checks.exact uses): the
matrices are taken at their exact rational values, P is repaired to B'P = H exactly by the
minimum-norm correction, and P > 0, -(PM + M'P + 2 beta P) > 0 are decided by Gaussian
elimination (all leading pivots positive). The boundary decay rate of a certificate, the
largest beta with -(PM + M'P + 2 beta P) >= 0, is computed with mpmath at 60 digits.
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np


def frac_matrix(X) -> list[list[Fraction]]:
    X = np.atleast_2d(np.asarray(X, dtype=float))
    return [[Fraction(float(v)) for v in row] for row in X]


def mul(X, Y):
    return [
        [sum((X[i][t] * Y[t][j] for t in range(len(Y))), Fraction(0)) for j in range(len(Y[0]))]
        for i in range(len(X))
    ]


def add(X, Y, a=1, b=1):
    return [[a * x + b * y for x, y in zip(rx, ry, strict=True)] for rx, ry in zip(X, Y, strict=True)]


def tr(X):
    return [list(r) for r in zip(*X, strict=True)]


def leading_pivots_positive(S) -> bool:
    """S symmetric is positive definite: Gaussian elimination without pivoting, pivots > 0."""
    a = [list(r) for r in S]
    n = len(a)
    for k in range(n):
        if a[k][k] <= 0:
            return False
        for i in range(k + 1, n):
            f = a[i][k] / a[k][k]
            for j in range(k, n):
                a[i][j] -= f * a[k][j]
    return True


def exact_data(A, B, C, E, lam, L, k):
    """M, B, H as exact rational matrices."""
    A, B, C, E, L = (frac_matrix(x) for x in (A, B, C, E, L))
    kk = frac_matrix(np.asarray(k, dtype=float).reshape(1, -1))
    H = add(E, mul(kk, C), 1, -1)
    lam = Fraction(float(lam))
    M = add(add(A, mul(L, C), 1, -1), mul(B, H), 1, -lam)
    return M, B, H


def repaired(P, B, H):
    """P symmetrised and corrected so that B'P = H holds exactly (B one column)."""
    P0 = frac_matrix(P)
    P = [[(P0[i][j] + P0[j][i]) / 2 for j in range(len(P0))] for i in range(len(P0))]
    R = add(H, mul(tr(B), P), 1, -1)  # 1 x n
    bb = mul(tr(B), B)[0][0]
    rb = mul(R, B)[0][0]
    dP = add(add(mul(B, R), mul(tr(R), tr(B))), mul(B, tr(B)), Fraction(1) / bb, -rb / bb**2)
    return add(P, dP)


def exact_certificate_holds(A, B, C, E, lam, L, k, P, beta) -> tuple[bool, bool, bool]:
    """(B'P = H exactly, P > 0, -(PM + M'P + 2 beta P) > 0) for the exactly repaired P."""
    M, Bq, H = exact_data(A, B, C, E, lam, L, k)
    Pr = repaired(P, Bq, H)
    PM = mul(Pr, M)
    b2 = 2 * Fraction(float(beta))
    Q = [[-(PM[i][j] + PM[j][i] + b2 * Pr[i][j]) for j in range(len(Pr))] for i in range(len(Pr))]
    return mul(tr(Bq), Pr) == H, leading_pivots_positive(Pr), leading_pivots_positive(Q)


def boundary_beta(A, B, C, E, lam, L, k, P, dps: int = 60):
    """The largest beta with -(PM + M'P + 2 beta P) >= 0 for the exactly repaired P (mpmath):
    the smallest eigenvalue of -Lc^-1 (PM + M'P) Lc^-T / 2, Lc the Cholesky factor of P."""
    import mpmath as mp

    M, Bq, H = exact_data(A, B, C, E, lam, L, k)
    Pr = repaired(P, Bq, H)
    PM = mul(Pr, M)
    n = len(Pr)
    with mp.workdps(dps):

        def mpq(x: Fraction):
            return mp.mpf(x.numerator) / x.denominator

        Pm = mp.matrix([[mpq(x) for x in r] for r in Pr])
        S = mp.matrix([[mpq(-(PM[i][j] + PM[j][i]) / 2) for j in range(n)] for i in range(n)])
        Lc = mp.cholesky(Pm)
        Li = mp.inverse(Lc)
        X = Li * S * Li.T
        X = (X + X.T) / 2
        return min(mp.eigsy(X, eigvals_only=True))
