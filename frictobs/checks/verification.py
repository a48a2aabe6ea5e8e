"""Verification of given gains: Theorem 1 (and Theorem 2 when N is given), decided exactly.

The decision uses no solver: (M, B, H) minimal by pole-zero cancellation (the same answer in
any units, :mod:`frictobs.checks.linsys`) and T(s) = H (sI - M)^-1 B SPR by the frequency-domain test
of :mod:`frictobs.checks.spr`. On top of the decision the result reports

* the largest decay rate these gains certify, ``beta_sup`` (SPR of T(s - beta), exact);
* a KYP certificate P at ``certificate_fraction * beta_sup`` (a small SDP,
  :mod:`frictobs.synthesis.kyp`), re-checked with numpy like every certificate;
* ``lambda_robust``: the most negative sector constant for which Theorem 1 still holds with
  these gains, i.e. the gains stay certified for any friction whose slope never drops below
  it (eq. 5 with a smaller lambda is a weaker assumption);
* ``passivity_index``: the output-feedback passivity (OFP) index rho of the error system
  without the loop transformation, T_0(s) = H (sI - (A - L C))^-1 B from the friction increment
  to s (what python-control's ``get_output_fb_index`` computes by an LMI): the largest gain that
  positive feedback around T_0 can have with the loop still passive. M = A - L C - lambda B H
  is T_0 under positive feedback -lambda, so Theorem 1 holds exactly for lambda > -rho: rho =
  -lambda_robust where Theorem 1 holds, and it is reported where it fails too (then lambda <=
  -rho, and -rho is the smallest sector constant the gains would tolerate).

Every numerical failure on the way is caught and reported as "not decided", never raised.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs._validate import as_finite
from frictobs.checks.certificate import Certificate, CertificateReport, Check, check_certificate
from frictobs.checks.linsys import Minimality, siso_minimality
from frictobs.checks.recheck import hurwitz_check
from frictobs.checks.spr import SPRReport, max_spr_decay_rate, spr_report
from frictobs.errors import InputError
from frictobs.model.plant import Plant
from frictobs.model.problem import Gains, Problem, ProblemAndGains, as_problem

__all__ = ["Verification", "lambda_robust", "passivity_index", "theorem1_holds", "verify"]


def _theorem1(problem: Problem, gains: Gains) -> tuple[Minimality, SPRReport]:
    M, H = problem.error_matrices(gains)
    B = problem.plant.B
    return siso_minimality(M, B, H), spr_report(M, B, H)


def theorem1_holds(problem: Problem, gains: Gains) -> bool:
    """Exact decision of Theorem 1 for the gains (minimality and frequency-domain SPR)."""
    minimal, spr = _theorem1(problem, gains)
    return minimal.minimal and spr.is_spr


@dataclass(frozen=True, eq=False)
class Verification(ProblemAndGains):
    """Outcome of :func:`verify`.

    Attributes
    ----------
    problem : Problem
        Plant and the sector constant lambda checked against [N m s/rad].
    gains : Gains
        L, k and N (None when not given).
    minimality : Minimality
        (M, B) controllable, (H, M) observable (pole-zero test).
    spr : SPRReport
        The frequency-domain test of T(s).
    theorem2_check : Check or None
        A + B N Hurwitz; None when N was not given.
    beta_sup : float
        Supremum of the decay rates the gains certify [1/s] (0 when Theorem 1 fails).
    certificate : Certificate or None
        P at ``certificate_fraction * beta_sup``, re-checked (``certificate_report``).
    lambda_robust : float or None
        Most negative lambda for which Theorem 1 still holds with these gains [N m s/rad].
    passivity_index : float or None
        Output-feedback passivity index of T_0 (module docstring) [N m s/rad]; ``math.inf``
        when Theorem 1 holds for every lambda down to -1e8 |lambda|; None when no lambda makes
        Theorem 1 hold (T_0 is not output-feedback passive for any gain: (M, B, H) not minimal,
        or H B <= 0, or zeros in the right half-plane).
    """

    problem: Problem
    gains: Gains
    minimality: Minimality
    spr: SPRReport
    theorem2_check: Check | None
    beta_sup: float
    certificate: Certificate | None
    certificate_report: CertificateReport | None
    lambda_robust: float | None
    passivity_index: float | None = None

    @property
    def controllable(self) -> bool:
        return self.minimality.controllable

    @property
    def observable(self) -> bool:
        return self.minimality.observable

    @property
    def theorem1(self) -> bool:
        return self.minimality.minimal and self.spr.is_spr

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
        m = self.minimality
        if not m.minimal:
            where = "" if m.cancellation is None else f" (a zero cancels the pole at {m.cancellation:.4g})"
            if not m.controllable:
                out.append("(M, B) is not controllable" + where)
            if not m.observable:
                out.append("(H, M) is not observable" + where)
        if not self.spr.is_spr:
            out.append("T(s) is not SPR: " + self.spr.reason)
        if self.theorem2 is False:
            out.append(f"A + B N is not Hurwitz (max Re eig = {self.theorem2_check.value:.4g})")
        return out

    def to_dict(self) -> dict[str, Any]:
        M, H = self.problem.error_matrices(self.gains)
        p = self.plant
        return {
            "plant": p.to_dict(),
            "A": p.A.tolist(),
            "B": p.B.tolist(),
            "C": p.C.tolist(),
            "E": p.E.tolist(),
            "lambda": self.lam,
            **self.gains.to_dict(),
            "H": H.tolist(),
            "M": M.tolist(),
            "theorem1": self.theorem1,
            "theorem2": self.theorem2,
            "passed": self.passed,
            "reasons": self.reasons,
            "controllable_M_B": self.controllable,
            "observable_H_M": self.observable,
            "pole_zero_gap": self.minimality.gap,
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
            "passivity_index": self.passivity_index,
        }


def lambda_robust(problem: Problem, gains: Gains) -> float:
    """Most negative lambda' <= lambda with Theorem 1 at lambda' (bisection, exact decisions).

    Returns -inf when Theorem 1 holds down to -1e8 |lambda|.
    """

    def holds(lam: float) -> bool:
        return theorem1_holds(Problem(problem.plant, lam, problem.limits), gains)

    lam = problem.lam
    scale = max(abs(lam), 1.0)
    ok, step, bad = lam, scale, None
    for _ in range(60):
        trial = ok - step
        if holds(trial):
            ok = trial
            step *= 2.0
            if step > 1e8 * scale:
                return -math.inf
        else:
            bad = trial
            break
    while bad is not None and (ok - bad) > 1e-9 * scale:
        mid = 0.5 * (ok + bad)
        if holds(mid):
            ok = mid
        else:
            bad = mid
    return ok


def passivity_index(problem: Problem, gains: Gains) -> float | None:
    """The output-feedback passivity index rho of T_0(s) = H (sI - (A - L C))^-1 B (module
    docstring): -(the boundary of the lambdas for which Theorem 1 holds), by bisection on the
    exact decision of Theorem 1 to 1e-9 max(|lambda|, 1).

    Returns ``math.inf`` when Theorem 1 holds down to -1e8 max(|lambda|, 1), None when it holds
    for no lambda up to +1e8 max(|lambda|, 1)."""

    def holds(lam: float) -> bool:
        return theorem1_holds(Problem(problem.plant, lam, problem.limits), gains)

    lam = problem.lam
    scale = max(abs(lam), 1.0)
    if holds(lam):
        robust = lambda_robust(problem, gains)
        return math.inf if math.isinf(robust) else -robust
    if not siso_minimality(*_error_system(problem, gains)).minimal:
        return None  # minimality does not depend on lambda (output injection, feedback)
    bad, step, ok = lam, scale, None
    while step <= 1e8 * scale:  # upwards: a larger lambda is stronger negative feedback
        trial = bad + step
        if holds(trial):
            ok = trial
            break
        bad = trial
        step *= 2.0
    if ok is None:
        return None
    while (ok - bad) > 1e-9 * scale:
        mid = 0.5 * (ok + bad)
        if holds(mid):
            ok = mid
        else:
            bad = mid
    return -ok


def _error_system(problem: Problem, gains: Gains) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    M, H = problem.error_matrices(gains)
    return M, problem.plant.B, H


def verify(
    problem: Problem | Plant,
    gains: Gains | None = None,
    *,
    k: Any = None,
    L: Any = None,
    N: Any = None,
    lam: float | None = None,
    certificate_fraction: float = 0.9,
    certificate: bool = True,
) -> Verification:
    """Decide Theorem 1 (and Theorem 2 when N is given) for given gains.

    The values are a :class:`~frictobs.model.problem.Problem` and
    :class:`~frictobs.model.problem.Gains`: ``verify(problem, gains)``; the convenience is a
    plant with ``lam`` and the loose gains ``k``, ``L``, ``N``, from which the two are built once
    (``verify(plant, k=[98], L=[100, 80])``). The problem's limits play no part.

    Parameters
    ----------
    problem : Problem or Plant
    gains : Gains, optional
        L, k and N; or give ``k``, ``L`` (and ``N``) instead.
    k : (m,) array_like
        Weighting of eq. (10).
    L : (n, m) array_like
        Observer gain of eq. (12); a flat list of n*m numbers is read row by row.
    N : (1, n) array_like, optional
        State-feedback gain (Theorem 2).
    lam : float, optional
        With a plant only: sector constant; default the plant's friction model's.
    certificate_fraction : float
        The KYP certificate is computed at this fraction of ``beta_sup``.
    certificate : bool
        Compute the KYP certificate P (needs cvxpy; the decision does not).
    """
    problem = as_problem(problem, lam=lam)
    plant = problem.plant
    if gains is not None:
        if k is not None or L is not None or N is not None:
            raise InputError("give either gains or k, L and N, not both")
        gains = problem.check(gains)
    elif k is None or L is None:
        raise InputError("give gains, or k and L (and N for Theorem 2)")
    else:
        gains = Gains.for_plant(plant, L=L, k=k, N=N)
    fraction = as_finite("certificate_fraction", certificate_fraction)
    if not 0 < fraction < 1:
        raise InputError(f"certificate_fraction must be in (0, 1), received {certificate_fraction!r}")
    minimal, spr = _theorem1(problem, gains)
    thm1 = minimal.minimal and spr.is_spr
    M, H = problem.error_matrices(gains)
    beta_sup = max_spr_decay_rate(M, plant.B, H) if thm1 else 0.0
    cert = report = None
    if thm1 and certificate and beta_sup > 0:
        from frictobs.synthesis.kyp import fixed_gain_certificate

        beta = fraction * beta_sup
        cert = fixed_gain_certificate(problem, gains, beta, rel_margin=0.5 * (1 - fraction))
        if cert is not None:
            report = check_certificate(problem, gains, cert)
    robust = lambda_robust(problem, gains) if thm1 else None
    return Verification(
        problem=problem,
        gains=gains,
        minimality=minimal,
        spr=spr,
        theorem2_check=None if gains.N is None else hurwitz_check(plant.A, plant.B, gains.N),
        beta_sup=beta_sup,
        certificate=cert,
        certificate_report=report,
        lambda_robust=robust,
        passivity_index=(-robust if robust is not None and not math.isinf(robust) else math.inf)
        if thm1
        else passivity_index(problem, gains),
    )
