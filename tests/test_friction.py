"""Friction models, eq. (1)-(8), (28)-(30): forces, the compensation term (eq. 11), lambda."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from frictobs import AssumptionError, FrictionModel, InputError, StribeckBranch
from frictobs.controller.compensation import compensation, friction_rows
from frictobs.model.friction import (
    rho_exponential,
    sigma_rational,
    stribeck_shape,
    stribeck_shape_derivatives,
)
from frictobs.model.paper import TABLE_I

from .cli_runner import run

#: The linear part of the arm (eq. 27) as plant-file lines, to which a [friction] table is added.
ARM_LINEAR = "A = [[0.0, 1.0], [0.0, -3.0]]\nB = [[0.0], [38.0]]\nC = [[1.0, 0.0]]\nE = [[0.0, 1.0]]\n"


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
    """g(v_hat) for v_hat != 0; min(|N xh|, Fs) sign(N xh) at v_hat = 0 (Fs+ / Fs-): the one
    compensation (the simulator's and the controller's) on Table I's rows."""
    rows = friction_rows(TABLE_I)

    def comp(vh, ulin, deadzone=0.0, gain=1.0):
        return compensation(rows, vh, ulin, deadzone, gain)

    assert comp(0.0, 0.2) == pytest.approx(0.2)
    assert comp(0.0, 3.0) == pytest.approx(0.57)
    assert comp(0.0, -3.0) == pytest.approx(-0.51)
    assert comp(0.0, 0.0) == 0.0
    # eq. (30) at v = vs+ (Fc + (Fs - Fc) / e + Fv v) and at v = -vs-
    assert comp(0.07, -3.0) == pytest.approx(0.39 + 0.18 * math.exp(-1) + 0.082 * 0.07, rel=1e-15)
    assert comp(-0.08, 3.0) == pytest.approx(-(0.38 + 0.13 * math.exp(-1)) - 0.079 * 0.08, rel=1e-15)
    # the remedies: |v_hat| < deadzone takes the v_hat = 0 value; c scales the whole term
    assert comp(0.01, 3.0, deadzone=0.02) == pytest.approx(0.57)
    assert comp(0.07, 0.0, gain=0.5) == pytest.approx(0.5 * (0.39 + 0.18 * math.exp(-1) + 0.082 * 0.07))
    assert math.isnan(comp(math.nan, 0.2))  # a NaN measurement gives a NaN torque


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


