"""Certificates of Theorem 1 and their re-verification with plain numpy.

A :class:`Certificate` is the KYP matrix P of eq. (18) together with the decay rate beta and
the overshoot alpha of eq. (15). :func:`check_certificate` re-derives everything from the
problem (plant, lambda), the gains L, k and P alone, without any solver:

* P = P' > 0 (eigenvalues);
* B'P = H, H = E - k C (eq. 18b; the residual, after the exact minimum-norm repair below,
  relative to the size of the terms: both sides cancel when P or k is large);
* Q_beta = -(P M + M'P + 2 beta P) > 0 (eq. 18a with decay rate beta);
* (M, B) controllable and (H, M) observable (Theorem 1), by pole-zero cancellation, which is
  invariant under any change of coordinates and units (:mod:`frictobs.checks.linsys`);
* T(s - beta) SPR by the exact frequency-domain test of :mod:`frictobs.checks.spr`.

The eigenvalue tests run in coordinates equilibrated by a diagonal congruence with powers of
two (D P D with unit-order diagonal; exact in floating point), so that their margins do not
depend on the units of the states, and Q = -(PM + M'P + 2 beta P) is formed in extended
precision (longdouble): the strict inequalities must clear five times their worst-case
rounding bound, which for a high-gain design (large L, hence cancellation in M and Q) is then
some two thousand times smaller than in double precision.

``B'P = H`` can hold only to rounding; a solver meets it to its own tolerance, so gain
recovery applies :func:`repair_equality`, the minimum-norm symmetric correction that makes it
hold to machine precision, and the check demands a relative residual of 1e-10.

**Where floating point cannot decide**, the final judge is exact (:func:`exact_lyapunov_checks`,
:mod:`frictobs.checks.exact`): when lambda_min(P) or lambda_min(Q) does not clear ``SAFETY`` times
its rounding bound (nor fall below minus that), the certificate is decided in rational
arithmetic: the given P, its rational value, repaired so that B'P = H holds *exactly* (the
same minimum-norm correction, in rationals), M and Q formed exactly from the plant, lambda, L
and k, and P > 0, Q > 0 by LDL' (Sylvester). Likewise the SPR cross-check falls back to the
exact polynomial test when the frequency-domain test fails or its margin is below
``SPR_FLOAT_MARGIN``. Each check says whether it was decided exactly (``Check.exact``; the
name says "exact").
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from frictobs._validate import check_magnitude
from frictobs.checks.linsys import siso_minimality
from frictobs.checks.spr import spr_report
from frictobs.errors import InputError
from frictobs.model.problem import Gains, Problem

__all__ = [
    "SAFETY",
    "Certificate",
    "CertificateReport",
    "Check",
    "check_certificate",
    "exact_error_matrices",
    "exact_lyapunov_checks",
    "exact_repair",
    "lyapunov_checks",
    "repair_equality",
    "shown_against",
]


def repair_equality(P: np.ndarray, B: np.ndarray, H: np.ndarray) -> np.ndarray:
    """Minimum-norm symmetric correction of P so that B'P = H holds to rounding.

    With R = H - B'P, dP = (B R + R'B') / |B|^2 - B (R B) B' / |B|^4 gives B'dP = R.
    """
    P = 0.5 * (P + P.T)
    R = H - B.T @ P
    bb = (B.T @ B).item()
    dP = (B @ R + R.T @ B.T) / bb - B @ (R @ B) @ B.T / bb**2
    return P + dP


@dataclass(frozen=True)
class Check:
    """One named verification check: the measured value, what it must satisfy, the verdict."""

    name: str
    passed: bool
    value: float
    requirement: str
    exact: bool = False  # decided in exact rational arithmetic (not by a rounding bound)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "passed": bool(self.passed),
            "value": float(self.value),
            "requirement": self.requirement,
            "exact": bool(self.exact),
        }

    def shown_value(self) -> str:
        """The value with 4 significant digits, or with as many more (up to 17) as tell it apart
        from the requirement's bound: 99.999 against ``< 100`` is shown as 99.999, not as 100."""
        return shown_against(self.value, self.requirement)

    def describe(self) -> str:
        """``name = value (needs requirement)``, or ``name: no`` for a yes/no check."""
        if self.requirement == "true":
            return f"{self.name}: {'yes' if self.passed else 'no'}"
        return f"{self.name} = {self.shown_value()} (needs {self.requirement})"


_BOUND = re.compile(r"^\s*(?:<=|>=|<|>)\s*([-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?)")


