"""A second, deliberately separate re-check of certificates, in plain numpy.

It shares no code with frictobs.checks.certificate or frictobs.checks.spr: eigenvalues of P and of
-(PM + M'P + 2 beta P), the residual of B'P = H, and Re T(jw - beta) sampled on a grid.
"""

from __future__ import annotations

import numpy as np


def independent_check(A, B, C, E, lam, L, k, P, beta) -> list[str]:
    """Problems found (empty when the certificate holds)."""
    A, B, C, E, L, P = (np.asarray(x, dtype=float) for x in (A, B, C, E, L, P))
    k = np.asarray(k, dtype=float).reshape(1, -1)
    H = E - k @ C
    M = A - L @ C - lam * B @ H
    n = A.shape[0]
    out = []
    if np.abs(P - P.T).max() > 1e-9 * np.abs(P).max():
        out.append("P not symmetric")
    ev = np.linalg.eigvalsh(P)
    if ev[0] <= 0:
        out.append(f"P not positive definite: {ev}")
    Q = -(P @ M + M.T @ P + 2 * beta * P)
    evq = np.linalg.eigvalsh((Q + Q.T) / 2)
    if evq[0] <= 0:
        out.append(f"PM + M'P + 2 beta P not negative definite: {evq}")
    if np.abs(B.T @ P - H).max() > 1e-9 * np.abs(H).max():
        out.append("B'P != H")
    if not beta > 0:
        out.append("beta not positive")
    w = np.concatenate(([0.0], np.geomspace(1e-3, 1e6, 3000)))
    Mb = M + beta * np.eye(n)
    re = np.array([np.real(H @ np.linalg.solve(1j * x * np.eye(n) - Mb, B)).item() for x in w])
    if np.any(re <= 0):
        out.append("Re T(jw - beta) not positive on the grid")
    return out
