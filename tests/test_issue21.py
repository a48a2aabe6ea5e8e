"""Issue 21, items 1, 3 and 5: raw-log identification, a model choice one can trust, honest sweeps.

The worm-drive-shaped logs come from :mod:`tests.rawlog_cases` (seeded, plain numpy); the
delta-10 servo is a constant-velocity map of a known model plus 5 mN m noise. Reference values
(per-run means, Mahalanobis distances, F-test p-values) are computed here with plain numpy or
an independent identity, sharing no code with the package.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from frictobs.errors import DataError, InputError
from frictobs.identification import fit_friction, synthetic_experiment
from frictobs.identification.modelchoice import branch_f_test
from frictobs.identification.rawlog import RawLog, batch_means_se, read_log, run_means, segment_runs
from frictobs.model.friction import FrictionModel, StribeckBranch
from frictobs.model.paper import TABLE_I

from .cli_runner import run
from .rawlog_cases import NOMINAL, RPM, friction, reference_means, true_lambda, worm_log, write_log

LOG_OPTIONS = ("--raw", "--columns", "t_s,vel_rpm,torque_pct", "--velocity-unit", "rpm", "--torque-scale",
               "9.84e-5")  # fmt: skip
SERVO = StribeckBranch(Fs=0.15, Fc=0.08, vs=0.1, delta=10.0, Fv=0.01)
SERVO_MODEL = FrictionModel(SERVO, SERVO)


def _raw(log: dict) -> RawLog:
    return RawLog(velocity=log["rpm"] * RPM, torque=log["pct"] / 100.0 * NOMINAL, time=log["time"])


def _servo_map(seed: int) -> tuple[np.ndarray, np.ndarray]:
    return synthetic_experiment(SERVO_MODEL, n_per_side=40, speed_range=(0.01, 5.0), noise=0.005, seed=seed)


# -- item 1: raw logs ------------------------------------------------------------------------
def test_issue21_item1_raw_log_fit_equals_the_per_run_fit(capsys, tmp_path):
    """The log's runs are found without a run column (the standstill rows separate them), the
    points are the per-run means computed here by plain numpy from the generator's run ids,
    and the fit of the raw log is the fit of those 46 means; with the run column too."""
    log = worm_log(0)
    path = tmp_path / "worm.csv"
    write_log(path, log, run_column=True)
    vm, tm = reference_means(log)
    reference = fit_friction(vm, tm, delta="auto")
    for extra in ((), ("--run-column", "run_id")):
        code, out, err = run(capsys, "fit", str(path), *LOG_OPTIONS, *extra, "--json")
        assert code == 0, err
        data = json.loads(out)
        pts = data["raw_log"]["points"]
        assert len(pts) == 46 and data["raw_log"]["found"] == (not extra)
        np.testing.assert_allclose([p["velocity"] for p in pts], vm, rtol=1e-12)
        np.testing.assert_allclose([p["torque"] for p in pts], tm, rtol=1e-12)
        assert data["lambda"] == pytest.approx(reference.sector_constant, rel=1e-9)
        assert data["lambda_stderr"] == pytest.approx(reference.sector_constant_se, rel=1e-9)


def test_issue21_item1_zero_velocity_rows_are_counted_and_said(capsys, tmp_path):
    log = worm_log(1)
    path = tmp_path / "worm.csv"
    write_log(path, log)
    standstill = int((~log["moving"]).sum())
    assert standstill == int((log["rpm"] == 0).sum()) and standstill > 400
    code, out, err = run(capsys, "fit", str(path), *LOG_OPTIONS)
    assert code == 0, err
    assert "23000 rows -> 46 constant-velocity runs (found from the velocity)" in out
    assert f"{standstill} rows at velocity 0: {standstill} in standstill stretches" in out
    assert "0 inside moving runs (kept in their run's mean)" in out


def test_issue21_item1_isolated_zeros_are_kept_and_standstills_excluded():
    """A slow run where the quantiser gives two isolated zeros: kept in the run's mean; a
    stretch of 5 zeros between runs: excluded; a time step backwards starts a new run."""
    slow = np.full(40, 1.0)
    slow[[7, 20]] = 0.0
    v = np.concatenate([np.zeros(5), slow, np.zeros(5), np.full(30, -2.0), np.full(30, -2.0)])
    tau = np.concatenate([np.zeros(5), np.full(40, 0.3), np.zeros(5), np.full(30, -0.4), np.full(30, -0.5)])
    time = np.concatenate([np.arange(80) * 1e-3, np.arange(30) * 1e-3])
    labels = segment_runs(v, time=time)
    assert list(np.unique(labels)) == [-1, 0, 1, 2]
    assert np.all(labels[:5] == -1) and np.all(labels[5:45] == 0) and np.all(labels[45:50] == -1)
    table = run_means(RawLog(velocity=v, torque=tau, time=time))
    assert table.n == 3 and table.zero_rows == 12 and table.standstill_rows == 10 and table.zero_kept == 2
    np.testing.assert_allclose(table.velocity, [38 / 40, -2.0, -2.0])
    np.testing.assert_allclose(table.torque, [0.3, -0.4, -0.5])


def test_issue21_item1_batch_means_closed_form():
    """20 rows in 10 batches of 2: the standard error is sd(batch means) / sqrt(10)."""
    x = np.repeat(np.arange(10.0), 2) + np.tile([-0.5, 0.5], 10)
    means = np.arange(10.0)
    want = math.sqrt(np.sum((means - means.mean()) ** 2) / 9) / math.sqrt(10)
    assert batch_means_se(x) == pytest.approx(want, rel=1e-14)
    with pytest.raises(DataError, match="cannot be cut into 10 batches"):
        batch_means_se(np.ones(9))


def _per_run_z(seeds: range) -> tuple[np.ndarray, np.ndarray]:
    """z-scores of the per-run means about the true friction, and of lambda about the truth."""
    z_run, z_lam = [], []
    for seed in seeds:
        log = worm_log(seed, edited=0)
        table = run_means(_raw(log))
        true = np.array([np.sign(s) * friction("positive" if s > 0 else "negative", np.array([abs(s)]))[0]
                         for s in log["speed"]])  # fmt: skip
        z_run += list((table.torque - true) / table.torque_se)
        fit = fit_friction(table.velocity, table.torque, delta=1.0)
        z_lam.append((fit.sector_constant - true_lambda()) / fit.sector_constant_se)
    return np.array(z_run), np.array(z_lam)


def test_issue21_item1_standard_errors_match_the_spread_5_seeds():
    """Cheap version of the 30-seed check: per-run 95 % intervals (t with 9 dof) cover the true
    mean torque (measured 92.5 % for AR(1) noise of coefficient 0.9 over 490 rows), and
    sum z**2 of lambda over 5 seeds stays below chi2_5's 99.9 % quantile (20.5)."""
    from scipy.stats import t as student_t

    z_run, z_lam = _per_run_z(range(5))
    cover = np.mean(np.abs(z_run) <= student_t.ppf(0.975, 9))
    assert 0.85 <= cover <= 0.99, cover
    assert float(np.sum(z_lam**2)) < 20.5, z_lam


