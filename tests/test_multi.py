"""Issue 22 item 2 (first part): synthesis and verification for p friction elements.

The references here share no code with frictobs' multi-friction modules: the eigenvalue checks
of the LMI with the returned (P, Theta) are plain numpy, and the reference synthesis is its own
cvxpy LMI (P >= I, no margin variable, no scaling, a fixed margin on the strict inequalities)
bisected on beta.
"""

from __future__ import annotations

import json
import statistics

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import frictobs
from frictobs.checks.multi import check_multi
from frictobs.errors import InfeasibleError, InputError, ShapeError, StructureError
from frictobs.model.multi import MultiPlant, two_mass_drive
from frictobs.synthesis.multi import synthesize_multi, verify_multi

from .reference_multi import reference_beta

R, KMAX = 100.0, 1000.0


def _own_check(A, B, C, E, lambdas, L, K, P, theta, beta, *, radius=None, kmax=None):
    """Plain-numpy decision of the certificate: eigenvalues of P, Theta, Q and M."""
    Lam = np.diag(lambdas)
    H = E - K @ C
    M = A - L @ C - B @ Lam @ H
    P = 0.5 * (P + P.T)
    scale = np.linalg.norm(np.abs(B).T @ np.abs(P)) + np.linalg.norm(
        np.diag(theta) @ (np.abs(E) + np.abs(K) @ np.abs(C))
    )
    assert np.linalg.norm(B.T @ P - np.diag(theta) @ H) <= 1e-9 * scale
    assert np.min(theta) > 0
    d = 1.0 / np.sqrt(np.diag(P))
    Pe = P * d[:, None] * d[None, :]
    assert np.linalg.eigvalsh(Pe)[0] > 1e-12
    Q = -(P @ M + M.T @ P + 2 * beta * P) * d[:, None] * d[None, :]
    assert np.linalg.eigvalsh(0.5 * (Q + Q.T))[0] > 0
    if radius is not None:
        assert np.max(np.abs(np.linalg.eigvals(M))) < radius
    if kmax is not None:
        assert np.max(np.abs(K)) <= kmax
    return M


def _random_plant(seed: int, p: int, m: int) -> MultiPlant:
    rng = np.random.default_rng(seed)
    n = 4
    while True:
        G = rng.standard_normal((n, n))
        A = G - (np.max(np.linalg.eigvals(G).real) + 0.5) * np.eye(n)
        B = rng.standard_normal((n, p))
        E = rng.standard_normal((p, n))
        eb = np.einsum("ij,ji->i", E, B)
        if np.min(np.abs(eb)) < 0.2:
            continue
        E = E * np.sign(eb)[:, None]
        C = rng.standard_normal((m, n))
        lambdas = -rng.uniform(0.1, 1.0, p)
        try:
            return MultiPlant(A=A, B=B, C=C, E=E, lambdas=lambdas, name=f"random {seed}")
        except StructureError:
            continue


def test_issue22_item2_p1_reduces_to_the_paper_lmi():
    """The arm (lambda = -2.572, R = 100, K = 1000): the p-element LMI posed for p = 1
    (``formulation="multi"``; by default a p = 1 plant takes the p = 1 path) gives the p = 1
    synthesis's beta to the search tolerance, below the closed-form bound R, and its gains."""
    arm = frictobs.rotating_arm()
    one = frictobs.synthesize(arm, lam=-2.572)
    multi = synthesize_multi(MultiPlant.from_plant(arm, -2.572), formulation="multi")
    assert multi.recheck().passed
    assert multi.beta < R and one.certificate.beta < R
    assert abs(multi.beta / one.certificate.beta - 1) <= 1.5e-3
    np.testing.assert_allclose(multi.L, one.gains.L, rtol=0.02)
    np.testing.assert_allclose(multi.K.ravel(), one.gains.k, rtol=0.02)
    _own_check(arm.A, arm.B, arm.C, arm.E, [-2.572], multi.L, multi.K, multi.P, multi.theta, multi.beta,
               radius=R, kmax=KMAX)  # fmt: skip


