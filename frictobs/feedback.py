"""The state-feedback gain N of Theorem 2 (A + B N Hurwitz), by pole placement or LQR.

The input is scalar, so the gain that places n given poles is unique. :func:`place` computes
it with Ackermann's formula in internal units (time scaled by the pole radius, states
balanced), which costs microseconds and needs no import of python-control (that import
alone takes about a second, more than a whole synthesis). ``method="python-control"``
calls :func:`control.place` instead; the test-suite checks that both agree.
Sign convention of the paper: u = N x, so N = -K for the K of ``control.place``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from ._validate import as_matrix
from .errors import InputError, StructureError
from .plant import is_controllable

__all__ = ["default_poles", "lqr", "place"]


def default_poles(n: int, bandwidth: float) -> np.ndarray:
    """Documented default: real poles at -bandwidth * (1, 1.2, 1.4, ...) [rad/s]."""
    return -bandwidth * (1.0 + 0.2 * np.arange(n))


def _check_poles(poles: np.ndarray, n: int) -> np.ndarray:
    poles = np.asarray(poles, dtype=complex).ravel()
    if poles.size != n:
        raise InputError(f"need {n} closed-loop poles for a plant with {n} states, received {poles.size}")
    if not np.all(np.isfinite(poles)):
        raise InputError(f"closed-loop poles must be finite, received {poles.tolist()}")
    if np.any(poles.real >= 0):
        raise InputError(
            f"closed-loop poles must have negative real part (Theorem 2), received {poles.tolist()}"
        )
    for p in poles[np.abs(poles.imag) > 0]:
        if not np.any(np.isclose(poles, np.conj(p))):
            raise InputError(f"complex poles must come in conjugate pairs; {p} has no partner")
    return poles


def place(
    A: np.ndarray,
    B: np.ndarray,
    poles: np.ndarray,
    *,
    method: Literal["ackermann", "python-control"] = "ackermann",
) -> np.ndarray:
    """N (1, n) with eig(A + B N) = poles (u = N x).

    Parameters
    ----------
    A : (n, n) array, B : (n, 1) array
    poles : n complex numbers with negative real parts, conjugate pairs together [rad/s]
    method : "ackermann" (numpy, default) or "python-control" (``control.place``)
    """
    A = as_matrix("A", A, (None, None))
    n = A.shape[0]
    B = as_matrix("B", B, (n, 1))
    poles = _check_poles(poles, n)
    if not is_controllable(A, B):
        raise StructureError("(A, B) is not controllable: the poles cannot be placed")
    if method == "python-control":
        import control

        return -np.atleast_2d(np.asarray(control.place(A, B, poles), dtype=float))
    if method != "ackermann":
        raise InputError(f"method must be 'ackermann' or 'python-control', received {method!r}")
    w = float(np.max(np.abs(poles)))
    As, Bs = A / w, B / w
    ctrb = np.hstack([np.linalg.matrix_power(As, i) @ Bs for i in range(n)])
    coeffs = np.real(np.poly(poles / w))
    phi = sum(c * np.linalg.matrix_power(As, n - i) for i, c in enumerate(coeffs))
    en = np.zeros((1, n))
    en[0, -1] = 1.0
    # eig(As - Bs K) = poles / w  <=>  eig(A - B K) = poles: the same K in user units
    K = en @ np.linalg.solve(ctrb, phi)
    return -K


def lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: float) -> np.ndarray:
    """N (1, n) of the LQR minimising the integral of x'Qx + R u^2 (u = N x)."""
    from scipy.linalg import solve_continuous_are

    A = as_matrix("A", A, (None, None))
    n = A.shape[0]
    B = as_matrix("B", B, (n, 1))
    Q = as_matrix("Q", Q, (n, n))
    if R <= 0:
        raise InputError(f"R must be positive, received {R}")
    X = solve_continuous_are(A, B, Q, np.array([[R]]))
    return -(B.T @ X) / R