@pytest.mark.slow
def test_issue21_item1_standard_errors_match_the_spread_30_seeds():
    """30 seeded logs (measured: lambda's z mean -0.32, SD 1.06; per-run coverage 0.92), and
    the naive fit of the raw samples as independent points, whose standard error is several
    times too small (measured 5.2x on seed 0)."""
    from scipy.stats import t as student_t

    z_run, z_lam = _per_run_z(range(30))
    assert 0.75 <= float(np.std(z_lam, ddof=1)) <= 1.35 and abs(float(np.mean(z_lam))) < 0.6
    assert 0.88 <= float(np.mean(np.abs(z_run) <= student_t.ppf(0.975, 9))) <= 0.98
    raw = _raw(worm_log(0, edited=0))
    table = run_means(raw)
    keep = raw.velocity != 0
    naive = fit_friction(raw.velocity[keep], raw.torque[keep], delta=1.0)
    per_run = fit_friction(table.velocity, table.torque, delta=1.0)
    assert per_run.sector_constant_se > 3.0 * naive.sector_constant_se


def test_issue21_item1_units_columns_and_errors(capsys, tmp_path):
    path = tmp_path / "map.csv"
    path.write_text("speed_deg,torque_mNm\n" + "\n".join(f"{s},{2 + s / 100}" for s in (-90, -45, 45, 90)))
    log = read_log(path, columns=("-", "speed_deg", "torque_mNm"), velocity_unit="deg/s", torque_scale=1e-3)
    np.testing.assert_allclose(log.velocity, np.array([-90, -45, 45, 90]) * math.pi / 180, rtol=1e-15)
    np.testing.assert_allclose(log.torque, (2 + np.array([-90, -45, 45, 90]) / 100) * 1e-3, rtol=1e-15)
    rpm = read_log(path, columns=("-", "speed_deg", "torque_mNm"), velocity_unit="rpm")
    assert rpm.velocity[3] == pytest.approx(90 * 2 * math.pi / 60, rel=1e-15)
    with pytest.raises(InputError, match="velocity unit must be one of"):
        read_log(path, velocity_unit="in/s")  # m/s and mm/s are a linear axis's (issue 21 item 2)
    with pytest.raises(DataError, match="no column 'velocity' for the velocity"):
        read_log(path)
    code, _, err = run(capsys, "fit", str(path), "--columns", "speed_deg,torque_mNm")
    assert code == 2 and err.count("\n") == 1 and "--columns needs three header names" in err
    code, _out, err = run(capsys, "fit", str(path), "--torque-scale", "-1")
    assert code == 2 and err.count("\n") == 1 and "--torque-scale" in err
    huge = tmp_path / "huge.csv"
    huge.write_text("velocity,torque\n1e308,1\n")
    code, _out, err = run(capsys, "fit", str(huge), "--raw", "--velocity-unit", "rpm")
    assert code == 2 and err.count("\n") == 1 and "line 2: velocity is '1e308', outside what the fit" in err
    code, _out, err = run(capsys, "fit", str(huge), "--run-column", "run")
    assert code == 2 and err.count("\n") == 1 and "no column 'run' for the run id" in err


