"""Exact decisions (frictobs.checks.exact) and the exact final judge of certificates (issue 18, item 4).

References share no code with the package: closed forms (polynomials with known roots, the
Hilbert matrix), Python's own rationals (tests/independent_exact.py: exact repair of B'P = H
and Gaussian elimination in ``fractions.Fraction``) and mpmath at 60 digits for the boundary
decay rate of a certificate.
"""

from __future__ import annotations

from fractions import Fraction

import pytest
from flint import fmpq, fmpq_mat, fmpq_poly

from frictobs.bench._plants import random_plant
from frictobs.checks import exact
from frictobs.checks.certificate import SAFETY, Certificate, check_certificate, lyapunov_checks
from frictobs.synthesis.observer import synthesize

from .independent_exact import boundary_beta, exact_certificate_holds


def _from_roots(*roots) -> fmpq_poly:
    p = fmpq_poly([1])
    for r in roots:
        p *= fmpq_poly([-fmpq(Fraction(r).numerator, Fraction(r).denominator), 1])
    return p


def test_item4_routh_sturm_and_disk_tests_against_polynomials_with_known_roots():
    assert exact.hurwitz_poly(_from_roots(-1, -1, -1, Fraction(-1, 10**12)))
    assert not exact.hurwitz_poly(_from_roots(-1, -2, Fraction(1, 10**12)))
    assert not exact.hurwitz_poly(_from_roots(-1, 0))
    assert exact.hurwitz_poly(fmpq_poly([5, 2, 1]))  # s^2 + 2 s + 5: -1 +- 2j
    assert not exact.hurwitz_poly(fmpq_poly([1, 0, 1]))  # +-j
    assert exact.real_roots_in(_from_roots(-3, -1, -1, 2, 5)) == 4  # distinct roots
    assert exact.real_roots_in(_from_roots(-3, -1, 2, 5), fmpq(0), None) == 2
    assert exact.real_roots_in(fmpq_poly([1, 0, 1])) == 0
    # roots -1 +- 2j: |s| = sqrt(5); the disk test decides on either side of it
    p = fmpq_poly([5, 2, 1])
    assert exact.disk_contains_roots(p, 2.2360679775) and not exact.disk_contains_roots(p, 2.2360679774)
    assert not exact.disk_contains_roots(_from_roots(-100), 100.0)  # open disk: on the circle is out
    assert exact.disk_contains_roots(_from_roots(-100), 100.00000000000001)


def test_item4_positive_definite_by_exact_pivots():
    n = 6
    hilbert = fmpq_mat(n, n, [fmpq(1, i + j + 1) for i in range(n) for j in range(n)])  # PD, cond 1.5e7
    assert exact.positive_definite(hilbert)
    det = hilbert.det()  # shift the (0, 0) entry so that det = -tiny: no longer PD
    minor = fmpq_mat(n - 1, n - 1, [hilbert[i, j] for i in range(1, n) for j in range(1, n)]).det()
    shifted = fmpq_mat(
        n,
        n,
        [
            hilbert[i, j] - (det / minor * fmpq(10**30 + 1, 10**30) if i == j == 0 else 0)
            for i in range(n)
            for j in range(n)
        ],
    )
    assert shifted.det() < 0 and not exact.positive_definite(shifted)


def test_item4_exact_spr_of_a_double_pole_family():
    """T(s) = (s + a) / (s + 1)^2: Re T(jw) = (a + (2 - a) w^2) / |.|^2, SPR iff 0 < a < 2."""
    M = exact.rational_matrix([[0.0, 1.0], [-1.0, -2.0]])
    B = exact.rational_matrix([[0.0], [1.0]])
    for a, expected in [(0.5, True), (1.0, True), (1.999, True), (2.0, False), (2.5, False), (-0.1, False)]:
        assert exact.spr(M, B, exact.rational_matrix([[a, 1.0]]))[0] is expected, a


@pytest.fixture(scope="module")
def hard_design():
    """A seeded design (n = 4, m = 2) whose decay LMI margin is below its rounding bound."""
    pr = random_plant(4, 1, m=2)
    return synthesize(pr.plant, lam=pr.lam, max_pole_radius=100.0, max_k=1000.0, binding=False)


def _args(d):
    p = d.plant
    return (p.A, p.B, p.C, p.E, d.lam, d.L, d.k, d.certificate.P)


def _q_ratio(d, cert):
    return next(
        c.value for c in lyapunov_checks(d.problem, d.gains, cert) if c.name.startswith("lambda_min(-(")
    )


def test_item4_exact_judge_accepts_a_design_float64_cannot_decide(hard_design):
    """The design's P at a decay rate 1e-10 below the boundary of that P (mpmath): valid, but
    its float margin is within its rounding bound, so only the exact judge can accept it."""
    d = hard_design
    cert = Certificate(P=d.certificate.P, beta=float(boundary_beta(*_args(d)) * (1 - 1e-10)))
    assert abs(_q_ratio(d, cert)) < SAFETY  # floating point cannot decide this one
    assert not check_certificate(d.problem, d.gains, cert, exact="never").passed
    report = check_certificate(d.problem, d.gains, cert)  # auto: the exact judge
    exact_checks = [c for c in report.checks if c.exact]
    assert report.passed and len(exact_checks) >= 3
    assert all(c["exact"] for c in report.to_dict()["checks"] if "exact:" in c["name"])
    assert exact_certificate_holds(*_args(d), cert.beta) == (True, True, True)  # Fractions


@pytest.mark.parametrize("side", [-1, 1])
def test_item4_exact_judge_decides_a_certificate_1e10_from_its_boundary(hard_design, side):
    """beta = beta* (1 -+ 1e-10), beta* the boundary of this P (mpmath, 60 digits): the float
    margin is within its rounding bound on both sides; the exact judge accepts below, rejects above."""
    d = hard_design
    b_star = boundary_beta(*_args(d))
    beta = float(b_star * (1 + side * 1e-10))
    cert = Certificate(P=d.certificate.P, beta=beta)
    assert abs(_q_ratio(d, cert)) < SAFETY
    below = side < 0
    assert exact_certificate_holds(*_args(d), beta) == (True, True, below)
    report = check_certificate(d.problem, d.gains, cert)
    q = next(c for c in report.checks if c.name.startswith("-(PM + M'P + 2 beta P) > 0 (exact"))
    assert q.exact and q.passed is below and report.passed is below


def test_item4_always_and_auto_agree_on_a_well_conditioned_design(arm):
    d = synthesize(arm, lam=-2.572, binding=False)
    auto = check_certificate(d.problem, d.gains, d.certificate)
    assert auto.passed and not any(c.exact for c in auto.checks)  # float64 decides the arm
    always = check_certificate(d.problem, d.gains, d.certificate, exact="always")
    assert always.passed and sum(c.exact for c in always.checks) == 4
