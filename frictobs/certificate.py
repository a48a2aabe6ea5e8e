"""Certificates of Theorem 1 and their re-verification with plain numpy.

A :class:`Certificate` is the KYP matrix P of eq. (18) together with the decay rate beta and
the overshoot alpha of eq. (15). :func:`check_certificate` re-derives everything from the
observer gains L, k, the sector constant lambda and P alone, without any solver:

* P = P' > 0 (eigenvalues);
* B'P = H, H = E - k C (eq. 18b; the residual, after the exact minimum-norm repair below);
* Q_beta = -(P M + M'P + 2 beta P) > 0 (eq. 18a with decay rate beta);
* (M, B) controllable and (H, M) observable (Theorem 1);
* T(s - beta) SPR by the exact frequency-domain test of :mod:`frictobs.spr`.

``B'P = H`` can hold only to rounding in floating point; a solver meets it to its own
tolerance, so gain recovery applies :func:`repair_equality`, the minimum-norm symmetric
correction that makes it hold to machine precision, and the check demands a residual of
1e-10. A design is reported only if every check passes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .plant import is_controllable, is_observable
from .spr import spr_report

__all__ = [
    "Certificate",
    "CertificateReport",
    "Check",
    "check_certificate",
    "observer_matrices",
    "repair_equality",
]


def observer_matrices(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, E: np.ndarray, lam: float, L: np.ndarray, k: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """H = E - k C and M = A - L C - lambda B H of Theorem 1."""
    H = E - np.atleast_2d(k) @ C
    M = A - L @ C - lam * B @ H
    return M, H


def repair_equality(P: np.ndarray, B: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Minimum-norm symmetric correction of P so that B'P = H holds to rounding.

    With R = H - B'P, dP = (B R + R'B') / |B|^2 - B (R B) B' / |B|^4 gives B'dP = R.
    """
    P = 0.5 * (P + P.T)
    R = H - B.T @ P
    bb = (B.T @ B).item()
    dP = (B @ R + R.T @ B.T) / bb - B @ (R @ B) @ B.T / bb**2
    return P + dP


@dataclass(frozen=True)
class Check:
    """One named verification check: the measured value, what it must satisfy, the verdict."""

    name: str
    passed: bool
    value: float
    requirement: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "passed": bool(self.passed),
            "value": float(self.value),
            "requirement": self.requirement,
        }


@dataclass(frozen=True)
class CertificateReport:
    """All checks of one certificate; ``passed`` only if every check passed."""

    checks: tuple[Check, ...]

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    @property
    def failures(self) -> list[str]:
        return [f"{c.name} = {c.value:.4g} (needs {c.requirement})" for c in self.checks if not c.passed]

    def to_dict(self) -> dict[str, Any]:
        return {"passed": bool(self.passed), "checks": [c.to_dict() for c in self.checks]}


@dataclass(frozen=True, eq=False)
class Certificate:
    """KYP certificate of Theorem 1 with decay rate (eq. 15, 18).

    Attributes
    ----------
    P : (n, n) array
        Lyapunov matrix of V(e) = e'Pe (eq. 19), normalised by B'P = H (units of H/B).
    beta : float
        Certified decay rate [1/s]: |e(t)| <= alpha |e(0)| exp(-beta t).
    alpha : float
        Overshoot bound sqrt(lambda_max(P) / lambda_min(P)) [-].
    """

    P: np.ndarray
    beta: float

    def __post_init__(self) -> None:
        P = np.array(self.P, dtype=float)  # a private, read-only copy
        P.setflags(write=False)
        object.__setattr__(self, "P", P)
        object.__setattr__(self, "beta", float(self.beta))

    @property
    def alpha(self) -> float:
        ev = np.linalg.eigvalsh(0.5 * (self.P + self.P.T))
        return float(np.sqrt(ev[-1] / ev[0])) if ev[0] > 0 else float("inf")

    def to_dict(self) -> dict[str, Any]:
        return {"P": self.P.tolist(), "beta": self.beta, "alpha": self.alpha}


def check_certificate(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    E: np.ndarray,
    lam: float,
    L: np.ndarray,
    k: np.ndarray,
    cert: Certificate,
    *,
    rtol: float = 1e-12,
    quick: bool = False,
) -> CertificateReport:
    """Re-check a certificate from L, k, lambda and P alone (numpy only).

    Parameters
    ----------
    A, B, C, E : arrays
        Plant matrices of eq. (9).
    lam : float
        Sector constant lambda of eq. (5).
    L : (n, m) array, k : (m,) array
        Observer gain and weighting (eq. 10, 12).
    cert : Certificate
        P and beta to check.
    quick : bool
        Only the Lyapunov checks (P > 0, Q_beta > 0, B'P = H, beta > 0), which alone prove
        eq. (15) through eq. (19)-(22); skips the frequency-domain and minimality
        cross-checks (used inside the bisection; final designs get the full check).
    rtol : float
        Relative margin that strict inequalities must clear. Forming Q and computing its
        eigenvalues in double precision errs by at most a small multiple of
        n * eps * |P| |M| (eps = 2.2e-16); 1e-12 clears that bound a hundredfold for n <= 6.
    """
    M, H = observer_matrices(A, B, C, E, lam, L, k)
    n = A.shape[0]
    P0 = np.asarray(cert.P, dtype=float)
    asym = float(np.linalg.norm(P0 - P0.T) / max(np.linalg.norm(P0), 1e-300))
    P = 0.5 * (P0 + P0.T)
    residual = float(np.linalg.norm(B.T @ P - H) / max(np.linalg.norm(H), 1e-300))
    evP = np.linalg.eigvalsh(P)
    pscale = max(abs(evP[-1]), 1e-300)
    beta = float(cert.beta)
    Q = -(P @ M + M.T @ P + 2.0 * beta * P)
    evQ = np.linalg.eigvalsh(0.5 * (Q + Q.T))
    qscale = max(np.linalg.norm(P @ M, 2), pscale * abs(beta), 1e-300)
    checks = (
        Check("P symmetric (relative asymmetry)", asym <= 1e-8, asym, "<= 1e-8"),
        Check("B'P = H (relative residual)", residual <= 1e-10, residual, "<= 1e-10"),
        Check("lambda_min(P) / lambda_max(P)", evP[0] / pscale > rtol, float(evP[0] / pscale), f"> {rtol:g}"),
        Check(
            "lambda_min(-(PM + M'P + 2 beta P)) / |PM|",
            evQ[0] / qscale > rtol,
            float(evQ[0] / qscale),
            f"> {rtol:g}",
        ),
        Check("beta [1/s]", beta > 0, beta, "> 0"),
    )
    if quick:
        return CertificateReport(checks)
    spr = spr_report(M + beta * np.eye(n), B, H)
    ctrb, obsv = is_controllable(M, B), is_observable(H, M)
    checks += (
        Check("(M, B) controllable", ctrb, float(ctrb), "true"),
        Check("(H, M) observable", obsv, float(obsv), "true"),
        Check(
            "T(s - beta) SPR, frequency domain (normalised margin of Re T)",
            spr.is_spr,
            spr.min_weighted_re,
            "> 0, no zero crossing" if spr.is_spr else spr.reason,
        ),
    )
    return CertificateReport(checks)