# -- item 3: model choice --------------------------------------------------------------------
def test_issue21_item3_f_test_p_value_is_the_t_test_of_one_parameter():
    """F(1, d) = t(d)**2: p = P(|t_d| > sqrt(F)), computed by the t law (an independent identity)."""
    from scipy.stats import t as student_t

    F, p = branch_f_test(rss_fixed=0.012, rss_free=0.010, dof_free=35)
    assert pytest.approx(0.002 / (0.010 / 35), rel=1e-14) == F
    assert p == pytest.approx(2 * student_t.sf(math.sqrt(F), 35), rel=1e-10)
    assert branch_f_test(0.01, 0.01, 35) == (0.0, 1.0)
    # two extra parameters (a bound changed the count): P[F(2, d) > F] = (1 + 2 F / d) ** (-d / 2)
    F, p = branch_f_test(rss_fixed=0.012, rss_free=0.010, dof_free=35, q=2)
    assert pytest.approx(0.001 / (0.010 / 35), rel=1e-14) == F
    assert p == pytest.approx((1 + 2 * F / 35) ** (-35 / 2), rel=1e-10)


def test_issue21_item3_delta10_servo_default_fit(capsys, tmp_path):
    """The default fit of the delta-10 servo rejects delta = 1 (lack-of-fit warning), frees delta,
    and its lambda is within 10 % of the model's -2.5785; delta = 1 fixed is far off."""
    lam = SERVO.sector_constant()
    assert lam == pytest.approx(-(10 * (0.9**0.9) * math.exp(-0.9)) * 0.07 / 0.1 + 0.01, rel=1e-12)
    v, t = _servo_map(0)
    path = tmp_path / "servo.csv"
    path.write_text("velocity,torque\n" + "\n".join(f"{a:.17g},{b:.17g}" for a, b in zip(v, t, strict=True)))
    code, out, err = run(capsys, "fit", str(path), "--json")
    assert code == 0
    data = json.loads(out)
    assert data["delta"] == "free" and data["model_choice"]["rejected"]
    assert "lack of fit of delta = 1" in err
    assert abs(data["lambda"] / lam - 1) < 0.1
    lo, hi = data["lambda_ci"]
    assert lo <= lam <= hi
    if 10.0 in (data["positive"]["delta"], data["negative"]["delta"]):
        assert "delta ended on its upper bound" in err
    fixed = fit_friction(v, t, delta=1.0)
    assert abs(fixed.sector_constant / lam - 1) > 0.5


def _servo_coverage(seeds: range) -> tuple[int, int]:
    lam, covered, close = SERVO.sector_constant(), 0, 0
    for seed in seeds:
        fit = fit_friction(*_servo_map(seed), delta="auto")
        lo, hi = fit.sector_constant_ci()
        covered += lo <= lam <= hi
        close += abs(fit.sector_constant / lam - 1) <= 0.1 or any("lack of fit" in w for w in fit.warnings)
    return covered, close


def test_issue21_item3_delta10_coverage_5_seeds():
    covered, close = _servo_coverage(range(5))
    assert close == 5 and covered >= 4


