"""Structural tests (frictobs.checks.linsys): the same verdict in any units, and the known cases."""

from __future__ import annotations

import numpy as np
import pytest

from frictobs.checks.linsys import (
    controllability_measure,
    fixed_zeros,
    is_controllable,
    is_observable,
    observability_measure,
    siso_minimality,
)
from frictobs.checks.stability import hurwitz
from frictobs.model.paper import ARM_FV_IN_A, ARM_INERTIA, PAPER_LAMBDA


def _arm_error_system(J_factor: float, k=123.6, L=(128.52, 114.62)):
    """M, B, H of the arm with J, Fv and lambda all scaled by J_factor (the same problem in
    other units of torque): A is unchanged, B = 1/J and lambda B are scaled consistently."""
    J, Fv, lam = ARM_INERTIA * J_factor, ARM_FV_IN_A * J_factor, PAPER_LAMBDA * J_factor
    A = np.array([[0.0, 1.0], [0.0, -Fv / J]])
    B = np.array([[0.0], [1.0 / J]])
    C = np.array([[1.0, 0.0]])
    E = np.array([[0.0, 1.0]])
    H = E - k * C
    M = A - np.array(L).reshape(2, 1) @ C - lam * B @ H
    return A, B, C, M, H


@pytest.mark.parametrize("J_factor", [1e-4 / ARM_INERTIA, 1.0, 300 / ARM_INERTIA, 1e3 / ARM_INERTIA])
def test_units_of_J_do_not_change_the_verdicts(J_factor):
    """J = 1e-4 ... 1e3 (friction scaled with J): the old PBH measure, normalised by
    max(|M|, |B|), said "not controllable" at J = 300; the balanced tests do not care."""
    A, B, C, M, H = _arm_error_system(J_factor)
    ref = _arm_error_system(1.0)
    assert controllability_measure(M, B) == pytest.approx(controllability_measure(ref[3], ref[1]), rel=1e-6)
    assert observability_measure(H, M) == pytest.approx(observability_measure(ref[4], ref[3]), rel=1e-6)
    assert is_controllable(A, B) and is_observable(C, A)
    assert siso_minimality(M, B, H).minimal
    assert hurwitz(M).is_hurwitz


