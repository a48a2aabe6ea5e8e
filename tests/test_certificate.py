"""The solver-independent re-check of certificates (frictobs.checks.certificate) on the paper's arm."""

from __future__ import annotations

import numpy as np
import pytest

from frictobs.checks.certificate import Certificate, check_certificate, repair_equality
from frictobs.model.paper import NOMINAL_K, NOMINAL_L, PAPER_LAMBDA
from frictobs.model.problem import Gains, Problem
from frictobs.synthesis.kyp import fixed_gain_certificate

from .independent import independent_check


@pytest.fixture(scope="module")
def nominal(arm):
    """The Table II gains with a KYP certificate at beta = 1 (they certify any beta < 2)."""
    problem, gains = Problem(arm, PAPER_LAMBDA), Gains(L=NOMINAL_L, k=NOMINAL_K)
    cert = fixed_gain_certificate(problem, gains, 1.0)
    assert cert is not None
    return problem, gains, cert


def test_nominal_certificate_passes_and_agrees_with_an_independent_check(nominal, arm):
    problem, gains, cert = nominal
    assert check_certificate(problem, gains, cert).passed
    assert (
        independent_check(arm.A, arm.B, arm.C, arm.E, PAPER_LAMBDA, gains.L, gains.k, cert.P, cert.beta) == []
    )


@pytest.mark.parametrize(
    ("change", "failing"),
    [
        (lambda p, g, c: (p, g, Certificate(P=c.P, beta=2.2)), "PM + M'P"),  # above the supremum 2
        (lambda p, g, c: (p, Gains(L=g.L, k=g.k * 0.5), c), "B'P = H"),
        (lambda p, g, c: (p, Gains(L=g.L * [[1.0], [0.2]], k=g.k), c), "PM + M'P"),
        (lambda p, g, c: (p, g, Certificate(P=c.P * [[-1, 1], [1, 1]], beta=c.beta)), "lambda_min(P)"),
        (lambda p, g, c: (p, g, Certificate(P=c.P * 1.001, beta=c.beta)), "B'P = H"),
        (lambda p, g, c: (Problem(p.plant, p.lam - 5.0), g, c), "PM + M'P"),
    ],
    ids=["beta above", "k halved", "L changed", "P indefinite", "P scaled", "lambda lowered"],
)
def test_tampering_is_caught(nominal, change, failing):
    report = check_certificate(*change(*nominal))
    assert not report.passed
    assert any(failing in f for f in report.failures), report.failures


def test_repair_makes_the_equality_exact(nominal, arm):
    problem, gains, cert = nominal
    _, H = problem.error_matrices(gains)
    P = cert.P + 1e-6 * np.array([[1.0, 2.0], [2.0, 3.0]])
    assert np.abs(arm.B.T @ P - H).max() > 1e-8
    assert np.abs(arm.B.T @ repair_equality(P, arm.B, H) - H).max() < 1e-12


def test_units_of_the_states_do_not_change_the_verdict(nominal):
    """The same certificate in other state units (x -> D x) passes the same checks."""
    problem, gains, cert = nominal
    p = problem.plant
    D = np.diag([1e-3, 1e4])
    Di = np.linalg.inv(D)
    from frictobs.model.plant import Plant

    scaled = Plant(A=Di @ p.A @ D, B=Di @ p.B, C=p.C @ D, E=p.E @ D, name="arm in other units")
    pr2 = Problem(scaled, problem.lam)
    g2 = Gains(L=Di @ gains.L, k=gains.k)
    c2 = Certificate(P=D @ cert.P @ D, beta=cert.beta)
    r1, r2 = check_certificate(problem, gains, cert), check_certificate(pr2, g2, c2)
    assert r1.passed and r2.passed
    assert [c.passed for c in r1.checks] == [c.passed for c in r2.checks]


@pytest.mark.parametrize(
    "value, requirement, shown",
    [
        (99.9989998, "< 100", "99.999"),  # 4 digits would print the bound the value is below
        (100.0, "< 100", "100"),  # the value is the bound: no more digits
        (1000.0004, "<= 1000", "1000.0004"),
        (157.43, "<= 1000", "157.4"),  # far from the bound: 4 digits
        (4.99999, "> 5 (times the rounding bound)", "4.99999"),
        (2.5e-9, "<= 1e-8", "2.5e-09"),
        (0.7, "true", "0.7"),  # no bound to tell apart
    ],
)
def test_a_value_is_shown_with_the_digits_that_tell_it_from_its_bound(value, requirement, shown):
    from frictobs.checks.certificate import Check, shown_against

    assert shown_against(value, requirement) == shown
    assert Check("x", True, value, requirement).shown_value() == shown
