"""The state-feedback gain N of Theorem 2 (frictobs.synthesis.feedback): placement, LQR, defaults."""

from __future__ import annotations

import numpy as np
import pytest

from frictobs.checks.certificate import hurwitz_check
from frictobs.errors import InfeasibleError, InputError
from frictobs.model.paper import ARM_FV_IN_A
from frictobs.synthesis.feedback import default_feedback, lqr, place


@pytest.mark.parametrize("seed", range(20))
def test_place_agrees_with_python_control(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    A, B = rng.normal(size=(n, n)), rng.normal(size=(n, 1))
    poles = -np.sort(rng.uniform(0.5, 5.0, size=n))
    N1 = place(A, B, poles)
    N2 = place(A, B, poles, method="python-control")
    np.testing.assert_allclose(N1, N2, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(A + B @ N1).real), np.sort(poles), rtol=1e-7)


def test_repeated_and_complex_poles(arm):
    N = place(arm.A, arm.B, [-10.0, -10.0])
    np.testing.assert_allclose(np.linalg.eigvals(arm.A + arm.B @ N), [-10.0, -10.0], atol=1e-4)
    N = place(arm.A, arm.B, [-10 + 5j, -10 - 5j])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(arm.A + arm.B @ N)), [-10 - 5j, -10 + 5j])


@pytest.mark.parametrize("seed", range(30))
def test_default_feedback_is_always_hurwitz(seed):
    """Fast default poles (bandwidth 200 rad/s) on random plants up to n = 8: the placement
    is checked, and the LQR fallback never leaves A + B N unstable (Ackermann's formula did)."""
    rng = np.random.default_rng(100 + seed)
    n = int(rng.integers(2, 9))
    A, B = rng.normal(size=(n, n)), rng.normal(size=(n, 1))
    N, how = default_feedback(A, B, 200.0)
    assert how in ("place (scipy)", "lqr")
    assert hurwitz_check(A, B, N).passed


@pytest.mark.parametrize(
    ("poles", "match"),
    [("-1 -2", "list"), ([[-1.0], [-2.0]], "flat"), ([-1.0], "need 2"), ([-1.0, 2.0], "negative real part"),
     ([-1 + 1j, -2.0], "conjugate"), ([float("nan"), -1.0], "finite")],
)  # fmt: skip
def test_bad_poles(arm, poles, match):
    with pytest.raises(InputError, match=match):
        place(arm.A, arm.B, poles)


def test_inaccurate_placement_is_an_error():
    """A chain of 8 integrators with poles at -1e4: the achieved poles miss the requested ones."""
    n = 8
    A = np.diag(np.ones(n - 1), 1)
    B = np.zeros((n, 1))
    B[-1] = 1e-6
    with pytest.raises(InfeasibleError, match="inaccurate"):
        place(A, B, -1e4 * (1 + 0.01 * np.arange(n)), method="ackermann")


def test_paper_N_is_hurwitz_iff_n1_negative_and_n2_below_Fv(arm):
    """Section V.B: A + B N Hurwitz iff n1 < 0 and n2 < Fv (Fv = 0.079 in A)."""
    rng = np.random.default_rng(1)
    for n1, n2 in rng.uniform(-1, 1, size=(2000, 2)) * np.array([10.0, 0.2]):
        if abs(n1) < 1e-6 or abs(n2 - ARM_FV_IN_A) < 1e-6:
            continue  # marginal: the verdict is "undecided", not Hurwitz
        assert hurwitz_check(arm.A, arm.B, np.array([[n1, n2]])).passed == (n1 < 0 and n2 < ARM_FV_IN_A)


def test_lqr_is_stabilising(arm):
    N = lqr(arm.A, arm.B, np.diag([100.0, 1.0]), 1e-2)
    assert np.all(np.linalg.eigvals(arm.A + arm.B @ N).real < 0)
