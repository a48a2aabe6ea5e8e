"""Structural tests of linear systems that give the same answer in any units.

A change of units rescales the states (x -> D x, D diagonal), time (A -> c A), inputs and
outputs. A threshold relative to max(|A|, |B|) changes its verdict under such a rescaling;
the tests here do not:

* **Controllability / observability** by the PBH test on a *balanced realisation*: the pair is
  first time-normalised (A / rho, rho the spectral radius of A, which a change of time unit
  leaves unchanged), its input normalised (B / |B|), and both balanced by a diagonal similarity
  (LAPACK's balancing of [[A, B], [B', 0]], powers of two). A change of state units is a
  diagonal similarity that the balancing undoes, so the measure
  min_s sigma_min([A - s I, B]) / |[A, B]| over the eigenvalues s of A is the same, up to
  factors of two, in any units, and zero exactly when the pair is uncontrollable.
  Observability is the same test on (A', C'). (A normalised gramian would be exactly
  invariant, but it is ~1e-16 for perfectly controllable random systems of order 8 and more.)
* **Hurwitz** by eigenvalues with their own rounding bounds where these decide: an eigenvalue
  counts as stable when its real part is below minus a multiple of eps |A_bal| kappa_i
  (kappa_i its condition number, A_bal the balanced matrix), unstable when above plus that
  bound; both the verdict and the bound are invariant under diagonal similarity and time
  scaling. The bound is first order in eps and fails at (nearly) defective eigenvalues (a
  Jordan block of size k moves by eps^(1/k)): when an eigenvalue is ill conditioned (kappa_i >
  ``KAPPA_FLOAT``) or a real part lies within its bound of zero, the verdict is decided
  exactly instead, by the Routh array of the characteristic polynomial of A in rational
  arithmetic (:func:`frictobs.checks.exact.matrix_hurwitz`).

All computations work on a diagonally balanced copy (powers of two, exact in floating point).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = [
    "CANCELLATION_TOL",
    "PBH_TOL",
    "Minimality",
    "balance",
    "controllability_measure",
    "fixed_zeros",
    "invariant_zeros",
    "is_controllable",
    "is_observable",
    "observability_measure",
    "siso_minimality",
    "spectral_radius",
]

#: A PBH measure at or below this counts as uncontrollable (unobservable): ~1e-16 for exactly
#: uncontrollable pairs, far above for controllable ones (seeded random plants, n <= 16).
PBH_TOL = 1e-9
_EPS = np.finfo(float).eps


def balance(A: np.ndarray) -> np.ndarray:
    """Diagonal of D (powers of two) such that D^-1 A D is balanced (no permutation)."""
    from frictobs.checks._lapack import balance_scaling

    A = np.asarray(A, dtype=float)
    if A.shape[0] == 1 or not np.any(A):
        return np.ones(A.shape[0])
    return balance_scaling(A)


def spectral_radius(A: np.ndarray) -> float:
    """max |eig A| (0 for a nilpotent matrix)."""
    return float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0


def _balanced_pair(A: np.ndarray, B: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) time-normalised (spectral radius 1) and balanced by a diagonal similarity.

    Both steps are what a change of units does (time scaling, diagonal state scaling, input
    scaling), so the result is, up to powers of two, the same for the pair in any units.
    """
    n = A.shape[0]
    Bn = B / np.linalg.norm(B)
    rho = spectral_radius(A)
    An = A / rho if rho > 0 else A
    Z = np.abs(np.block([[An, Bn], [Bn.T, np.zeros((Bn.shape[1],) * 2)]]))
    # structural zeros get a small weight, so that balancing a reducible pattern stays bounded
    # (nonzero entries are left alone: a change of units keeps the pattern)
    Z[Z == 0] = 1e-3 * float(Z[Z > 0].min())
    dz = balance(Z)
    d = dz[:n] / dz[n]
    Ab = An * d[None, :] / d[:, None]
    Bb = Bn / d[:, None]
    Bb = Bb / np.linalg.norm(Bb)  # the input scale is free
    if not rho > 0:  # nilpotent: no time scale of its own; normalise the balanced matrix
        scale = float(np.linalg.norm(Ab, 2))
        Ab = Ab / scale if scale > 0 else Ab
    return Ab, Bb


