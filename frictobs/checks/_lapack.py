"""The LAPACK routines behind two of scipy.linalg's functions, called directly for small real
matrices in hot loops (the checks run them hundreds of times a synthesis, and scipy.linalg's
Python wrappers cost some twenty times the work at n <= 10). Same routines, same arguments
and workspaces, same results and errors as :func:`scipy.linalg.matrix_balance` (no
permutation) and :func:`scipy.linalg.eigvals` of a pencil; other dtypes go to scipy.linalg.
"""

from __future__ import annotations

import numpy as np

__all__ = ["balance_scaling", "eig_left_right", "pencil_eigvals"]


def _finite_float(*arrays: np.ndarray) -> bool:
    """True when every array is float64 (else scipy.linalg is called); ValueError, as scipy.linalg
    raises it, when one holds an inf or a NaN."""
    if not all(isinstance(a, np.ndarray) and a.dtype == np.float64 and a.ndim == 2 for a in arrays):
        return False
    for a in arrays:
        if not np.isfinite(a).all():
            raise ValueError("array must not contain infs or NaNs")
    return True


def balance_scaling(A: np.ndarray) -> np.ndarray:
    """The scaling of ``scipy.linalg.matrix_balance(A, permute=False, separate=True)`` (LAPACK
    dgebal with job 'S')."""
    if not _finite_float(A):
        from scipy.linalg import matrix_balance

        _, (scale, _) = matrix_balance(A, permute=False, separate=True)
        return np.asarray(scale, dtype=float)
    from scipy.linalg.lapack import get_lapack_funcs

    (gebal,) = get_lapack_funcs(("gebal",), (A,))
    _, lo, hi, ps, info = gebal(A, scale=1, permute=0)
    if info < 0:
        raise ValueError(f"illegal value in argument {-info} of internal gebal (matrix_balance)")
    scaling = np.ones_like(ps, dtype=float)
    scaling[lo : hi + 1] = ps[lo : hi + 1]
    return scaling


def pencil_eigvals(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The generalized eigenvalues of ``scipy.linalg.eigvals(a, b)`` (LAPACK dggev, no vectors,
    the optimal workspace; inf where beta = 0 and alpha != 0, NaN where both vanish)."""
    if not _finite_float(a, b):
        from scipy.linalg import eigvals

        return eigvals(a, b)
    from scipy.linalg import LinAlgError
    from scipy.linalg.lapack import get_lapack_funcs

    (ggev,) = get_lapack_funcs(("ggev",), (a, b))
    query = ggev(a, b, lwork=-1)
    lwork = query[-2][0].real.astype(np.int_)
    alphar, alphai, beta, _, _, _, info = ggev(a, b, 0, 0, lwork, 0, 0)
    if info < 0:
        raise ValueError(f"illegal value in {-info}-th argument of internal generalized eig algorithm (ggev)")
    if info > 0:
        raise LinAlgError(f"generalized eig algorithm (ggev) did not converge (LAPACK info={info})")
    alpha = alphar + 1j * alphai
    w = np.empty_like(alpha)
    alpha_zero, beta_zero = alpha == 0, beta == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        w[~beta_zero] = alpha[~beta_zero] / beta[~beta_zero]
    w[~alpha_zero & beta_zero] = np.inf
    w[alpha_zero & beta_zero] = np.nan if np.all(alpha.imag == 0) else complex(np.nan, np.nan)
    return w


def eig_left_right(A: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(w, vl, vr) of ``scipy.linalg.eig(A, left=True, right=True)`` (LAPACK dgeev with its
    computed workspace; complex eigenvectors assembled as scipy.linalg does)."""
    if not _finite_float(A) or A.shape[0] == 0:
        from scipy.linalg import eig

        return eig(A, left=True, right=True)
    from scipy.linalg import LinAlgError
    from scipy.linalg.lapack import _compute_lwork, get_lapack_funcs

    geev, geev_lwork = get_lapack_funcs(("geev", "geev_lwork"), (A,))
    lwork = _compute_lwork(geev_lwork, A.shape[0], compute_vl=1, compute_vr=1)
    wr, wi, vl, vr, info = geev(A, lwork=lwork, compute_vl=1, compute_vr=1, overwrite_a=0)
    if info < 0:
        raise ValueError(f"illegal value in argument {-info} of internal eig algorithm (geev)")
    if info > 0:
        raise LinAlgError(
            f"eig algorithm (geev) did not converge (only eigenvalues with order >= {info} have converged)"
        )
    w = wr + 1j * wi
    if not np.all(w.imag == 0.0):
        vl, vr = _complex_vectors(w, vl), _complex_vectors(w, vr)
    return w, vl, vr


def _complex_vectors(w: np.ndarray, vin: np.ndarray) -> np.ndarray:
    """Complex eigenvectors from LAPACK's real pairs (scipy.linalg's ``_make_complex_eigvecs``)."""
    v = np.array(vin, dtype=w.dtype)
    m = w.imag > 0
    m[:-1] |= w.imag[1:] < 0  # LAPACK's conjugate pairs (scipy ticket #709)
    for i in np.flatnonzero(m):
        v.imag[:, i] = vin[:, i + 1]
        np.conj(v[:, i], v[:, i + 1])
    return v
