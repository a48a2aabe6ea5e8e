"""Strict positive realness of T(s) = H (sI - M)^-1 B (eq. 14), decided in the frequency domain.

The test is exact up to floating point and independent of any SDP solver. For SISO and
strictly proper T (Khalil, Nonlinear Systems, Lemma 6.1) T is SPR iff M is Hurwitz,
Re T(jw) > 0 for all real w and lim w^2 Re T(jw) = -H M B > 0. Since

    Re T(jw) = -H M (w^2 I + M^2)^-1 B =: G(w^2),

positivity on the whole axis is positivity of the rational function G on [0, inf). G has no
pole there when M is Hurwitz, so it is positive iff G(0) > 0, its tail -HMB > 0, and it has
no real zero in (0, inf): the zeros are the invariant zeros of (-M^2, B, -HM), eigenvalues of
a small pencil. Frequencies are scaled by the spectral radius of M first.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .plant import is_controllable, is_observable

__all__ = ["SPRReport", "max_spr_decay_rate", "re_transfer", "spr_report", "transfer_coefficients"]


@dataclass(frozen=True)
class SPRReport:
    """Outcome of the frequency-domain SPR test of T(s) = H (sI - M)^-1 B.

    Attributes
    ----------
    is_spr : bool
        The decision.
    hurwitz : bool
        All eigenvalues of M in the open left half plane.
    spectral_abscissa : float
        max Re eig(M) [1/s].
    hb : float
        H B, the high-frequency gain (must be > 0).
    re_at_zero : float
        Re T(0) = G(0) (must be > 0).
    tail : float
        lim w^2 Re T(jw) = -H M B (must be > 0).
    crossings : tuple of float
        Frequencies w >= 0 [rad/s] where Re T(jw) = 0 (must be empty).
    min_weighted_re : float
        min over w of Re T(jw) (1 + (w/w0)^2) / |T(0)|-scale, a dimensionless margin
        on a log grid (informative; the decision does not use it).
    reason : str
        Empty when SPR, else what fails.
    """

    is_spr: bool
    hurwitz: bool
    spectral_abscissa: float
    hb: float
    re_at_zero: float
    tail: float
    crossings: tuple[float, ...]
    min_weighted_re: float
    reason: str

    def to_dict(self) -> dict:
        return {
            "is_spr": self.is_spr,
            "hurwitz": self.hurwitz,
            "spectral_abscissa": self.spectral_abscissa,
            "HB": self.hb,
            "re_T_at_0": self.re_at_zero,
            "tail_minus_HMB": self.tail,
            "crossings_rad_s": list(self.crossings),
            "min_weighted_re": self.min_weighted_re,
            "reason": self.reason,
        }


def re_transfer(M: np.ndarray, B: np.ndarray, H: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Re T(jw) for an array of frequencies w [rad/s]."""
    n = M.shape[0]
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    stack = 1j * omega[:, None, None] * np.eye(n)[None] - M[None]
    rhs = np.broadcast_to(B.astype(complex), (omega.size, n, 1))
    return np.real(H @ np.linalg.solve(stack, rhs))[:, 0, 0]


