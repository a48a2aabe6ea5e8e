"""The solver-independent re-check rejects tampered certificates; feedback by pole placement."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from frictobs.certificate import Certificate, check_certificate
from frictobs.feedback import lqr, place
from frictobs.synthesis import synthesize
from frictobs.verification import verify

from .conftest import NOMINAL_K, NOMINAL_L, NOMINAL_N, PAPER_LAMBDA


@pytest.fixture(scope="module")
def design(arm):
    return synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=50.0, decay_fraction=0.9, binding=False)


def _check(design, **changes):
    d = dataclasses.replace(design, **changes)
    return d.verify()


def test_design_verifies(design):
    assert design.verify().passed


def test_tampered_beta_fails(design):
    cert = Certificate(P=design.certificate.P, beta=design.beta_sup * 1.05)
    assert not _check(design, certificate=cert).passed


def test_tampered_gains_fail(design):
    assert not _check(design, k=design.k * 0.5).passed
    assert not _check(design, L=design.L * np.array([[1.0], [0.2]])).passed


def test_tampered_P_fails(design):
    P = design.certificate.P.copy()
    P[0, 0] = -P[0, 0]
    rep = _check(design, certificate=Certificate(P=P, beta=design.beta))
    assert not rep.passed
    P = design.certificate.P * 1.001  # breaks B'P = H
    rep = _check(design, certificate=Certificate(P=P, beta=design.beta))
    assert any("B'P = H" in f for f in rep.failures)


def test_wrong_lambda_fails(design):
    assert not _check(design, lam=design.lam - 5.0).passed


def test_nominal_gains_certificate(arm):
    v = verify(arm, k=[NOMINAL_K], L=NOMINAL_L, N=NOMINAL_N, lam=PAPER_LAMBDA)
    assert v.passed and v.theorem2
    assert v.beta_sup == pytest.approx(2.0, rel=1e-5)
    assert v.certificate_report.passed
    rep = check_certificate(
        arm.A, arm.B, arm.C, arm.E, PAPER_LAMBDA, NOMINAL_L, np.array([NOMINAL_K]), v.certificate
    )
    assert rep.passed
    # Theorem 1 holds down to lambda with k = -(lambda + Fv)/J, i.e. lambda = -(98 J + Fv)
    assert v.lambda_robust == pytest.approx(-(NOMINAL_K * 0.026 + 0.079), rel=1e-5)


@pytest.mark.parametrize("seed", range(20))
def test_place_agrees_with_python_control(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, 1))
    poles = -np.sort(rng.uniform(0.5, 5.0, size=n))
    N1 = place(A, B, poles)
    N2 = place(A, B, poles, method="python-control")
    np.testing.assert_allclose(N1, N2, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A + B @ N1).real), np.sort(poles), rtol=1e-7)


def test_paper_N_is_hurwitz_iff_n1_negative_and_n2_below_Fv(arm):
    """Section V.B: A + B N Hurwitz iff n1 < 0 and n2 < Fv (Fv = 0.079 in A)."""
    from frictobs.design import hurwitz_check

    rng = np.random.default_rng(1)
    for n1, n2 in rng.uniform(-1, 1, size=(2000, 2)) * np.array([10.0, 0.2]):
        assert hurwitz_check(arm.A, arm.B, np.array([[n1, n2]])).passed == (n1 < 0 and n2 < 0.079)


def test_lqr_is_stabilising(arm):
    N = lqr(arm.A, arm.B, np.diag([100.0, 1.0]), 1e-2)
    assert np.all(np.linalg.eigvals(arm.A + arm.B @ N).real < 0)


def test_results_serialise_to_strict_json(design, arm):
    import json

    from frictobs.design import Design

    back = Design.from_dict(json.loads(design.to_json(allow_nan=False)))
    assert back.verify().passed
    np.testing.assert_array_equal(back.certificate.P, design.certificate.P)
    v = verify(arm, k=[NOMINAL_K], L=NOMINAL_L, N=NOMINAL_N, lam=PAPER_LAMBDA)
    assert json.loads(json.dumps(v.to_dict(), allow_nan=False))["passed"] is True
