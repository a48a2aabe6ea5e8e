"""The trade-off curve (frictobs.analysis.tradeoff) and the lab options of the CLI (--rate, --quantize,
--max-noise-gain, frictobs tradeoff)."""

from __future__ import annotations

import csv
import io
import json
import math

import pytest

from frictobs.analysis.tradeoff import knee_index, pareto_front, tradeoff
from frictobs.model.paper import ARM_FV_IN_A, ARM_INERTIA, PAPER_LAMBDA

from .cli_runner import run, run_usage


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
    curve = tradeoff(arm, lam=PAPER_LAMBDA, points=6, rate=5000.0, quantize=20000.0)
    betas = [p.beta for p in curve.points]
    assert betas == sorted(betas) and len(curve.points) == 6
    for p in curve.points:
        assert p.design.recheck().passed
        assert p.beta / p.radius >= 0.99  # the disk binds: beta -> R
        assert p.t_1pct == pytest.approx(math.log(100 * p.alpha) / p.beta)
        assert p.gamma >= p.k and p.sampled == "ok" and p.noise_rms > 0
    assert curve.knee is not None and curve.knee in curve.front
    assert 0 < curve.knee < len(curve.points) - 1


def test_noise_limited_points_reach_the_closed_form(arm):
    curve = tradeoff(arm, lam=PAPER_LAMBDA, noise_gains=[150.0, 200.0], max_pole_radius=1000.0)
    for p in curve.points:
        bound = p.max_noise_gain + (PAPER_LAMBDA + ARM_FV_IN_A) / ARM_INERTIA
        assert p.gamma <= p.max_noise_gain and p.beta >= 0.99 * bound


# -- command line ---------------------------------------------------------------------------------
def test_synthesize_reports_noise_rms_sampled_check_and_knee(capsys):
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572", "--rate", "5000", "--quantize", "20000")
    assert code == 0, err
    assert "noise gain   gamma = 195.8" in out and "noise RMS" in out and "sampled      OK at 5000 Hz" in out
    assert "knee of beta against gamma: beta = 24.09 1/s" in out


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
    argv = ("synthesize", "--lambda", "-2.572", "--max-pole-radius", "1000", "--rate", "250", "--json")
    code, out, err = run(capsys, *argv)
    assert code == 1 and err.count("\n") == 1 and "UNSTABLE when sampled at 250 Hz" in err
    d = json.loads(out)
    assert d["status"] == "sampled_unstable" and "passes at" in d["reason"]


def test_verify_at_a_rate(capsys):
    base = ("verify", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9", "--lambda", "-2.572")
    code, out, _ = run(capsys, *base, "--rate", "5000", "--quantize", "20000")
    assert code == 0 and "gamma = 340.8" in out and "sampled      OK" in out
    code, out, err = run(capsys, *base, "--rate", "50")
    assert code == 1 and "UNSTABLE when sampled at 50 Hz" in err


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
