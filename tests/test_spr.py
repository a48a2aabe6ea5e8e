"""SPR of T(s) (eq. 14): the frequency-domain test, the arm's design rule, Table II."""

from __future__ import annotations

import numpy as np
import pytest

from frictobs.certificate import observer_matrices
from frictobs.rules import arm_rule, table_ii_bounds
from frictobs.spr import max_spr_decay_rate, re_transfer, spr_report, transfer_coefficients
from frictobs.verification import theorem1_holds

from .conftest import NOMINAL_K, NOMINAL_L, PAPER_LAMBDA

J = 0.026
FV = 0.079


def test_table_ii_bounds():
    """Table II: k, l1 > 95.75 (x2 > 0) and > 59.47 (x2 < 0) from Table I."""
    pos, neg = table_ii_bounds()
    assert pos == pytest.approx(95.75, abs=0.01)
    assert neg == pytest.approx(59.47, abs=0.02)


def test_transfer_function_matches_eq_32(arm):
    k, l1, l2, lam = 98.0, 100.0, 80.0, PAPER_LAMBDA
    M, H = observer_matrices(arm.A, arm.B, arm.C, arm.E, lam, np.array([[l1], [l2]]), np.array([k]))
    num, den = transfer_coefficients(M, arm.B, H)
    num_32 = np.array([1.0, l1 - k]) / J
    den_32 = np.array([J, J * l1 + lam + FV, J * l2 + l1 * (lam + FV) - lam * k]) / J
    np.testing.assert_allclose(num[-2:], num_32, rtol=1e-9)
    np.testing.assert_allclose(den, den_32, rtol=1e-9)
    # eq. (33) for Re T(jw)
    w = np.geomspace(1e-2, 1e4, 50)
    re33 = ((lam + FV + k * J) * w**2 + J * l2 * (l1 - k) + lam * (l1 - k) ** 2 + l1 * FV * (l1 - k)) / (
        (-J * w**2 + l1 * (lam + FV) + J * l2 - lam * k) ** 2 + (J * l1 + lam + FV) ** 2 * w**2
    )
    np.testing.assert_allclose(re_transfer(M, arm.B, H, w), re33, rtol=1e-9)


def test_nominal_gains_are_spr(arm):
    M, H = observer_matrices(arm.A, arm.B, arm.C, arm.E, PAPER_LAMBDA, NOMINAL_L, np.array([NOMINAL_K]))
    assert spr_report(M, arm.B, H).is_spr
    # T(s - beta) has numerator s + (l1 - k - beta): SPR exactly for beta < l1 - k = 2
    assert max_spr_decay_rate(M, arm.B, H) == pytest.approx(2.0, rel=1e-5)


def test_printed_rule_is_not_sufficient(arm):
    """k = 98, l1 = 97 satisfies the paper's printed inequalities but T is not SPR (l1 < k)."""
    rule = arm_rule(J=J, Fv=FV, lam=PAPER_LAMBDA)
    k, l1, l2 = 98.0, 97.0, 80.0
    assert k > rule.k_min and l1 > rule.k_min and l2 > rule.phi(k, l1)
    assert not rule.holds(k, l1, l2)
    assert not theorem1_holds(arm, PAPER_LAMBDA, np.array([[l1], [l2]]), np.array([k]))


def test_rule_and_numerical_spr_agree_on_10000_triples(arm):
    """The closed-form rule against the exact frequency-domain decision, 10,000 seeded triples."""
    rng = np.random.default_rng(2024)
    lam = PAPER_LAMBDA
    rule = arm_rule(J=J, Fv=FV, lam=lam)
    n = 10_000
    # around the boundaries: k near k_min, l1 near k, l2 near phi
    k = rule.k_min + rng.normal(scale=20.0, size=n)
    l1 = k + rng.normal(scale=15.0, size=n)
    l2 = np.array([rule.phi(a, b) for a, b in zip(k, l1, strict=True)]) + rng.normal(scale=3e3, size=n)
    agree = 0
    positives = 0
    for a, b, c in zip(k, l1, l2, strict=True):
        exact = theorem1_holds(arm, lam, np.array([[b], [c]]), np.array([a]))
        positives += exact
        agree += exact == rule.holds(a, b, c)
    assert agree == n
    # both outcomes well represented, so the agreement says something
    assert 0.1 * n < positives < 0.9 * n


@pytest.mark.parametrize("seed", range(5))
def test_spr_test_against_dense_grid(seed):
    """The pencil-based decision agrees with brute-force sampling of Re T(jw) on random systems."""
    rng = np.random.default_rng(seed)
    agree = 0
    for _ in range(200):
        n = rng.integers(2, 6)
        M = rng.normal(size=(n, n)) - 2.5 * np.eye(n)
        B = rng.normal(size=(n, 1))
        H = rng.normal(size=(1, n))
        rep = spr_report(M, B, H)
        w = np.concatenate(([0.0], np.geomspace(1e-4, 1e5, 20000)))
        re = re_transfer(M, B, H, w)
        brute = rep.hurwitz and np.all(re > 0) and rep.tail > 0 and rep.hb > 0
        agree += bool(brute) == rep.is_spr
    assert agree == 200
