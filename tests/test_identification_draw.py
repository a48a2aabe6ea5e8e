"""Monte Carlo friction models from a fit's estimates and covariance (``fit --json``)."""

from __future__ import annotations

import json
import math
from functools import cache

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from frictobs.errors import DataError, InputError
from frictobs.identification import (
    PARAMETERS,
    draw_frictions,
    fit_friction,
    read_friction_csv,
    synthetic_experiment,
)
from frictobs.model.paper import TABLE_I

from .cli_runner import run
from .friction_cases import EXAMPLE, SIDES


@cache
def _fit(noise: float = 0.005, seed: int = 0, delta: float | str = 1.0):
    return fit_friction(*synthetic_experiment(TABLE_I, noise=noise, seed=seed), delta=delta)


def _sample(models, side: str) -> np.ndarray:
    """(count, 5) array of (Fs, Fc, vs, Fv, delta) of one branch of the drawn models."""
    return np.array([[getattr(getattr(m, side), p) for p in PARAMETERS] for m in models])


def test_draws_are_deterministic_per_seed_and_index():
    fit = _fit()
    ten = fit.draw(10, seed=3)
    assert fit.draw(4, seed=3) == ten[:4]  # draw i does not depend on count
    assert fit.draw(10, seed=3) == ten
    assert fit.draw(10, seed=4) != ten
    assert len(set(ten)) == 10


def test_mean_and_covariance_of_many_draws_match_the_reported_ones():
    """4000 draws from the Table I fit (seed 0, delta fixed): far from every bound, so the
    truncation does not matter; means within 4 standard errors of the mean, variances within
    10 % (4 sd of a sample variance is 9 %), correlations within 0.07."""
    fit = _fit()
    models = fit.draw(4000, seed=11)
    for side in SIDES:
        b = getattr(fit, side)
        x = _sample(models, side)
        mean = np.array([b.value(p) for p in PARAMETERS])
        cov = b.covariance
        sd = np.sqrt(np.diag(cov))
        est = slice(0, 4)  # delta is fixed: zero variance, drawn exactly at its value
        assert np.all(np.abs(x[:, est].mean(axis=0) - mean[est]) <= 4 * sd[est] / math.sqrt(len(x)))
        np.testing.assert_array_equal(x[:, 4], 1.0)
        sample = np.cov(x[:, est].T)
        np.testing.assert_allclose(np.diag(sample), np.diag(cov)[est], rtol=0.10)
        corr = sample / np.outer(np.sqrt(np.diag(sample)), np.sqrt(np.diag(sample)))
        want = cov[est, est] / np.outer(sd[est], sd[est])
        np.testing.assert_allclose(corr, want, atol=0.07)


def test_json_of_the_cli_gives_the_same_draws(capsys):
    code, out, _ = run(capsys, "fit", str(EXAMPLE), "--json")
    assert code == 0
    d = json.loads(out)
    data = read_friction_csv(EXAMPLE)
    fit = fit_friction(data.velocity, data.torque)
    for side in SIDES:
        cov = d[side]["covariance"]
        assert cov["parameters"] == ["Fs", "Fc", "vs", "Fv", "delta"]
        np.testing.assert_array_equal(np.array(cov["matrix"]), getattr(fit, side).covariance)
        assert np.allclose(cov["matrix"], np.array(cov["matrix"]).T)
        assert cov["matrix"][4] == [0.0] * 5  # delta fixed: no variance
    assert draw_frictions(d, 50, seed=7) == fit.draw(50, seed=7)  # JSON floats round-trip exactly


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), which=st.sampled_from([(0.05, 0), (0.1, 0), (0.02, 3)]))
def test_every_drawn_model_satisfies_assumption_1(seed, which):
    """Property, on noisy fits whose intervals reach the bounds (vs of noise 0.05: 0.051 +/-
    0.034 rad/s): every draw has Fs >= Fc >= 0, vs > 0, delta >= 1, and its lambda bounds the
    difference quotients of its force (eq. 5) on random pairs."""
    noise, data_seed = which
    models = _fit(noise, data_seed).draw(20, seed=seed)
    rng = np.random.default_rng(seed)
    v1, v2 = rng.normal(scale=0.3, size=(2, 2000))
    for m in models:
        for b in (m.positive, m.negative):
            assert b.Fs >= b.Fc >= 0 and b.vs > 0 and b.delta >= 1
        lam = m.sector_constant()
        lhs = (m.force(v1) - m.force(v2)) * (v1 - v2)
        assert np.all(lhs >= lam * (v1 - v2) ** 2 - 1e-12)


def test_truncation_is_active_on_a_wide_fit():
    """noise 0.1, seed 0: vs- = 0.042 +/- 0.089 rad/s, so the normal law puts about a third of
    its mass below vs = 0; the draws keep vs > 0 and their mean moves above the estimate."""
    fit = _fit(0.1, 0)
    b = fit.negative
    vs, se = b.value("vs"), b.stderr["vs"]
    assert se > vs / 2
    x = _sample(fit.draw(2000, seed=0), "negative")
    assert x[:, 2].min() > 0 and x[:, 2].mean() > vs + 0.2 * se


def test_free_delta_draws_stay_at_or_above_one():
    models = _fit(0.005, 1, "free").draw(500, seed=2)
    d = np.concatenate([_sample(models, s)[:, 4] for s in SIDES])
    assert d.min() >= 1.0 and d.std() > 0


def test_unidentified_parameters_cannot_be_drawn():
    """noise 0.3, seed 0: the negative drop and vs have infinite variance."""
    with pytest.raises(DataError, match=r"negative velocities: \['Fs', 'vs'\] have infinite variance"):
        _fit(0.3, 0).draw(3)


@pytest.mark.parametrize(
    ("args", "kwargs", "match"),
    [
        ((0,), {}, "count must be an integer >= 1"),
        ((True,), {}, "count must be an integer >= 1"),
        ((2.5,), {}, "count must be an integer >= 1"),
        ((3,), {"seed": -1}, "seed must be an integer >= 0"),
    ],
)
def test_bad_counts_and_seeds(args, kwargs, match):
    with pytest.raises(InputError, match=match):
        _fit().draw(*args, **kwargs)


def test_bad_json_objects():
    d = _fit().to_dict()
    with pytest.raises(InputError, match="needs the JSON object of a fit"):
        draw_frictions({"positive": d["positive"]}, 3)
    broken = json.loads(json.dumps({**d, "positive": {**d["positive"], "Fs": "0.5"}}, default=str))
    with pytest.raises(InputError, match=r"positive\.Fs must be a number"):
        draw_frictions(broken, 3)
    reordered = dict(
        d["negative"], covariance={"parameters": ["Fc", "Fs", "vs", "Fv", "delta"], "matrix": []}
    )
    with pytest.raises(InputError, match=r"negative\.covariance\.parameters must be"):
        draw_frictions({**d, "negative": reordered}, 3)