def transfer_coefficients(M: np.ndarray, B: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator coefficients of T(s) (highest power first)."""
    den = np.real(np.poly(M))
    # numerator = H adj(sI - M) B = det(sI - M + B H) - det(sI - M)
    num = np.real(np.poly(M - B @ H)) - den
    return num[1:], den


def spr_report(M: np.ndarray, B: np.ndarray, H: np.ndarray, *, rtol: float = 1e-9) -> SPRReport:
    """Decide whether T(s) = H (sI - M)^-1 B is strictly positive real.

    Parameters
    ----------
    M : (n, n) array
    B : (n, 1) array
    H : (1, n) array
    rtol : float
        Relative tolerance below which a value counts as zero and an imaginary part of a
        zero of G counts as real.
    """
    M, B, H = (np.asarray(a, dtype=float) for a in (M, B, H))
    n = M.shape[0]
    eig = np.linalg.eigvals(M)
    abscissa = float(np.max(eig.real))
    w0 = float(max(np.max(np.abs(eig)), 1e-12))
    Ms, Bs = M / w0, B / w0
    hb = (H @ B).item()
    tail = -(H @ M @ B).item()
    hurwitz = bool(abscissa < -rtol * w0)
    crossings: list[float] = []
    g0 = np.nan
    min_w = np.nan
    reasons = []
    if not hurwitz:
        reasons.append(f"M is not Hurwitz (max Re eig = {abscissa:.4g})")
    else:
        Aw = -Ms @ Ms
        c = -H @ Ms
        g0 = (c @ np.linalg.solve(-Aw, Bs)).item()
        # real zeros of G(w) on (0, inf): finite eigenvalues of the Rosenbrock pencil
        pencil_a = np.block([[Aw, Bs], [c, np.zeros((1, 1))]])
        pencil_b = np.block([[np.eye(n), np.zeros((n, 1))], [np.zeros((1, n + 1))]])
        zeros = sla.eigvals(pencil_a, pencil_b)
        zeros = zeros[np.isfinite(zeros)]
        for z in zeros:
            if abs(z.imag) <= 1e-6 * (1.0 + abs(z)) and z.real > -1e-12:
                crossings.append(float(np.sqrt(max(z.real, 0.0)) * w0))
        grid = np.concatenate(([0.0], np.geomspace(1e-4, 1e4, 161), crossings))
        re = re_transfer(Ms, Bs, H, grid)
        scale = max(abs(g0), abs(hb) / w0 * 1e-3, 1e-300)
        min_w = float(np.min(re * (1.0 + grid**2)) / scale)
        if hb <= rtol * np.linalg.norm(H) * np.linalg.norm(B):
            reasons.append(f"H B = {hb:.4g} is not positive (relative degree must be one)")
        if g0 <= rtol * abs(hb) / w0:
            reasons.append(f"Re T(0) = {g0 * 1.0:.4g} is not positive")
        if tail <= rtol * abs(hb) * w0:
            reasons.append(f"lim w^2 Re T(jw) = -HMB = {tail:.4g} is not positive")
        if crossings:
            reasons.append(
                "Re T(jw) reaches zero at w = " + ", ".join(f"{w:.4g}" for w in crossings) + " rad/s"
            )
    return SPRReport(
        is_spr=not reasons,
        hurwitz=hurwitz,
        spectral_abscissa=abscissa,
        hb=float(hb),
        re_at_zero=float(g0),
        tail=float(tail),
        crossings=tuple(crossings),
        min_weighted_re=min_w,
        reason="; ".join(reasons),
    )


def is_minimal(M: np.ndarray, B: np.ndarray, H: np.ndarray) -> tuple[bool, bool]:
    """((M, B) controllable, (H, M) observable), as Theorem 1 requires."""
    return is_controllable(M, B), is_observable(H, M)


def max_spr_decay_rate(M: np.ndarray, B: np.ndarray, H: np.ndarray, *, rtol: float = 1e-6) -> float:
    """Largest beta with T(s - beta) = H (sI - M - beta I)^-1 B SPR [1/s].

    This is the supremum of the decay rates that V = e'Pe can certify with these gains
    (``P(M + beta I) + (M + beta I)'P < 0``, ``B'P = H``). The SPR set is an interval in beta
    (shrinking beta adds 2 (beta - beta') P < 0), so bisection is exact. Returns 0.0 when T
    itself is not SPR (no positive rate is certified) and returns the infimum ``-max Re eig(M)``
    at most.
    """
    if not spr_report(M, B, H).is_spr:
        return 0.0
    n = M.shape[0]
    lo, hi = 0.0, -float(np.max(np.linalg.eigvals(M).real))
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if spr_report(M + mid * np.eye(n), B, H).is_spr:
            lo = mid
        else:
            hi = mid
    return lo
