"""The state-feedback gain N of Theorem 2 (A + B N Hurwitz), by pole placement or LQR.

:func:`place` computes the unique single-input gain by the eigenvector method of Kautsky,
Nichols and Van Dooren (step A of the algorithm behind :func:`scipy.signal.place_poles`, which
python-control's ``place`` wraps): with B = U0 z (QR), each closed-loop eigenvector x_j spans the
kernel of U1' (A - p_j I) (an orthonormal QR basis), A + B N = X diag(p) X^-1, and
N = z^-1 U0' (X diag(p) X^-1 - A). It is implemented here with numpy (importing
``scipy.signal`` costs more than a synthesis); ``method="scipy"`` calls ``place_poles`` itself.
Repeated poles, which the method does not take for one input, go through Ackermann's formula
in scaled units. Either way the achieved poles are compared with the requested ones, and an
inaccurate placement is an error that says what to change. Sign convention of the paper:
u = N x, so N = -K for the K of ``place_poles`` / ``control.place``.

:func:`default_feedback` is what synthesis uses without ``poles`` or ``N``: real poles at
-w_c (1, 1.2, 1.4, ...), checked, with the LQR gain (always stabilising for a controllable
pair) as the fallback should the placement be inaccurate.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from frictobs._validate import as_matrix, as_positive, check_magnitude
from frictobs.checks.linsys import is_controllable
from frictobs.checks.stability import hurwitz
from frictobs.errors import InfeasibleError, InputError, StructureError

__all__ = ["default_feedback", "default_poles", "lqr", "place"]

#: Achieved closed-loop poles must match the requested ones to this relative accuracy.
PLACEMENT_RTOL = 1e-6


def default_poles(n: int, bandwidth: float) -> np.ndarray:
    """Documented default: real poles at -bandwidth * (1, 1.2, 1.4, ...) [rad/s]."""
    return -bandwidth * (1.0 + 0.2 * np.arange(n))


def _check_poles(poles: object, n: int) -> np.ndarray:
    if isinstance(poles, (str, bytes, dict)):
        raise InputError(f"closed-loop poles must be a list of {n} numbers, received {poles!r}")
    try:
        arr = np.asarray(poles, dtype=complex)
    except (TypeError, ValueError):
        raise InputError(f"closed-loop poles must be a list of {n} numbers, received {poles!r}") from None
    if arr.ndim > 1:
        raise InputError(f"closed-loop poles must be a flat list of {n} numbers, received shape {arr.shape}")
    arr = arr.ravel()
    if arr.size != n:
        raise InputError(f"need {n} closed-loop poles for a plant with {n} states, received {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"closed-loop poles must be finite, received {arr.tolist()}")
    check_magnitude("poles", arr, action="place [rad/s]", remedy="choose slower poles")
    if np.min(np.abs(arr)) < 1e-100:
        raise InputError(
            f"closed-loop poles of magnitude {np.min(np.abs(arr)):.3g} are below what double precision can "
            "place (at least 1e-100 rad/s); choose faster poles"
        )
    if np.any(arr.real >= 0):
        raise InputError(
            f"closed-loop poles must have negative real part (Theorem 2), received {arr.tolist()}"
        )
    for p in arr[np.abs(arr.imag) > 0]:
        if not np.any(np.isclose(arr, np.conj(p))):
            raise InputError(f"complex poles must come in conjugate pairs; {p} has no partner")
    return arr


def _ackermann(A: np.ndarray, B: np.ndarray, poles: np.ndarray) -> np.ndarray:
    n = A.shape[0]
    w = float(np.max(np.abs(poles)))
    As, Bs = A / w, B / w
    ctrb = np.hstack([np.linalg.matrix_power(As, i) @ Bs for i in range(n)])
    coeffs = np.real(np.poly(poles / w))
    phi = sum(c * np.linalg.matrix_power(As, n - i) for i, c in enumerate(coeffs))
    en = np.zeros((1, n))
    en[0, -1] = 1.0
    return -(en @ np.linalg.solve(ctrb, phi))


def _eigenvector_place(A: np.ndarray, B: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """N with eig(A + B N) = poles for one input (distinct poles; module docstring)."""
    n = A.shape[0]
    if n == 1:
        return np.array([[(poles[0].real - A[0, 0]) / B[0, 0]]])
    u, z = np.linalg.qr(B, mode="complete")
    u0, u1, z0 = u[:, :1], u[:, 1:], z[0, 0]
    # conjugate pairs adjacent, the one with positive imaginary part first
    order = sorted(poles, key=lambda p: (p.real, abs(p.imag), -p.imag))
    X = np.empty((n, n), dtype=complex)
    j = 0
    while j < n:
        p = order[j]
        S = (u1.T @ (A - p * np.eye(n))).T  # (n, n - 1): U1' (A - p I) x = S' x = 0
        Q, _ = np.linalg.qr(S, mode="complete")
        x = np.conj(Q[:, -1])  # Q[:, -1]^H S = 0, so S' conj(Q[:, -1]) = 0
        X[:, j] = x / np.linalg.norm(x)
        if abs(p.imag) > 0:  # the partner's eigenvector is the conjugate
            order[j + 1] = np.conj(p)
            X[:, j + 1] = np.conj(X[:, j])
            j += 1
        j += 1
    try:
        closed = np.linalg.solve(X.T, np.diag(order) @ X.T).T  # X diag(p) X^-1
    except np.linalg.LinAlgError:
        raise InfeasibleError(
            "pole placement failed (singular eigenvector matrix); choose other poles"
        ) from None
    return np.real(u0.T @ (closed - A) / z0).reshape(1, n)


def _placement_error(A: np.ndarray, B: np.ndarray, N: np.ndarray, poles: np.ndarray) -> float:
    """Largest relative distance between requested and achieved poles (matched greedily)."""
    if not np.all(np.isfinite(N)):
        return np.inf
    got = list(np.linalg.eigvals(A + B @ N))
    worst = 0.0
    for p in sorted(poles, key=abs, reverse=True):
        i = int(np.argmin([abs(g - p) for g in got]))
        worst = max(worst, abs(got.pop(i) - p) / max(abs(p), 1e-300))
    return worst


def place(
    A: np.ndarray,
    B: np.ndarray,
    poles: object,
    *,
    method: Literal["eigenvectors", "scipy", "ackermann", "python-control"] = "eigenvectors",
) -> np.ndarray:
    """N (1, n) with eig(A + B N) = poles (u = N x), the achieved poles checked.

    Parameters
    ----------
    A : (n, n) array, B : (n, 1) array
    poles : n complex numbers with negative real parts, conjugate pairs together [rad/s]
    method : "eigenvectors" (default: the single-input eigenvector method of the module
        docstring, scipy's placement when that misses the poles and scipy's does not;
        Ackermann for repeated poles), "scipy" (``scipy.signal.place_poles``, the
        same for distinct poles), "ackermann", or "python-control" (``control.place``)

    Raises
    ------
    InputError
        Bad poles or method.
    StructureError
        (A, B) not controllable.
    InfeasibleError
        The achieved poles miss the requested ones (ill-conditioned placement).
    """
    A = as_matrix("A", A, (None, None))
    n = A.shape[0]
    B = as_matrix("B", B, (n, 1))
    arr = _check_poles(poles, n)
    if not is_controllable(A, B):
        raise StructureError("(A, B) is not controllable: the poles cannot be placed")
    scale = float(np.max(np.abs(arr)))  # repeated up to 12 digits relative to the fastest pole
    repeated = len({complex(round(p.real / scale, 12), round(p.imag / scale, 12)) for p in arr}) < n
    if method == "python-control":
        import control

        N = -np.atleast_2d(np.asarray(control.place(A, B, arr), dtype=float))
    elif method == "ackermann" or (method in ("scipy", "eigenvectors") and repeated):
        with np.errstate(all="ignore"):
            try:
                N = _ackermann(A, B, arr)
            except np.linalg.LinAlgError as exc:
                raise InfeasibleError(f"pole placement failed ({exc}); choose other poles") from None
    elif method == "eigenvectors":
        with np.errstate(all="ignore"):
            N = _eigenvector_place(A, B, arr)
    elif method == "scipy":
        from scipy.signal import place_poles

        try:
            with np.errstate(all="ignore"):
                N = -np.atleast_2d(place_poles(A, B, arr).gain_matrix)
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise InfeasibleError(f"pole placement failed ({exc}); choose other poles") from None
    else:
        raise InputError(
            f"method must be 'eigenvectors', 'scipy', 'ackermann' or 'python-control', received {method!r}"
        )
    err = _placement_error(A, B, N, arr)
    if not err <= PLACEMENT_RTOL and method == "eigenvectors" and not repeated:
        # ill-conditioned for the eigenvector formula: scipy's robust (Tits-Yang) placement may
        # still meet the poles; it is taken only when its achieved poles pass the same check
        from scipy.signal import place_poles

        try:
            with np.errstate(all="ignore"):
                N2 = -np.atleast_2d(place_poles(A, B, arr).gain_matrix)
        except (ValueError, np.linalg.LinAlgError):
            N2 = None
        err2 = math.inf if N2 is None else _placement_error(A, B, N2, arr)
        if err2 < err:
            N, err = N2, err2
    if not err <= PLACEMENT_RTOL:
        raise InfeasibleError(
            f"pole placement is inaccurate: the achieved poles of A + B N miss the requested ones by "
            f"{100 * err:.3g} % (relative); poles this far from the plant's own are ill-conditioned to "
            "place: choose slower poles (`poles`) or give N directly"
        )
    return N


def lqr(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: float) -> np.ndarray:
    """N (1, n) of the LQR minimising the integral of x'Qx + R u^2 (u = N x)."""
    from scipy.linalg import solve_continuous_are

    A = as_matrix("A", A, (None, None))
    n = A.shape[0]
    B = as_matrix("B", B, (n, 1))
    Q = as_matrix("Q", Q, (n, n))
    R = as_positive("R", R)
    X = solve_continuous_are(A, B, Q, np.array([[R]]))
    return -(B.T @ X) / R


