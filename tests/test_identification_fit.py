"""Fit of eq. (31): recovery of Table I from seeded data, forms, delta, outliers, result type.

Reference experiment and tolerances: :mod:`tests.friction_cases`.
"""

from __future__ import annotations

import json
import math
from dataclasses import FrozenInstanceError

import numpy as np
import pytest

from frictobs.identification import fit_friction, synthetic_experiment
from frictobs.model.paper import TABLE_I

from .friction_cases import SIDES, TOL, TOL_RATIONAL, estimate, true_value, with_form, worst_error


# -- recovery of Table I --------------------------------------------------------------------
@pytest.mark.parametrize("loss", ["linear", "soft_l1", "huber"])
def test_recovers_table_i_within_tolerance(loss):
    for seed in range(10):
        v, t = synthetic_experiment(TABLE_I, seed=seed)
        fit = fit_friction(v, t, loss=loss)
        for side in SIDES:
            for p, tol in TOL.items():
                est, se = estimate(fit, side, p)
                err = est - true_value(TABLE_I, side, p)
                assert abs(err) <= tol, (seed, side, p, est)
                assert abs(err) <= 4 * se, (seed, side, p, err, se)
        assert fit.warnings == ()
        assert fit.positive.at_bound == () and fit.negative.at_bound == ()


def test_noise_free_data_give_table_i_exactly():
    v, t = synthetic_experiment(TABLE_I, noise=0.0)
    for loss in ("linear", "huber"):
        fit = fit_friction(v, t, loss=loss)
        for side in SIDES:
            got, want = getattr(fit, side).branch, getattr(TABLE_I, side)
            for p in ("Fs", "Fc", "vs", "Fv", "delta"):
                assert getattr(got, p) == pytest.approx(getattr(want, p), abs=1e-9)
        assert fit.sector_constant == pytest.approx(TABLE_I.sector_constant(), abs=1e-8)
        assert fit.model.sector_constant() == pytest.approx(-0.18 / 0.07 + 0.082, abs=1e-8)


def test_rational_form_recovered():
    truth = with_form(TABLE_I, "rational")
    for seed in range(5):
        v, t = synthetic_experiment(truth, seed=seed)
        fit = fit_friction(v, t, form="rational")
        assert fit.model.positive.form == "rational"
        assert worst_error(fit, truth, TOL_RATIONAL) <= 1.0, seed
    # the exponential shape does not describe rational data as well
    v, t = synthetic_experiment(truth, noise=0.0)
    assert (
        fit_friction(v, t, form="exp").positive.rms > 100 * fit_friction(v, t, form="rational").positive.rms
    )


def test_free_delta_recovers_delta_two():
    """With delta = 2 in the truth, a free delta is recovered within 0.6 (about 4 sd)."""
    truth = with_form(TABLE_I, "exp", delta=2.0)
    for seed in range(5):
        v, t = synthetic_experiment(truth, seed=seed)
        fit = fit_friction(v, t, delta="free")
        assert fit.free_delta
        for side in SIDES:
            b = getattr(fit, side)
            assert abs(b.value("delta") - 2.0) <= 0.6
            assert math.isfinite(b.stderr["delta"]) and b.stderr["delta"] > 0
            assert b.dof == 40 - 5
        assert worst_error(fit, truth, TOL) <= 1.0
        # lambda of the truth via eq. (6) with rho(2) = exp(-1/2) sqrt(2)
        assert true_value(truth, "positive", "lambda") == pytest.approx(
            -math.sqrt(2 / math.e) * 0.18 / 0.07 + 0.082
        )


def test_free_delta_on_table_i_stays_at_or_near_one():
    """Table I has delta = 1, the lower bound of a free delta (Assumption 1)."""
    hits = 0
    for seed in range(10):
        v, t = synthetic_experiment(TABLE_I, seed=seed)
        fit = fit_friction(v, t, delta="free")
        for side in SIDES:
            b = getattr(fit, side)
            assert 1.0 <= b.value("delta") <= 1.5
            if "delta" in b.at_bound:
                hits += 1
                assert b.value("delta") == 1.0 and math.isnan(b.stderr["delta"])
                assert b.dof == 40 - 4  # delta on its bound is held there
    assert hits >= 3  # about half of the fits end on the bound


def test_fixed_delta_two_is_used_as_given():
    truth = with_form(TABLE_I, "exp", delta=2.0)
    v, t = synthetic_experiment(truth, seed=3)
    fit = fit_friction(v, t, delta=2.0)
    assert fit.positive.value("delta") == 2.0 and fit.positive.fixed == ("delta",)
    assert worst_error(fit, truth, TOL) <= 1.0


