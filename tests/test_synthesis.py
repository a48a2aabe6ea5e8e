"""Synthesis (Theorem 1 LMIs, maximal decay rate) on the paper's arm, against closed forms."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from frictobs import InfeasibleError, InputError, Plant
from frictobs.model.paper import ARM_FV_IN_A, ARM_INERTIA, PAPER_LAMBDA
from frictobs.model.problem import Binding
from frictobs.synthesis.observer import max_decay_rate, synthesize

from .independent import independent_check

J, FV = ARM_INERTIA, ARM_FV_IN_A


def _recheck(d):
    p = d.plant
    return independent_check(p.A, p.B, p.C, p.E, d.lam, d.L, d.k, d.certificate.P, d.beta)


@pytest.mark.parametrize("lam", [0.0, 0.5, PAPER_LAMBDA, -10.0])
@pytest.mark.parametrize("R", [1.0, 10.0, 100.0, 1000.0])
def test_arm_reaches_the_disk_radius(arm, lam, R):
    """Where the disk binds the supremum is R (closed form): beta >= 0.99 R, a proven bound, the
    limits met, the certificate re-checked independently. Where |k| <= K binds instead
    (lambda = -10, R = 1000: K + (lambda + Fv)/J = 618.4 < R), 99 % of that closed form."""
    K = 1e5 if R == 1000.0 and lam != -10.0 else 1000.0
    d = synthesize(arm, lam=lam, max_pole_radius=R, max_k=K)
    sup = min(R, K + (lam + FV) / J)
    assert 0.99 * sup <= d.beta < sup
    assert d.beta_sup is not None and d.beta_sup >= d.beta
    assert d.binding in (Binding.POLE_RADIUS, Binding.K)
    assert np.max(np.abs(d.observer_poles)) < R and np.max(np.abs(d.k)) <= K
    assert d.recheck().passed
    assert _recheck(d) == []


@pytest.mark.parametrize("K", [150.0, 200.0, 400.0])
def test_arm_k_limit_reaches_its_closed_form(arm, K):
    sup = K + (PAPER_LAMBDA + FV) / J
    d = synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=None, max_k=K)
    assert 0.99 * sup < d.beta < sup
    assert d.beta_sup == pytest.approx(sup, rel=1e-12) and d.binding is Binding.K
    assert d.stats.solves <= 10
    assert _recheck(d) == []


@pytest.mark.parametrize("factor", [1e-4 / ARM_INERTIA, 1e-2, 1.0, 1e3 / ARM_INERTIA])
def test_the_same_problem_in_other_units(arm, factor):
    """J, the friction and lambda scaled together (torque in other units): beta / R is the same."""
    p = Plant(A=arm.A, B=arm.B / factor, C=arm.C, E=arm.E, name="arm in other units")
    d = synthesize(p, lam=PAPER_LAMBDA * factor, max_pole_radius=100.0, max_k=1000.0, binding=False)
    assert 0.99 <= d.beta / 100.0 < 1.0
    assert d.recheck().passed


def test_two_outputs(arm):
    """The arm measuring position and velocity (C = I): k is a row of two."""
    p = Plant(A=arm.A, B=arm.B, C=np.eye(2), E=arm.E, friction=arm.friction, name="arm, C = I")
    d = synthesize(p, lam=PAPER_LAMBDA, max_pole_radius=100.0, max_k=1000.0)
    assert d.k.shape == (2,) and d.L.shape == (2, 2)
    assert 0.99 * 100.0 <= d.beta < 100.0
    assert d.recheck().passed and _recheck(d) == []


def test_few_solves_on_the_arm(arm):
    d = synthesize(arm, lam=PAPER_LAMBDA)
    assert d.stats.solves <= 10 and d.stats.search_solves <= 8
    assert d.stats.bracket[0] >= 0.999 * 100.0


@pytest.mark.parametrize("path", ["direct", "dpp", "rebuild"])
def test_solve_paths_agree(arm, path):
    d = synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=100.0, max_k=1000.0, path=path, binding=False)
    assert 99.0 < d.beta < 100.0


def test_decay_fraction_trades_beta_for_alpha(arm):
    fast = synthesize(arm, lam=PAPER_LAMBDA, binding=False)
    slow = synthesize(arm, lam=PAPER_LAMBDA, binding=False, decay_fraction=0.8)
    assert slow.beta == pytest.approx(0.8 * fast.beta, rel=0.02)
    assert slow.alpha < fast.alpha / 3


def test_default_feedback_places_poles(arm):
    d = synthesize(arm, lam=PAPER_LAMBDA, binding=False)
    np.testing.assert_allclose(np.sort(d.controller_poles.real), [-24.0, -20.0], rtol=1e-9)
    d2 = synthesize(arm, lam=PAPER_LAMBDA, binding=False, N=[[-8.0, -0.9]])
    np.testing.assert_array_equal(d2.N, [[-8.0, -0.9]])


def test_max_k_below_spr_requirement_is_declined_with_the_closed_form(arm):
    """SPR needs k > -(lambda + Fv)/J = 95.88 for lambda = -2.572 (C B = 0: a closed form)."""
    with pytest.raises(
        InfeasibleError, match=r"`max_k` = 90 is below what SPR needs \(\|k\| > 95\.88"
    ) as info:
        synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=None, max_k=90.0)
    assert "closed form" in str(info.value)


def test_negative_EB_is_structurally_infeasible():
    p = Plant(A=[[0, 1], [0, -1.0]], B=[[0], [-1.0]], C=[[1, 0]], E=[[0, 1]])
    with pytest.raises(InfeasibleError, match="E B"):
        synthesize(p, lam=-1.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"max_pole_radius": None, "max_k": None}, "unbounded without limits"),
        ({"max_pole_radius": -1.0}, "must be positive"),
        ({"max_k": float("nan")}, "finite"),
        ({"max_k": 1e308}, "double precision"),
        ({"max_pole_radius": True}, "max_pole_radius must be a real number"),
        ({"poles": [-1.0, 2.0]}, "negative real part"),
        ({"poles": [-1.0]}, "need 2 closed-loop poles"),
        ({"poles": "-1 -2"}, "list of 2 numbers"),
        ({"N": [[1.0, 2.0, 3.0]]}, "N must have shape"),
        ({"lam": float("nan")}, "finite"),
        ({"lam": "-2.5"}, "number"),
        ({"lam": -1e308}, "double precision"),
        ({"decay_fraction": 0.0}, "decay_fraction"),
        ({"decay_fraction": "x"}, "decay_fraction"),
    ],
)
def test_bad_requests(arm, kwargs, match):
    with pytest.raises(InputError, match=match):
        synthesize(arm, **{"lam": PAPER_LAMBDA, **kwargs})


def test_unstable_N_is_declined(arm):
    with pytest.raises(InfeasibleError, match="not Hurwitz"):
        synthesize(arm, lam=PAPER_LAMBDA, N=[[8.0, 0.0]])


def test_max_decay_rate_bracket(arm):
    lo, hi = max_decay_rate(arm, lam=PAPER_LAMBDA, max_pole_radius=50.0, max_k=1e5)
    assert 0.999 * 50.0 <= lo < hi <= 50.0


@settings(max_examples=30, deadline=None, derandomize=True)
@given(r=st.floats(20.0, 500.0), K=st.floats(50.0, 5000.0), lam=st.floats(-4.0, 1.0))
def test_property_arm_designs_verify_and_respect_closed_form_bounds(arm, r, K, lam):
    """Every returned arm design verifies, respects its limits and the closed-form bound
    beta < min(r, K + (lambda + Fv)/J), reaching 99 % of it; a declined request is one the
    closed form forbids (K at most what SPR needs)."""
    kmin = -(lam + FV) / J
    try:
        d = synthesize(arm, lam=lam, max_pole_radius=r, max_k=K, rtol=1e-3, binding=False)
    except InfeasibleError as exc:
        assert kmin * (1 + 1e-9) >= K, str(exc)
        return
    sup = min(r, K + (lam + FV) / J)
    assert d.recheck().passed and _recheck(d) == []
    assert 0.99 * sup <= d.beta < sup
    assert np.max(np.abs(d.k)) <= K and np.max(np.abs(d.observer_poles)) < r


def _zeros_of_the_position_channel(plant):
    """Zeros of C (sI - A)^-1 B from the numerator det(sI - A + B C) - det(sI - A)."""
    num = np.poly(plant.A - plant.B @ plant.C) - np.poly(plant.A)
    num = np.trim_zeros(np.where(np.abs(num) > 1e-12 * np.max(np.abs(num)), num, 0.0), "f")
    return np.roots(num)


@pytest.mark.parametrize(("modes", "seed"), [(1, 0), (1, 1), (3, 0), (3, 1)])
def test_flexible_arm_reaches_its_anti_resonance(modes, seed):
    """Collocated flexible arm (E = C A): the slowest anti-resonance z of C (sI - A)^-1 B is a
    zero of T(s) for every gain, so beta < -Re z; the synthesis reaches 99 % of it, says so
    (proven bound, binding: the plant), in few solves."""
    from frictobs.bench import flexible_arm

    pr = flexible_arm(modes, seed)
    p = pr.plant
    assert np.allclose(p.E, p.C @ p.A, rtol=0, atol=0) and np.all(p.C @ p.B == 0)
    bound = float(np.min(-_zeros_of_the_position_channel(p).real))
    d = synthesize(p, lam=pr.lam, max_pole_radius=100.0, max_k=1000.0)
    assert d.beta >= 0.99 * bound
    assert d.beta_sup == pytest.approx(bound, rel=1e-6)
    assert "invariant zero" in d.upper_bound.source
    assert d.binding is Binding.PLANT
    assert d.stats.solves <= 12
    assert d.recheck().passed and _recheck(d) == []


def test_flexible_arm_gains_never_beat_the_fixed_zero():
    """Independent of the synthesis: perturbed gains, decided by the exact SPR test, never
    certify a rate at or above -Re z."""
    from frictobs.bench import flexible_arm
    from frictobs.checks.verification import verify

    pr = flexible_arm(1, 1)
    bound = float(np.min(-_zeros_of_the_position_channel(pr.plant).real))
    d = synthesize(pr.plant, lam=pr.lam, max_pole_radius=100.0, max_k=1000.0, binding=False)
    rng = np.random.default_rng(3)
    rates = []
    for _ in range(40):
        L = d.L * (1 + 0.1 * rng.uniform(-1, 1, size=d.L.shape))
        k = d.k * (1 + 0.1 * rng.uniform(-1, 1))
        v = verify(pr.plant, k=k, L=L, lam=pr.lam, certificate=False)
        if v.theorem1:
            rates.append(v.beta_sup)
    assert len(rates) >= 10
    assert max(rates) < bound


def test_a_right_half_plane_fixed_zero_is_refused_without_a_solve(monkeypatch):
    """C (sI - A)^-1 B = (s - 1) / (s^3 + 2 s^2 + s + 1), E = C A: T(s) has the zero s = 1 for
    every gain, so no design exists; the refusal needs no solver."""
    from frictobs.synthesis.solve import LMISolver

    def no_solve(*args, **kwargs):
        raise AssertionError("the solver was called")

    monkeypatch.setattr(LMISolver, "solve", no_solve)
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -1.0, -2.0]])
    B = np.array([[0.0], [0.0], [1.0]])
    C = np.array([[-1.0, 1.0, 0.0]])
    plant = Plant(A=A, B=B, C=C, E=C @ A, name="non-minimum phase")
    expected = r"invariant zero .* at 1 is a zero of T\(s\) for every L and k"
    with pytest.raises(InfeasibleError, match=expected):
        synthesize(plant, lam=-1.0)