def _pbh_measure(A: np.ndarray, B: np.ndarray) -> float:
    A = np.asarray(A, dtype=float)
    B = np.asarray(B, dtype=float)
    n = A.shape[0]
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))) or not np.any(B):
        return 0.0
    Ab, Bb = _balanced_pair(A, B)
    scale = max(float(np.linalg.norm(Ab, 2)), 1.0)
    worst = math.inf
    for s in np.linalg.eigvals(Ab):
        sv = np.linalg.svd(np.hstack([Ab - s * np.eye(n), Bb]), compute_uv=False)
        worst = min(worst, float(sv[n - 1]) / scale)
    return worst


def controllability_measure(A: np.ndarray, B: np.ndarray) -> float:
    """PBH distance of (A, B) from uncontrollability on its balanced realisation, in [0, 1].

    min over the eigenvalues s of A of sigma_min([A - s I, B]) / |[A, B]|, with (A, B)
    time-normalised and balanced first (module docs); 0 when uncontrollable.
    """
    return _pbh_measure(A, B)


def observability_measure(C: np.ndarray, A: np.ndarray) -> float:
    """PBH distance of (C, A) from unobservability, the dual test on (A', C')."""
    return _pbh_measure(np.asarray(A, float).T, np.asarray(C, float).T)


def is_controllable(A: np.ndarray, B: np.ndarray, *, tol: float = PBH_TOL) -> bool:
    """(A, B) controllable: the balanced PBH measure exceeds ``tol`` (unit-invariant test)."""
    return controllability_measure(A, B) > tol


def is_observable(C: np.ndarray, A: np.ndarray, *, tol: float = PBH_TOL) -> bool:
    """(C, A) observable: the balanced PBH measure of (A', C') exceeds ``tol``."""
    return observability_measure(C, A) > tol


@dataclass(frozen=True)
class Minimality:
    """Verdict of :func:`siso_minimality` for T(s) = C (sI - A)^-1 B.

    Attributes
    ----------
    controllable, observable : bool
        No mode that the input misses / the output misses.
    gap : float
        min over poles p and zeros z of |p - z| / (|p| + |z|) [-] (inf without zeros): 0 at a
        pole-zero cancellation, the same in any state coordinates, time and I/O units.
    cancellation : complex or None
        The pole that a zero cancels, if any.
    """

    controllable: bool
    observable: bool
    gap: float
    cancellation: complex | None

    @property
    def minimal(self) -> bool:
        return self.controllable and self.observable


#: A pole and a zero closer than this (relative) cancel: exactly constructed cancellations come
#: out of QZ 1e-15 to 1e-11 apart (a few hundred times the rounding), distinct ones farther.
CANCELLATION_TOL = 1e-9


def invariant_zeros(A: np.ndarray, B: np.ndarray, C: np.ndarray) -> np.ndarray:
    """Finite invariant zeros of the SISO system (A, B, C, 0): eigenvalues of the Rosenbrock
    pencil (QZ on the balanced realisation); decoupling zeros included."""
    from frictobs.checks._lapack import pencil_eigvals

    n = A.shape[0]
    d = balance(np.abs(A) + 1e-300)
    Ab, Bb, Cb = A * d[None, :] / d[:, None], B / d[:, None], C * d[None, :]
    Bb, Cb = Bb / np.linalg.norm(Bb), Cb / np.linalg.norm(Cb)
    S = np.block([[Ab, Bb], [Cb, np.zeros((1, 1))]])
    T = np.block([[np.eye(n), np.zeros((n, 1))], [np.zeros((1, n + 1))]])
    z = pencil_eigvals(S, T)
    return z[np.isfinite(z)]


#: Rank decisions of :func:`fixed_zeros`: singular values below this, relative to the largest
#: one of the balanced matrices, count as zero.
ZERO_RANK_TOL = 1e-10


