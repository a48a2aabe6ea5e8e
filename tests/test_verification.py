"""Verification of given gains (frictobs.checks.verification): Theorem 1 and 2 decided exactly."""

from __future__ import annotations

import math

import numpy as np
import pytest

from frictobs.checks.verification import verify
from frictobs.model.paper import ARM_FV_IN_A, ARM_INERTIA, NOMINAL_K, NOMINAL_L, NOMINAL_N, PAPER_LAMBDA


def test_nominal_gains(arm):
    v = verify(arm, k=NOMINAL_K, L=NOMINAL_L, N=NOMINAL_N, lam=PAPER_LAMBDA)
    assert v.passed and v.theorem1 and v.theorem2
    assert v.beta_sup == pytest.approx(2.0, rel=1e-7)  # T(s - beta) has its zero at beta - (l1 - k)
    assert v.certificate is not None and v.certificate_report.passed
    # k > -(lambda + Fv)/J solved for lambda: the gains tolerate lambda down to -(k J + Fv)
    assert v.lambda_robust == pytest.approx(-(NOMINAL_K[0] * ARM_INERTIA + ARM_FV_IN_A), rel=1e-7)


def test_l1_below_k_is_rejected(arm):
    v = verify(arm, k=NOMINAL_K, L=[97.0, 80.0], lam=PAPER_LAMBDA)
    assert not v.passed and "not SPR" in " ".join(v.reasons)


@pytest.mark.parametrize(
    ("lam", "k", "L", "beta_sup"),
    [
        (PAPER_LAMBDA, 123.60276855425465, (128.5202514735798, 114.62434077283672), None),
        (-1000.0, 4e4, (4.1e4, 5e7), 1000.0),
        (None, 1e12, (2e12, 1e14), None),
    ],
    ids=["near the boundary", "lambda -1000", "stiff"],
)
def test_examples_that_used_to_fail(arm, lam, k, L, beta_sup):
    """Near-boundary SPR gains crashed (singular M in lambda_robust), lambda = -1000 said "not
    controllable", the stiff gains "not Hurwitz": all three satisfy Theorem 1."""
    v = verify(arm, k=[k], L=L, lam=lam)
    assert v.passed, v.reasons
    assert v.beta_sup > 0 and math.isfinite(v.lambda_robust)
    if beta_sup is not None:
        assert v.beta_sup == pytest.approx(beta_sup, rel=1e-6)


def test_two_outputs(arm):
    """The arm measuring position and velocity (C = I): k = [98, 0], L = [[100, 0], [80, 0]] is
    the nominal design written for two outputs."""
    from frictobs.model.plant import Plant

    p = Plant(A=arm.A, B=arm.B, C=np.eye(2), E=arm.E, friction=arm.friction)
    v = verify(p, k=[98.0, 0.0], L=[100.0, 0.0, 80.0, 0.0], lam=PAPER_LAMBDA)
    assert v.passed
    assert v.beta_sup == pytest.approx(2.0, rel=1e-7)


def test_item5_repeated_feedback_poles_pass_theorem2(arm, capsys):
    """--poles -20 -20: A + B N = [[0, 1], [b N1, -a + b N2]] has det(sI - A - B N) = (s + 20)^2
    for N1 = -400 / b, N2 = (a - 40) / b (closed form); Theorem 2 holds, exactly decided."""
    from frictobs.synthesis.observer import synthesize

    from .cli_runner import run

    a, b = -arm.A[1, 1], arm.B[1, 0]
    d = synthesize(arm, lam=-2.572, poles=[-20.0, -20.0], binding=False)
    assert np.allclose(d.N, [[-400.0 / b, (a - 40.0) / b]], rtol=1e-9)
    thm2 = next(c for c in d.recheck().checks if c.name.startswith("A + B N Hurwitz"))
    assert thm2.passed and thm2.exact
    v = verify(arm, k=98.0, L=[100.0, 80.0], N=[-10.4, -0.961])
    assert v.theorem2 is True and v.passed
    code, out, _ = run(capsys, "synthesize", "--lambda", "-2.572", "--poles", "-20", "-20", "--no-knee")
    assert code == 0 and "PASSED" in out
