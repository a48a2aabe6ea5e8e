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


# -- issue 18, item 3: the reported beta is the rate the returned gains certify ----------------

Q_PLANT = {  # the plant q (its friction's sector constant: lambda = -0.63763)
    "A": [
        [0.07905956171305975, -0.3322297779215921, 0.7905876903096001, -0.7286087815017119],
        [1.3704509613822728, -0.3268318135795815, 0.1744490523398284, 0.5644801295436509],
        [1.0954886110980548, -0.05060854918240739, -0.1631757240279804, 0.7920625682642312],
        [0.11259415848939928, 0.33924466837779427, 1.0222175389147323, -0.476610761713855],
    ],
    "B": [[0.7060894557043609], [1.290100262075604], [1.189806862113682], [0.12407821291548159]],
    "C": [[-0.4616100858845599, -0.3194081573611295, 0.6133441535782209, -1.5369771222916082]],
    "E": [[0.4129853481111119, -0.8013569624210019, 0.05906075793137003, 0.5190726428851479]],
}
Q_FRICTION = '[friction]\nform = "exp"\nFs = 1.0637630384051833\nFc = 1.0\nvs = 0.1\ndelta = 1.0\nFv = 0.0\n'


def _spr_at(M, B, H, beta) -> bool:
    """T(s - beta) SPR from the definitions (numpy): M + beta I Hurwitz, H B > 0, the tail
    -H (M + beta I) B > 0 and Re T(jw - beta) > 0 at 0 and 6,000 log-spaced frequencies."""
    n = M.shape[0]
    Mb = M + beta * np.eye(n)
    if np.max(np.linalg.eigvals(Mb).real) >= 0 or not (H @ B).item() > 0 or not -(H @ Mb @ B).item() > 0:
        return False
    w0 = float(np.max(np.abs(np.linalg.eigvals(Mb)))) + 1.0
    w = np.concatenate(([0.0], np.geomspace(1e-4 * w0, 1e4 * w0, 6000)))
    Z = 1j * w[:, None, None] * np.eye(n)[None] - Mb[None]
    T = (H[None] @ np.linalg.solve(Z, np.broadcast_to(B.astype(complex), (w.size, n, 1))))[:, 0, 0]
    return bool(np.all(T.real > 0))


def _independent_rate(design) -> float:
    """Supremal decay rate of the design's gains by bisection on _spr_at (to 1e-7 relative)."""
    p, lam = design.plant, design.lam
    k = np.asarray(design.k, float).reshape(1, -1)
    H = p.E - k @ p.C
    M = p.A - np.asarray(design.L) @ p.C - lam * p.B @ H
    lo, hi = 0.0, -float(np.max(np.linalg.eigvals(M).real))
    if _spr_at(M, p.B, H, hi * (1 - 1e-9)):
        return hi
    while hi - lo > 1e-7 * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if _spr_at(M, p.B, H, mid) else (lo, mid)
    return lo


def _assert_beta_is_the_gains_rate(design):
    """beta within rtol below the gains' rate. The grid check is a necessary condition only, so
    the reference can lie above the true supremum (by the grid's resolution), never below."""
    rate = _independent_rate(design)
    rtol = design.stats.rtol
    assert design.beta <= rate * (1 + 1e-6)  # the certificate is real (re-checked independently too)
    assert design.beta >= rate * (1 - rtol), (design.beta, rate)  # and not below what the gains certify
    lo, hi = design.stats.bracket
    assert lo <= hi
    assert rate * (1 - rtol) <= design.stats.exact_rate <= rate * (1 + 1e-6)
    if design.beta_sup is not None:
        assert design.beta_sup >= rate * (1 - 1e-6)


def test_item3_plant_q_reports_the_rate_its_gains_certify(tmp_path):
    """Issue 18 item 3: `synthesize --plant q.toml --no-knee --json` reported beta = 0.24276 with
    stats.bracket starting at 0.24488, the exact rate of the gains found."""
    from frictobs.model.plant import load_plant

    path = tmp_path / "q.toml"
    path.write_text('name = "q"\n' + "".join(f"{k} = {v!r}\n" for k, v in Q_PLANT.items()) + Q_FRICTION)
    plant = load_plant(path)
    assert plant.sector_constant == pytest.approx(-0.63763, abs=1e-5)
    d = synthesize(plant)
    assert d.beta > 0.2448
    _assert_beta_is_the_gains_rate(d)


@pytest.mark.parametrize(("n", "seed"), [(3, 2), (3, 5), (4, 2), (5, 3)])
def test_item3_random_plants_report_their_gains_rate_and_an_ordered_bracket(n, seed):
    """Seeded random plants (frictobs.bench.random_plant, default limits R = 100, K = 1000): the
    reported beta is within rtol of the rate the returned gains certify (independent bisection
    in numpy) and stats.bracket is ordered."""
    from frictobs.bench import random_plant

    pr = random_plant(n, seed)
    d = synthesize(pr.plant, lam=pr.lam)  # (3, 2) certifies by fixed gains at the search's best
    _assert_beta_is_the_gains_rate(d)
