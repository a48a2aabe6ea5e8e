"""The trade-off curve (frictobs.analysis.tradeoff) and the lab options of the CLI (--rate, --quantize,
--max-noise-gain, frictobs tradeoff)."""

from __future__ import annotations

import csv
import io
import json
import math

import numpy as np
import pytest

from frictobs.analysis.tradeoff import knee_index, pareto_front, tradeoff
from frictobs.model.paper import ARM_FV_IN_A, ARM_INERTIA, PAPER_LAMBDA

from .cli_runner import run, run_usage
from .independent import independent_check


def test_pareto_front_drops_dominated_points():
    beta = [1.0, 2.0, 1.5, 3.0, 2.5]
    cost = [1.0, 2.0, 3.0, 4.0, 4.5]  # (1.5, 3) is beaten by (2, 2); (2.5, 4.5) by (3, 4)
    assert pareto_front(beta, cost) == [0, 1, 3]


def test_knee_of_a_curve_with_a_known_corner():
    """beta = min(cost, 10) sampled on a log grid: the knee is the corner at cost = 10."""
    cost = [10 ** (k / 4) for k in range(9)]  # 1 .. 100
    beta = [min(c, 10.0) + 1e-3 * c for c in cost]
    front = pareto_front(beta, cost)
    assert cost[knee_index(beta, cost, front)] == pytest.approx(10.0)
    assert knee_index(beta[:2], cost[:2], [0, 1]) is None


def test_arm_curve_is_certified_and_monotone(arm):
    # the implicit scheme at 5 kHz behind 2e4 counts: every design settles, so the knee is the curve's
    curve = tradeoff(arm, lam=PAPER_LAMBDA, points=6, rate=5000.0, quantize=20000.0, scheme="implicit")
    betas = [p.beta for p in curve.points]
    assert betas == sorted(betas) and len(curve.points) == 6
    for p in curve.points:
        assert p.design.recheck().passed
        assert p.beta / p.radius >= 0.99  # the disk binds: beta -> R
        assert p.t_1pct == pytest.approx(math.log(100 * p.alpha) / p.beta)
        assert p.gamma >= p.k and p.sampled in ("ok", "hunts") and p.noise_rms > 0
    assert curve.knee is not None and curve.knee in curve.front
    assert 0 < curve.knee < len(curve.points) - 1


def test_noise_limited_points_reach_the_closed_form(arm):
    curve = tradeoff(arm, lam=PAPER_LAMBDA, noise_gains=[150.0, 200.0], max_pole_radius=1000.0)
    for p in curve.points:
        bound = p.max_noise_gain + (PAPER_LAMBDA + ARM_FV_IN_A) / ARM_INERTIA
        assert p.gamma <= p.max_noise_gain and p.beta >= 0.99 * bound


# -- command line ---------------------------------------------------------------------------------
def test_synthesize_reports_noise_rms_sampled_check_and_knee(capsys):
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572", "--rate", "5000", "--quantize", "20000",
                         "--scheme", "zoh")  # fmt: skip
    assert code == 0, err
    # ZOH at 5 kHz behind 2e4 counts: the default design hunts in a bounded half-count cycle
    assert "noise gain   gamma = 195.8" in out and "noise RMS" in out
    assert "sampled      HUNTS at 5000 Hz" in out
    assert "3 of them hunt in a bounded limit cycle (+-0.5 counts" in out
    # so does every design of the curve (issue 19 item 4): no knee, the best hunting one is named
    assert (
        "no knee of the trade-off: no design settles at 5000 Hz" in out
        and "the best hunting one is R = " in out
    )
    assert "knee of beta against gamma: beta = " not in out


def test_the_printed_flags_reproduce_the_knee(capsys):
    # the knee's L, k and N come back from a plain synthesize with the flags the summary prints
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572", "--json")
    assert code == 0, err
    knee = json.loads(out)["knee"]
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572")
    line = next(s for s in out.splitlines() if s.startswith("  trade-off"))
    printed = line.split("frictobs synthesize ")[1].split(" gets it")[0]
    assert printed == knee["synthesize_flags"]
    flags = ["--lambda", "-2.572", *printed.split(), "--no-knee", "--json"]
    code, out, err = run(capsys, "synthesize", *flags)
    assert code == 0, err
    again = json.loads(out)
    assert again["beta"] == pytest.approx(knee["beta"], rel=1e-3)
    assert again["N"][0] == pytest.approx(knee["gains"]["N"][0], rel=1e-4)
    assert again["k"] == pytest.approx(knee["gains"]["k"], rel=1e-3)