# -- the shape, written once -------------------------------------------------------------------
@pytest.mark.parametrize("form", ["exp", "rational"])
@pytest.mark.parametrize("delta", [1.0, 1.7, 4.0])
def test_shape_derivatives_match_finite_differences(form, delta):
    u = np.geomspace(0.05, 30.0, 200)  # below, central differences of s ~ 1 drown in rounding
    s, ds_du, ds_dd = stribeck_shape_derivatives(u, delta, form)
    np.testing.assert_array_equal(s, StribeckBranch(Fs=1, Fc=0, delta=delta, form=form).shape(u))
    h = 1e-6
    fd_u = (stribeck_shape(u * (1 + h), delta, form) - stribeck_shape(u * (1 - h), delta, form)) / (2 * h * u)
    fd_d = (stribeck_shape(u, delta + h, form) - stribeck_shape(u, delta - h, form)) / (2 * h)
    np.testing.assert_allclose(ds_du, fd_u, rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(ds_dd, fd_d, rtol=1e-5, atol=1e-9)


def test_shape_overflow_is_silent_and_exact(recwarn):
    """u**delta overflows for u = 1e4, delta = 100: s is 0 (its limit) and nothing is printed."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        u = np.array([0.0, 1.0, 1e4])
        assert stribeck_shape(u, 100.0, "exp").tolist() == [1.0, math.exp(-1.0), 0.0]
        assert stribeck_shape(u, 100.0, "rational").tolist() == [1.0, 0.5, 0.0]
        s, ds_du, ds_dd = stribeck_shape_derivatives(np.array([1e4]), 100.0, "exp")
        assert (s[0], ds_du[0], ds_dd[0]) == (0.0, 0.0, 0.0)
        b = StribeckBranch(Fs=0.57, Fc=0.39, vs=0.07, delta=1e6)
        assert float(b.magnitude(2.0)) == pytest.approx(0.39)


# -- the numeric sector constant for large delta ------------------------------------------------
@pytest.mark.parametrize("form", ["exp", "rational"])
@pytest.mark.parametrize("delta", [10.0, 1e3, 1e6])
def test_numeric_lambda_resolves_large_delta(form, delta):
    """rho(delta) of eq. (6) grows like delta / e: the steep band around vs is vs / delta wide.

    A fixed 4000-point grid gave -215 for the closed form -5.003e5 (Fs 1.5, Fc 0.14, vs 1,
    delta 1e6); the zoom agrees within 1e-6.
    """
    model = FrictionModel.stribeck(Fs=1.5, Fc=0.14, vs=1.0, delta=delta, form=form)
    check = model.check_sector_constant()
    assert check.resolved and check.warnings == () and check.agree
    assert check.numeric == pytest.approx(check.closed_form, rel=1e-6)
    if form == "exp" and delta == 1e6:
        assert check.closed_form == pytest.approx(-1.36 * 1e6 / math.e, rel=1e-5)  # rho ~ delta / e
    # the steepest slope sits where u**delta = (delta - 1)/delta (eq. 6) or (delta - 1)/(delta + 1) (eq. 7)
    w = (delta - 1) / delta if form == "exp" else (delta - 1) / (delta + 1)
    assert abs(check.velocity) == pytest.approx(w ** (1 / delta), rel=1e-3)


def test_numeric_lambda_says_when_it_cannot_be_computed():
    """delta = 1e8: the band vs / delta = 7e-10 rad/s is below what the velocity resolves."""
    model = FrictionModel.stribeck(Fs=0.57, Fc=0.39, vs=0.07, delta=1e8)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check = model.check_sector_constant()
    assert not check.resolved and not check.agree
    assert check.closed_form == pytest.approx(-rho_exponential(1e8) * 0.18 / 0.07, rel=1e-12)
    assert check.numeric > check.closed_form  # every quotient is real: it can only miss the steep part
    assert "cannot be computed reliably" in check.warnings[0] and "missed the steepest" in check.warnings[1]


@settings(max_examples=60, deadline=None)
@given(
    Fc=st.floats(0.0, 10.0),
    drop=st.floats(1e-3, 10.0),
    vs=st.floats(1e-4, 1e3),
    delta=st.floats(1.0, 1e4),
    Fv=st.floats(-1.0, 1.0),
    form=st.sampled_from(["exp", "rational"]),
)
def test_numeric_lambda_is_a_real_quotient_and_matches_closed_form(Fc, drop, vs, delta, Fv, form):
    """Property: numeric >= closed form up to the rounding the zoom accepts (2e-6 of the slope,
    1e-7 of the scale Fs/vs + |Fv|; every quotient is a real pair of F) and they agree within
    1e-4 for delta <= 1e4."""
    model = FrictionModel.stribeck(Fs=Fc + drop, Fc=Fc, vs=vs, delta=delta, Fv=Fv, form=form)
    check = model.check_sector_constant()
    scale = (drop + Fc) / vs + abs(Fv)
    assert check.numeric >= check.closed_form - 2e-6 * abs(check.closed_form) - 1e-7 * scale
    assert check.agree, check.warnings


# -- plant-file friction tables: strict types, one-line errors naming the key -------------------
@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"Fs": True, "Fc": 0.3}, r"friction\.Fs must be a number, received the boolean true"),
        ({"Fs": 0.5, "Fc": False}, r"friction\.Fc must be a number, received the boolean false"),
        ({"Fs": "0.5", "Fc": 0.3}, r"friction\.Fs must be a number, received the string '0.5'"),
        ({"Fs": 0.5, "Fc": 0.3, "vs": [0.1]}, r"friction\.vs must be a number"),
        (
            {"Fs": 0.5, "Fc": 0.3, "form": 3},
            r"friction\.form must be one of \['exp', 'rational'\], received 3",
        ),
        (
            {"model": "dahl", "Fc": 0.3},
            r"friction\.model must be one of \['coulomb', 'stribeck'\], received 'dahl'",
        ),
        ({"model": True, "Fc": 0.3}, r"friction\.model must be one of"),
        (
            {"model": "coulomb", "Fc": 0.3, "Fs": 0.5},
            r"model = 'coulomb' takes Fc \(and Fv\) only, received \['Fs'\]",
        ),
        ({"Fs": 0.5, "Fc": 0.3, "vss": 0.1}, r"unknown key\(s\) \['vss'\] in friction"),
        ({"Fs": 0.5}, r"friction lacks \['Fc'\]"),
        ({"Fs": 0.5, "Fc": 0.3, "delta": 0.5}, r"friction: .*Assumption 1"),
        (
            {"positive": {"Fs": 0.5, "Fc": 0.3}, "negative": {"Fs": 0.5, "Fc": True}},
            r"friction\.negative\.Fc must be a number, received the boolean true",
        ),
        (
            {"positive": {"Fs": 0.5, "Fc": 0.3}, "negative": {"Fs": 0.5, "Fc": 0.3}, "Fv": 0.1},
            r"unknown key\(s\) \['Fv'\] in \[friction\]",
        ),
        ({"positive": {"Fs": 0.5, "Fc": 0.3}}, r"needs \[friction\.negative\]"),
        ({"positive": {"Fs": 0.5, "Fc": 0.3}, "negative": 0.4}, r"friction\.negative must be a table"),
    ],
)
def test_friction_table_is_checked_strictly(table, match):
    with pytest.raises(InputError, match=match) as info:
        FrictionModel.from_dict(table)
    assert "\n" not in str(info.value)


def test_booleans_and_strings_are_not_numbers_in_the_api():
    with pytest.raises(InputError, match="boolean true"):
        StribeckBranch(Fs=True, Fc=0.0)
    with pytest.raises(InputError, match="string"):
        StribeckBranch(Fs="0.5", Fc=0.3)
    with pytest.raises(InputError, match="boolean"):
        FrictionModel.coulomb(np.bool_(True))
    # numpy and integer numbers are numbers
    b = StribeckBranch(Fs=np.float64(0.5), Fc=1 // 2, vs=np.array(0.1), delta=2)
    assert (b.Fs, b.Fc, b.vs, b.delta) == (0.5, 0.0, 0.1, 2.0)


@pytest.mark.parametrize(
    ("friction", "match"),
    [
        ("Fs = true\nFc = 0.3\n", "friction.Fs must be a number, received the boolean true"),
        ('Fs = "0.5"\nFc = 0.3\n', "friction.Fs must be a number, received the string '0.5'"),
        (
            'model = "dahl"\nFc = 0.3\n',
            "friction.model must be one of ['coulomb', 'stribeck'], received 'dahl'",
        ),
        ("Fs = 0.5\nFc = 0.3\nform = 3\n", "friction.form must be one of ['exp', 'rational'], received 3"),
        ("Fs = 0.5\nFc = 0.3\nstiction = 0.6\n", "unknown key(s) ['stiction'] in friction"),
    ],
)
def test_plant_file_friction_errors_are_one_line_exit_2(tmp_path, capsys, friction, match):
    path = tmp_path / "bad.toml"
    path.write_text(ARM_LINEAR + "[friction]\n" + friction, encoding="utf-8")
    code, out, err = run(capsys, "friction", "--plant", str(path))
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("frictobs friction: error: ") and "Traceback" not in err
    assert match in err and str(path) in err


def test_coulomb_model_table():
    m = FrictionModel.from_dict({"model": "coulomb", "Fc": 0.2, "Fv": 0.01})
    assert m.positive == StribeckBranch(Fs=0.2, Fc=0.2, Fv=0.01)
    assert FrictionModel.from_dict({"model": "stribeck", "Fs": 0.5, "Fc": 0.3}).positive.Fs == 0.5