def test_issue22_item2_two_mass_drive_certified_diagonal_and_scalar():
    """Two-mass drive (both encoders): a design re-checked by eigenvalues here; the scalar
    multiplier is a restriction, so it certifies at most the diagonal's beta (to the search
    tolerance). Both are printed (pytest -s)."""
    plant = two_mass_drive()
    diag = synthesize_multi(plant)
    scal = synthesize_multi(plant, multiplier="scalar")
    print(f"two-mass drive: beta diagonal = {diag.beta:.6g}, scalar = {scal.beta:.6g} 1/s")
    for d in (diag, scal):
        assert d.recheck().passed
        _own_check(plant.A, plant.B, plant.C, plant.E, plant.lambdas, d.L, d.K, d.P, d.theta, d.beta,
                   radius=R, kmax=KMAX)  # fmt: skip
    assert np.ptp(scal.theta / np.max(scal.theta)) == 0.0
    assert scal.beta <= diag.beta * (1 + 1e-3)
    # C B = 0, so B'P = Theta H gives the velocity block of P in closed form: P22 = theta_1 Jm,
    # P44 = theta_2 Jl, P24 = 0. The scalar multiplier fixes P22 / P44 = Jm / Jl (the kinetic
    # energy's weighting), which this drive's best certificates do not need to leave.
    for d in (diag, scal):
        vel = d.P[np.ix_([1, 3], [1, 3])]
        np.testing.assert_allclose(
            vel, np.diag(d.theta * [0.01, 0.05]), rtol=1e-9, atol=1e-12 * np.abs(vel).max()
        )
    assert 0.99 * R <= diag.beta < R  # the disk binds: at most R (closed form), within 1 % of it
    data = diag.to_dict()
    assert data["multiplier"] == "diagonal" and len(data["theta"]) == 2


def test_issue22_item2_motor_encoder_only_has_a_fixed_zero():
    """With the motor's encoder only, [[-A, B], [C, 0], [E, 0]] is singular at s = 0 (the load
    angle held by the two friction torques): no decay rate can be certified, and the synthesis
    says so."""
    plant = two_mass_drive(encoders="motor")
    ks = 20.0
    x, u = np.array([0, 0, 1.0, 0]), np.array([ks, -ks])  # A x = B u, C x = 0, E x = 0
    np.testing.assert_allclose(plant.A @ x, plant.B @ u, atol=1e-12)
    assert not np.any(plant.C @ x) and not np.any(plant.E @ x)
    with pytest.raises(InfeasibleError, match="fixed zero at s = 0"):
        synthesize_multi(plant)


def test_issue22_item2_verify_finds_theta_for_given_gains():
    """verify_multi on a design's gains certifies nearly its rate, at most -max Re eig M."""
    plant = two_mass_drive()
    d = synthesize_multi(plant)
    v = verify_multi(plant, d.L, d.K)
    M = _own_check(plant.A, plant.B, plant.C, plant.E, plant.lambdas, v.L, v.K, v.P, v.theta, v.beta)
    assert 0.99 * d.beta <= v.beta < -np.max(np.linalg.eigvals(M).real)


def _ratios(cases):
    """Ratios of the package's beta to the reference's; a plant the package refuses counts only
    when the reference finds no feasible point either (then no ratio)."""
    out = []
    for seed, p, m in cases:
        plant = _random_plant(seed, p, m)
        ref = reference_beta(plant.A, plant.B, plant.C, plant.E, plant.lambdas, R, KMAX)
        try:
            d = synthesize_multi(plant)
        except InfeasibleError:
            print(f"seed {seed} p = {p} m = {m}: refused, reference {ref:.5g}")
            assert ref == 0.0
            continue
        _own_check(plant.A, plant.B, plant.C, plant.E, plant.lambdas, d.L, d.K, d.P, d.theta, d.beta,
                   radius=R, kmax=KMAX)  # fmt: skip
        out.append(d.beta / ref)
        print(
            f"seed {seed} p = {p} m = {m}: beta = {d.beta:.5g}, reference {ref:.5g}, ratio {d.beta / ref:.4f}"
        )
    return out


def test_issue22_item2_random_plants_match_the_reference():
    """Seeded random plants, p = 2 and 3, C of one and two rows: every design re-checked here,
    and the package's beta against the reference bisection (median ratio >= 0.99)."""
    ratios = _ratios([(7, 2, 1), (1, 2, 2), (1, 3, 2)])
    assert len(ratios) == 3
    assert statistics.median(ratios) >= 0.99


def test_issue22_item2_scalar_multiplier_certifies_less_on_random_plants():
    """Where the elements' directions are not decoupled, one multiplier for all elements is a
    real restriction: on these seeded plants the scalar Theta = theta I certifies a clearly
    smaller rate (its search found no certified point at 95 % of the diagonal's) or none."""
    for seed, p, m in ((7, 2, 1), (8, 3, 2)):
        plant = _random_plant(seed, p, m)
        diag = synthesize_multi(plant)
        try:
            scal = synthesize_multi(plant, multiplier="scalar")
        except InfeasibleError:
            print(f"seed {seed}: diagonal {diag.beta:.5g}, scalar none")
            continue
        print(
            f"seed {seed}: diagonal {diag.beta:.5g}, scalar {scal.beta:.5g} "
            f"(its search's upper end {scal.search_hi:.5g})"
        )
        assert scal.recheck().passed
        assert scal.search_hi < 0.95 * diag.beta