@pytest.mark.slow
def test_issue21_item3_delta10_coverage_30_seeds():
    """Measured: 28 of 30 default-fit 95 % intervals cover lambda (delta = 1 fixed: 0 of 30);
    29 of 30 lambdas within 10 %, every fit warns of the lack of fit of delta = 1."""
    covered, close = _servo_coverage(range(30))
    assert close == 30 and covered >= 25


def test_issue21_item3_table_i_keeps_delta_fixed_and_widens_lambda_by_the_hull():
    """Table I data (delta = 1): the F-test keeps delta = 1 and lambda's interval is the hull of
    the fixed and the free model's intervals, both refitted here."""
    v, t = synthetic_experiment(TABLE_I, seed=3)
    fit = fit_friction(v, t, delta="auto")
    assert not fit.model_choice.rejected and not fit.free_delta
    a = fit_friction(v, t, delta=1.0).sector_constant_ci()
    b = fit_friction(v, t, delta="free").sector_constant_ci()
    assert fit.sector_constant_ci() == pytest.approx((min(a[0], b[0]), max(a[1], b[1])), rel=1e-12)
    assert fit.sector_constant_ci(model_choice=False) == pytest.approx(a, rel=1e-12)


def test_issue21_item3_outliers_flagged_and_soft_l1_changes_the_answer():
    """Four gross outliers of 0.3 N m on Table I data: flagged from the residuals, and the
    soft_l1 refit moves lambda back next to Table I's (-2.5 within 0.5 N m s/rad) while the
    linear fit misses it."""
    v, t = synthetic_experiment(TABLE_I, seed=2, outliers=4)
    fit = fit_friction(v, t)
    assert len(fit.outliers) >= 3 and fit.robust_refit is not None
    assert any("`loss` = soft_l1" in w for w in fit.warnings)  # the CLI prints it as --loss soft_l1
    lam = TABLE_I.sector_constant()
    assert abs(fit.robust_refit["lambda"] - lam) < 0.5 < abs(fit.sector_constant - lam)
    clean = fit_friction(*synthetic_experiment(TABLE_I, seed=2))
    assert clean.outliers == () and clean.robust_refit is None


def test_issue21_item3_worm_log_edited_samples_are_flagged(capsys, tmp_path):
    log = worm_log(0)
    path = tmp_path / "worm.csv"
    write_log(path, log)
    _code, out, err = run(capsys, "fit", str(path), *LOG_OPTIONS, "--json")
    data = json.loads(out)
    lines = [int(r) + 2 for r in log["edited_rows"]]  # header on line 1
    assert data["raw_log"]["outlier_lines"] == lines
    assert data["outliers"] and "refit with --loss soft_l1" in err
    lam = true_lambda()
    assert abs(data["robust_refit"]["lambda"] - lam) < abs(data["lambda"] - lam)


def test_issue21_item3_out_needs_inertia_and_name(capsys, tmp_path):
    from .friction_cases import EXAMPLE

    out_path = tmp_path / "axis.toml"
    code, _, err = run(capsys, "fit", str(EXAMPLE), "--out", str(out_path))
    assert code == 2 and err.count("\n") == 1 and "--out needs --inertia J and --name TEXT" in err
    assert not out_path.exists()
    code, _out, err = run(capsys, "fit", str(EXAMPLE), "--out", str(out_path), "--inertia", "0.05",
                         "--name", "test axis")  # fmt: skip
    assert code == 0
    from frictobs.model.plant import load_plant

    plant = load_plant(out_path)
    assert plant.name == "test axis" and float(plant.B[1, 0]) == pytest.approx(1 / 0.05, rel=1e-12)


# -- item 5: sweeps --------------------------------------------------------------------------
def test_issue21_item5_hunting_runs_are_not_within():
    from frictobs.sweep import summarize

    cols = {
        "run": np.arange(4),
        "final_window_error": np.array([1e-4, 2e-4, 5e-3, 1e-4]),
        "diverged": np.array([False, False, False, True]),
        "hunting": np.array([False, True, False, False]),
        "verdict": np.array(["at rest", "hunting", "sliding", "diverged"]),
        "steady_state_error": np.zeros(4),
    }
    s = summarize(cols, (), 1e-3)
    assert s.within == 1 and s.hunting_inside == 1 and s.band is None


def _fit_json(cov_diag: list[float], Fv: float = 0.08) -> dict:
    branch = {"Fs": 0.5, "Fc": 0.35, "vs": 0.07, "Fv": Fv, "delta": 1.0, "form": "exp",
              "covariance": {"parameters": ["Fs", "Fc", "vs", "Fv", "delta"],
                             "matrix": np.diag(cov_diag).tolist()}}  # fmt: skip
    return {"positive": branch, "negative": dict(branch), "confidence": 0.9}


