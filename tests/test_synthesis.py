"""Synthesis (Theorem 1 LMIs, maximal decay rate) on reference problems and random plants."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from frictobs import InfeasibleError, InputError, Plant, StructureError
from frictobs.errors import CertificateError
from frictobs.synthesis import max_decay_rate, synthesize

from .conftest import PAPER_LAMBDA
from .independent import independent_check

J = 0.026
FV = 0.079


def _recheck(d):
    p = d.plant
    return independent_check(p.A, p.B, p.C, p.E, d.lam, d.L, d.k, d.certificate.P, d.beta)


@pytest.mark.parametrize("K", [150.0, 200.0, 400.0])
def test_arm_k_limit_only_reaches_closed_form_supremum(arm, K):
    """With only |k| <= K the (2,2) entry of the decay LMI gives beta < K + (lambda + Fv)/J."""
    sup = K + (PAPER_LAMBDA + FV) / J
    d = synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=None, max_k=K)
    assert d.beta < sup
    assert d.beta > 0.99 * sup
    assert d.binding == "max_k"
    assert abs(d.k[0]) <= K
    assert _recheck(d) == []


@pytest.mark.parametrize("r", [30.0, 100.0, 300.0])
def test_arm_pole_disk_reaches_its_radius(arm, r):
    """With the disk |s| < r and a loose k bound the supremum of beta is r itself."""
    d = synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=r, max_k=1e5)
    assert r * 0.99 < d.beta < r
    assert d.binding == "max_pole_radius"
    assert np.max(np.abs(d.observer_poles)) < r
    assert np.all(d.observer_poles.real < -d.beta)
    assert d.verify().passed
    assert _recheck(d) == []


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


def test_max_k_below_spr_requirement_is_declined_with_the_number(arm):
    """SPR needs k > -(lambda + Fv)/J = 95.88 for lambda = -2.572."""
    with pytest.raises(InfeasibleError, match=r"max-k 90 is below what SPR needs \(\|k\| >= 95\.") as info:
        synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=None, max_k=90.0)
    needed = float(str(info.value).split(">= ")[1].rstrip(")"))
    assert needed == pytest.approx(-(PAPER_LAMBDA + FV) / J, rel=2e-3)


def test_tiny_disk_is_declined(arm):
    with pytest.raises(InfeasibleError, match="max-pole-radius 1 is below"):
        synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=1.0, max_k=1000.0)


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
        ({"poles": [-1.0, 2.0]}, "negative real part"),
        ({"poles": [-1.0]}, "need 2 closed-loop poles"),
        ({"N": [[1.0, 2.0, 3.0]]}, "N must have shape"),
        ({"lam": float("nan")}, "finite"),
        ({"decay_fraction": 0.0}, "decay_fraction"),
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
    assert lo < hi <= 50.0 and hi - lo <= 1e-3 * hi + 1e-12


def _random_plant(rng):
    n = int(rng.integers(2, 7))
    m = int(rng.integers(1, 3))
    A = rng.normal(size=(n, n))
    B = rng.normal(size=(n, 1))
    C = rng.normal(size=(m, n))
    E = rng.normal(size=(1, n))
    return Plant(A=A, B=B, C=C, E=E, name=f"random n={n} m={m}"), float(rng.uniform(-3.0, 3.0))


@pytest.mark.slow
def test_every_design_on_1000_random_plants_verifies():
    """1,000 seeded random plants (n = 2..6, m = 1..2, lambda of either sign): every returned
    design passes both re-checks; every declined request carries a reason."""
    rng = np.random.default_rng(12345)
    designs = declined = 0
    lam_signs = set()
    sizes = set()
    while designs + declined < 1000:
        try:
            plant, lam = _random_plant(rng)
        except StructureError:
            continue
        try:
            d = synthesize(plant, lam=lam, max_pole_radius=10.0, max_k=100.0, rtol=5e-2, binding=False)
        except (InfeasibleError, CertificateError) as exc:
            declined += 1
            assert len(str(exc)) > 30
            continue
        designs += 1
        lam_signs.add(np.sign(lam))
        sizes.add((plant.n, plant.m))
        assert d.verify().passed
        assert _recheck(d) == [], plant.name
        assert np.max(np.abs(d.k)) <= 100.0 * (1 + 1e-6)
        assert np.max(np.abs(d.observer_poles)) < 10.0
    assert designs > 500
    assert lam_signs == {-1.0, 1.0}
    assert len(sizes) == 10


@settings(max_examples=40, deadline=None, derandomize=True)
@given(
    r=st.floats(20.0, 500.0),
    K=st.floats(50.0, 5000.0),
    lam=st.floats(-4.0, 1.0),
)
def test_property_arm_designs_verify_and_respect_closed_form_bounds(arm, r, K, lam):
    """Every returned arm design verifies, respects its limits and the closed-form bound
    beta < min(r, K + (lambda + Fv)/J); every declined request says why."""
    try:
        d = synthesize(arm, lam=lam, max_pole_radius=r, max_k=K, rtol=1e-2, binding=False)
    except InfeasibleError as exc:
        assert "below what SPR needs" in str(exc) or "limits together" in str(exc)
        # declined only when the k bound is below SPR's requirement or the disk is tight
        assert -(lam + FV) / J * 1.05 >= K or r < 2.5 * (-(lam + FV) / J)
        return
    assert d.verify().passed
    assert _recheck(d) == []
    assert d.beta < min(r, K + (lam + FV) / J)
    assert np.max(np.abs(d.k)) <= K
    assert np.max(np.abs(d.observer_poles)) < r


def test_direct_path_reads_the_primal_vector_like_cvxpy(arm):
    """The direct path reads P, Yt, t, kappa from Clarabel's x; on the same solution this must
    reproduce cvxpy's unpack_results (to 1e-12), or the reader is dropped."""
    from frictobs.design import Limits
    from frictobs.synthesis import _Search

    search = _Search(arm, PAPER_LAMBDA, Limits(100.0, 1000.0), path="direct", solver="CLARABEL")
    assert search.attempt(50.0) is not None
    reader = search.solver._reader
    assert reader is not None and reader.validated
    reader.validated = False  # force the comparison again, on another solution
    point = search.solver.solve(0.5)
    assert point is not None
    assert search.solver._reader is reader and reader.validated
    np.testing.assert_allclose(point.P, point.P.T)