@pytest.mark.slow
def test_issue22_item2_random_plants_match_the_reference_many():
    ratios = _ratios([(s, p, m) for s in range(2, 9) for p in (2, 3) for m in (1, 2)])
    assert len(ratios) >= 10
    assert statistics.median(ratios) >= 0.99


def test_issue22_item2_bad_input_is_refused():
    A = np.diag([-1.0, -2.0])
    with pytest.raises(StructureError, match="E_i B_i must be > 0"):
        MultiPlant(A=A, B=[[1.0], [1.0]], C=[[1.0, 0.0]], E=[[-1.0, 0.0]], lambdas=[-1.0])
    with pytest.raises(ShapeError, match="lambdas must have 1 entries"):
        MultiPlant(A=A, B=[[1.0], [1.0]], C=[[1.0, 0.0]], E=[[1.0, 0.0]], lambdas=[-1.0, 2.0])
    with pytest.raises(InputError, match="must be a frictobs MultiPlant"):
        synthesize_multi(frictobs.rotating_arm())
    with pytest.raises(InputError, match="multiplier must be"):
        synthesize_multi(two_mass_drive(), multiplier="full")
    with pytest.raises(InputError, match="max_pole_radius or max_k"):
        synthesize_multi(two_mass_drive(), max_pole_radius=None, max_k=None)
    with pytest.raises(InputError, match="decay_fraction must be"):
        synthesize_multi(two_mass_drive(), decay_fraction=0.0)
    with pytest.raises(InputError, match="encoders must be"):
        two_mass_drive(encoders="load")


def test_issue22_item2_recheck_refuses_tampered_certificates():
    """The re-check can fail: each defect injected into a certified design is caught by its check."""
    plant = two_mass_drive()
    d = synthesize_multi(plant)
    args = (plant, d.L, d.K, d.P, d.theta, d.beta)
    assert check_multi(*args, max_pole_radius=R, max_k=KMAX).passed

    def failures(*a, **kw):
        return " ".join(check_multi(*a, **kw).failures)

    assert "min theta_i" in failures(plant, d.L, d.K, d.P, -d.theta, d.beta)
    assert "B'P = Theta H" in failures(plant, d.L, d.K, d.P, d.theta * [1.0, 1.001], d.beta)
    assert "lambda_min(-(PM" in failures(plant, d.L, d.K, d.P, d.theta, 1.01 * R)
    assert "lambda_min(P)" in failures(plant, d.L, d.K, -d.P, -d.theta, d.beta)
    assert "max |eig M|" in failures(*args, max_pole_radius=99.0)
    assert "max |K_ij|" in failures(*args, max_k=100.0)
    assert "shapes" in failures(plant, d.L, d.K[:1], d.P, d.theta, d.beta)
    assert "finite" in failures(plant, d.L, d.K, d.P, d.theta, float("nan"))


def test_issue22_item2_from_plant_and_results_travel_as_json():
    arm = frictobs.rotating_arm()
    one = MultiPlant.from_plant(arm)
    assert one.p == 1 and one.lambdas[0] == arm.sector_constant
    d = synthesize_multi(two_mass_drive(), max_pole_radius=50.0)
    data = json.loads(json.dumps(d.to_dict()))
    assert data["beta"] == d.beta and data["upper_bound"] == 50.0
    np.testing.assert_array_equal(np.array(data["K"]), d.K)
    assert d.beta < 50.0


def test_issue22_item2_verify_refuses_gains_without_decay():
    """L = 0, K = 0: M = A - B Lambda E has the frictions' negative slopes as damping (lambda_1 =
    -0.6 against 0.025 N m s/rad of viscous damping on the motor), so it is not Hurwitz."""
    plant = two_mass_drive()
    M = plant.A - plant.B @ np.diag(plant.lambdas) @ plant.E
    assert np.max(np.linalg.eigvals(M).real) > 0
    with pytest.raises(InfeasibleError, match="not Hurwitz"):
        verify_multi(plant, np.zeros((4, 2)), np.zeros((2, 2)))
    with pytest.raises(ShapeError, match="K must have shape"):
        verify_multi(plant, np.zeros((4, 2)), np.zeros((2, 1)))


