"""Honest fits: what the data do not identify is said, in the result, the text and the JSON.

Seeded experiments on Table I (40 speeds per side, +/-[0.005, 2] rad/s) at growing noise:
0.005 N m identifies everything; 0.1 N m leaves lambda's 95 % interval wider than |lambda|;
5 N m (ten times the friction) is noise: the fit runs when the median torque happens to be
positive and says the residuals are as large as the torque, and refuses the data as too noisy
(not as mis-signed) otherwise.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import t as student_t

from frictobs.errors import DataError
from frictobs.identification import fit_friction, synthetic_experiment, write_friction_csv
from frictobs.identification.quality import NOISE_RATIO
from frictobs.model.paper import TABLE_I

from .cli_runner import run


def _fit(noise: float, seed: int, **kwargs):
    return fit_friction(*synthetic_experiment(TABLE_I, noise=noise, seed=seed), **kwargs)


@pytest.mark.parametrize("loss", ["linear", "soft_l1", "huber"])
@pytest.mark.parametrize("form", ["exp", "rational"])
def test_table_i_data_are_identified(loss, form):
    for seed in range(5):
        fit = _fit(0.005, seed, loss=loss, form=form)
        assert fit.identifiable and fit.to_dict()["identifiable"] is True
        for b in fit.branches:
            assert b.sigma < 0.02 * b.signal  # noise 0.005 N m against torques of about 0.45 N m


def test_wide_lambda_interval_is_reported():
    """noise 0.1 N m, seed 0 (regression pin of this seeded fit): lambda = -6.93 +/- 5.07."""
    fit = _fit(0.1, 0)
    assert fit.sector_constant == pytest.approx(-6.9269, abs=1e-3)
    assert fit.sector_constant_se == pytest.approx(5.0703, abs=1e-3)
    lo, hi = fit.sector_constant_ci()
    assert hi - fit.sector_constant > abs(fit.sector_constant)  # 1.96 * 5.07 = 9.94 > 6.93
    assert not fit.identifiable
    line = next(w for w in fit.warnings if w.startswith("lambda"))
    assert line.startswith("lambda = -6.927 +/- 5.1 N m s/rad is not identified by these data")
    assert f"[{lo:.3g}, {hi:.3g}]" in line and "do not design with it" in line
    # the negative branch's Stribeck drop 0.059 +/- 0.049 N m: its 95 % interval includes 0
    neg = next(w for w in fit.warnings if w.startswith("negative velocities: not identified"))
    assert "Fs - Fc = 0.0588 +/- 0.049 N m (interval includes 0)" in neg
    drop, se = fit.negative.drop
    assert 0 < drop <= student_t.ppf(0.975, fit.negative.dof) * se


def test_residuals_comparable_to_the_torque_are_reported():
    """noise 5 N m, seed 1: the median torque is positive on both sides, the fit runs, and the
    residual scale is about 104 % of the RMS torque on each side."""
    fit = _fit(5.0, 1)
    assert not fit.identifiable
    for b in fit.branches:
        assert b.sigma > NOISE_RATIO * b.signal
        assert 0.9 < b.sigma / b.signal < 1.2
        line = next(w for w in fit.warnings if w.startswith(f"{b.side} velocities: residual scale"))
        assert f"{100 * b.sigma / b.signal:.0f} % of the RMS torque" in line
    assert any(w.startswith("lambda = ") and "not identified" in w for w in fit.warnings)


def test_noise_is_not_called_mis_signed():
    """noise 5 N m, seed 2: median of sign(v) torque on the negative side -0.31 N m, 22 of 40
    points below 0, within one standard error (0.92 N m) of 0: too noisy, not "flip its sign"."""
    v, t = synthetic_experiment(TABLE_I, noise=5.0, seed=2)
    with pytest.raises(DataError) as info:
        fit_friction(v, t)
    msg = str(info.value)
    assert "flip" not in msg
    assert "median of sign(v)*torque is -0.3123 N m, within 3 standard errors (0.921 N m) of 0" in msg
    assert "22 of 40 points below 0" in msg and "too noisy to fit eq. (31)" in msg


def test_mis_signed_data_are_called_mis_signed():
    v, t = synthetic_experiment(TABLE_I, noise=0.005, seed=0)
    with pytest.raises(
        DataError, match=r"40 of 40 points below 0, .* standard errors below 0\).*flip its sign"
    ):
        fit_friction(v, -t)
    # only one side recorded with the wrong sign (torque magnitudes instead of signed torques)
    with pytest.raises(DataError, match=r"on the negative side .*flip its sign"):
        fit_friction(v, np.abs(t))


def test_noise_that_stops_the_solver_is_called_noise():
    """noise 5 N m, seed 168 (found by the property below): least_squares stops at its
    evaluation limit; the message says why (residuals 97 % of the torque), not "units"."""
    v, t = synthetic_experiment(TABLE_I, noise=5.0, seed=168)
    with pytest.raises(DataError, match=r"did not converge .* are 97 % of the RMS torque .* too noisy"):
        fit_friction(v, t)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_pure_noise_is_never_called_mis_signed(seed):
    """Property: torques that are noise (std 5 N m around Table I) are refused as too noisy or
    fitted with warnings, never called mis-signed, never reported as identified."""
    v, t = synthetic_experiment(TABLE_I, noise=5.0, seed=seed)
    try:
        fit = fit_friction(v, t)
    except DataError as exc:
        assert "too noisy" in str(exc) and "flip" not in str(exc)
    else:
        assert not fit.identifiable and fit.warnings


def test_cli_says_not_identified_in_text_json_and_stderr(tmp_path, capsys):
    path = tmp_path / "noisy.csv"
    write_friction_csv(path, *synthetic_experiment(TABLE_I, noise=0.3, seed=1))
    code, out, err = run(capsys, "fit", str(path))
    assert code == 0
    assert "NOT IDENTIFIED by these data" in out and "do not design with this model" in out
    lines = err.splitlines()
    assert lines and all(line.startswith("frictobs fit: warning: ") for line in lines)
    # regression pin of this seeded fit: lambda = -303 +/- 3.7e3 N m s/rad
    assert any("lambda = -303.4 +/- 3.7e+03 N m s/rad is not identified" in line for line in lines)
    code, out, err2 = run(capsys, "fit", str(path), "--json")
    d = json.loads(out)
    assert code == 0 and d["identifiable"] is False
    assert d["warnings"] == [line.removeprefix("frictobs fit: warning: ") for line in lines]
    assert err2 == err


def test_plant_file_of_an_unidentified_fit_says_so(tmp_path):
    fit = _fit(0.3, 1)
    assert "# WARNING: the data do not identify this model" in fit.plant_toml()
    assert "WARNING" not in _fit(0.005, 0).plant_toml()


def test_infinite_standard_errors_mark_the_fit():
    """noise 0.3, seed 0: the negative branch's drop and vs load on a null direction of J."""
    fit = _fit(0.3, 0)
    assert any("['Fs - Fc', 'vs'] not identifiable from these speeds" in w for w in fit.warnings)
    assert math.isinf(fit.negative.stderr["vs"]) and np.isinf(fit.negative.covariance).any()
    assert not fit.identifiable