def test_synthesize_with_a_noise_limit(capsys):
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572", "--max-noise-gain", "150", "--json")
    assert code == 0, err
    d = json.loads(out)
    bound = 150 + (PAPER_LAMBDA + ARM_FV_IN_A) / ARM_INERTIA
    assert d["lab"]["noise_gain"]["gamma"] <= 150 and d["beta"] >= 0.99 * bound
    assert d["noise_limit"]["upper_bound"]["value"] == pytest.approx(bound, rel=1e-12)
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572", "--max-noise-gain", "150")
    assert "among gains with gamma <= 150 < 54.1154, closed form" in out


def test_synthesize_refuses_a_noise_limit_below_the_spr_requirement(capsys):
    code, _out, err = run(capsys, "synthesize", "--lambda", "-2.572", "--max-noise-gain", "90")
    assert code == 1 and err.count("\n") == 1 and "SPR needs |k| > 95.88" in err


def test_synthesize_refuses_a_design_unstable_at_the_rate(capsys):
    argv = ("synthesize", "--lambda", "-2.572", "--max-pole-radius", "1000", "--rate", "250", "--json",
            "--scheme", "zoh")  # fmt: skip
    code, out, err = run(capsys, *argv)
    assert code == 1 and err.count("\n") == 1 and "UNSTABLE when sampled at 250 Hz" in err
    d = json.loads(out)
    assert d["status"] == "sampled_unstable" and "passes at" in d["reason"]


def test_verify_at_a_rate(capsys):
    base = ("verify", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9", "--lambda", "-2.572",
            "--scheme", "zoh")  # fmt: skip
    code, out, _ = run(capsys, *base, "--rate", "5000", "--quantize", "20000")
    assert code == 0 and "gamma = 340.8" in out and "sampled      HUNTS" in out  # bounded: it passes
    # at 20 Hz the loop at lambda grows but the runs settle (stiction holds): it passes; at 10 Hz
    # the loop at the friction's high-speed slope grows too (radius 1.05): refused
    code, out, err = run(capsys, *base, "--rate", "20")
    assert code == 0 and "cannot settle where the friction's slope is lambda" in out and "all settle" in out
    code, out, err = run(capsys, *base, "--rate", "10")
    assert code == 1 and "UNSTABLE when sampled at 10 Hz" in err


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (("synthesize", "--quantize", "20000"), "--quantize needs --rate"),
        (("synthesize", "--rate", "-5"), "rate must be positive"),
        (("tradeoff", "--quantize", "20000"), "--quantize needs --rate"),
        (("verify", "--k", "98", "--L", "100", "80", "--rate", "5000"), "--rate needs --N"),
    ],
)
def test_bad_lab_options_are_one_line(capsys, argv, match):
    code, _out, err = run(capsys, *argv)
    assert code == 2 and err.count("\n") == 1 and match in err and "Traceback" not in err


def test_tradeoff_points_option_is_checked(capsys):
    code, _, err = run_usage(capsys, "tradeoff", "--points", "1")
    assert code == 2 and "2 to 200 points" in err


def test_tradeoff_command_table_csv_json_and_figure(capsys, tmp_path):
    base = ("tradeoff", "--points", "5", "--no-simulation", "--lambda", "-2.572")
    fig = tmp_path / "curve.png"
    code, out, err = run(capsys, *base, "--plot", str(fig))
    assert code == 0, err
    assert "<- knee" in out and "Table II" in out and "frictobs synthesize --max-pole-radius" in out
    assert fig.stat().st_size > 10_000
    code, out, _ = run(capsys, *base, "--csv")
    rows = list(csv.DictReader(io.StringIO(out)))
    assert len(rows) == 6 and rows[-1]["label"] == "Table II"
    assert float(rows[-1]["gamma"]) == pytest.approx(340.84, abs=0.01)
    code, out, _ = run(capsys, *base, "--json")
    d = json.loads(out)
    assert len(d["points"]) == 5 and d["knee"] in d["front"]