def test_issue22_item2_gain_limit_alone_has_no_proven_bound():
    """|K_ij| <= 60 without a disk: the search finds its upper end by doubling, and no proven
    bound is claimed. The rate is a regression pin (the package's own value, both multipliers)."""
    plant = two_mass_drive()
    for multiplier in ("diagonal", "scalar"):
        d = synthesize_multi(plant, max_pole_radius=None, max_k=60.0, multiplier=multiplier)
        assert d.upper_bound is None and d.upper_bound_source == "not known"
        assert d.beta <= d.search_hi <= d.beta * (1 + 1e-3)
        assert np.max(np.abs(d.K)) <= 60.0
        assert d.beta == pytest.approx(2.4986, rel=2e-3)  # regression pin


def test_issue22_item2_p1_conditioned_design_matches_the_paper_synthesis():
    """decay_fraction = 0.5 on the arm: the best-conditioned certificate of the multi synthesis
    has the p = 1 synthesis's rate and overshoot alpha = sqrt(cond P) (eq. 15) to 1 %."""
    arm = frictobs.rotating_arm()
    one = frictobs.synthesize(arm, lam=-2.572, decay_fraction=0.5)
    multi = synthesize_multi(MultiPlant.from_plant(arm, -2.572), decay_fraction=0.5, formulation="multi")
    assert multi.recheck().passed
    assert abs(multi.beta / one.certificate.beta - 1) <= 1.5e-3
    assert multi.alpha == pytest.approx(one.certificate.alpha, rel=0.01)
    ev = np.linalg.eigvalsh(multi.P)
    assert multi.alpha == pytest.approx(np.sqrt(ev[-1] / ev[0]), rel=1e-12)
    _own_check(arm.A, arm.B, arm.C, arm.E, [-2.572], multi.L, multi.K, multi.P, multi.theta, multi.beta,
               radius=R, kmax=KMAX)  # fmt: skip


def test_issue22_item2_p1_verify_matches_the_frequency_domain_rate():
    """Table II's gains on the arm: the rate verify_multi certifies with its (P, theta) is, to its
    search tolerance, the supremum of the beta with T(s - beta) SPR (KYP), computed by the p = 1
    frequency-domain test (frictobs.checks.spr, a different method: no LMI), and not above it."""
    from frictobs.checks.spr import max_spr_decay_rate
    from frictobs.model.paper import NOMINAL_K, NOMINAL_L

    arm = MultiPlant.from_plant(frictobs.rotating_arm(), -2.572)
    L, K = np.array(NOMINAL_L), np.array([NOMINAL_K])
    v = verify_multi(arm, L, K, formulation="multi")
    H = arm.E - K @ arm.C
    M = arm.A - L @ arm.C - arm.B @ arm.Lambda @ H
    sup = max_spr_decay_rate(M, arm.B, H)
    assert (1 - 1.5e-3) * sup <= v.beta <= sup
    _own_check(arm.A, arm.B, arm.C, arm.E, [-2.572], L, K, v.P, v.theta, v.beta)


@settings(max_examples=12, deadline=None, derandomize=True)
@given(seed=st.integers(0, 10**6), p=st.sampled_from([2, 3]), m=st.sampled_from([1, 2]))
def test_issue22_item2_property_every_returned_design_verifies_in_plain_numpy(seed, p, m):
    """Property: whatever the (seeded random) plant, a design synthesize_multi returns satisfies
    the issue's LMI conditions when re-derived here with plain numpy from (P, Theta, K, L) alone:
    Theta diagonal positive, B'P = Theta H, P > 0, PM + M'P + 2 beta P <= 0, the limits held. An
    infeasible plant is refused (no claim made); nothing else may happen."""
    plant = _random_plant(seed, p, m)
    R, KMAX = 20.0, 50.0
    try:
        d = synthesize_multi(plant, max_pole_radius=R, max_k=KMAX)
    except InfeasibleError:
        return
    A, B, C, E = plant.A, plant.B, plant.C, plant.E
    H = E - d.K @ C
    M = A - d.L @ C - B @ np.diag(plant.lambdas) @ H
    P = 0.5 * (d.P + d.P.T)
    theta = np.asarray(d.theta, dtype=float).ravel()
    assert theta.shape == (p,) and np.all(theta > 0)
    scale = np.linalg.norm(B) * np.linalg.norm(P) + np.linalg.norm(np.diag(theta) @ H)
    assert np.linalg.norm(B.T @ P - np.diag(theta) @ H) <= 1e-8 * scale
    ev = np.linalg.eigvalsh(P)
    assert ev[0] > 0
    lyap = np.linalg.eigvalsh(P @ M + M.T @ P + 2.0 * d.beta * P)
    assert lyap[-1] <= 1e-9 * np.max(np.abs(lyap))
    assert d.beta > 0 and np.max(np.abs(np.linalg.eigvals(M))) < R * (1 + 1e-9)
    assert np.max(np.abs(d.K)) <= KMAX * (1 + 1e-9)
    assert d.recheck().passed
