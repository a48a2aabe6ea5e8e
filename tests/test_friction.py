"""Friction models, eq. (1)-(8), (28)-(30): forces, the compensation term (eq. 11), lambda."""

from __future__ import annotations

import math

import numpy as np
import pytest

from frictobs import TABLE_I, AssumptionError, FrictionModel, InputError, StribeckBranch
from frictobs.friction import rho_exponential, sigma_rational


def _stribeck_only(branch: StribeckBranch) -> FrictionModel:
    return FrictionModel(StribeckBranch(Fs=branch.Fs, Fc=branch.Fc, vs=branch.vs, delta=branch.delta))


@pytest.mark.parametrize(
    ("branch", "expected"),
    [(TABLE_I.positive, -2.5714), (TABLE_I.negative, -1.625)],
    ids=["lambda+", "lambda-"],
)
@pytest.mark.parametrize("method", ["closed-form", "numeric"])
def test_table_i_sector_constants(branch, expected, method):
    """Section V.A: lambda+ = -2.572 and lambda- = -1.625 for the Stribeck curves of Table I."""
    lam = _stribeck_only(branch).sector_constant(method=method)
    assert lam == pytest.approx(expected, abs=5e-5)


def test_table_i_asymmetric_model_lambda_is_the_smaller_branch():
    model = FrictionModel.asymmetric(
        StribeckBranch(Fs=0.57, Fc=0.39, vs=0.07), StribeckBranch(Fs=0.51, Fc=0.38, vs=0.08)
    )
    assert model.sector_constant() == pytest.approx(-0.18 / 0.07, rel=1e-12)
    assert model.sector_constant(method="numeric") == pytest.approx(-0.18 / 0.07, rel=1e-5)


@pytest.mark.parametrize("delta", [1.0, 1.5, 2.0, 3.0])
@pytest.mark.parametrize("form", ["exp", "rational"])
def test_closed_forms_match_numerical_minimum_slope(delta, form):
    """Eq. (6) and (7) against a direct minimisation of difference quotients of F."""
    model = FrictionModel.stribeck(Fs=0.57, Fc=0.39, vs=0.07, delta=delta, form=form)
    assert model.sector_constant() == pytest.approx(model.sector_constant(method="numeric"), rel=1e-5)


@pytest.mark.parametrize("delta", [1.5, 2.0, 3.0])
def test_rho_sigma_against_derivative_on_fine_grid(delta):
    """rho, sigma = max of -ds/du, checked on a fine grid with analytic derivatives."""
    u = np.linspace(1e-6, 5.0, 2_000_001)
    d_exp = delta * u ** (delta - 1) * np.exp(-(u**delta))
    d_rat = delta * u ** (delta - 1) / (1 + u**delta) ** 2
    assert rho_exponential(delta) == pytest.approx(d_exp.max(), rel=1e-9)
    assert sigma_rational(delta) == pytest.approx(d_rat.max(), rel=1e-9)


def test_delta_two_closed_form_value():
    # delta = 2: max of 2u exp(-u^2) at u = 1/sqrt(2): sqrt(2) exp(-1/2)
    assert rho_exponential(2.0) == pytest.approx(math.sqrt(2) * math.exp(-0.5), rel=1e-14)
    # rational, delta = 2: max of 2u/(1+u^2)^2 at u = 1/sqrt(3): 3 sqrt(3) / 8
    assert sigma_rational(2.0) == pytest.approx(3 * math.sqrt(3) / 8, rel=1e-14)


def test_coulomb_and_viscous():
    m = FrictionModel.coulomb(0.3, Fv=0.05)
    assert m.sector_constant() == pytest.approx(0.05)
    assert m.sector_constant(method="numeric") == pytest.approx(0.05, rel=1e-5)
    assert float(m.force(2.0)) == pytest.approx(0.3 + 0.1)
    assert float(m.force(-2.0)) == pytest.approx(-0.3 - 0.1)


@pytest.mark.parametrize("delta", [0.5, 0.99])
def test_delta_below_one_violates_assumption_1(delta):
    with pytest.raises(AssumptionError, match="Assumption 1"):
        FrictionModel.stribeck(Fs=0.5, Fc=0.3, vs=0.1, delta=delta)


def test_delta_below_one_without_stribeck_drop_is_fine():
    FrictionModel(StribeckBranch(Fs=0.3, Fc=0.3, vs=0.1, delta=0.5))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"Fs": 0.2, "Fc": 0.3},
        {"Fs": 0.5, "Fc": -0.1},
        {"Fs": 0.5, "Fc": 0.3, "vs": 0.0},
        {"Fs": float("nan"), "Fc": 0.3},
        {"Fs": 0.5, "Fc": 0.3, "form": "cubic"},
    ],
)
def test_bad_parameters_are_refused(kwargs):
    with pytest.raises(InputError):
        StribeckBranch(**kwargs)


def test_force_is_set_valued_at_zero_and_asymmetric():
    assert TABLE_I.force_set(0.0) == (-0.51, 0.57)
    assert float(TABLE_I.force(0.0, at_zero=5.0)) == 0.57
    assert float(TABLE_I.force(0.0, at_zero=-5.0)) == -0.51
    # eq. (30) at v = vs+: Fc + (Fs - Fc) / e + Fv v
    v = 0.07
    assert float(TABLE_I.force(v)) == pytest.approx(0.39 + 0.18 * math.exp(-1) + 0.082 * v)
    assert float(TABLE_I.force(-0.08)) == pytest.approx(-(0.38 + 0.13 * math.exp(-1)) - 0.079 * 0.08)


def test_compensation_term_eq_11():
    """g(v_hat) for v_hat != 0; min(|N xh|, Fs) sign(N xh) at v_hat = 0 (Fs+ / Fs-)."""
    assert float(TABLE_I.compensation(0.0, 0.2)) == pytest.approx(0.2)
    assert float(TABLE_I.compensation(0.0, 3.0)) == pytest.approx(0.57)
    assert float(TABLE_I.compensation(0.0, -3.0)) == pytest.approx(-0.51)
    assert float(TABLE_I.compensation(0.0, 0.0)) == 0.0
    assert float(TABLE_I.compensation(0.5, -3.0)) == pytest.approx(float(TABLE_I.force(0.5)))


def test_sector_condition_holds_on_random_pairs():
    """Eq. (5) with the computed lambda on 100,000 seeded pairs (across v = 0 included)."""
    rng = np.random.default_rng(5)
    v1, v2 = rng.normal(scale=0.2, size=(2, 100_000))
    lam = TABLE_I.sector_constant()
    lhs = (TABLE_I.force(v1) - TABLE_I.force(v2)) * (v1 - v2)
    assert np.all(lhs >= lam * (v1 - v2) ** 2 - 1e-12)
    # tight: a slightly larger lambda fails near v = 0+
    v = np.array([1e-7, 2e-7])
    slope = (TABLE_I.force(v[1]) - TABLE_I.force(v[0])) / (v[1] - v[0])
    assert float(slope) < lam + 1e-5


def test_roundtrip_dict():
    assert FrictionModel.from_dict(TABLE_I.to_dict()) == TABLE_I
    sym = FrictionModel.from_dict({"Fs": 0.5, "Fc": 0.3, "vs": 0.1, "form": "rational"})
    assert sym.is_symmetric and sym.positive.form == "rational"
    assert FrictionModel.from_dict({"model": "coulomb", "Fc": 0.2}).positive.Fs == 0.2
    with pytest.raises(InputError, match="unknown key"):
        FrictionModel.from_dict({"Fs": 0.5, "Fc": 0.3, "vss": 0.1})
