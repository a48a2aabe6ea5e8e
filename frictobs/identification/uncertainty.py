"""Uncertainty of a branch fit of eq. (31): covariance, standard errors, lambda by the delta method.

Standard errors come from the Jacobian J of the residuals at the solution,
``cov = sigma2 (J'J)^-1``, mapped to ``(Fs, Fc, vs, Fv, delta)`` by the linear map
``Fs = Fc + dF``. For the linear loss ``sigma2 = RSS / (n - p)``. For the robust losses
(``soft_l1``, ``huber``) the M-estimator covariance of Huber (1981, section 7.6) is used,

    cov = K**2 [sum psi(r)**2 / (n - p)] / [mean psi'(r)]**2 (J'J)^-1,
    K = 1 + (p / n) var(psi') / mean(psi')**2,

with psi the derivative of the loss in torque units; it reduces to the linear formula for
the linear loss. Confidence intervals are ``estimate +/- t(n - p) se``. A direction of
parameter space that the data do not determine (a singular value of J below rounding) gets
infinite variance. The sector constant lambda (eq. 5) of a branch is the closed form of
eq. (6)/(7) plus the viscous term; its variance follows by the delta method,
``var = g' cov g`` with the analytic gradient g (:func:`~.model.lambda_gradient`).

References
----------
P. J. Huber, *Robust Statistics*, Wiley, 1981, section 7.6 (covariance of M-estimators).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from frictobs.identification.model import INTERNAL, PARAMETERS, TO_REPORTED

__all__ = [
    "HUBER_C",
    "MAD_TO_SIGMA",
    "BranchUncertainty",
    "branch_uncertainty",
    "loss_derivatives",
    "quad",
    "residual_variance",
    "robust_sigma",
]

#: Huber's tuning constant (95 % efficiency at the normal); f_scale = this times sigma.
HUBER_C = 1.345
#: 1.4826 MAD estimates the standard deviation of normal noise.
MAD_TO_SIGMA = 1.4826


def loss_derivatives(loss: str, r: np.ndarray, c: float) -> tuple[np.ndarray, np.ndarray]:
    """psi(r) and psi'(r) of the loss 0.5 c**2 rho((r/c)**2) used by least_squares."""
    if loss == "linear":
        return r.copy(), np.ones_like(r)
    z = (r / c) ** 2
    if loss == "soft_l1":
        d1 = 1.0 / np.sqrt(1.0 + z)
        d2 = -0.5 * (1.0 + z) ** -1.5
    else:  # huber
        inside = z <= 1.0
        zs = np.where(inside, 1.0, z)
        d1 = np.where(inside, 1.0, zs**-0.5)
        d2 = np.where(inside, 0.0, -0.5 * zs**-1.5)
    return r * d1, d1 + 2.0 * z * d2


def robust_sigma(r: np.ndarray, floor: float) -> float:
    """1.4826 MAD of ``r`` (a noise standard deviation that ignores outliers), at least ``floor``."""
    return max(MAD_TO_SIGMA * float(np.median(np.abs(r - np.median(r)))), floor)


def residual_variance(loss: str, r: np.ndarray, scale: float | None, p: int) -> float:
    """sigma2 of the covariance: RSS/dof (linear) or Huber's M-estimator scale (robust)."""
    n = r.size
    dof = n - p
    if loss == "linear":
        return float(r @ r) / dof
    psi, dpsi = loss_derivatives(loss, r, 1.0 if scale is None else scale)
    mean_dpsi = float(dpsi.mean())
    if mean_dpsi <= 0:
        return math.inf
    K = 1.0 + (p / n) * float(dpsi.var()) / mean_dpsi**2
    return K**2 * float(psi @ psi) / dof / mean_dpsi**2


def quad(g: np.ndarray, cov: np.ndarray) -> float:
    """g' cov g, with 0 * inf treated as 0 (a zero gradient entry ignores that parameter).

    An infinite variance reached by a nonzero gradient entry gives inf.
    """
    idx = np.flatnonzero(g)
    if idx.size == 0:
        return 0.0
    sub = cov[np.ix_(idx, idx)]
    if not np.all(np.isfinite(sub)):
        return math.inf
    return float(g[idx] @ sub @ g[idx])