def default_feedback(A: np.ndarray, B: np.ndarray, bandwidth: float) -> tuple[np.ndarray, str]:
    """(N, method): poles at ``-bandwidth (1, 1.2, ...)`` by :func:`place`, else the LQR gain with
    Q = I in balanced units and R chosen for the bandwidth; the result is checked Hurwitz."""
    n = A.shape[0]
    try:
        N = place(A, B, default_poles(n, bandwidth))
    except (InfeasibleError, InputError):
        # an ill-conditioned placement, or poles too slow or fast to place in double precision:
        # the LQR gain below is always stabilising
        N = None
    if N is not None and hurwitz(A + B @ N).is_hurwitz:
        return N, "place"
    for q, r in ((bandwidth**2, 1.0 / bandwidth**2), (1.0, 1.0)):
        try:
            with np.errstate(all="ignore"):
                N = lqr(A, B, np.eye(n) * q, r)
        except (np.linalg.LinAlgError, ValueError, OverflowError):
            continue  # a weighting beyond double precision (bandwidth near 1e-150): the next one
        if np.all(np.isfinite(N)) and hurwitz(A + B @ N).is_hurwitz:
            return N, "lqr"
    raise InfeasibleError(
        "neither pole placement nor LQR gave a Hurwitz A + B N for this plant; give N or `poles`"
    )
