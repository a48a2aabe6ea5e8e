"""SPR of T(s) (eq. 14): the frequency-domain test, the arm's design rule, Table II."""

from __future__ import annotations

import numpy as np
import pytest

from frictobs.checks.rules import arm_rule, table_ii_bounds
from frictobs.checks.spr import max_spr_decay_rate, re_transfer, spr_report, transfer_coefficients
from frictobs.checks.verification import theorem1_holds
from frictobs.model.paper import (
    ARM_FV_IN_A,
    ARM_INERTIA,
    NOMINAL_K,
    NOMINAL_L,
    PAPER_LAMBDA,
    TABLE_II_BOUND_MINUS,
    TABLE_II_BOUND_PLUS,
)
from frictobs.model.problem import Gains, Problem

J, FV = ARM_INERTIA, ARM_FV_IN_A


def _error(arm, lam, k, l1, l2):
    return Problem(arm, lam).error_matrices(Gains(L=[[l1], [l2]], k=[k]))


def test_table_ii_bounds():
    """Table II: k, l1 > 95.75 (x2 > 0) and > 59.47 (x2 < 0) from Table I."""
    pos, neg = table_ii_bounds()
    assert pos == pytest.approx(TABLE_II_BOUND_PLUS, abs=0.01)
    assert neg == pytest.approx(TABLE_II_BOUND_MINUS, abs=0.02)


def test_transfer_function_matches_eq_32_33(arm):
    k, l1, l2, lam = 98.0, 100.0, 80.0, PAPER_LAMBDA
    M, H = _error(arm, lam, k, l1, l2)
    num, den = transfer_coefficients(M, arm.B, H)
    num_32 = np.array([1.0, l1 - k]) / J
    den_32 = np.array([J, J * l1 + lam + FV, J * l2 + l1 * (lam + FV) - lam * k]) / J
    np.testing.assert_allclose(num[-2:], num_32, rtol=1e-9)
    np.testing.assert_allclose(den, den_32, rtol=1e-9)
    w = np.geomspace(1e-2, 1e4, 50)
    re33 = ((lam + FV + k * J) * w**2 + J * l2 * (l1 - k) + lam * (l1 - k) ** 2 + l1 * FV * (l1 - k)) / (
        (-J * w**2 + l1 * (lam + FV) + J * l2 - lam * k) ** 2 + (J * l1 + lam + FV) ** 2 * w**2
    )
    np.testing.assert_allclose(re_transfer(M, arm.B, H, w), re33, rtol=1e-9)


def test_nominal_gains_are_spr(arm):
    M, H = _error(arm, PAPER_LAMBDA, NOMINAL_K[0], NOMINAL_L[0][0], NOMINAL_L[1][0])
    assert spr_report(M, arm.B, H).is_spr
    # T(s - beta) has numerator s + (l1 - k - beta): SPR exactly for beta < l1 - k = 2
    assert max_spr_decay_rate(M, arm.B, H) == pytest.approx(2.0, rel=1e-7)


def test_printed_rule_is_not_sufficient(arm):
    """k = 98, l1 = 97 satisfies the paper's printed inequalities but T is not SPR (l1 < k)."""
    rule = arm_rule(J=J, Fv=FV, lam=PAPER_LAMBDA)
    k, l1, l2 = 98.0, 97.0, 80.0
    assert k > rule.k_min and l1 > rule.k_min and l2 > rule.phi(k, l1)
    assert not rule.holds(k, l1, l2)
    assert not theorem1_holds(Problem(arm, PAPER_LAMBDA), Gains(L=[[l1], [l2]], k=[k]))


@pytest.mark.parametrize("n", [2_000, pytest.param(10_000, marks=pytest.mark.slow)])
def test_rule_and_numerical_spr_agree_on_seeded_triples(arm, n):
    """The closed-form rule against the exact frequency-domain decision on n seeded triples."""
    rng = np.random.default_rng(2024)
    lam = PAPER_LAMBDA
    problem = Problem(arm, lam)
    rule = arm_rule(J=J, Fv=FV, lam=lam)
    k = rule.k_min + rng.normal(scale=20.0, size=n)
    l1 = k + rng.normal(scale=15.0, size=n)
    l2 = np.array([rule.phi(a, b) for a, b in zip(k, l1, strict=True)]) + rng.normal(scale=3e3, size=n)
    agree = positives = 0
    for a, b, c in zip(k, l1, l2, strict=True):
        exact = theorem1_holds(problem, Gains(L=[[b], [c]], k=[a]))
        positives += exact
        agree += exact == rule.holds(a, b, c)
    assert agree == n
    assert 0.1 * n < positives < 0.9 * n


def _dense_decision(M, B, H):
    """An independent decision: eigenvalues, H B, -H M B and Re T(jw) on 40,000 frequencies
    (plain batched numpy solves, no balancing, no zeros)."""
    ev = np.linalg.eigvals(M)
    if np.max(ev.real) >= 0:
        return False
    w0 = float(np.max(np.abs(ev)))
    w = np.concatenate(([0.0], np.geomspace(1e-5 * w0, 1e5 * w0, 40_000)))
    n = M.shape[0]
    pencil = 1j * w[:, None, None] * np.eye(n) - M  # one (n, n) system per frequency
    re = np.real(H @ np.linalg.solve(pencil, np.broadcast_to(B, (w.size, n, 1))))[:, 0, 0]
    return bool(np.all(re > 0) and (H @ B).item() > 0 and -(H @ M @ B).item() > 0)


@pytest.mark.parametrize("seed", [0, 1, *(pytest.param(s, marks=pytest.mark.slow) for s in (2, 3))])
def test_spr_test_against_dense_frequency_evaluation(seed):
    """The zero-based decision agrees with a dense evaluation of Re T(jw) on random systems
    (the old pencil test reported spurious zero crossings on some of these)."""
    rng = np.random.default_rng(seed)
    for _ in range(100):
        n = int(rng.integers(2, 7))
        M = rng.normal(size=(n, n)) - 2.5 * np.eye(n)
        B, H = rng.normal(size=(n, 1)), rng.normal(size=(1, n))
        assert spr_report(M, B, H).is_spr == _dense_decision(M, B, H)


def test_decay_rate_is_the_boundary(arm):
    """max_spr_decay_rate: SPR just below, not SPR just above (bisection to 1e-9)."""
    M, H = _error(arm, PAPER_LAMBDA, 123.60276855425465, 128.5202514735798, 114.62434077283672)
    beta = max_spr_decay_rate(M, arm.B, H)
    assert beta > 0
    assert spr_report(M + beta * (1 - 1e-6) * np.eye(2), arm.B, H).is_spr
    assert not spr_report(M + beta * (1 + 1e-6) * np.eye(2), arm.B, H).is_spr


@pytest.mark.parametrize(("a", "expected"), [(0.5, True), (1.5, True), (2.5, False)])
def test_item5_spr_of_the_double_pole_family(a, expected):
    """T(s) = (s + a) / (s + 1)^2, M the companion matrix (defective): Re T(jw) = (a + (2 - a) w^2)
    / |(jw + 1)^2|^2, SPR iff 0 < a < 2; it used to say "M is marginal"."""
    M = np.array([[0.0, 1.0], [-1.0, -2.0]])
    r = spr_report(M, np.array([[0.0], [1.0]]), np.array([[a, 1.0]]))
    assert r.hurwitz and r.is_spr is expected
    assert r.re_at_zero == pytest.approx(a, rel=1e-12)
    assert "marginal" not in r.reason