def test_issue21_item5_band_is_the_joint_confidence_region():
    """A narrow law (truncation inactive): the band flag equals a Mahalanobis distance computed
    here from the drawn columns (Fs, Fc, vs, Fv of both branches, a diagonal covariance), and
    the fraction of 2000 draws in the 90 % band is 0.90 within 4 binomial SDs."""
    from scipy.stats import chi2

    from frictobs.model.plant import rotating_arm
    from frictobs.sweep import SweepSpec

    var = [1e-6, 4e-6, 1e-6, 1e-6, 0.0]
    spec = SweepSpec(monte_carlo=2000, fit=_fit_json(var), seed=4)
    model = FrictionModel.stribeck(Fs=0.5, Fc=0.35, vs=0.07, Fv=0.08)
    plant = rotating_arm(friction=model, viscous_in_A=0.0)
    limit = chi2.ppf(0.9, 8)
    flags = []
    for i in range(2000):
        val = spec.values(i, plant.friction)
        d2 = 0.0
        for s in "+-":
            x = np.array([val["Fs" + s], val["Fc" + s], val["vs" + s], val["Fv" + s]])
            d2 += float(np.sum((x - [0.5, 0.35, 0.07, 0.08]) ** 2 / var[:4]))
        flags.append(spec.in_band(i))
        assert flags[-1] == (d2 <= limit)
    assert abs(np.mean(flags) - 0.9) < 4 * math.sqrt(0.09 / 2000)


def test_issue21_item5_fit_draws_keep_signs():
    """Fv = 0.001 +/- 0.01 and Fc = 0.35 +/- 0.3: every draw has Fv >= 0 and Fs >= Fc > 0."""
    from frictobs.identification import draw_frictions

    fit = _fit_json([1e-4, 0.09, 1e-6, 1e-4, 0.0], Fv=0.001)
    for m in draw_frictions(fit, 500, seed=1):
        for b in (m.positive, m.negative):
            assert b.Fv >= 0 and b.Fs >= b.Fc > 0


def test_issue21_item5_cli_says_hunting_and_the_band(capsys, tmp_path):
    from .friction_cases import EXAMPLE

    code, fit_json, err = run(capsys, "fit", str(EXAMPLE), "--json")
    fit_path = tmp_path / "fit.json"
    fit_path.write_text(fit_json)
    code, out, err = run(
        capsys, "sweep", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9", "--monte-carlo", "3",
        "--from-fit", str(fit_path), "--rate", "5000", "--T", "0.2", "--quiet",
    )  # fmt: skip
    assert code == 0, err
    assert "and no hunting" in out and "truncated to Fs >= Fc > 0, vs > 0, Fv >= 0, delta >= 1" in out
    assert "joint confidence region are within" in out


def test_issue21_item5_recheck_rederives_in_band_and_hunting():
    """A sweep from a fit: the in_band column and the hunting-aware within column are
    re-derived by the re-check; a flipped flag in either is found."""
    from dataclasses import replace

    from frictobs.model.plant import rotating_arm
    from frictobs.model.problem import Gains
    from frictobs.sweep import SweepSpec, sweep

    model = FrictionModel.stribeck(Fs=0.5, Fc=0.35, vs=0.07, Fv=0.08)
    plant = rotating_arm(friction=model, viscous_in_A=0.0)
    spec = SweepSpec(monte_carlo=2, fit=_fit_json([1e-6, 4e-6, 1e-6, 1e-6, 0.0]), seed=0)
    gains = Gains.for_plant(plant, L=[100.0, 80.0], k=[98.0], N=[-8.0, -0.9])
    res = sweep(plant, spec, gains=gains, T=0.1)
    assert res.recheck() == [] and list(res.columns["in_band"]) == [spec.in_band(i) for i in range(2)]
    cols = dict(res.columns, in_band=~res.columns["in_band"])
    assert any("in_band column" in f for f in replace(res, columns=cols).recheck())
    zero, yes = np.zeros(2), np.ones(2, dtype=bool)
    base = dict(res.columns, final_window_error=zero, diverged=~yes, hunting=yes)  # settled but hunting
    assert any("within column" in f for f in replace(res, columns=dict(base, within=yes)).recheck())
    assert not any("within column" in f for f in replace(res, columns=dict(base, within=~yes)).recheck())
