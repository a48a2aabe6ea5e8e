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


# -- issue 18, item 8: the output-feedback passivity index --------------------------------------
def _independent_ofp_index(A, B, C, E, L, k) -> float:
    """rho* = sup{rho : A - L C + rho B H Hurwitz and Re(1/T_0(jw)) > rho for all w}, with
    T_0(s) = H (sI - A + L C)^-1 B: plain numpy on a dense grid refined by golden section.
    Positive feedback rho around T_0 gives T_0 / (1 - rho T_0), whose real part is positive
    exactly when Re T_0 > rho |T_0|^2, i.e. Re(1/T_0) > rho, and whose poles are
    eig(A - L C + rho B H)."""
    A, B, C, E, L = (np.asarray(x, float) for x in (A, B, C, E, L))
    k = np.asarray(k, float).reshape(1, -1)
    H = E - k @ C
    A0 = A - L @ C
    n = A.shape[0]

    def f(logw: float) -> float:
        T = (H @ np.linalg.solve(1j * 10.0**logw * np.eye(n) - A0, B)).item()
        return (1.0 / T).real

    grid = np.linspace(-4.0, 7.0, 4001)
    vals = np.array([f(x) for x in grid])
    i = int(np.argmin(vals))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    g = (math.sqrt(5.0) - 1.0) / 2.0
    for _ in range(200):  # golden section on the bracket around the grid minimum
        a, b = hi - g * (hi - lo), lo + g * (hi - lo)
        if f(a) < f(b):
            hi = b
        else:
            lo = a
    T0 = (H @ np.linalg.solve(-A0, B)).item()  # w = 0
    rho = min(f(0.5 * (lo + hi)), (1.0 / T0).real)
    below = A0 + (rho - 1e-6 * max(abs(rho), 1.0)) * B @ H
    assert np.max(np.linalg.eigvals(below).real) < 0  # the Hurwitz condition holds below rho
    return rho


def _p3():
    from frictobs.model.paper import TABLE_I
    from frictobs.model.plant import Plant

    return Plant(
        A=[[0, 1, 0], [0, -3, 1], [0, -1, -5]], B=[[0], [38.46153846153846], [0]], C=[[1, 0, 0]],
        E=[[0, 1, 0]], friction=TABLE_I, name="p3",
    )  # fmt: skip


@pytest.mark.parametrize(
    ("which", "k", "L", "lam"),
    [
        ("arm", [98.0], [100.0, 80.0], PAPER_LAMBDA),  # Theorem 1 holds
        ("arm", [98.0], [100.0, 80.0], -5.0),  # fails: lambda below -rho
        ("arm", [150.0], [160.0, 900.0], -1.0),
        ("arm", [60.0], [75.0, 400.0], -3.0),  # fails
        ("p3", [101.38659862501954], [106.01133665798753, 212.88014206609606, -100.24187322907763], None),
        ("p3", [40.0], [60.0, 300.0, -50.0], -3.5),
    ],
)
def test_item8_passivity_index_matches_an_independent_computation(arm, which, k, L, lam):
    plant = arm if which == "arm" else _p3()
    v = verify(plant, k=k, L=L, lam=lam, certificate=False)
    expected = _independent_ofp_index(plant.A, plant.B, plant.C, plant.E, np.reshape(L, (-1, 1)), k)
    assert v.passivity_index == pytest.approx(expected, rel=1e-6)
    if v.theorem1:
        assert v.passivity_index == pytest.approx(-v.lambda_robust, rel=1e-9)
    else:
        assert v.lam <= -v.passivity_index  # Theorem 1 fails exactly below -rho
        assert verify(plant, k=k, L=L, lam=-v.passivity_index * (1 - 1e-6), certificate=False).theorem1


def test_item8_verify_prints_the_passivity_index_when_theorem1_fails(capsys):
    from .cli_runner import run

    code, out, _ = run(capsys, "verify", "--k", "98", "--L", "100", "80", "--lambda", "-5")
    assert code == 1 and "Theorem 1    NO" in out
    # the arm's closed form: rho = k J + Fv (k > -(lambda + Fv) / J solved for lambda)
    rho = NOMINAL_K[0] * ARM_INERTIA + ARM_FV_IN_A
    assert f"rho = {rho:.6g} N m s/rad; Theorem 1 would hold for lambda > {-rho:.6g}" in out