# -- outliers ---------------------------------------------------------------------------------
def test_gross_outliers_robust_losses_hold_tolerance_linear_does_not():
    """Four gross outliers (+/- 0.3 N m, random points): robust within tolerance, linear not.

    Measured for seeds 0-9: worst |error|/tolerance 2.6 ... 37 with the linear loss,
    at most 0.63 with soft_l1 and huber.
    """
    worst = {"linear": [], "soft_l1": [], "huber": []}
    for seed in range(10):
        v, t = synthetic_experiment(TABLE_I, seed=seed, outliers=4, outlier_size=0.3)
        for loss in worst:
            worst[loss].append(worst_error(fit_friction(v, t, loss=loss), TABLE_I, TOL))
    assert max(worst["soft_l1"]) <= 1.0
    assert max(worst["huber"]) <= 1.0
    assert min(worst["linear"]) > 2.0  # every linear fit leaves the tolerance
    assert np.median(worst["linear"]) > 10 * np.median(worst["huber"])


def test_robust_scale_and_uncertainty_with_outliers():
    v, t = synthetic_experiment(TABLE_I, seed=0, outliers=4)
    fit = fit_friction(v, t, loss="huber")
    for side in SIDES:
        b = getattr(fit, side)
        # f_scale = 1.345 * MAD sigma of the noise (0.005), not of the outliers (0.3)
        assert 0.004 < b.f_scale < 0.012
        # Huber's M-estimator sigma stays near the noise level, the raw RMS does not
        assert 0.003 < b.sigma < 0.008
    assert max(fit.positive.rms, fit.negative.rms) > 0.04
    # an explicit f_scale is used as given
    assert fit_friction(v, t, loss="soft_l1", f_scale=0.01).positive.f_scale == 0.01


@pytest.mark.parametrize("seed", [0, 4])
def test_plant_lambda_and_viscous_split(seed):
    """min(Fv+, Fv-) goes into A; lambda_plant = lambda - min(Fv+, Fv-) with its own se.

    Seed 0 fits Fv- < Fv+ (as Table I), seed 4 Fv+ < Fv- (they differ by about one se).
    """
    v, t = synthetic_experiment(TABLE_I, seed=seed)
    fit = fit_friction(v, t)
    plant = fit.plant()
    p, n = fit.positive, fit.negative
    fv = min(p.branch.Fv, n.branch.Fv)
    assert fit.viscous_in_A == fv and fit.active_side == "positive"
    assert plant.A[1, 1] == pytest.approx(-fv / 0.026)
    lam_p, se_p = fit.plant_sector_constant
    assert plant.sector_constant == pytest.approx(lam_p)
    assert lam_p == pytest.approx(fit.sector_constant - fv)
    if n.branch.Fv < p.branch.Fv:  # lambda+ - Fv-: independent branches, variances add
        assert seed == 0
        assert se_p == pytest.approx(math.hypot(p.sector_constant_se, n.stderr["Fv"]), rel=1e-9)
    else:  # lambda+ - Fv+ = -(Fs+ - Fc+)/vs+: the Stribeck slope alone
        assert seed == 4
        b = p.branch
        g = np.array([0.0, -1 / b.vs, (b.Fs - b.Fc) / b.vs**2, 0.0, 0.0])
        assert se_p == pytest.approx(math.sqrt(g @ p._internal_cov @ g), rel=1e-9)
    assert fit.plant(inertia=0.05).B[1, 0] == pytest.approx(20.0)


# -- result type ------------------------------------------------------------------------------
def test_result_is_frozen_and_serialisable():
    v, t = synthetic_experiment(TABLE_I, seed=0)
    fit = fit_friction(v, t)
    with pytest.raises(FrozenInstanceError):
        fit.loss = "huber"  # type: ignore[misc]
    with pytest.raises(TypeError):
        fit.positive.stderr["Fs"] = 0.0  # type: ignore[index]
    assert not fit.velocity.flags.writeable and not fit.positive.residuals.flags.writeable
    d = json.loads(json.dumps(fit.to_dict(), allow_nan=True))
    assert d["positive"]["Fs"] == fit.positive.branch.Fs
    assert d["lambda"] == fit.sector_constant
    assert fit.model.to_dict() == {
        "positive": fit.positive.branch.to_dict(),
        "negative": fit.negative.branch.to_dict(),
    }
    assert fit.predict([-1.0, 0.0, 1.0]).tolist() == pytest.approx(
        [-fit.negative.branch.magnitude(1.0), 0.0, fit.positive.branch.magnitude(1.0)]
    )
