"""The state-feedback gain N of Theorem 2 (frictobs.synthesis.feedback): placement, LQR, defaults."""

from __future__ import annotations

import numpy as np
import pytest

from frictobs.checks.recheck import hurwitz_check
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
    assert how in ("place", "lqr")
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


# -- issue 18, item 18: pole placement without scipy.signal -------------------------------------
@pytest.mark.parametrize("seed", range(40))
def test_item18_own_placement_matches_scipy_place_poles(seed):
    """The numpy eigenvector method against scipy.signal.place_poles (real and complex poles,
    n = 1 to 8): the same unique gain, the poles achieved."""
    from scipy.signal import place_poles

    rng = np.random.default_rng([18, seed])
    n = int(rng.integers(1, 9))
    A, B = rng.normal(size=(n, n)), rng.normal(size=(n, 1))
    poles = list(-rng.uniform(0.5, 5.0, size=n))
    for i in range(0, n - 1, 2):
        if rng.uniform() < 0.5:  # a conjugate pair in place of two real poles
            re, im = -rng.uniform(0.5, 5.0), rng.uniform(0.1, 3.0)
            poles[i : i + 2] = [re + 1j * im, re - 1j * im]
    poles = np.array(poles, dtype=complex)
    K = place_poles(A, B, poles).gain_matrix
    try:
        N = place(A, B, poles)
    except InfeasibleError:  # refused as inaccurate: then scipy's gain misses the poles as far
        achieved = np.sort_complex(np.linalg.eigvals(A - B @ K))
        assert np.max(np.abs(achieved - np.sort_complex(poles)) / np.abs(poles)) > 1e-6
        return
    np.testing.assert_allclose(N, -K, rtol=1e-7, atol=1e-9 * np.abs(K).max())
    got = np.sort_complex(np.linalg.eigvals(A + B @ N))
    np.testing.assert_allclose(got, np.sort_complex(poles), rtol=1e-6)
    assert place(A, B, poles, method="scipy") == pytest.approx(N, rel=1e-7, abs=1e-9 * np.abs(K).max())


def test_item18_placement_of_the_arm_by_closed_form(arm):
    """For the arm (x = [position, velocity]) A + B N has the characteristic polynomial
    s^2 - (a22 + b n2) s - (a21 + b n1): poles -20, -24 give n1 = -(480 + a21) / b and
    n2 = -(44 + a22) / b."""
    a21, a22, b = arm.A[1, 0], arm.A[1, 1], arm.B[1, 0]
    N = place(arm.A, arm.B, [-20.0, -24.0])
    np.testing.assert_allclose(N, [[-(480.0 + a21) / b, -(44.0 + a22) / b]], rtol=1e-12)