# -- issue 18, item 7: an advisory step never kills the main result -----------------------------
def _dense_noise_gain(d: dict) -> float:
    """max over a dense grid of |T_w(jw)| = |-H (jwI - M)^-1 L2 - k|, plain numpy."""
    A, B, C, E = (np.array(d[x], float) for x in "ABCE")
    L, k, lam = np.array(d["L"], float), np.array(d["k"], float).reshape(1, -1), d["lambda"]
    H = E - k @ C
    M = A - L @ C - lam * B @ H
    L2 = L - lam * B @ k
    n = A.shape[0]
    w = np.geomspace(1e-3, 1e7, 20001)
    return max(np.linalg.norm(-H @ np.linalg.solve(1j * x * np.eye(n) - M, L2) - k, 2) for x in w)


def test_item7_max_noise_gain_100_on_the_arm_gives_a_design(capsys):
    """It exited 2 ("the noise-gain iteration did not converge"), while 99 and 101 worked."""
    code, out, err = run(capsys, "synthesize", "--max-noise-gain", "100", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["status"] == "ok" and d["verification"]["passed"]
    assert (
        independent_check(d["A"], d["B"], d["C"], d["E"], d["lambda"], d["L"], d["k"], d["P"], d["beta"])
        == []
    )
    gamma = _dense_noise_gain(d)
    assert 0.999 * np.max(np.abs(d["k"])) <= gamma <= 100.0 * (1 + 1e-9)  # |k| is approached at w -> inf


def test_item7_a_trial_whose_noise_gain_fails_is_skipped_and_said(arm, monkeypatch):
    """The first noise gain of the search raises: the trial is recorded with its reason and
    taken as above the limit, the search still returns a design under the limit."""
    import frictobs.analysis.noise_limit as nl
    from frictobs.errors import NumericalError

    calls = []

    def failing_once(problem, gains):
        calls.append(1)
        if len(calls) == 1:
            raise NumericalError("the noise-gain iteration did not converge (injected)")
        return real(problem, gains)

    real = nl.noise_gain
    monkeypatch.setattr(nl, "noise_gain", failing_once)
    r = nl.synthesize_noise_limited(arm, lam=PAPER_LAMBDA, max_noise_gain=150.0, max_pole_radius=1000.0)
    assert len(r.skipped) == 1 and "injected" in r.skipped[0].note and r.skipped[0].gamma is None
    assert r.trials[0] is r.skipped[0] and r.to_dict()["skipped"] == 1
    assert r.noise.upper <= 150.0 and r.design.recheck().passed


def test_item7_tradeoff_over_noise_limits_keeps_the_curve(capsys):
    code, out, err = run(
        capsys, "tradeoff", "--max-noise-gain", "100", "150", "200", "--no-simulation", "--json"
    )
    assert code == 0, err
    d = json.loads(out)
    labels = [p["label"] for p in d["points"]] + [s["label"] for s in d["skipped"]]
    assert sorted(labels) == ["G = 100", "G = 150", "G = 200"]
    for p in d["points"]:
        assert p["gamma"] <= p["max_noise_gain"] * (1 + 1e-9)


def test_item7_a_failed_knee_is_a_note_and_the_design_stands(capsys, monkeypatch):
    import frictobs.analysis.tradeoff as tr
    from frictobs.errors import NumericalError

    def failing(*args, **kwargs):
        raise NumericalError("the noise-gain iteration did not converge (injected)")

    monkeypatch.setattr(tr, "knee", failing)  # what synthesize computes its knee with
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572", "--max-pole-radius", "20")
    assert code == 0, err
    assert (
        "  note         the knee of the trade-off was not computed: the noise-gain iteration did not " in out
    )
    assert "verification (numpy, independent of the solver): PASSED" in out
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572", "--max-pole-radius", "20", "--json")
    d = json.loads(out)
    assert code == 0 and d["status"] == "ok" and "knee" not in d and "injected" in d["knee_note"]


def test_item7_the_knee_passes_the_sampled_check_at_the_rate(arm):
    """tradeoff --max-pole-radius 1000 --rate 250 named R = 118.4 (unstable at 250 Hz) the knee."""
    curve = tradeoff(arm, lam=PAPER_LAMBDA, max_pole_radius=1000.0, points=6, rate=250.0, scheme="zoh")
    verdicts = [p.sampled for p in curve.points]
    passing = ("ok", "hunts")  # hunts: bounded, it passes with a warning
    assert "unstable" in verdicts and any(v in passing for v in verdicts)  # the case is a real one
    assert all(curve.points[i].sampled in passing for i in curve.front)
    if verdicts.count("ok") >= 3:  # then only designs whose runs settle make the front
        assert all(curve.points[i].sampled == "ok" for i in curve.front)
    assert curve.knee is None or curve.points[curve.knee].sampled in passing


# -- issue 18, item 8: the gear ratio ----------------------------------------------------------
def test_item8_tradeoff_uses_the_gear_ratio(capsys):
    base = ("tradeoff", "--max-pole-radius", "20", "40", "--no-simulation", "--rate", "5000",
            "--quantize", "20000", "--json")  # fmt: skip
    rms = {}
    for ratio in ("1", "10"):
        code, out, err = run(capsys, *base, "--gear-ratio", ratio)
        assert code == 0, err
        d = json.loads(out)
        assert d["gear_ratio"] == float(ratio) and d["noise_rms_scheme"] == "zoh"
        rms[ratio] = [p["noise_rms"] for p in d["points"]]
    # one count is 2 pi / (counts * ratio): the RMS is linear in the noise's standard deviation
    assert rms["10"] == pytest.approx([r / 10 for r in rms["1"]], rel=1e-12)
    # the curve's N has its poles at -(40 / 5) (1, 1.2): synthesize the first point alone
    code, out, _ = run(capsys, "synthesize", "--max-pole-radius", "20", "--poles", "-8", "-9.6", "--no-knee",
                       "--rate", "5000", "--quantize", "20000", "--gear-ratio", "10", "--json")  # fmt: skip
    assert json.loads(out)["lab"]["noise_rms"]["rms"] == pytest.approx(rms["10"][0], rel=1e-9)
    # the text says whose loop the RMS is (the ZOH controller's), not the implicit scheme of the check
    code, out, _ = run(capsys, *base[:-1], "--points", "2")
    assert (
        code == 0 and "the ZOH controller's linear loop" in out and "not known for the implicit scheme" in out
    )


@pytest.mark.parametrize("command", ["tradeoff", "synthesize", "verify"])
@pytest.mark.parametrize("ratio", ["-5", "0"])
def test_item8_gear_ratio_zero_or_negative_is_refused(capsys, command, ratio):
    extra = ("--k", "98", "--L", "100", "80") if command == "verify" else ()
    code, _, err = run_usage(capsys, command, *extra, "--gear-ratio", ratio)
    assert code == 2 and "--gear-ratio" in err and "positive" in err and err.count("\n") == 1


def test_item8_library_refuses_a_bad_gear_ratio(arm):
    from frictobs.analysis.lab import lab_report
    from frictobs.errors import InputError
    from frictobs.model.problem import Gains, Problem

    gains = Gains.for_plant(arm, L=[100.0, 80.0], k=[98.0])
    with pytest.raises(InputError, match="gear_ratio must be positive"):
        lab_report(Problem.of(arm, lam=PAPER_LAMBDA), gains, gear_ratio=-5.0)
    with pytest.raises(InputError, match="gear_ratio must be positive"):
        tradeoff(arm, lam=PAPER_LAMBDA, radii=[20.0, 40.0], gear_ratio=0.0)


# -- issue 18, item 18: the knee of synthesize, located from the searches, only the knee certified --
def _kneedle(beta: list[float], gamma: list[float]) -> int:
    """The knee by the rule of the docs, written apart from the package: the points no other
    beats (higher beta at a gamma no larger), the farthest above the chord through the ends of
    that front in (log gamma, log beta) normalised to the unit square."""
    order = sorted(range(len(beta)), key=lambda i: (gamma[i], -beta[i]))
    front, best = [], -math.inf
    for i in order:
        if beta[i] > best:
            front.append(i)
            best = beta[i]
    x = np.log(np.array([gamma[i] for i in front]))
    y = np.log(np.array([beta[i] for i in front]))
    x, y = (x - x[0]) / (x[-1] - x[0]), (y - y[0]) / (y[-1] - y[0])
    return front[int(np.argmax(y - x))]


def _spr_shifted(M, B, H, b: float) -> bool:
    """T(s - b) = H (sI - M - bI)^-1 B strictly positive real, decided on a dense grid with plain
    numpy: M + bI Hurwitz, Re T(jw - b) > 0 from w = 0 to far above every pole, H B > 0."""
    Mb = M + b * np.eye(M.shape[0])
    if np.max(np.linalg.eigvals(Mb).real) >= 0 or not (H @ B).item() > 0:
        return False
    w = np.concatenate(([0.0], np.geomspace(1e-4, 1e7, 4000)))
    re = [np.real(H @ np.linalg.solve(1j * x * np.eye(M.shape[0]) - Mb, B)).item() for x in w]
    return min(re) > 0


@pytest.mark.parametrize("radius", [100.0, 20.0])
def test_issue18_item18_the_knee_of_synthesize_is_the_knee_of_the_certified_curve(arm, radius):
    """The knee that synthesize prints is located from the searches of the 12 radii and only its
    design is certified: it is the knee of the curve of 12 certified designs (the knee rule
    applied here, apart from the package), with the same beta and gamma to the search's
    tolerance, and its certificate holds (independent numpy check)."""
    from frictobs.analysis.tradeoff import knee
    from frictobs.model.problem import as_problem

    problem = as_problem(arm, lam=PAPER_LAMBDA, max_pole_radius=radius, max_k=1000.0)
    curve = tradeoff(problem)
    assert not curve.skipped and len(curve.points) == 12
    full = curve.points[_kneedle([p.beta for p in curve.points], [p.gamma for p in curve.points])]
    got = knee(problem)
    point = got.knee_point
    assert point is not None and got.located_among == 12 and not got.skipped
    assert point.label == full.label and point.radius == pytest.approx(full.radius, rel=1e-12)
    assert point.beta == pytest.approx(full.beta, rel=1e-3)
    assert point.gamma == pytest.approx(full.gamma, rel=1e-3)
    d = point.design
    assert d.recheck().passed and point.beta == d.beta and point.alpha == d.alpha
    assert (
        independent_check(arm.A, arm.B, arm.C, arm.E, PAPER_LAMBDA, d.L, d.k, d.certificate.P, d.beta) == []
    )


def test_issue18_item18_a_knee_that_fails_its_certification_is_skipped_and_located_again(arm, monkeypatch):
    from frictobs.analysis.tradeoff import knee
    from frictobs.errors import CertificateError
    from frictobs.model.problem import as_problem
    from frictobs.synthesis.observer import SearchedDesign

    problem = as_problem(arm, lam=PAPER_LAMBDA, max_pole_radius=100.0, max_k=1000.0)
    first = knee(problem).knee_point.label
    original = SearchedDesign.design
    refused: list[str] = []

    def failing_once(self):
        if not refused:
            refused.append(f"R = {self.problem.limits.max_pole_radius:.4g}")
            raise CertificateError("the design failed its re-check: injected")
        return original(self)

    monkeypatch.setattr(SearchedDesign, "design", failing_once)
    got = knee(problem)
    assert refused == [first]
    assert got.skipped == ((first, "the design failed its re-check: injected"),) and got.located_among == 12
    # the knee of the certified curve without that radius
    radii = [r for r in np.geomspace(2.0, 100.0, 12) if f"R = {r:.4g}" != first]
    curve = tradeoff(problem, radii=radii)
    assert len(curve.points) == 11
    other = curve.points[_kneedle([p.beta for p in curve.points], [p.gamma for p in curve.points])]
    assert got.knee_point.label == other.label != first
    assert got.knee_point.design.recheck().passed


def test_issue18_item18_a_located_point_sits_at_the_exact_rate_of_its_gains(arm):
    """rate_every_step=False: the search's steps count at the rate each certificate proves, and
    the point's rate is the exact decay rate of the best gains (the largest beta with
    T(s - beta) SPR), checked on a dense grid here; the pole disk binds (beta -> R)."""
    from frictobs.model.problem import as_problem
    from frictobs.synthesis.observer import search_design

    R = 24.11
    problem = as_problem(arm, lam=PAPER_LAMBDA, max_pole_radius=R, max_k=1000.0)
    found = search_design(problem, rate_every_step=False)
    M, H = problem.error_matrices(found.gains)
    rate = found.rate
    assert found.certificate.beta <= rate <= R
    assert rate >= (1 - 1e-3) * R
    assert _spr_shifted(M, arm.B, H, rate * (1 - 1e-5))
    assert not _spr_shifted(M, arm.B, H, rate * (1 + 1e-4))
    # and the certification of that point is a design of its own exact rate, as synthesize's
    d = found.design()
    assert d.recheck().passed and d.beta == pytest.approx(rate, rel=1e-3) and d.beta <= rate * (1 + 1e-9)