@pytest.mark.parametrize("seed", range(10))
def test_diagonal_state_scaling_and_time_scaling(seed):
    """A change of state units (diagonal, up to 1e+-6) and of the time unit keeps the measure
    within a factor of a few (balancing works in powers of two) and the verdict the same."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(3, 8))
    A, B, C = rng.normal(size=(n, n)), rng.normal(size=(n, 1)), rng.normal(size=(1, n))
    D = np.diag(10.0 ** rng.uniform(-6, 6, n))
    Di = np.linalg.inv(D)
    c = 10.0 ** rng.uniform(-3, 3)
    m0, m1 = controllability_measure(A, B), controllability_measure(c * Di @ A @ D, Di @ B * 1e-7)
    assert 0.2 < m1 / m0 < 5.0
    o0, o1 = observability_measure(C, A), observability_measure(C @ D * 1e4, c * Di @ A @ D)
    assert 0.2 < o1 / o0 < 5.0
    assert siso_minimality(A, B, C).gap == pytest.approx(
        siso_minimality(c * Di @ A @ D, Di @ B, C @ D).gap, rel=1e-4
    )


def test_known_uncontrollable_and_unobservable():
    A = np.diag([-1.0, -2.0, -3.0])
    assert controllability_measure(A, np.array([[1.0], [1.0], [0.0]])) < 1e-12
    assert controllability_measure(np.diag([-1.0, -1.0]), np.array([[1.0], [1.0]])) < 1e-12  # repeated mode
    assert observability_measure(np.array([[0.0, 1.0]]), np.array([[0.0, 1.0], [0.0, 0.0]])) < 1e-12
    m = siso_minimality(A, np.array([[1.0], [1.0], [0.0]]), np.ones((1, 3)))
    assert not m.controllable and m.observable and m.cancellation == pytest.approx(-3.0)
    m = siso_minimality(A, np.ones((3, 1)), np.array([[1.0, 1.0, 0.0]]))
    assert m.controllable and not m.observable


def test_arm_rule_cancellation_is_found():
    """The arm's T(s) = (s + a)/(J (s^2 + b s + c)) loses minimality exactly when
    c = a (b - a) (a zero at -a cancels a pole); the closed form of frictobs.checks.rules."""
    J, Fv, lam, k, l1 = ARM_INERTIA, ARM_FV_IN_A, PAPER_LAMBDA, 98.0, 100.0
    a, b = l1 - k, l1 + (lam + Fv) / J
    l2 = a * (b - a) - (l1 * (lam + Fv) - lam * k) / J
    _, B, _, M, H = _arm_error_system(1.0, k=k, L=(l1, l2))
    m = siso_minimality(M, B, H)
    assert not m.minimal and m.cancellation == pytest.approx(-a, rel=1e-6)
    _, B, _, M, H = _arm_error_system(1.0, k=k, L=(l1, l2 * (1 + 1e-3)))
    assert siso_minimality(M, B, H).minimal


def test_stiff_systems_are_judged_by_their_own_rounding():
    """k = 1e12, L = [2e12, 1e14]: eigenvalues -2e12 and -3.6. A threshold relative to the
    spectral radius called this "not Hurwitz (max Re eig = -3.6)"; it is Hurwitz and minimal."""
    _, B, _, M, H = _arm_error_system(1.0, k=1e12, L=(2e12, 1e14))
    st = hurwitz(M)
    assert st.is_hurwitz and st.abscissa == pytest.approx(-3.58, abs=0.05)
    assert siso_minimality(M, B, H).minimal


def test_hurwitz_verdicts():
    assert hurwitz(np.array([[-1.0, 5.0], [0.0, -2.0]])).verdict == "stable"
    assert hurwitz(np.array([[1e-3, 0.0], [0.0, -2.0]])).verdict == "unstable"
    # an integrator: an eigenvalue exactly at 0 (decided exactly: float cannot)
    st = hurwitz(np.array([[0.0, 1.0], [0.0, -1.0]]))
    assert st.verdict == "marginal" and st.exact and not st.is_hurwitz
    assert "marginal" in hurwitz(np.zeros((2, 2))).describe("M")


@pytest.mark.parametrize("n", [4, 8, 16])
def test_random_controllable_systems_clear_the_threshold(n):
    """The PBH measure of seeded random pairs stays far above PBH_TOL (they are controllable)."""
    from frictobs.checks.linsys import PBH_TOL

    rng = np.random.default_rng(n)
    worst = min(controllability_measure(rng.normal(size=(n, n)), rng.normal(size=(n, 1))) for _ in range(100))
    assert worst > 1e3 * PBH_TOL


def _derivative_plant(seed: int, n: int):
    """A random plant with E = C A and C B = 0: the friction velocity is the derivative of the
    measured output, so the fixed zeros are the zeros of C (sI - A)^-1 B."""
    rng = np.random.default_rng([7, seed])
    A, B, C = rng.normal(size=(n, n)), rng.normal(size=(n, 1)), rng.normal(size=(1, n))
    B = B - C.T * (C @ B).item() / (C @ C.T).item()
    return A, B, C, C @ A


def _transfer_zeros(A, B, C):
    """Zeros of C (sI - A)^-1 B from its numerator polynomial, det(sI - A + B C) - det(sI - A)
    (a rank-one determinant identity): no pencil, no staircase."""
    num = np.poly(A - B @ C) - np.poly(A)
    num = np.trim_zeros(np.where(np.abs(num) > 1e-12 * np.max(np.abs(num)), num, 0.0), "f")
    return np.roots(num)


@pytest.mark.parametrize("seed", range(6))
def test_fixed_zeros_are_the_transfer_zeros_when_E_is_C_A(seed):
    n = 3 + seed % 3
    A, B, C, E = _derivative_plant(seed, n)
    z = np.sort_complex(fixed_zeros(A, B, C, E))
    ref = np.sort_complex(_transfer_zeros(A, B, C))
    assert z.size == n - 2 == ref.size
    assert np.allclose(z, ref, rtol=1e-8, atol=1e-10)


@pytest.mark.parametrize("seed", range(4))
def test_fixed_zeros_in_other_units(seed):
    """States scaled by a diagonal of 1e-3..1e3 and time by 1e4: the zeros scale with time only."""
    A, B, C, E = _derivative_plant(seed, 5)
    z = np.sort_complex(fixed_zeros(A, B, C, E))
    rng = np.random.default_rng(seed)
    D = np.diag(10.0 ** rng.uniform(-3, 3, 5))
    Di = np.linalg.inv(D)
    c = 1e4
    zs = fixed_zeros(c * Di @ A @ D, Di @ B, C @ D * 2.0, c * E @ D * 0.5)
    assert np.allclose(np.sort_complex(zs) / c, z, rtol=1e-7)


@pytest.mark.parametrize("seed", range(10))
def test_generic_plants_have_no_fixed_zero(seed):
    rng = np.random.default_rng([8, seed])
    n = 2 + seed % 6
    A, B, C, E = (rng.normal(size=s) for s in ((n, n), (n, 1), (1, n), (1, n)))
    assert fixed_zeros(A, B, C, E).size == 0


@pytest.mark.parametrize(
    ("A", "verdict"),
    [
        ([[-20.0, 1.0], [0.0, -20.0]], "stable"),  # the double pole of --poles -20 -20
        ([[-1e-3, 1.0, 0.0], [0.0, -1e-3, 1.0], [0.0, 0.0, -1e-3]], "stable"),  # eps^(1/3) ~ 6e-6 moves
        ([[1e-3, 1.0, 0.0], [0.0, 1e-3, 1.0], [0.0, 0.0, 1e-3]], "unstable"),
        ([[0.0, 1.0], [0.0, 0.0]], "marginal"),  # double integrator
        (
            [[0.0, 1.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, -1.0, 0.0]],
            "marginal",
        ),
        ([[0.0, 1.0], [-1.0, -2.0]], "stable"),  # companion of (s + 1)^2
    ],
)
def test_item5_defective_matrices_are_decided_exactly(A, verdict):
    """Jordan blocks (eigenvalues known in closed form) defeat the first-order error bound."""
    st = hurwitz(np.array(A))
    assert st.verdict == verdict and st.exact
    assert st.is_hurwitz is (verdict == "stable")


def test_item5_a_similarity_transformed_jordan_block_is_hurwitz():
    """T J T^-1 with J a 4 x 4 Jordan block at -0.5 (a seeded T): the float eigenvalues scatter
    by eps^(1/4) |A| ~ 1e-4, yet the matrix (within rounding of one with eigenvalue -0.5) is
    Hurwitz; the exact characteristic polynomial decides."""
    rng = np.random.default_rng(18)
    T = rng.normal(size=(4, 4))
    J = -0.5 * np.eye(4) + np.diag(np.ones(3), 1)
    st = hurwitz(T @ J @ np.linalg.inv(T))
    assert st.verdict == "stable" and st.exact
