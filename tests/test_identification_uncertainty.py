"""Uncertainty of the fit: standard errors against Monte Carlo, Huber's M-estimator, the
covariance and the delta method for lambda (eq. 6/7), the analytic Jacobian.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from frictobs.identification import fit_friction, shape_factor, shape_factor_derivative, synthetic_experiment
from frictobs.identification.model import INTERNAL, jacobian, magnitude
from frictobs.model.friction import StribeckBranch
from frictobs.model.paper import TABLE_I

from .friction_cases import SIDES, estimate, true_value, with_form


# -- uncertainty ------------------------------------------------------------------------------
def test_standard_errors_match_monte_carlo_and_intervals_cover():
    """Reported se within 20 % of the spread over 150 seeds; the 95 % intervals of Fs, Fc, vs
    and Fv of both branches (1200 in all) cover the truth 92-98 % of the time (measured: 96.5 %)."""
    keys = [
        ("positive", "Fs"),
        ("positive", "vs"),
        ("negative", "Fc"),
        ("negative", "Fv"),
        ("positive", "lambda"),
        ("negative", "lambda"),
    ]
    est = {k: [] for k in keys}
    ses = {k: [] for k in keys}
    covered = []
    for seed in range(100, 250):
        v, t = synthetic_experiment(TABLE_I, seed=seed)
        fit = fit_friction(v, t)
        for side, p in keys:
            e, se = estimate(fit, side, p)
            est[(side, p)].append(e)
            ses[(side, p)].append(se)
        for side in SIDES:
            for p in ("Fs", "Fc", "vs", "Fv"):
                lo, hi = getattr(fit, side).ci[p]
                covered.append(lo <= true_value(TABLE_I, side, p) <= hi)
    for k in keys:
        ratio = np.mean(ses[k]) / np.std(est[k], ddof=1)
        assert 0.8 < ratio < 1.2, (k, ratio)
    assert 0.92 <= np.mean(covered) <= 0.98, np.mean(covered)


def test_robust_standard_errors_equal_linear_ones_without_outliers():
    v, t = synthetic_experiment(TABLE_I, seed=5)
    lin, hub = fit_friction(v, t), fit_friction(v, t, loss="huber")
    for side in SIDES:
        for p in ("Fs", "Fc", "vs", "Fv"):
            assert getattr(hub, side).stderr[p] == pytest.approx(getattr(lin, side).stderr[p], rel=0.2)


def test_parameter_covariance_and_ci_are_consistent():
    v, t = synthetic_experiment(TABLE_I, seed=1)
    fit = fit_friction(v, t, confidence=0.9)
    b = fit.positive
    cov = b.covariance
    assert not cov.flags.writeable
    assert np.allclose(cov, cov.T)
    assert np.sqrt(np.diag(cov))[:4] == pytest.approx([b.stderr[p] for p in ("Fs", "Fc", "vs", "Fv")])
    # Fs = Fc + dF: var(Fs) = var(Fc) + var(dF) + 2 cov(Fc, dF), and cov(Fs, Fc) = var(Fc) + cov(Fc, dF)
    ci = b._internal_cov
    assert cov[0, 0] == pytest.approx(ci[0, 0] + ci[1, 1] + 2 * ci[0, 1])
    assert cov[0, 1] == pytest.approx(ci[0, 0] + ci[0, 1])
    from scipy.stats import t as student_t

    q = student_t.ppf(0.95, b.dof)
    assert b.ci["vs"] == pytest.approx(
        (b.value("vs") - q * b.stderr["vs"], b.value("vs") + q * b.stderr["vs"])
    )
    assert math.isnan(b.stderr["delta"]) and all(math.isnan(x) for x in b.ci["delta"])
    assert cov[4].tolist() == [0.0] * 5


def test_lambda_delta_method_matches_numeric_gradient():
    truth = with_form(TABLE_I, "exp", delta=2.0)
    v, t = synthetic_experiment(truth, seed=2)
    for form in ("exp", "rational"):
        fit = fit_friction(v, t, delta="free", form=form)
        b = fit.positive
        assert "delta" not in b.at_bound
        th = np.array([b.branch.Fc, b.branch.Fs - b.branch.Fc, b.branch.vs, b.branch.Fv, b.branch.delta])

        def lam(x, form=form):
            return StribeckBranch(
                Fs=x[0] + x[1], Fc=x[0], vs=x[2], Fv=x[3], delta=x[4], form=form
            ).sector_constant()

        g = np.array(
            [
                (lam(th + h * e) - lam(th - h * e)) / (2 * h)
                for e, h in zip(np.eye(5), 1e-6 * np.maximum(th, 1), strict=True)
            ]
        )
        se = math.sqrt(g @ b._internal_cov @ g)
        assert b.sector_constant_se == pytest.approx(se, rel=1e-5)
        # closed form of the fitted model = numeric minimum slope of its force
        assert fit.model.sector_constant() == pytest.approx(
            fit.model.sector_constant(method="numeric"), abs=1e-5
        )


@pytest.mark.parametrize("form", ["exp", "rational"])
@pytest.mark.parametrize("delta", [1.3, 2.0, 4.0])
def test_shape_factor_derivative(form, delta):
    h = 1e-6
    fd = (shape_factor(delta + h, form) - shape_factor(delta - h, form)) / (2 * h)
    assert shape_factor_derivative(delta, form) == pytest.approx(fd, rel=1e-6)


@pytest.mark.parametrize("form", ["exp", "rational"])
def test_analytic_jacobian_matches_finite_differences(form):
    speed = np.geomspace(0.005, 2.0, 30)
    th = np.array([0.39, 0.18, 0.07, 0.082, 1.7])
    J = jacobian(th, speed, form)
    for i, name in enumerate(INTERNAL):
        h = 1e-7 * max(abs(th[i]), 1e-3)
        e = np.zeros(5)
        e[i] = h
        fd = (magnitude(th + e, speed, form) - magnitude(th - e, speed, form)) / (2 * h)
        assert np.allclose(J[:, i], fd, rtol=1e-6, atol=1e-8), name
