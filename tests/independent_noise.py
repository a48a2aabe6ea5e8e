"""An independent evaluation of an H-infinity norm, in plain numpy: no frictobs code.

sup_w sigma_max(C (jw I - A)^-1 B + D) of a stable system by a dense frequency sweep in the
modal form (A = V diag(p) V^-1: the sweep of 4,000 frequencies over eight decades and those of
the poles is one broadcast), a golden-section refinement (in the modal form) of the sweep's
largest local maxima, and the value at the refined frequency by a direct solve. Only values
actually evaluated enter the result, so (up to rounding) it is a lower bound of the norm; the
sweep makes it the norm itself for the peaks that such a grid resolves.
"""

from __future__ import annotations

import math

import numpy as np

_GOLD = (math.sqrt(5.0) - 1.0) / 2.0


def _sigma_max(G: np.ndarray) -> np.ndarray:
    """Largest singular value of each G[f] (a vector's 2-norm when G[f] is one row or column)."""
    if G.shape[1] == 1 or G.shape[2] == 1:
        return np.sqrt(np.sum(np.abs(G) ** 2, axis=(1, 2)))
    return np.linalg.svd(G, compute_uv=False)[:, 0]


def sigma_direct(A, B, C, D, w) -> np.ndarray:
    """sigma_max of G(jw) for an array of frequencies w, by np.linalg.solve per frequency."""
    A, B, C, D = (np.asarray(x, dtype=float) for x in (A, B, C, D))
    w = np.atleast_1d(np.asarray(w, dtype=float))
    n = A.shape[0]
    Z = 1j * w[:, None, None] * np.eye(n)[None] - A[None]
    G = C[None] @ np.linalg.solve(Z, np.broadcast_to(B, (w.size, *B.shape))) + D[None]
    return _sigma_max(G)


class _Modal:
    """G(jw) through the eigendecomposition of A (distinct eigenvalues assumed)."""

    def __init__(self, A, B, C, D) -> None:
        self.p, V = np.linalg.eig(A)
        self.Bm = np.linalg.solve(V, B)  # (n, m)
        self.Cm = C @ V  # (p, n)
        self.D = D

    def sweep(self, w: np.ndarray) -> np.ndarray:
        r = 1.0 / (1j * w[:, None] - self.p[None, :])  # (F, n)
        G = np.stack([(r * c) @ self.Bm for c in self.Cm], axis=1) + self.D[None]  # (F, p, m)
        return _sigma_max(G)

    def at(self, w: float) -> float:
        G = (self.Cm * (1.0 / (1j * w - self.p))) @ self.Bm + self.D
        if G.shape[0] == 1 or G.shape[1] == 1:
            return math.sqrt(float(np.sum(G.real**2 + G.imag**2)))
        return float(np.linalg.svd(G, compute_uv=False)[0])


def dense_hinf(A, B, C, D, *, points: int = 4_000, refine: int = 3) -> tuple[float, float]:
    """(the norm, its frequency; inf when the feedthrough sigma_max(D) is the largest value)."""
    A, B, C, D = (np.asarray(x, dtype=float) for x in (A, B, C, D))
    g = _Modal(A, B, C, D)
    w0 = float(np.max(np.abs(g.p)))
    grid = np.geomspace(1e-4 * w0, 1e4 * w0, points)
    w = np.unique(np.concatenate(([0.0], grid, np.abs(g.p.imag), np.abs(g.p))))
    s = g.sweep(w)
    inner = np.flatnonzero((s[1:-1] >= s[:-2]) & (s[1:-1] >= s[2:])) + 1
    peaks = inner[np.argsort(-s[inner])][:refine]
    cands = [float(w[int(np.argmax(s))])]
    for i in peaks:  # golden section in w on [w[i-1], w[i+1]], one evaluation per step
        a, b = float(w[i - 1]), float(w[i + 1])
        c, d = b - _GOLD * (b - a), a + _GOLD * (b - a)
        fc, fd = g.at(c), g.at(d)
        for _ in range(60):
            if fc > fd:
                b, d, fd = d, c, fc
                c = b - _GOLD * (b - a)
                fc = g.at(c)
            else:
                a, c, fc = c, d, fd
                d = a + _GOLD * (b - a)
                fd = g.at(d)
        cands.append(0.5 * (a + b))
    vals = sigma_direct(A, B, C, D, np.array(cands))
    j = int(np.argmax(vals))
    feed = float(np.linalg.norm(D, 2))
    return (float(vals[j]), cands[j]) if vals[j] > feed else (feed, math.inf)