def _null_and_range(X: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal bases (null space, row space) of X; singular values <= tol count as zero."""
    if X.shape[0] == 0:
        return np.eye(X.shape[1]), np.zeros((X.shape[1], 0))
    _, sv, Vt = np.linalg.svd(X)
    rank = int(np.sum(sv > tol))
    return Vt[rank:].T, Vt[:rank].T


def fixed_zeros(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, E: np.ndarray, *, tol: float = ZERO_RANK_TOL
) -> np.ndarray:
    """Invariant zeros of the one-input system (A, B, [C; E]): the z at which
    ``[[A - z I, B], [C, 0], [E, 0]]`` loses column rank (requires [C; E] B != 0).

    For every L and k such a z is an invariant zero of T(s) = H (sI - M)^-1 B of Theorem 1
    (with (zI - A) x + B u = 0, C x = 0, E x = 0: (zI - M) x = -B u and H x = 0), so no gains
    move it. Generic plants have none; structured ones do: with E = C A (the friction velocity is
    the derivative of the measured position), they are the zeros of C (sI - A)^-1 B, e.g. the
    anti-resonances of a collocated flexible arm.

    Computed by a staircase reduction on a diagonally balanced copy: x = N w in the null space of
    [C; E], the input eliminated through the rows it reaches, then the subspace on which the
    remaining constraints stay zero (the unobservable subspace of the reduced pair), whose
    eigenvalues are the zeros. Each zero is verified on the original pencil (smallest singular
    value <= 1e-8 of its scale) before it is returned.
    """
    A, B = np.asarray(A, dtype=float), np.asarray(B, dtype=float)
    Cc = np.vstack([np.asarray(C, dtype=float), np.asarray(E, dtype=float)])
    n = A.shape[0]
    d = balance(np.abs(A) + np.abs(B) @ np.abs(B).T + np.abs(Cc).T @ np.abs(Cc) + 1e-300)
    Ab, Bb, Cb = A * d[None, :] / d[:, None], B / d[:, None], Cc * d[None, :]
    Bb = Bb / np.linalg.norm(Bb)
    Cb = Cb / np.linalg.norm(Cb, axis=1, keepdims=True).clip(1e-300)
    rho = max(float(np.linalg.norm(Ab, 2)), 1.0)
    Ab = Ab / rho  # time-normalised: every matrix below has entries of order one
    N, R = _null_and_range(Cb, tol)
    if N.shape[1] == 0:
        return np.zeros(0, dtype=complex)
    D = R.T @ Bb  # the input's reach into the constrained rows: nonzero when [C; E] B != 0
    if not np.linalg.norm(D) > tol:
        raise ValueError("fixed_zeros needs [C; E] B != 0")
    Dp = np.linalg.pinv(D)
    Ch = R.T @ Ab @ N
    Ared = N.T @ Ab @ N - (N.T @ Bb) @ Dp @ Ch
    Cred = (np.eye(D.shape[0]) - D @ Dp) @ Ch
    while Ared.shape[0] > 0:  # the largest Ared-invariant subspace inside null(Cred)
        Nk, _ = _null_and_range(Cred, tol)
        if Nk.shape[1] == Ared.shape[0]:
            break
        if Nk.shape[1] == 0:
            return np.zeros(0, dtype=complex)
        _, Rk = _null_and_range(Nk.T, tol)  # complement of the null space
        Cred = Rk.T @ Ared @ Nk
        Ared = Nk.T @ Ared @ Nk
    z = np.linalg.eigvals(Ared) if Ared.size else np.zeros(0, dtype=complex)
    keep = []
    for zi in z:
        pencil = np.block([[Ab - zi * np.eye(n), Bb], [Cb, np.zeros((Cb.shape[0], 1))]])
        if np.linalg.svd(pencil, compute_uv=False)[-1] <= 1e-8 * max(1.0, abs(zi)):
            keep.append(zi * rho)
    return np.array(keep, dtype=complex)


def siso_minimality(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, *, tol: float = CANCELLATION_TOL
) -> Minimality:
    """Minimality of a SISO realisation by pole-zero cancellation (invariant under any change
    of state coordinates, time and I/O units); a cancelling pole is attributed to the input
    (uncontrollable) or the output (unobservable) by its left and right eigenvectors."""
    A, B, C = (np.asarray(x, dtype=float) for x in (A, B, C))
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B)) and np.all(np.isfinite(C))):
        return Minimality(False, False, 0.0, None)
    if not np.any(B) or not np.any(C):
        return Minimality(bool(np.any(B)), bool(np.any(C)), 0.0, None)
    from scipy.linalg import eig

    poles, vl, vr = eig(A, left=True, right=True)
    zeros = invariant_zeros(A, B, C)
    if zeros.size == 0:
        return Minimality(True, True, math.inf, None)
    rel = np.abs(poles[:, None] - zeros[None, :]) / np.maximum(
        np.abs(poles[:, None]) + np.abs(zeros[None, :]), 1e-300
    )
    i, j = np.unravel_index(int(np.argmin(rel)), rel.shape)
    gap = float(rel[i, j])
    if gap > tol:
        return Minimality(True, True, gap, None)
    w, v = vl[:, i], vr[:, i]
    wb = abs(np.conj(w) @ B[:, 0]) / (np.linalg.norm(w) * np.linalg.norm(B))
    cv = abs(C[0] @ v) / (np.linalg.norm(C) * np.linalg.norm(v))
    return Minimality(bool(wb > cv), bool(cv >= wb), gap, complex(poles[i]))
