"""A KYP certificate for given gains: P = P' > 0 with P(M + beta I) + (.)'P < 0, B'P = H.

With L and k fixed, eq. (18) is an LMI in P alone. :func:`fixed_gain_certificate` solves it
for the best-conditioned P (weighted towards the plant's units, so that alpha = sqrt(cond P)
is the alpha of eq. 15; see :func:`frictobs.synthesis.lmi.conditioning_values`), a little above beta so
that beta holds with a margin proportional to P, and returns the certificate only after the
numpy re-check of :mod:`frictobs.checks.certificate` passes. Near the gains' supremal rate the LMI is
thin; the coordinates are then recentred at a certificate for a lower rate (as the search
does) and the solve repeated. It serves ``frictobs verify`` (a certificate for the user's
gains) and synthesis (a certificate for the search's best gains).
"""

from __future__ import annotations

import warnings

import numpy as np

from frictobs.checks.certificate import Certificate, check_certificate, repair_equality
from frictobs.checks.linsys import balance, spectral_radius
from frictobs.model.problem import Gains, Problem

__all__ = ["Tally", "fixed_gain_certificate"]

#: cond(G) is capped so: the plant's units can be far worse scaled than the LMI tolerates.
_MAX_G_CONDITION = 1e4


class Tally:
    """Counts the SDP solves (and their seconds) of fixed-gain certificates for a caller's stats."""

    def __init__(self) -> None:
        self.solves = 0
        self.seconds = 0.0


def _initial_T(M: np.ndarray, B: np.ndarray, H: np.ndarray) -> np.ndarray:
    n = M.shape[0]
    Z = np.abs(np.block([[M, B], [H, np.zeros((1, 1))]]))
    Z[Z == 0] = 1e-9 * float(Z.max())
    return np.diag(balance(Z)[:n])


def _weight(T: np.ndarray, weighted: bool) -> np.ndarray:
    """G = (T'T)^p with cond(G) <= _MAX_G_CONDITION (p = 1: the plant's own units), or I."""
    if not weighted:
        return np.eye(T.shape[0])
    w, V = np.linalg.eigh(T.T @ T)
    w = np.maximum(w, w[-1] * 1e-300)
    spread = float(np.log10(w[-1] / w[0]))
    p = min(1.0, np.log10(_MAX_G_CONDITION) / spread) if spread > 0 else 1.0
    return (V * (w / w[0]) ** p) @ V.T


def _solve(
    M: np.ndarray,
    B: np.ndarray,
    H: np.ndarray,
    beta: float,
    T: np.ndarray,
    solver: str,
    weighted: bool,
    tally: Tally | None = None,
) -> tuple[np.ndarray, np.ndarray] | None:
    """(P in the coordinates x = T z, P in the plant's units with B'P = H), or None."""
    import time

    import cvxpy as cp

    start = time.perf_counter()
    if tally is not None:
        tally.solves += 1

    n = M.shape[0]
    w0 = max(spectral_radius(M), 1e-12)
    Ti = np.linalg.inv(T)
    Ms = (Ti @ M @ T + beta * np.eye(n)) / w0
    Bs, Hs = Ti @ B, H @ T
    nb, nh = float(np.linalg.norm(Bs)), float(np.linalg.norm(Hs))
    G = _weight(T, weighted)
    P = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    g = cp.Variable()
    cons = [
        P >> G,
        P << g * G,
        t * (Hs / nh) == (Bs / nb).T @ P,
        P @ Ms + Ms.T @ P << -1e-9 * np.eye(n),
        t >= 0,
    ]
    prob = cp.Problem(cp.Minimize(g), cons)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            prob.solve(solver=solver)
    except BaseException as exc:
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        return None
    finally:
        if tally is not None:
            tally.seconds += time.perf_counter() - start
    if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or t.value is None or not t.value > 0:
        return None
    Pz = np.asarray(P.value, dtype=float)
    Pu = Ti.T @ Pz @ Ti * (nh / (nb * float(t.value)))
    return Pz, 0.5 * (Pu + Pu.T)


def _recentred(T: np.ndarray, Pz: np.ndarray) -> np.ndarray:
    P = 0.5 * (Pz + Pz.T)
    ev = np.linalg.eigvalsh(P)
    P = P + max(1e-8 * ev[-1] - ev[0], 0.0) * np.eye(P.shape[0])
    Tn = T @ np.linalg.inv(np.linalg.cholesky(P).T)
    return Tn / abs(np.linalg.det(Tn)) ** (1.0 / Tn.shape[0])


def fixed_gain_certificate(
    problem: Problem,
    gains: Gains,
    beta: float,
    *,
    solver: str = "CLARABEL",
    rel_margin: float = 1e-4,
    T: np.ndarray | None = None,
    tally: Tally | None = None,
) -> Certificate | None:
    """The best-conditioned KYP certificate of ``gains`` at decay rate ``beta`` [1/s], or None.

    Solved at ``beta (1 + rel_margin)`` in the coordinates x = T z (default: a balancing of
    (M, B, H)), first with cond(P) weighted towards the plant's units, then in those
    coordinates, recentred up to twice at a certificate of a lower rate when both fail;
    None when no point passes the numpy re-check (Lyapunov conditions) at ``beta``.
    """
    M, H = problem.error_matrices(gains)
    B = problem.plant.B
    T = _initial_T(M, B, H) if T is None else np.asarray(T, dtype=float)
    for lower in (None, 0.5, 0.9):
        if lower is not None:
            low = _solve(M, B, H, lower * beta, T, solver, False, tally)
            if low is None:
                continue
            try:
                T = _recentred(T, low[0])
            except np.linalg.LinAlgError:
                continue
        for weighted in (True, False):  # the plant's units first, the solver's if that fails
            got = _solve(M, B, H, beta * (1 + rel_margin), T, solver, weighted, tally)
            if got is None:
                continue
            cert = Certificate(P=repair_equality(got[1], B, H), beta=beta)
            if check_certificate(problem, gains, cert, quick=True).passed:
                return cert
    return None
