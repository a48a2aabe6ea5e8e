"""Strict positive realness of T(s) = H (sI - M)^-1 B (eq. 14), decided in the frequency domain.

The test is exact up to floating point and uses no SDP solver. For SISO, strictly proper T
(Khalil, Nonlinear Systems, Lemma 6.1) T is SPR iff M is Hurwitz, Re T(jw) > 0 for every
real w, and lim w^2 Re T(jw) = -H M B > 0 (with H B > 0, relative degree one). Re T(jw)
vanishes exactly at the imaginary-axis zeros of Phi(s) = T(s) + T(-s), whose realisation

    Phi(s) = [H, -B'] (sI - diag(M, -M'))^-1 [B; H']

has the same eigenvalue spread as M (no squaring of M, which would square the spread of a
stiff M). Its zeros are the finite eigenvalues of a (2n + 1)-pencil (QZ). Every zero near the
imaginary axis is a *candidate* crossing, confirmed or dropped by evaluating Re T(jw) there
(rounding can move a true crossing off the axis, or a pair of complex zeros onto it); a
log-spaced grid over all the time scales of M is a last guard. All computations run on a
diagonally balanced copy of (M, B, H) (powers of two, exact), so the verdict is the same in
any units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from frictobs.checks.linsys import balance
from frictobs.checks.stability import Stability, hurwitz

__all__ = ["SPRReport", "max_spr_decay_rate", "re_transfer", "spr_report", "transfer_coefficients"]

#: A real part counts as zero below this relative size (rounding of the evaluations).
_RTOL = 1e-12
#: Zeros of Phi with |Re z| <= this times |z| are candidate crossings.
_AXIS_TOL = 1e-6


@dataclass(frozen=True)
class SPRReport:
    """Outcome of the frequency-domain SPR test of T(s) = H (sI - M)^-1 B.

    Attributes
    ----------
    is_spr : bool
        The decision.
    hurwitz : bool
        All eigenvalues of M in the open left half plane (beyond rounding).
    spectral_abscissa : float
        max Re eig(M) [1/s].
    hb : float
        H B, the high-frequency gain w Re T... (must be > 0).
    re_at_zero : float
        Re T(0) (must be > 0); NaN when M is not Hurwitz.
    tail : float
        lim w^2 Re T(jw) = -H M B (must be > 0).
    crossings : tuple of float
        Frequencies w >= 0 [rad/s] where Re T(jw) <= 0 (must be empty).
    min_weighted_re : float
        min over a log grid of Re T(jw) (1 + (w/w0)^2) / max(Re T(0), H B / w0), w0 the
        spectral radius of M: a dimensionless margin (informative; the decision does not use it).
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


@dataclass(frozen=True, eq=False)
class _Balanced:
    """(M, B, H) balanced by D (powers of two) with B and H normalised: T_b = T / (|B_d| |H_d|)."""

    M: np.ndarray
    B: np.ndarray
    H: np.ndarray
    gain: float  # T = gain * T_b


def _balanced(M: np.ndarray, B: np.ndarray, H: np.ndarray) -> _Balanced:
    n = M.shape[0]
    Z = np.abs(np.block([[M, B], [H, np.zeros((1, 1))]]))
    Z[Z == 0] = 1e-3 * float(Z[Z > 0].min()) if np.any(Z > 0) else 1.0
    dz = balance(Z)
    d = dz[:n]
    Mb = M * d[None, :] / d[:, None]
    Bb, Hb = B / d[:, None], H * d[None, :]
    nb, nh = float(np.linalg.norm(Bb)), float(np.linalg.norm(Hb))
    return _Balanced(Mb, Bb / max(nb, 1e-300), Hb / max(nh, 1e-300), nb * nh)


