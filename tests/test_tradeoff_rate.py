"""Issue 19, item 4: the trade-off at a rate and encoder ranks its designs by their sampled
behaviour (frictobs.analysis.tradeoff, the rate path).

The knee's and a rejected row's behaviour is re-simulated here with frictobs.simulation from
starts of the test's own (the ranking itself reads the sampled check's runs)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from frictobs.analysis.tradeoff import tradeoff
from frictobs.model.encoder import encoder_quantum
from frictobs.model.paper import PAPER_LAMBDA
from frictobs.simulation import Sampling, simulate

from .cli_runner import run

RATE, COUNTS = 5000.0, 20000.0


@pytest.fixture(scope="module")
def curve(arm):
    # ZOH at 5 kHz behind 2e4 counts, radii 8..400: the slow designs hunt, the fast ones settle
    return tradeoff(arm, lam=PAPER_LAMBDA, max_pole_radius=400.0, points=8, rate=RATE, quantize=COUNTS,
                    scheme="zoh")  # fmt: skip


def test_issue19_item4_knee_does_not_hunt_and_a_rejected_row_does(arm, curve):
    """The knee is among the rows that pass without hunting; its own runs from six other starts do
    not hunt; a row the ranking rejects hunts when simulated from the check's starts."""
    knee = curve.knee_point
    assert knee is not None and knee.sampled == "ok" and knee.hunting_runs == "0/3"
    rejected = [p for p in curve.points if p.sampled == "hunts"]
    assert rejected and all(curve.points.index(p) not in curve.front for p in rejected)
    assert all(curve.points[i].sampled == "ok" for i in curve.front)
    q = encoder_quantum(COUNTS)
    s = Sampling(rate=RATE, quantize=COUNTS, scheme="zoh")
    for y0 in (1.0, -0.3, 0.2, -1.2, 0.8, -0.6):
        x0 = np.array([y0, 0.0])
        m = simulate(arm, gains=knee.gains, x0=x0, xhat0=0.9 * x0, T=10.0, sampling=s).metrics
        assert not m.diverged and not m.hunting.hunting, y0
        assert m.steady_state_error <= 0.5 * q * (1 + 1e-9)  # within half a count
    row = rejected[0]
    hunted = []
    for y0 in (-1.57, 0.5, -0.05):  # the check's starts, the estimate at 1.5 / 1.57 of the state
        x0 = np.array([y0, 0.0])
        m = simulate(arm, gains=row.gains, x0=x0, xhat0=1.5 / 1.57 * x0, T=10.0, sampling=s).metrics
        hunted.append(m.hunting.hunting)
    assert sum(hunted) == row.runs.hunting >= 1
    assert row.runs.amplitude >= 0.5 * q * (1 - 1e-9)


def test_issue19_item4_ranking_ties_go_to_the_smaller_final_error(curve):
    """The knee has the largest knee criterion among the settling front, or lies within KNEE_TIE
    of it with a smaller final error than every point of larger criterion."""
    from frictobs.analysis.tradeoff import KNEE_TIE, knee_distances

    front = list(curve.front)
    betas = [p.beta for p in curve.points]
    gammas = [p.gamma for p in curve.points]
    dist = knee_distances(betas, gammas, front)
    j = front.index(curve.knee)
    assert dist[j] >= dist.max() - KNEE_TIE
    for jj, i in enumerate(front):
        if dist[jj] > dist[j]:
            assert curve.points[i].final_error_counts > curve.knee_point.final_error_counts


def test_issue19_item4_columns_in_the_json_and_the_text(capsys, curve):
    """Per row: hunting runs of how many, final error in counts, reversals/s, peak torque of the
    runs; with no settling row the note names the best hunting one with its amplitude."""
    base = ("tradeoff", "--lambda", "-2.572", "--max-pole-radius", "400", "--points", "2", "--no-simulation",
            "--rate", "5000", "--quantize", "20000", "--scheme", "zoh")  # fmt: skip
    code, out, err = run(capsys, *base, "--json")
    assert code == 0, err
    data = json.loads(out)
    q = encoder_quantum(COUNTS)
    for row in data["points"]:
        runs = row["sampled_runs"]
        assert row["hunting_runs"] == f"{runs['hunting'] + runs['diverged']}/{runs['runs']}"
        assert row["final_error_counts"] == pytest.approx(runs["final_error"] / q, rel=1e-12)
        assert row["reversals_per_second"] == runs["reversals_per_second"]
        assert row["runs_peak_torque"] == runs["peak_torque"] > 0
    verdicts = [row["sampled"] for row in data["points"]]
    assert verdicts == ["hunts", "ok"]  # R = 8 hunts, R = 400 settles (as in the 8-point curve)
    assert data["knee"] is None and "only 1 design(s) settle" in data["ranking_note"] and "R = 400" in data[
        "ranking_note"]  # fmt: skip
    code, out, err = run(capsys, *base)
    assert code == 0, err
    head = next(ln for ln in out.splitlines() if "hunting" in ln and "design" in ln)
    assert head.split()[-5:] == ["hunting", "final", "rev/s", "runs", "|u|"]
    r8 = next(ln for ln in out.splitlines() if ln.strip().startswith("R = 8 "))
    assert data["points"][0]["hunting_runs"] in r8.split()
    assert "ranking      only 1 design(s) settle at 5000 Hz" in out


def test_issue19_item4_no_settling_row_names_the_best_hunting_one(arm):
    """ZOH at 5 kHz, 2e4 counts, radii 2..100: every design hunts; no knee, the best hunting one named."""
    c = tradeoff(arm, lam=PAPER_LAMBDA, radii=[2.0, 100.0], max_pole_radius=100.0, rate=RATE, quantize=COUNTS,
                 scheme="zoh")  # fmt: skip
    assert [p.sampled for p in c.points] == ["hunts", "hunts"]
    assert c.knee is None and c.front == () and c.best_hunting is not None
    best = c.points[c.best_hunting]
    assert best.runs.amplitude == min(p.runs.amplitude for p in c.points)
    amp = best.runs.amplitude / encoder_quantum(COUNTS)
    assert "no design settles at 5000 Hz" in c.ranking_note and f"+-{amp:.3g} counts" in c.ranking_note


def test_issue19_item4_no_rate_no_runs(arm):
    c = tradeoff(arm, lam=PAPER_LAMBDA, radii=[10.0, 20.0, 40.0], max_pole_radius=40.0)
    assert all(p.runs is None and p.hunting_runs is None for p in c.points)
    assert c.ranking_note == "" and c.best_hunting is None