def shown_against(value: float, requirement: str) -> str:
    """``value`` with 4 significant digits, more where 4 would print the bound of ``requirement``
    (a leading ``<``, ``<=``, ``>`` or ``>=`` and a number) for a value that is not the bound."""
    text = f"{value:.4g}"
    match = _BOUND.match(requirement)
    if match is None or not math.isfinite(value):
        return text
    bound = float(match.group(1))
    digits = 4
    while value != bound and digits < 17 and float(text) == float(f"{bound:.{digits}g}"):
        digits += 1
        text = f"{value:.{digits}g}"
    return text


@dataclass(frozen=True)
class CertificateReport:
    """All checks of one certificate; ``passed`` only if every check passed."""

    checks: tuple[Check, ...]

    @property
    def passed(self) -> bool:
        return all(c.passed for c in self.checks)

    @property
    def failures(self) -> list[str]:
        return [c.describe() for c in self.checks if not c.passed]

    def extended(self, *checks: Check) -> CertificateReport:
        return CertificateReport((*self.checks, *checks))

    def to_dict(self) -> dict[str, Any]:
        return {"passed": bool(self.passed), "checks": [c.to_dict() for c in self.checks]}


@dataclass(frozen=True, eq=False)
class Certificate:
    """KYP certificate of Theorem 1 with decay rate (eq. 15, 18).

    Attributes
    ----------
    P : (n, n) array
        Lyapunov matrix of V(e) = e'Pe (eq. 19), normalised by B'P = H (units of H/B).
    beta : float
        Certified decay rate [1/s]: |e(t)| <= alpha |e(0)| exp(-beta t).
    alpha : float
        Overshoot bound sqrt(lambda_max(P) / lambda_min(P)) [-] (in the plant's units).
    """

    P: np.ndarray
    beta: float

    def __post_init__(self) -> None:
        P = np.array(self.P, dtype=float)  # a private, read-only copy
        check_magnitude("P", P, action="check", remedy="synthesise the design again")  # NaN: the re-check's
        P.setflags(write=False)
        object.__setattr__(self, "P", P)
        object.__setattr__(self, "beta", float(self.beta))

    @property
    def alpha(self) -> float:
        P = 0.5 * (self.P + self.P.T)
        if not np.all(np.isfinite(P)):
            return math.inf
        ev = np.linalg.eigvalsh(P)
        return float(np.sqrt(ev[-1] / ev[0])) if ev[0] > 0 else math.inf

    def to_dict(self) -> dict[str, Any]:
        return {"P": self.P.tolist(), "beta": self.beta, "alpha": self.alpha}


def _equilibrator(P: np.ndarray) -> np.ndarray:
    """Powers of two d with d_i^2 P_ii ~ 1 (a diagonal congruence, exact in floating point)."""
    diag = np.abs(np.diag(P))
    diag = np.where(diag > 0, diag, 1.0)
    return np.exp2(np.round(-0.5 * np.log2(diag)))


#: A strict inequality must clear its worst-case rounding bound this many times over.
SAFETY = 5.0
_EPS = float(np.finfo(float).eps)
_EPS_LD = float(np.finfo(np.longdouble).eps)


def _decay_matrix(problem: Problem, gains: Gains, P: np.ndarray, beta: float, d: np.ndarray):
    """Q = -(PM + M'P + 2 beta P) in the equilibrated coordinates (D P D, D^-1 M D; powers of
    two, exact), formed in extended precision (longdouble), and a bound on its error.

    The bound covers forming M = A - L C - lambda B (E - k C) and the products with P in
    longdouble (entrywise, n + m + 4 roundings of eps_ld times the magnitudes of the terms),
    then rounding Q to double and its symmetric eigenvalues ((2 n + 1) eps |Q|).
    """
    p = problem.plant
    ld = np.longdouble
    Dl = d.astype(ld)
    A, B, C, E = (x.astype(ld) for x in (p.A, p.B, p.C, p.E))
    L, k, lam = gains.L.astype(ld), gains.k.astype(ld)[None, :], ld(problem.lam)
    H = E - k @ C
    M = A - L @ C - lam * B @ H
    M = M / Dl[:, None] * Dl[None, :]
    Pl = P.astype(ld) * Dl[:, None] * Dl[None, :]
    PM = Pl @ M
    Q = -(PM + PM.T + 2 * ld(beta) * Pl)
    absH = np.abs(p.E) + np.abs(gains.k)[None, :] @ np.abs(p.C)
    absM = np.abs(p.A) + np.abs(gains.L) @ np.abs(p.C) + abs(problem.lam) * np.abs(p.B) @ absH
    absM = absM / d[:, None] * d[None, :]
    absP = np.abs(P) * d[:, None] * d[None, :]
    n, m = p.n, p.m
    entry = (n + m + 4) * _EPS_LD * (2.0 * absP @ absM + 2.0 * abs(beta) * absP)
    Qd = np.asarray(Q, dtype=float)
    Qd = 0.5 * (Qd + Qd.T)
    bound = float(np.linalg.norm(entry, 2)) + (2 * n + 1) * _EPS * float(np.linalg.norm(Qd, 2))
    return Qd, bound