def _transfer(M: np.ndarray, B: np.ndarray, H: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """T(jw) for an array of frequencies (complex); NaN where jw I - M is singular."""
    n = M.shape[0]
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    stack = 1j * omega[:, None, None] * np.eye(n)[None] - M[None]
    rhs = np.broadcast_to(B.astype(complex), (omega.size, n, 1))
    try:
        return (H @ np.linalg.solve(stack, rhs))[:, 0, 0]
    except np.linalg.LinAlgError:
        out = np.empty(omega.size, dtype=complex)
        for i in range(omega.size):
            try:
                out[i] = (H @ np.linalg.solve(stack[i], rhs[i])).item()
            except np.linalg.LinAlgError:
                out[i] = complex(math.nan, math.nan)
        return out


def re_transfer(M: np.ndarray, B: np.ndarray, H: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """Re T(jw) for an array of frequencies w [rad/s] (evaluated on the balanced realisation)."""
    M, B, H = (np.asarray(a, dtype=float) for a in (M, B, H))
    bal = _balanced(M, B, H)
    return bal.gain * _transfer(bal.M, bal.B, bal.H, omega).real


def transfer_coefficients(M: np.ndarray, B: np.ndarray, H: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Numerator and denominator coefficients of T(s) (highest power first)."""
    den = np.real(np.poly(M))
    # numerator = H adj(sI - M) B = det(sI - M + B H) - det(sI - M)
    num = np.real(np.poly(M - B @ H)) - den
    return num[1:], den


def _axis_candidates(bal: _Balanced) -> list[float]:
    """Frequencies w > 0 where a zero of Phi(s) = T(s) + T(-s) lies near the imaginary axis."""
    from scipy.linalg import LinAlgError

    from frictobs.checks._lapack import pencil_eigvals

    M, B, H = bal.M, bal.B, bal.H
    n = M.shape[0]
    A_phi = np.block([[M, np.zeros((n, n))], [np.zeros((n, n)), -M.T]])
    B_phi = np.vstack([B, H.T])
    C_phi = np.hstack([H, -B.T])
    S = np.block([[A_phi, B_phi], [C_phi, np.zeros((1, 1))]])
    T = np.block([[np.eye(2 * n), np.zeros((2 * n, 1))], [np.zeros((1, 2 * n + 1))]])
    try:
        z = pencil_eigvals(S, T)
    except (LinAlgError, ValueError):
        return []
    z = z[np.isfinite(z)]
    near = np.abs(z.real) <= _AXIS_TOL * np.abs(z)
    return sorted({float(abs(v.imag)) for v in z[near] if abs(v.imag) > 0})


def _grid(M: np.ndarray, per_decade: int) -> np.ndarray:
    """Log-spaced frequencies over every time scale of M (``per_decade`` points a decade)."""
    mags = np.abs(np.linalg.eigvals(M))
    mags = mags[mags > 0]
    lo = float(mags.min()) if mags.size else 1.0
    hi = float(mags.max()) if mags.size else 1.0
    decades = max(math.log10(hi / lo), 0.0) + 6.0
    return np.geomspace(1e-3 * lo, 1e3 * hi, int(min(per_decade * decades, 600)) + 1)


def spr_report(M: np.ndarray, B: np.ndarray, H: np.ndarray, *, per_decade: int = 20) -> SPRReport:
    """Decide whether T(s) = H (sI - M)^-1 B is strictly positive real (module docs).

    Parameters
    ----------
    M : (n, n) array
    B : (n, 1) array
    H : (1, n) array
    per_decade : int
        Density of the guard grid (and of the informative margin); the decision rests on the
        imaginary-axis zeros of Phi, the grid only guards against a zero QZ might miss.
    """
    M, B, H = (np.asarray(a, dtype=float) for a in (M, B, H))
    stab: Stability = hurwitz(M)
    hb = float((H @ B).item())
    tail = float(-(H @ M @ B).item())
    nan = math.nan
    if not stab.is_hurwitz:
        return SPRReport(False, False, stab.abscissa, hb, nan, tail, (), nan, stab.describe("M"))
    bal = _balanced(M, B, H)
    reasons = []
    hb_b = float((bal.H @ bal.B).item())  # normalised: |H_b| = |B_b| = 1
    tail_b = float(-(bal.H @ bal.M @ bal.B).item())
    if not hb_b > 8 * _RTOL * M.shape[0]:
        reasons.append(f"H B = {hb:.4g} is not positive (relative degree one needs H B > 0)")
    if not tail_b > _RTOL * float(np.linalg.norm(bal.M @ bal.B)):
        reasons.append(f"lim w^2 Re T(jw) = -H M B = {tail:.4g} is not positive")
    try:
        x0 = np.linalg.solve(bal.M, bal.B)
        g0_b = float(-(bal.H @ x0).item())
        g0_ok = g0_b > _RTOL * float(np.linalg.norm(x0))
    except np.linalg.LinAlgError:
        g0_b, g0_ok = nan, False
    g0 = bal.gain * g0_b
    if not g0_ok:
        reasons.append(f"Re T(0) = {g0:.4g} is not positive")
    crossings = []
    for w in _axis_candidates(bal):
        ws = w * (1.0 + np.array([-1e-7, 0.0, 1e-7]))
        t = _transfer(bal.M, bal.B, bal.H, ws)
        if np.any(~np.isfinite(t.real)) or np.any(t.real <= _RTOL * np.abs(t)):
            crossings.append(w)
    grid = _grid(bal.M, per_decade)
    tg = _transfer(bal.M, bal.B, bal.H, grid)
    bad = ~np.isfinite(tg.real) | (tg.real <= _RTOL * np.abs(tg))
    if np.any(bad) and not crossings:
        crossings.append(float(grid[np.argmax(bad)]))
    if crossings:
        reasons.append("Re T(jw) reaches zero at w = " + ", ".join(f"{w:.4g}" for w in crossings) + " rad/s")
    w0 = float(np.max(np.abs(np.linalg.eigvals(bal.M))))
    ref = max(abs(g0_b) if math.isfinite(g0_b) else 0.0, abs(hb_b) / max(w0, 1e-300), 1e-300)
    weighted = tg.real * (1.0 + (grid / max(w0, 1e-300)) ** 2) / ref
    min_w = float(np.min(weighted[np.isfinite(weighted)])) if np.any(np.isfinite(weighted)) else nan
    return SPRReport(
        is_spr=not reasons,
        hurwitz=True,
        spectral_abscissa=stab.abscissa,
        hb=hb,
        re_at_zero=g0,
        tail=tail,
        crossings=tuple(sorted(set(crossings))),
        min_weighted_re=min_w,
        reason="; ".join(reasons),
    )


def _is_spr_shifted(M: np.ndarray, B: np.ndarray, H: np.ndarray, beta: float) -> bool:
    return spr_report(M + beta * np.eye(M.shape[0]), B, H, per_decade=4).is_spr


def max_spr_decay_rate(
    M: np.ndarray, B: np.ndarray, H: np.ndarray, *, rtol: float = 1e-9, lower: float = 0.0
) -> float:
    """Supremum of the beta with T(s - beta) = H (sI - M - beta I)^-1 B SPR [1/s].

    This is the largest decay rate V = e'Pe can certify with these gains (KYP: some P with
    P(M + beta I) + (.)'P < 0, B'P = H). The set of such beta is an interval (a smaller beta
    adds 2 (beta - beta') P < 0), so bisection is exact; its upper end is at most the smallest
    of -max Re eig M (Hurwitz), -H M B / H B (the tail) and minus the largest real zero of T
    (Re T(0) > 0), and equals it when T(s - beta) is still SPR just below it, which is tried
    first. Returns 0.0 when T itself is not SPR. ``lower``: a rate known to be certified
    (checked first), where the bisection starts.
    """
    M, B, H = (np.asarray(a, dtype=float) for a in (M, B, H))
    from frictobs.checks.linsys import invariant_zeros

    def caps() -> list[float]:
        out = [-float(np.max(np.linalg.eigvals(M).real))]
        hb = float((H @ B).item())
        if hb != 0.0:
            out.append(-float((H @ M @ B).item()) / hb)
        z = invariant_zeros(M, B, H)
        real = z[(np.abs(z.imag) <= 1e-9 * np.abs(z)) & (z.real < 0)].real
        if real.size:
            out.append(-float(real.max()))
        return out

    found = caps()
    positive = [c for c in found if c > 0]
    probed = False
    if lower > 0.0 and positive and lower < min(positive):
        # a rate known to be certified: the cap is tried first, and when T(s - probe) is SPR so
        # is T(s - b) for every 0 <= b <= probe (the set is an interval), T itself included
        probe = min(positive) * (1.0 - 10 * rtol)
        if _is_spr_shifted(M, B, H, probe):
            return probe
        probed = True
    if not spr_report(M, B, H).is_spr:
        return 0.0
    cap = min(c for c in found if c > 0)
    lo, hi = 0.0, cap
    if 0.0 < lower < cap and _is_spr_shifted(M, B, H, lower):
        lo = lower
    probe = cap * (1.0 - 10 * rtol)
    if not probed and _is_spr_shifted(M, B, H, probe):
        return probe
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if _is_spr_shifted(M, B, H, mid):
            lo = mid
        else:
            hi = mid
    return lo
