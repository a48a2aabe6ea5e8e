"""Gain recovery: from the decay rate the search found to the returned gains and certificate.

At the chosen beta the conditioning LMI gives the best-conditioned certificate (alpha of eq.
15); when it fails, the best gains of the search get a fixed-gain certificate
(:mod:`frictobs.synthesis.kyp`). At ``decay_fraction`` 1 the certificate is then raised to
the exact rate of the returned gains (:func:`at_own_rate`), so the reported beta is what the
gains certify. Kept apart from the search (:mod:`frictobs.synthesis.search`) and from the
entry point (:mod:`frictobs.synthesis.observer`).
"""

from __future__ import annotations

import numpy as np

from frictobs.checks.certificate import Certificate, check_certificate, repair_equality
from frictobs.errors import CertificateError
from frictobs.model.problem import Gains, Problem
from frictobs.synthesis.kyp import Tally, fixed_gain_certificate
from frictobs.synthesis.lmi import recover
from frictobs.synthesis.oracle import MarginOracle, minimal_nearby
from frictobs.synthesis.search import Bracket
from frictobs.synthesis.solve import LMISolver

__all__ = ["at_own_rate", "best_point", "certify", "conditioned"]


def conditioned(
    problem: Problem, oracle: MarginOracle, cond: LMISolver, target: float, weight: float | None
) -> tuple[Gains, Certificate] | None:
    """One conditioning solve at ``target``: its gains and certificate if they pass the full check."""
    point = cond.solve(oracle.best_coords, target, weight=weight)
    if point is None or not point.t > 0:
        return None
    try:
        rec = recover(oracle.best_coords, problem, point.P, point.Y, point.t, point.kappa)
    except np.linalg.LinAlgError:
        return None
    gains = rec.gains
    _, H = problem.error_matrices(gains)
    cert = Certificate(P=repair_equality(rec.P, problem.plant.B, H), beta=target)
    report = check_certificate(problem, gains, cert)
    if not report.passed and all(c.passed for c in report.checks[:5]):  # only the minimality failed
        gains = minimal_nearby(problem, gains, cert)
        if gains is None:
            return None
        report = check_certificate(problem, gains, cert)
    if (
        report.passed and oracle.rate(gains, lower=0.5 * target, rtol=1e-6) > 0
    ):  # limits, SPR (its rate, for at_own_rate)
        return gains, cert
    return None


def best_point(problem: Problem, bracket: Bracket) -> tuple[Gains, Certificate] | None:
    """The search point with the highest own certificate that passes the full check."""
    points = sorted(
        (e.payload for e in bracket.evaluations if e.kind == "feasible"), key=lambda gc: -gc[1].beta
    )
    for gains, cert in points:
        if check_certificate(problem, gains, cert).passed:
            return gains, cert
    return None


def certify(
    problem: Problem,
    oracle: MarginOracle,
    bracket: Bracket,
    target: float,
    cond: LMISolver,
    rtol: float,
    tally: Tally,
) -> tuple[Gains, Certificate, str]:
    """Gains and a certificate at ``target`` or a little below.

    One conditioning solve at ``target`` (G weighted towards the plant's units). If that fails
    and the search's points lie well above ``target`` (``decay_fraction`` < 1), the same a
    little below ``target``. Then the best search point, whose own certificate passed the
    re-check, when it is within 1 % of ``target``; otherwise, at ``target`` and at rates halfway
    and a quarter of the way up from that point's, the conditioning LMI and a fixed-gain
    certificate for the best gains of the search (:mod:`frictobs.synthesis.kyp`); and the point itself
    when they all fail.
    """
    got = conditioned(problem, oracle, cond, target, None)
    if got is not None:
        return *got, "conditioning LMI"
    point = best_point(problem, bracket)
    if point is None:
        raise CertificateError(
            "no certificate of the search passes the full re-check (minimality, frequency-domain SPR); "
            "try a smaller decay_fraction, wider limits, or another lambda"
        )
    base = point[1].beta
    if base > target * (1.0 + 1e-2):  # decay_fraction < 1: new gains a little below the target
        for fraction in (0.999, 0.99, 0.95):
            got = conditioned(problem, oracle, cond, fraction * target, None)
            if got is not None:
                return *got, "conditioning LMI"
    if base >= (1.0 - max(10 * rtol, 1e-2)) * target:
        return *point, "search point"
    best_gains = bracket.best.payload[0]
    for fraction in (1.0, 0.5, 0.25):
        beta = base + fraction * (target - base)
        got = conditioned(problem, oracle, cond, beta, None)
        if got is not None:
            return *got, "conditioning LMI"
        cert = fixed_gain_certificate(
            problem, best_gains, beta * (1.0 - 1e-3), T=oracle.best_coords.T, tally=tally
        )
        if cert is not None and check_certificate(problem, best_gains, cert).passed:
            return best_gains, cert, "fixed gains"
    return *point, "search point"


def at_own_rate(
    problem: Problem,
    oracle: MarginOracle,
    bracket: Bracket,
    found: tuple[Gains, Certificate, str],
    rtol: float,
    tally: Tally,
) -> tuple[Gains, Certificate, str]:
    """The gains that certify the highest exact rate among those found (the certified ones, the
    search's best), with a certificate within ``rtol`` of their own exact rate.

    A certificate (the search point's own, or one at the conditioning target) can lie below what
    its gains certify (their exact rate, frequency domain), and the search's best gains can
    certify more than the gains certified: the design reports beta = the rate of its own
    certificate, so that is brought up to the exact rate of the best gains (a fixed-gain
    certificate, :func:`frictobs.synthesis.kyp.fixed_gain_certificate`, at 1 - rtol / 4 and 1 - rtol of
    it). When none of that passes the re-check, ``found`` is returned unchanged."""
    gains, cert, route = found
    candidates = [(oracle.rate(gains, lower=cert.beta, rtol=1e-6), gains, cert, route)]
    if bracket.best is not None and bracket.best.payload[0] is not gains:
        best = bracket.best.payload[0]
        candidates.append((oracle.rate(best, lower=0.5 * bracket.lo, rtol=1e-6), best, None, ""))
    candidates.sort(key=lambda c: -c[0])
    for rate, g, c, r in candidates:
        if c is not None and c.beta >= (1.0 - rtol) * rate:
            return g, c, r
        for f in (0.25 * rtol, rtol):
            new = fixed_gain_certificate(problem, g, rate * (1.0 - f), T=oracle.best_coords.T, tally=tally)
            if new is not None and check_certificate(problem, g, new).passed:
                return g, new, "fixed gains" if c is None else r + ", fixed-gain certificate at its rate"
    return found
