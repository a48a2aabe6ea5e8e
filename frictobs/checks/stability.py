"""Stability decided with rounding in mind: Hurwitz and pole-disk verdicts of a matrix.

Eigenvalues are taken with their own first-order rounding bounds (on a diagonally balanced
copy); where those cannot decide (an ill-conditioned or defective eigenvalue, a real part
within its bound of zero) the verdict is decided exactly, by the Routh array of the
characteristic polynomial in rational arithmetic (:mod:`frictobs.checks.exact`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from frictobs.checks.linsys import _EPS, balance

__all__ = ["KAPPA_FLOAT", "Stability", "eigenvalue_bounds", "hurwitz", "poles_within"]


@dataclass(frozen=True)
class Stability:
    """Verdict of :func:`hurwitz`.

    Attributes
    ----------
    verdict : {"stable", "unstable", "marginal", "undecided"}
        "marginal": eigenvalues on the imaginary axis and none right of it (exact decision);
        "undecided": the matrix has non-finite entries.
    abscissa : float
        max Re eig [1/s] (floating point; the verdict does not rest on it when ``exact``).
    rounding : float
        Rounding bound of the eigenvalue with the largest real part [1/s].
    exact : bool
        The verdict was decided in exact rational arithmetic (Routh array of the
        characteristic polynomial), because the floating-point bound could not decide.
    """

    verdict: Literal["stable", "unstable", "marginal", "undecided"]
    abscissa: float
    rounding: float
    exact: bool = False

    @property
    def is_hurwitz(self) -> bool:
        return self.verdict == "stable"

    def describe(self, name: str = "the matrix") -> str:
        how = "; decided exactly by the Routh array in rationals" if self.exact else ""
        if self.verdict == "stable":
            return f"{name} is Hurwitz (max Re eig = {self.abscissa:.4g}{how})"
        if self.verdict == "unstable":
            return f"{name} is not Hurwitz (max Re eig = {self.abscissa:.4g}{how})"
        if self.verdict == "marginal":
            return f"{name} is marginal: it has eigenvalues on the imaginary axis (decided exactly)"
        return (
            f"{name} is marginal: max Re eig = {self.abscissa:.4g} lies within its rounding bound "
            f"{self.rounding:.2g} of zero"
        )


#: Eigenvalues with a condition number above this are not judged by their first-order bound.
KAPPA_FLOAT = 1e6


def eigenvalue_bounds(
    A: np.ndarray, *, factor: float = 10.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Eigenvalues w_i of A (balanced copy), ``factor`` times their first-order rounding bounds
    eps |A_bal| kappa_i, and the condition numbers kappa_i; None when A is not finite or the
    eigensolver fails. The bounds are meaningful only for kappa_i <= ``KAPPA_FLOAT``."""
    from scipy.linalg import LinAlgError

    from frictobs.checks._lapack import eig_left_right

    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    if not np.all(np.isfinite(A)):
        return None
    d = balance(A)
    Ab = A * d[None, :] / d[:, None]
    try:
        w, vl, vr = eig_left_right(Ab)
    except (LinAlgError, ValueError):
        return None
    norm = float(np.linalg.norm(Ab, 2)) if n else 0.0
    dots = np.abs(np.sum(np.conj(vl) * vr, axis=0))
    norms = np.linalg.norm(vl, axis=0) * np.linalg.norm(vr, axis=0)
    kappa = np.where(dots > 0, norms / np.maximum(dots, 1e-300), np.inf)
    bound = factor * _EPS * max(norm, 1e-300) * np.minimum(kappa, 1e16)
    return w, bound, kappa


def hurwitz(A: np.ndarray, *, factor: float = 10.0) -> Stability:
    """Decide whether A is Hurwitz (module docs).

    An eigenvalue lambda_i of the balanced matrix is computed to about eps |A_bal| kappa_i
    (kappa_i = |y_i| |x_i| / |y_i^H x_i|); ``factor`` times that bound separates the verdicts
    when every kappa_i <= ``KAPPA_FLOAT``. Otherwise, or when a real part lies within its
    bound of zero, the exact test of :func:`frictobs.checks.exact.matrix_hurwitz` decides.
    """
    from frictobs.checks.exact import matrix_hurwitz

    A = np.asarray(A, dtype=float)
    if not np.all(np.isfinite(A)):
        return Stability("undecided", math.nan, math.inf)
    eb = eigenvalue_bounds(A, factor=factor)
    if eb is None:
        return Stability(matrix_hurwitz(A), math.nan, math.inf, exact=True)
    w, bound, kappa = eb
    re = w.real
    i = int(np.argmax(re))
    if np.all(re < -bound):
        verdict = "stable"
    elif np.any(re > bound):
        verdict = "unstable"
    else:
        verdict = "undecided"
    worst = int(np.argmax(re + bound)) if verdict != "unstable" else i
    if verdict == "undecided" or not np.all(kappa <= KAPPA_FLOAT):
        return Stability(matrix_hurwitz(A), float(re[i]), float(bound[worst]), exact=True)
    return Stability(verdict, float(re[i]), float(bound[worst]))


def poles_within(
    A: np.ndarray, radius: float, *, factor: float = 10.0, exact_matrix: Callable[[], Any] | None = None
) -> tuple[bool, float, bool]:
    """Whether every eigenvalue of A lies in the open disk |s| < ``radius``.

    Returns (inside, max |eig A| in floating point, exact). Decided by the eigenvalues and their
    rounding bounds (:func:`eigenvalue_bounds`) when every eigenvalue is well conditioned and
    clears the circle by its bound; otherwise exactly, by the Routh array of the Moebius image
    of det(sI - A) in rational arithmetic (:func:`frictobs.checks.exact.disk_contains_roots`).
    ``exact_matrix``: returns the exact rational value (``fmpq_mat``) of the matrix that A
    rounds, for the exact decision (default: A's own value).
    """
    A = np.asarray(A, dtype=float)
    eb = eigenvalue_bounds(A, factor=factor)
    if eb is not None:
        w, bound, kappa = eb
        mag = np.abs(w)
        rad = float(np.max(mag)) if mag.size else 0.0
        if np.all(kappa <= KAPPA_FLOAT):
            if np.all(mag < radius - bound):
                return True, rad, False
            if np.any(mag > radius + bound):
                return False, rad, False
    else:
        rad = math.nan
    if not np.all(np.isfinite(A)):
        return False, rad, False
    from frictobs.checks.exact import disk_contains_roots, rational_matrix

    Aq = rational_matrix(A) if exact_matrix is None else exact_matrix()
    return bool(disk_contains_roots(Aq.charpoly(), radius)), rad, True