_P_NAME = "lambda_min(P) / its rounding bound"
_Q_NAME = "lambda_min(-(PM + M'P + 2 beta P)) / its rounding bound"


def lyapunov_checks(
    problem: Problem, gains: Gains, cert: Certificate, *, safety: float = SAFETY
) -> tuple[Check, ...]:
    """P > 0, B'P = H, -(PM + M'P + 2 beta P) > 0 and beta > 0: alone they prove eq. (15)
    through eq. (19)-(22). The strict inequalities must clear ``safety`` times their
    worst-case rounding bound (equilibrated coordinates; Q formed in extended precision)."""
    p = problem.plant
    _, H = problem.error_matrices(gains)
    P0 = np.asarray(cert.P, dtype=float)
    beta = float(cert.beta)
    finite = bool(np.all(np.isfinite(P0)) and math.isfinite(beta))
    if not finite:
        bad = Check("P and beta finite", False, math.nan, "finite entries")
        return (bad,)
    asym = float(np.linalg.norm(P0 - P0.T) / max(np.linalg.norm(P0), 1e-300))
    P = 0.5 * (P0 + P0.T)
    # B'P = H, relative to the size of the terms it is formed from: |B|'|P| and |E| + |k| |C|
    # (both sides cancel when P or k is large; rounding then errs by eps times the terms)
    terms = max(
        float(np.linalg.norm(np.abs(p.B).T @ np.abs(P))),
        float(np.linalg.norm(np.abs(p.E) + np.abs(gains.k)[None, :] @ np.abs(p.C))),
    )
    residual = float(np.linalg.norm(p.B.T @ P - H) / max(terms, 1e-300))
    d = _equilibrator(P)
    Pe = P * d[:, None] * d[None, :]
    evP = np.linalg.eigvalsh(Pe)
    p_bound = max(4 * p.n * _EPS * float(np.linalg.norm(Pe, 2)), 1e-300)
    Q, q_bound = _decay_matrix(problem, gains, P, beta, d)
    evQ = np.linalg.eigvalsh(Q)
    q_bound = max(q_bound, 1e-300)
    need = f"> {safety:g} (times the rounding bound)"
    return (
        Check("P symmetric (relative asymmetry)", asym <= 1e-8, asym, "<= 1e-8"),
        Check(
            "B'P = H (residual relative to |B||P| and |E| + |k||C|)", residual <= 1e-10, residual, "<= 1e-10"
        ),
        Check(_P_NAME, evP[0] / p_bound > safety, float(evP[0] / p_bound), need),
        Check(
            _Q_NAME,
            evQ[0] / q_bound > safety,
            float(evQ[0] / q_bound),
            need,
        ),
        Check("beta [1/s]", beta > 0, beta, "> 0"),
    )


#: Below this normalised margin (or when it fails) the frequency-domain SPR test is redone exactly.
SPR_FLOAT_MARGIN = 1e-6


def exact_error_matrices(problem: Problem, gains: Gains) -> tuple[Any, Any, Any]:
    """(M, B, H) of the problem as exact rational matrices (``fmpq_mat``), formed without rounding
    from the doubles of A, B, C, E, lambda, L and k."""
    from frictobs.checks.exact import rational, rational_matrix

    p = problem.plant
    A, B, C, E = (rational_matrix(x) for x in (p.A, p.B, p.C, p.E))
    L = rational_matrix(gains.L)
    k = rational_matrix(np.asarray(gains.k, dtype=float).reshape(1, -1))
    H = E - k * C
    M = A - L * C - rational(problem.lam) * (B * H)
    return M, B, H


def exact_repair(P: np.ndarray, B: Any, H: Any) -> Any:
    """The rational value of P, symmetrised and repaired so that B'P = H holds exactly (the
    minimum-norm correction of :func:`repair_equality`, in rational arithmetic)."""
    from frictobs.checks.exact import rational_matrix

    P0 = rational_matrix(P)
    Pq = (P0 + P0.transpose()) / 2
    Bt = B.transpose()
    R = H - Bt * Pq
    bb = (Bt * B)[0, 0]
    rb = (R * B)[0, 0]
    return Pq + (B * R + R.transpose() * Bt) / bb - (B * Bt) * (rb / bb**2)


