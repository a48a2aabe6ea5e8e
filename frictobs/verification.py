"""Verification of given gains: Theorem 1 (and Theorem 2 when N is given), decided exactly.

The decision uses no solver: (M, B) controllable and (H, M) observable by the PBH test, and
T(s) = H (sI - M)^-1 B SPR by the frequency-domain test of :mod:`frictobs.spr`. On top of
the decision the result reports

* the largest decay rate these gains certify, ``beta_sup`` (SPR of T(s - beta), bisection);
* a KYP certificate P at ``certificate_fraction * beta_sup`` (a small SDP), re-checked
  with numpy like every certificate;
* ``lambda_robust``: the most negative sector constant for which Theorem 1 still holds with
  these gains, i.e. the gains stay certified for any friction whose slope never drops
  below it (eq. 5 with a smaller lambda is a weaker assumption).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from ._validate import as_matrix, as_vector
from .certificate import (
    Certificate,
    CertificateReport,
    Check,
    check_certificate,
    observer_matrices,
    repair_equality,
)
from .design import gains_dict, hurwitz_check
from .errors import InputError
from .plant import Plant, is_controllable, is_observable
from .spr import SPRReport, max_spr_decay_rate, spr_report

__all__ = ["Verification", "kyp_certificate", "theorem1_holds", "verify"]


def theorem1_holds(plant: Plant, lam: float, L: np.ndarray, k: np.ndarray) -> bool:
    """Exact decision of Theorem 1 for the gains (minimality and frequency-domain SPR)."""
    M, H = observer_matrices(plant.A, plant.B, plant.C, plant.E, lam, L, k)
    return is_controllable(M, plant.B) and is_observable(H, M) and spr_report(M, plant.B, H).is_spr


def kyp_certificate(
    M: np.ndarray, B: np.ndarray, H: np.ndarray, beta: float, *, solve_beta: float | None = None
) -> np.ndarray | None:
    """P = P' > 0 with P(M + beta I) + (.)'P < 0 and B'P = H, best conditioned; None if none.

    A small cvxpy/Clarabel problem in P alone (t > 0 free scale, P >= I), then rescaled so
    that B'P = H and repaired to machine precision. The LMI is solved at ``solve_beta``
    (default ``beta``) >= beta, so that the reported beta holds with the margin
    2 (solve_beta - beta) P, which scales with P.
    """
    beta = beta if solve_beta is None else solve_beta
    import warnings

    import cvxpy as cp

    n = M.shape[0]
    w0 = max(float(np.max(np.abs(np.linalg.eigvals(M)))), 1e-9)
    Ms = (M + beta * np.eye(n)) / w0
    bn = float(np.linalg.norm(B))
    hn = float(np.linalg.norm(H))
    P = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    g = cp.Variable()
    cons = [
        P >> np.eye(n),
        P << g * np.eye(n),
        t * (H / hn) == (B / bn).T @ P,
        P @ Ms + Ms.T @ P << -1e-9 * np.eye(n),
    ]
    prob = cp.Problem(cp.Minimize(g), cons)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            prob.solve(solver=cp.CLARABEL)
    except BaseException as exc:
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        return None
    if prob.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or t.value is None or t.value <= 0:
        return None
    Pu = np.asarray(P.value) * hn / (bn * float(t.value))
    return repair_equality(Pu, B, H)


@dataclass(frozen=True, eq=False)
class Verification:
    """Outcome of :func:`verify`.

    Attributes
    ----------
    theorem1 : bool
        (M, B) controllable, (H, M) observable and T SPR (exact decision).
    theorem2 : bool or None
        A + B N Hurwitz; None when N was not given.
    controllable, observable : bool
    spr : SPRReport
        The frequency-domain test of T(s).
    beta_sup : float
        Supremum of the decay rates the gains certify [1/s] (0 when Theorem 1 fails).
    certificate : Certificate or None
        P at ``certificate_fraction * beta_sup``, re-checked (``certificate_report``).
    lambda_robust : float or None
        Most negative lambda for which Theorem 1 still holds with these gains [N m s/rad].
    """

    plant: Plant
    lam: float
    L: np.ndarray
    k: np.ndarray
    N: np.ndarray | None
    controllable: bool
    observable: bool
    spr: SPRReport
    theorem2_check: Check | None
    beta_sup: float
    certificate: Certificate | None
    certificate_report: CertificateReport | None
    lambda_robust: float | None

    @property
    def theorem1(self) -> bool:
        return self.controllable and self.observable and self.spr.is_spr

    @property
    def theorem2(self) -> bool | None:
        return None if self.theorem2_check is None else bool(self.theorem2_check.passed)

    @property
    def passed(self) -> bool:
        """Theorem 1 holds, and Theorem 2 too when N was given."""
        return self.theorem1 and self.theorem2 is not False

    @property
    def reasons(self) -> list[str]:
        out = []
        if not self.controllable:
            out.append("(M, B) is not controllable")
        if not self.observable:
            out.append("(H, M) is not observable")
        if not self.spr.is_spr:
            out.append("T(s) is not SPR: " + self.spr.reason)
        if self.theorem2 is False:
            out.append(f"A + B N is not Hurwitz (max Re eig = {self.theorem2_check.value:.4g})")
        return out

    def to_dict(self) -> dict[str, Any]:
        M, H = observer_matrices(
            self.plant.A, self.plant.B, self.plant.C, self.plant.E, self.lam, self.L, self.k
        )
        return {
            **gains_dict(self.plant, self.lam, self.L, self.k, self.N),
            "H": H.tolist(),
            "M": M.tolist(),
            "theorem1": self.theorem1,
            "theorem2": self.theorem2,
            "passed": self.passed,
            "reasons": self.reasons,
            "controllable_M_B": self.controllable,
            "observable_H_M": self.observable,
            "spr": self.spr.to_dict(),
            "beta_sup": self.beta_sup,
            "P": None if self.certificate is None else self.certificate.P.tolist(),
            "beta": None if self.certificate is None else self.certificate.beta,
            "alpha": None if self.certificate is None else self.certificate.alpha,
            "certificate_checks": None
            if self.certificate_report is None
            else self.certificate_report.to_dict(),
            "theorem2_check": None if self.theorem2_check is None else self.theorem2_check.to_dict(),
            "lambda_robust": self.lambda_robust,
        }


def _lambda_robust(plant: Plant, lam: float, L: np.ndarray, k: np.ndarray) -> float:
    """Most negative lambda' <= lam with Theorem 1 at lambda' (bisection, verified)."""
    scale = max(abs(lam), 1.0)
    lo_ok = lam
    step = scale
    bad = None
    for _ in range(60):
        trial = lo_ok - step
        if theorem1_holds(plant, trial, L, k):
            lo_ok = trial
            step *= 2.0
        else:
            bad = trial
            break
        if step > 1e8 * scale:
            return -np.inf
    while bad is not None and (lo_ok - bad) > 1e-6 * scale:
        mid = 0.5 * (lo_ok + bad)
        if theorem1_holds(plant, mid, L, k):
            lo_ok = mid
        else:
            bad = mid
    return lo_ok


def verify(
    plant: Plant,
    *,
    k: Any,
    L: Any,
    N: Any = None,
    lam: float | None = None,
    certificate_fraction: float = 0.9,
    certificate: bool = True,
) -> Verification:
    """Decide Theorem 1 (and Theorem 2 when ``N`` is given) for given gains.

    Parameters
    ----------
    plant : Plant
    k : (m,) array_like
        Weighting of eq. (10).
    L : (n, m) array_like
        Observer gain of eq. (12); a flat list of n*m numbers is read row by row.
    N : (1, n) array_like, optional
        State-feedback gain (Theorem 2).
    lam : float, optional
        Sector constant; default the plant's friction model's.
    certificate_fraction : float
        The KYP certificate is computed at this fraction of ``beta_sup``.
    certificate : bool
        Compute the KYP certificate P (needs cvxpy; the decision does not).
    """
    if not isinstance(plant, Plant):
        raise InputError(f"plant must be a frictobs.Plant, received {type(plant).__name__}")
    n, m = plant.n, plant.m
    lam = plant.resolve_lambda(lam)
    k = as_vector("k", k, m)
    L_arr = np.asarray(L, dtype=float) if not isinstance(L, np.ndarray) else L
    if np.size(L_arr) == n * m and np.ndim(L_arr) <= 1:
        L_arr = np.reshape(L_arr, (n, m))
    L = as_matrix("L", L_arr, (n, m))
    if N is not None:
        N = as_matrix("N", N, (1, n))
    if not 0 < certificate_fraction < 1:
        raise InputError(f"certificate_fraction must be in (0, 1), received {certificate_fraction}")
    M, H = observer_matrices(plant.A, plant.B, plant.C, plant.E, lam, L, k)
    ctrb = is_controllable(M, plant.B)
    obsv = is_observable(H, M)
    spr = spr_report(M, plant.B, H)
    thm1 = ctrb and obsv and spr.is_spr
    beta_sup = max_spr_decay_rate(M, plant.B, H) if thm1 else 0.0
    cert = report = None
    if thm1 and certificate:
        beta = certificate_fraction * beta_sup
        P = kyp_certificate(M, plant.B, H, beta, solve_beta=0.5 * (beta + beta_sup))
        if P is not None:
            cert = Certificate(P=P, beta=beta)
            report = check_certificate(plant.A, plant.B, plant.C, plant.E, lam, L, k, cert)
    lam_rob = _lambda_robust(plant, lam, L, k) if thm1 else None
    thm2 = None if N is None else hurwitz_check(plant.A, plant.B, N)
    return Verification(
        plant=plant,
        lam=lam,
        L=L,
        k=k,
        N=N,
        controllable=ctrb,
        observable=obsv,
        spr=spr,
        theorem2_check=thm2,
        beta_sup=beta_sup,
        certificate=cert,
        certificate_report=report,
        lambda_robust=lam_rob,
    )
