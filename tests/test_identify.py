"""Friction identification of eq. (31): recovery of Table I, uncertainty, data errors, CLI, pipeline.

Reference experiment (as in section V.A): 40 constant velocities per sign on a log-spaced
grid in +/-[0.005, 2] rad/s, Gaussian torque noise of 0.005 N m, Table I as the truth.
Tolerances (absolute, both branches), about 4 Monte-Carlo standard deviations of the
estimators at this noise level:

    Fs, Fc: 0.012 N m   vs: 0.02 rad/s   Fv: 0.015 N m s/rad   lambda: 0.5 N m s/rad

The rational form (eq. 4) spreads Fc and vs about twice as much; its tolerances are doubled.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import FrozenInstanceError
from pathlib import Path

import numpy as np
import pytest

from frictobs.cli import main
from frictobs.errors import AssumptionError, DataError
from frictobs.friction import TABLE_I, FrictionModel, StribeckBranch
from frictobs.identify import (
    _INTERNAL,
    _jacobian,
    _magnitude,
    fit_friction,
    read_friction_csv,
    shape_factor,
    shape_factor_derivative,
    synthetic_experiment,
    write_friction_csv,
)
from frictobs.plant import load_plant

from .cli_runner import run

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "arm_friction.csv"
TOL = {"Fs": 0.012, "Fc": 0.012, "vs": 0.02, "Fv": 0.015, "lambda": 0.5}
TOL_RATIONAL = {k: 2 * v for k, v in TOL.items()}
SIDES = ("positive", "negative")


def _truth(model: FrictionModel, side: str, p: str) -> float:
    b = getattr(model, side)
    return b.sector_constant() if p == "lambda" else getattr(b, p)


def _estimate(fit, side: str, p: str) -> tuple[float, float]:
    b = getattr(fit, side)
    if p == "lambda":
        return b.sector_constant, b.sector_constant_se
    return b.value(p), b.stderr[p]


def _worst(fit, model: FrictionModel, tol: dict[str, float]) -> float:
    """Largest |estimate - truth| / tolerance over all parameters of both branches."""
    return max(abs(_estimate(fit, s, p)[0] - _truth(model, s, p)) / tol[p] for s in SIDES for p in tol)


def _with_form(model: FrictionModel, form: str, delta: float | None = None) -> FrictionModel:
    def conv(b: StribeckBranch) -> StribeckBranch:
        d = b.delta if delta is None else delta
        return StribeckBranch(Fs=b.Fs, Fc=b.Fc, vs=b.vs, delta=d, Fv=b.Fv, form=form)

    return FrictionModel(conv(model.positive), conv(model.negative))


# -- recovery of Table I --------------------------------------------------------------------
@pytest.mark.parametrize("loss", ["linear", "soft_l1", "huber"])
def test_recovers_table_i_within_tolerance(loss):
    for seed in range(10):
        v, t = synthetic_experiment(TABLE_I, seed=seed)
        fit = fit_friction(v, t, loss=loss)
        for side in SIDES:
            for p, tol in TOL.items():
                est, se = _estimate(fit, side, p)
                err = est - _truth(TABLE_I, side, p)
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
    truth = _with_form(TABLE_I, "rational")
    for seed in range(5):
        v, t = synthetic_experiment(truth, seed=seed)
        fit = fit_friction(v, t, form="rational")
        assert fit.model.positive.form == "rational"
        assert _worst(fit, truth, TOL_RATIONAL) <= 1.0, seed
    # the exponential shape does not describe rational data as well
    v, t = synthetic_experiment(truth, noise=0.0)
    assert (
        fit_friction(v, t, form="exp").positive.rms > 100 * fit_friction(v, t, form="rational").positive.rms
    )


def test_free_delta_recovers_delta_two():
    """With delta = 2 in the truth, a free delta is recovered within 0.6 (about 4 sd)."""
    truth = _with_form(TABLE_I, "exp", delta=2.0)
    for seed in range(5):
        v, t = synthetic_experiment(truth, seed=seed)
        fit = fit_friction(v, t, delta="free")
        assert fit.free_delta
        for side in SIDES:
            b = getattr(fit, side)
            assert abs(b.value("delta") - 2.0) <= 0.6
            assert math.isfinite(b.stderr["delta"]) and b.stderr["delta"] > 0
            assert b.dof == 40 - 5
        assert _worst(fit, truth, TOL) <= 1.0
        # lambda of the truth via eq. (6) with rho(2) = exp(-1/2) sqrt(2)
        assert _truth(truth, "positive", "lambda") == pytest.approx(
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
    truth = _with_form(TABLE_I, "exp", delta=2.0)
    v, t = synthetic_experiment(truth, seed=3)
    fit = fit_friction(v, t, delta=2.0)
    assert fit.positive.value("delta") == 2.0 and fit.positive.fixed == ("delta",)
    assert _worst(fit, truth, TOL) <= 1.0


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
            worst[loss].append(_worst(fit_friction(v, t, loss=loss), TABLE_I, TOL))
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
            e, se = _estimate(fit, side, p)
            est[(side, p)].append(e)
            ses[(side, p)].append(se)
        for side in SIDES:
            for p in ("Fs", "Fc", "vs", "Fv"):
                lo, hi = getattr(fit, side).ci[p]
                covered.append(lo <= _truth(TABLE_I, side, p) <= hi)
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
    truth = _with_form(TABLE_I, "exp", delta=2.0)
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
    J = _jacobian(th, speed, form)
    for i, name in enumerate(_INTERNAL):
        h = 1e-7 * max(abs(th[i]), 1e-3)
        e = np.zeros(5)
        e[i] = h
        fd = (_magnitude(th + e, speed, form) - _magnitude(th - e, speed, form)) / (2 * h)
        assert np.allclose(J[:, i], fd, rtol=1e-6, atol=1e-8), name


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


def test_coulomb_data_give_no_stribeck_drop(tmp_path, capsys):
    model = FrictionModel(StribeckBranch(Fs=0.4, Fc=0.4, Fv=0.05), StribeckBranch(Fs=0.3, Fc=0.3, Fv=0.06))
    v, t = synthetic_experiment(model, seed=0, noise=0.002)
    write_friction_csv(tmp_path / "coulomb.csv", v, t)
    code, out, err = run(capsys, *["fit", str(tmp_path / "coulomb.csv")])
    assert code == 0 and "not identifiable" in out
    assert err.startswith("frictobs fit: warning: negative velocities: no Stribeck drop found")
    fit = fit_friction(v, t)
    for side in SIDES:
        b = getattr(fit, side)
        assert b.value("Fs") - b.value("Fc") < 0.01
    drop_free = [s for s in SIDES if "Fs" in getattr(fit, s).at_bound]
    for s in drop_free:
        b = getattr(fit, s)
        assert math.isnan(b.stderr["vs"]) and b.sector_constant == b.value("Fv")
        assert any(s in w and "not identifiable" in w for w in fit.warnings)
    assert abs(fit.sector_constant - 0.05) < 0.2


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


# -- CSV --------------------------------------------------------------------------------------
def test_example_file_is_the_seeded_table_i_experiment():
    data = read_friction_csv(EXAMPLE)
    v, t = synthetic_experiment(TABLE_I, seed=0)
    assert np.allclose(data.velocity, v, rtol=1e-5, atol=0)
    assert np.allclose(data.torque, t, rtol=0, atol=1e-6)
    fit = fit_friction(data.velocity, data.torque)
    assert _worst(fit, TABLE_I, TOL) <= 1.0


def test_csv_extra_columns_header_case_and_zero_rows(tmp_path):
    v, t = synthetic_experiment(TABLE_I, seed=7)
    path = tmp_path / "d.csv"
    lines = ["time, Torque ,VELOCITY,note"]
    lines += [f"{i},{float(b)!r},{float(a)!r},x" for i, (a, b) in enumerate(zip(v, t, strict=True))]
    lines += ["", "99,0.123,0,hold", "100,-0.3,0.0,hold", "101,0.0,-0,hold"]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    data = read_friction_csv(path)
    assert data.n == 83
    fit = fit_friction(data.velocity, data.torque, source=data.source)
    assert fit.n_zero_dropped == 3 and fit.velocity.size == 80
    ref = fit_friction(v, t)
    assert fit.positive.branch == ref.positive.branch and fit.negative.branch == ref.negative.branch


def test_write_and_read_round_trip(tmp_path):
    v, t = synthetic_experiment(TABLE_I, seed=0)
    write_friction_csv(tmp_path / "x.csv", v, t)
    assert (tmp_path / "x.csv").read_text() == EXAMPLE.read_text()


# -- bad data through the CLI: exit code 2, one line, no traceback -----------------------------
def _write(tmp_path, text, name="d.csv"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return str(p)


def _rows(v, t):
    return "velocity,torque\n" + "".join(f"{a},{b}\n" for a, b in zip(v, t, strict=True))


BAD = {
    "too_few_points": (
        lambda: _rows([-0.1, -0.5, -1, -2, 0.1, 0.5, 1.0], [-0.5, -0.4, -0.45, -0.5, 0.5, 0.4, 0.45]),
        "needs at least 5 points",
    ),
    "only_positive": (lambda: _rows(np.geomspace(0.01, 1, 20), np.full(20, 0.4)), "only positive velocities"),
    "only_negative": (
        lambda: _rows(-np.geomspace(0.01, 1, 20), np.full(20, -0.4)),
        "only negative velocities",
    ),
    "nan": (lambda: "velocity,torque\n0.1,0.5\n-0.1,nan\n", "line 3: torque is 'nan'"),
    "inf": (lambda: "velocity,torque\ninf,0.5\n-0.1,-0.5\n", "line 2: velocity is 'inf'"),
    "missing_column": (lambda: "v,tau\n0.1,0.5\n", "column(s) ['velocity', 'torque'] missing"),
    "missing_torque": (lambda: "velocity,force\n0.1,0.5\n", "found columns ['velocity', 'force']"),
    "non_numeric": (
        lambda: "velocity,torque\n0.1,0.5\n-0.1,0,5\n0.2,abc\n",
        "torque cell 'abc' is not a number",
    ),
    "empty_cell": (lambda: "velocity,torque\n0.1,\n", "torque cell '' is not a number"),
    "short_row": (lambda: "velocity,torque\n0.1\n", "line 2: 1 cell(s)"),
    "zero_only": (lambda: _rows([0.0] * 6, [0.1, -0.2, 0.3, 0.0, 0.1, 0.2]), "all 6 rows have velocity 0"),
    "header_only": (lambda: "velocity,torque\n", "no data rows"),
    "empty_file": (lambda: "", "the file is empty"),
    "wrong_sign": (
        lambda: _rows(
            np.r_[-np.geomspace(0.01, 1, 10), np.geomspace(0.01, 1, 10)],
            np.r_[np.full(10, 0.4), np.full(10, -0.4)],
        ),
        "flip its sign",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_data_is_one_line_exit_2(tmp_path, capsys, case):
    make, expected = BAD[case]
    path = _write(tmp_path, make())
    code, out, err = run(capsys, *["fit", path])
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("frictobs fit: error: "), err
    assert "Traceback" not in err
    assert expected in err, err


def test_unreadable_files_are_one_line_exit_2(tmp_path, capsys):
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"\xff\xfe\x00\x81velocity")
    for path, expected in (
        (tmp_path / "absent.csv", "cannot read data file"),
        (tmp_path, "cannot read data file"),  # a directory
        (binary, "not a UTF-8 text file"),
    ):
        code, out, err = run(capsys, *["fit", str(path)])
        assert code == 2 and out == ""
        assert err.count("\n") == 1 and expected in err and "Traceback" not in err, err


def test_bad_options_exit_2(tmp_path, capsys):
    code, _, err = run(capsys, *["fit", str(EXAMPLE), "--delta", "0.5"])
    assert code == 2 and "Assumption 1" in err and err.count("\n") == 1
    with pytest.raises(SystemExit) as exc:
        main(["fit", str(EXAMPLE), "--delta", "2", "--free-delta"])
    assert exc.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1
    code, _, err = run(capsys, *["fit", str(EXAMPLE), "--out", str(tmp_path / "no" / "such" / "dir.toml")])
    assert code == 2 and "cannot write plant file" in err and err.count("\n") == 1
    with pytest.raises(AssumptionError):
        fit_friction([1, 2], [1, 2], delta=0.9)
    with pytest.raises(DataError, match="velocity has 2 entries but torque has 3"):
        fit_friction([1, 2], [1, 2, 3])


# -- CLI output -------------------------------------------------------------------------------
def test_cli_json_reports_each_parameter_per_sign(capsys):
    code, out, err = run(capsys, *["fit", str(EXAMPLE), "--json"])
    assert code == 0 and err == ""
    d = json.loads(out)
    fit = fit_friction(*synthetic_experiment(TABLE_I, seed=0))
    for side in SIDES:
        for p in ("Fs", "Fc", "vs", "Fv", "delta"):
            assert d[side][p] == pytest.approx(getattr(getattr(fit, side).branch, p), rel=1e-4)
            assert p in d[side]["stderr"]
        assert d[side]["stderr"]["delta"] is None  # fixed: no standard error (null)
        assert d[side]["stderr"]["Fs"] > 0 and d[side]["rms"] > 0
    assert d["lambda"] == pytest.approx(fit.sector_constant, rel=1e-3)
    assert d["lambda_stderr"] > 0 and d["lambda_ci"][0] < d["lambda"] < d["lambda_ci"][1]
    assert d["lambda_side"] == "positive"
    assert d["n_points"] == 80 and d["loss"] == "linear" and d["delta"] == "fixed"


def test_cli_text_table_and_free_delta_rational(capsys):
    code, out, _ = run(capsys, *["fit", str(EXAMPLE)])
    assert code == 0
    assert "v > 0 (eq. 30)" in out and "v < 0 (eq. 29)" in out
    row = next(line for line in out.splitlines() if line.strip().startswith("Fs [N m]"))
    assert "+/-" in row
    code, out, _ = run(
        capsys, "fit", str(EXAMPLE), "--free-delta", "--form", "rational", "--loss", "soft_l1", "--json"
    )
    d = json.loads(out)
    assert code == 0 and d["delta"] == "free" and d["form"] == "rational" and d["loss"] == "soft_l1"
    assert d["positive"]["delta"] >= 1.0 and d["positive"]["f_scale"] > 0


def test_cli_plot_writes_png(tmp_path, capsys):
    png = tmp_path / "fig3.png"
    code, out, _ = run(capsys, *["fit", str(EXAMPLE), "--plot", str(png)])
    assert code == 0 and f"wrote figure {png}" in out
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_cli_does_not_import_heavy_modules_for_help():
    code = (
        "import sys, frictobs.cli as c; c.build_parser(); "
        "print(any(m in sys.modules for m in ('scipy.optimize', 'matplotlib')))"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "False"


# -- the whole path: fit, plant file, synthesise, verify ---------------------------------------
def test_fit_plant_file_synthesize_verify(tmp_path, capsys):
    from frictobs.synthesis import synthesize
    from frictobs.verification import verify

    plant_file = tmp_path / "arm_fitted.toml"
    code, out, _ = run(capsys, *["fit", str(EXAMPLE), "--loss", "huber", "--out", str(plant_file), "--json"])
    assert code == 0
    d = json.loads(out)
    plant = load_plant(plant_file)
    fit = fit_friction(*synthetic_experiment(TABLE_I, seed=0), loss="huber")
    assert plant.sector_constant == pytest.approx(d["lambda_plant"], rel=1e-9)
    assert plant.sector_constant == pytest.approx(fit.plant_sector_constant[0], rel=1e-4)
    assert plant.A[1, 1] == pytest.approx(-d["viscous_in_A"] / 0.026)

    # CLI: synthesize from the plant file, then verify the gains it printed
    code, out, err = run(capsys, *["synthesize", "--plant", str(plant_file), "--json"])
    assert code == 0, err
    design = json.loads(out)
    assert design["lambda"] == pytest.approx(plant.sector_constant)
    k, L, N = np.ravel(design["k"]), np.ravel(design["L"]), np.ravel(design["N"])
    argv = [
        "verify",
        "--plant",
        str(plant_file),
        "--k",
        *map(str, k.tolist()),
        "--L",
        *map(str, L.tolist()),
        "--N",
        *map(str, N.tolist()),
    ]
    code, out, err = run(capsys, *[*argv, "--json"])
    assert code == 0, err
    report = json.loads(out)
    assert report["theorem1"] and report["theorem2"] and report["passed"]

    # Python API on the same plant
    des = synthesize(plant)
    assert des.verify().passed
    ver = verify(plant, k=des.k, L=des.L, N=des.N)
    assert ver.passed
    # the gains tolerate the fitted lambda minus three standard errors of it
    assert ver.lambda_robust <= plant.sector_constant - 3 * d["lambda_plant_stderr"]