def exact_lyapunov_checks(problem: Problem, gains: Gains, cert: Certificate) -> tuple[Check, ...]:
    """P > 0, B'P = H and -(PM + M'P + 2 beta P) > 0 decided in exact rational arithmetic, for
    the given P repaired exactly (:func:`exact_repair`) and M formed exactly from the problem.

    Together with beta > 0 they prove eq. (15) for the repaired P, which differs from the
    given one by the B'P = H residual (checked in floating point, <= 1e-10 relative)."""
    from frictobs.checks.exact import positive_definite, rational

    M, B, H = exact_error_matrices(problem, gains)
    P = exact_repair(np.asarray(cert.P, dtype=float), B, H)
    n = M.nrows()
    PM = P * M
    Q = -(PM + PM.transpose() + (2 * rational(cert.beta)) * P)
    equal = B.transpose() * P == H
    pd_p, pd_q = positive_definite(P), positive_definite(Q)
    how = "exact: LDL' in rationals of P repaired to B'P = H exactly"
    return (
        Check("B'P = H after the exact repair", bool(equal), float(equal), "true", exact=True),
        Check(f"P > 0 ({how}; n = {n})", pd_p, float(pd_p), "true", exact=True),
        Check(f"-(PM + M'P + 2 beta P) > 0 ({how})", pd_q, float(pd_q), "true", exact=True),
    )


def _undecided(check: Check, safety: float) -> bool:
    return not (check.value > safety or check.value < -safety)


def check_certificate(
    problem: Problem,
    gains: Gains,
    cert: Certificate,
    *,
    safety: float = SAFETY,
    quick: bool = False,
    exact: Literal["auto", "always", "never"] = "auto",
) -> CertificateReport:
    """Re-check a certificate from the problem, the gains L, k and P alone (numpy only).

    Parameters
    ----------
    problem : Problem
        Plant of eq. (9) and the sector constant lambda of eq. (5).
    gains : Gains
        Observer gain L and weighting k (eq. 10, 12); N is not used here.
    cert : Certificate
        P and beta to check.
    safety : float
        How many times over the strict inequalities must clear their worst-case rounding
        bounds: for P, 4 n eps |P|; for Q = -(PM + M'P + 2 beta P), formed in extended precision,
        the rounding of M and of the products (eps of longdouble times the magnitudes of the
        terms, entrywise) plus rounding Q to double and its eigenvalues ((2n + 1) eps |Q|).
    quick : bool
        Only the Lyapunov checks (:func:`lyapunov_checks`), which alone prove eq. (15); skips
        the frequency-domain and minimality cross-checks (used inside the search; final
        designs get the full check). Floating point only.
    exact : {"auto", "always", "never"}
        When to decide P > 0, Q > 0 and the SPR cross-check in exact rational arithmetic
        (module docs): "auto" where floating point cannot decide (a margin within ``safety``
        times its rounding bound of zero; an SPR test that fails or has a margin below
        ``SPR_FLOAT_MARGIN``), "always", or "never". The exact checks replace the floating-point
        ones they decide.
    """
    if exact not in ("auto", "always", "never"):
        raise InputError(f"exact must be 'auto', 'always' or 'never', received {exact!r}")
    checks = lyapunov_checks(problem, gains, cert, safety=safety)
    if quick or len(checks) == 1:
        return CertificateReport(checks)
    by_name = {c.name: c for c in checks}
    if exact == "always" or (
        exact == "auto" and (_undecided(by_name[_P_NAME], safety) or _undecided(by_name[_Q_NAME], safety))
    ):
        checks = (
            *(c for c in checks if c.name not in (_P_NAME, _Q_NAME)),
            *exact_lyapunov_checks(problem, gains, cert),
        )
    M, H = problem.error_matrices(gains)
    B = problem.plant.B
    n = M.shape[0]
    minimal = siso_minimality(M, B, H)
    spr = spr_report(M + cert.beta * np.eye(n), B, H)
    spr_check = Check(
        "T(s - beta) SPR, frequency domain (normalised margin of Re T)",
        spr.is_spr,
        spr.min_weighted_re,
        "> 0, no zero crossing" if spr.is_spr else spr.reason,
    )
    if exact == "always" or (exact == "auto" and not (spr.is_spr and spr.min_weighted_re > SPR_FLOAT_MARGIN)):
        from frictobs.checks.exact import rational
        from frictobs.checks.exact import spr as exact_spr

        Mq, Bq, Hq = exact_error_matrices(problem, gains)
        shift = rational(cert.beta)
        Ms = Mq + type(Mq)(n, n, [shift if i == j else 0 for i in range(n) for j in range(n)])
        ok, why = exact_spr(Ms, Bq, Hq)
        spr_check = Check(
            "T(s - beta) SPR, exact (Routh and Sturm on the polynomials of T in rationals)",
            ok,
            float(ok),
            "true" if ok else why,
            exact=True,
        )
    return CertificateReport(
        (
            *checks,
            Check("(M, B) controllable", minimal.controllable, float(minimal.controllable), "true"),
            Check("(H, M) observable", minimal.observable, float(minimal.observable), "true"),
            spr_check,
        )
    )