@dataclass(frozen=True, eq=False)
class BranchUncertainty:
    """Covariance of one branch fit and what follows from it.

    Attributes
    ----------
    sigma2 : float
        Residual variance of the covariance formula [N^2 m^2].
    internal : ndarray
        (5, 5) covariance of ``(Fc, dF, vs, Fv, delta)`` (zero rows for parameters that were
        not estimated, inf for directions the data do not determine), read-only.
    reported : ndarray
        (5, 5) covariance of ``(Fs, Fc, vs, Fv, delta)`` (:data:`~.model.PARAMETERS`) with
        the same conventions, read-only.
    stderr : dict
        Standard error per reported parameter (NaN: not estimated, inf: not determined).
    ci : dict
        ``estimate +/- t(dof) se`` per reported parameter (NaN where se is not finite).
    lambda_gradient : ndarray
        Gradient of the branch's lambda in the internal parameters, zero where not estimated.
    lambda_se : float
        Delta-method standard error of the branch's lambda [N m s/rad].
    undetermined : tuple of str
        Internal parameters that load on a null direction of J.
    """

    sigma2: float
    internal: np.ndarray
    reported: np.ndarray
    stderr: dict[str, float]
    ci: dict[str, tuple[float, float]]
    lambda_gradient: np.ndarray
    lambda_se: float
    undetermined: tuple[str, ...]


def _internal_covariance(J: np.ndarray, sigma2: float) -> tuple[np.ndarray, np.ndarray]:
    """sigma2 (J'J)^+ by SVD, with inf on parameters that load on a null direction of J."""
    _, sv, Vt = np.linalg.svd(J, full_matrices=False)
    tol = sv.max() * max(J.shape) * np.finfo(float).eps * 1e3 if sv.size else 0.0
    good = sv > tol
    sub = (Vt[good].T / sv[good] ** 2) @ Vt[good] * sigma2
    null = np.zeros(J.shape[1], dtype=bool)
    if not good.all():
        null = np.abs(Vt[~good]).max(axis=0) > 1e-8
        sub[null, :] = np.inf
        sub[:, null] = np.inf
    return sub, null


def branch_uncertainty(
    J: np.ndarray,
    residuals: np.ndarray,
    estimable: np.ndarray,
    values: dict[str, float],
    *,
    loss: str,
    scale: float | None,
    t_quantile: float,
    gradient: np.ndarray,
) -> BranchUncertainty:
    """Covariance, standard errors, intervals and lambda's se of one branch fit.

    Parameters
    ----------
    J : ndarray
        (n, 5) Jacobian of the model in ``(Fc, dF, vs, Fv, delta)`` at the solution.
    residuals : ndarray
        Fitted minus measured magnitudes [N m].
    estimable : ndarray of bool
        Internal parameters that were estimated (free and not on a bound).
    values : dict
        Reported estimates ``Fs, Fc, vs, Fv, delta``.
    loss, scale : str, float or None
        Loss of the fit and its inlier scale ``f_scale`` [N m].
    t_quantile : float
        Quantile of Student's t with n - p degrees of freedom for the intervals.
    gradient : ndarray
        Gradient of the branch's lambda in the internal parameters.
    """
    p_est = int(estimable.sum())
    sigma2 = residual_variance(loss, residuals, scale, p_est)
    cov_int = np.zeros((5, 5))
    sub, null = _internal_covariance(J[:, estimable], sigma2)
    cov_int[np.ix_(estimable, estimable)] = sub
    undetermined = tuple(str(p) for p, b in zip(np.array(INTERNAL)[estimable], null, strict=True) if b)
    finite_cov = np.where(np.isfinite(cov_int), cov_int, 0.0)
    cov_rep = TO_REPORTED @ finite_cov @ TO_REPORTED.T
    # A reported parameter has a standard error when it depends on an estimable internal one;
    # it is infinite when it depends on an undetermined one (infinite variance). The others
    # are orthogonal to the null directions (to 1e-8), so their variance is well defined.
    reported_ok = (np.abs(TO_REPORTED) @ estimable.astype(float)) > 0
    var_inf = (np.abs(TO_REPORTED) @ np.isinf(np.diag(cov_int)).astype(float)) > 0
    stderr: dict[str, float] = {}
    ci: dict[str, tuple[float, float]] = {}
    for i, p in enumerate(PARAMETERS):
        if not reported_ok[i]:
            se = math.nan
        elif var_inf[i]:
            se = math.inf
        else:
            se = math.sqrt(max(float(cov_rep[i, i]), 0.0))
        stderr[p] = se
        v = values[p]
        ci[p] = (v - t_quantile * se, v + t_quantile * se) if math.isfinite(se) else (math.nan, math.nan)
    cov_rep[~reported_ok, :] = 0.0
    cov_rep[:, ~reported_ok] = 0.0
    cov_rep[var_inf, :] = math.inf
    cov_rep[:, var_inf] = math.inf
    g = gradient * estimable
    for a in (cov_rep, cov_int, g):
        a.setflags(write=False)
    return BranchUncertainty(
        sigma2=sigma2,
        internal=cov_int,
        reported=cov_rep,
        stderr=stderr,
        ci=ci,
        lambda_gradient=g,
        lambda_se=math.sqrt(max(quad(g, cov_int), 0.0)),
        undetermined=undetermined,
    )
