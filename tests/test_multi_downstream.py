"""Issue 22, item 4: the sampled verdict downstream for p > 1, and the rule that calls a run diverging.

* the rule (frictobs.analysis.growth) on traces written here in closed form: a run resting or
  hunting a few counts away is not diverging, a growing one and one far past every start are;
* the false DIVERGES of a coarse encoder (256 counts per revolution, a 0.05 rad start ending some
  counts away) is gone, for p = 1 (the arm, R = 15) and p = 2 (the two-mass drive), the run's
  boundedness recounted from its own recorded samples; a truly unstable sampled loop (a very low
  rate) is still DIVERGES, its runs leaving the divergence bound;
* ``tradeoff --plant FILE --rate R [--quantize Q]``: each row's verdict is that of
  sampled_check_multi for the curve's N, the front is the Pareto front (written here) of the rows
  that settle, text / JSON / CSV;
* ``sweep --plant FILE --rate R --quantize Q``: hunting and final counts per run, the counts
  recounted from an independent run of the simulator, the envelope not claimed as proven;
* ``verify --plant FILE --k --L --N --rate R [--quantize Q]``: the verdict of the given gains.
"""

from __future__ import annotations

import csv
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from frictobs.analysis.growth import growth_of
from frictobs.model.multi import load_multi_plant

from .cli_runner import run

TWO_MASS = Path(__file__).resolve().parents[1] / "examples" / "two_mass.toml"
Q256 = 2 * math.pi / 256  # one count of a 256-count encoder [rad]
START = ["--x0", "-1.57", "0", "-1.2", "0", "--xhat0", "-1.5", "0", "-1.25", "0"]


@pytest.fixture(scope="module")
def plant():
    return load_multi_plant(TWO_MASS)


@pytest.fixture(scope="module")
def r50(plant):
    """The two-mass design at R = 50 with N at -R/5 (1, 1.2, 1.4, 1.6), as synthesize --plant."""
    from frictobs.synthesis.multi import synthesize_multi
    from frictobs.synthesis.multi_feedback import default_poles_multi, place_multi

    design = synthesize_multi(plant, max_pole_radius=50.0)
    return design, place_multi(plant, default_poles_multi(plant.n, 10.0)).N


def _flat(M) -> list[str]:
    return [repr(float(v)) for v in np.asarray(M).ravel()]


# -- the rule, on traces written in closed form ---------------------------------------------------
def test_issue22_item4_growth_rule_on_closed_form_traces():
    t = np.linspace(0.0, 10.0, 10001)
    y0 = 0.05
    # at rest 6 counts away (over twice the start): not growing, not past twice the largest start
    rest = np.where(t < 1.0, y0, 6 * Q256)
    g = growth_of(t, rest, start=y0, largest_start=1.57, quantum=Q256)
    assert not g.grew and g.final_peak == pytest.approx(6 * Q256) and g.final_peak > 2 * y0
    # a cycle of +-5 counts about +1 count, period 3.3 s (longer than a quarter): not growing
    cycle = Q256 * (1.0 + 5.0 * np.sin(2 * math.pi * t / 3.3))
    assert not growth_of(t, cycle, start=y0, largest_start=1.57, quantum=Q256).grew
    # growing as exp(0.3 t): last quarter 0.05 e^3 = 1.0 rad, the quarter before 0.05 e^2.25
    grow = y0 * np.exp(0.3 * t)
    g = growth_of(t, grow, start=y0, largest_start=1.57, quantum=Q256)
    assert g.grew and g.growing and g.final_peak == pytest.approx(y0 * math.exp(3.0), rel=1e-12)
    assert g.earlier_peak == pytest.approx(y0 * math.exp(0.3 * 7.5), rel=1e-3)
    # the same growth within the band of 4 counts (0.098 rad) from a start of 0.01: not called so
    small = 0.01 * np.exp(0.2 * t)  # ends at 0.074 rad, 3 counts
    assert not growth_of(t, small, start=0.01, largest_start=1.57, quantum=Q256).grew
    # bounded but past twice the largest start (3.14 rad): diverging
    far = np.where(t < 5.0, 0.5, 3.2)
    assert growth_of(t, far, start=0.5, largest_start=1.57, quantum=None).grew
    # without an encoder the band is 2 |y(0)|: a run growing past it is diverging
    assert growth_of(t, grow, start=y0, largest_start=1.57, quantum=None).grew
    # two outputs: the larger counts; a NaN is diverging
    both = np.column_stack([rest, grow])
    assert growth_of(t, both, start=y0, largest_start=1.57, quantum=Q256).grew
    assert growth_of(t, np.where(t > 9, np.nan, rest), start=y0, largest_start=1.57, quantum=Q256).grew


# -- the false DIVERGES, p = 1 and p = 2 -------------------------------------------------------------
def test_issue22_item4_coarse_encoder_is_not_diverges_p1():
    """The arm with R = 15 at 1 kHz and 256 counts: the 0.05 rad start ends over 4 counts away (the
    rule before called it diverging: over 2 x 0.05 rad); its recorded |y| over the last quarter is
    no larger than over the quarter before (bounded): OK now."""
    from frictobs import rotating_arm
    from frictobs.analysis.sampled import sampled_check
    from frictobs.model.paper import PAPER_LAMBDA
    from frictobs.simulation import Sampling, simulate
    from frictobs.synthesis.observer import synthesize

    arm = rotating_arm()
    d = synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=15.0, binding=False)
    c = sampled_check(d.problem, d.gains, rate=1000.0, quantize=256.0)
    assert c.verdict == "ok" and c.passed and c.runs.diverged == 0
    r = simulate(arm, gains=d.gains, x0=[-0.05, 0.0], xhat0=[-0.05 * 1.5 / 1.57, 0.0], T=10.0,
                 sampling=Sampling(rate=1000.0, quantize=256.0))  # fmt: skip
    y, t = np.abs(r.y[:, 0]), r.t
    last, before = y[t >= 7.5].max(), y[(t >= 5.0) & (t < 7.5)].max()
    assert last > 2 * 0.05 and last > 4 * Q256  # what the rule before called grown
    assert last <= before + Q256 and y[t >= 2.0].max() < 8 * Q256  # bounded: a few counts
    assert not r.metrics.diverged


def test_issue22_item4_coarse_encoder_is_not_diverges_p2(plant):
    """The two-mass drive (poles -10 .. -16, half its maximal rate) at 1 kHz and 256 counts: the
    0.05 rad start ends over 4 counts away; recounted from the controller's own samples, bounded."""
    from frictobs.analysis.sampled_multi import sampled_check_multi
    from frictobs.simulation.multi import simulate_multi
    from frictobs.synthesis.multi import synthesize_multi
    from frictobs.synthesis.multi_feedback import place_multi

    design = synthesize_multi(plant, decay_fraction=0.5)
    N = place_multi(plant, [-10.0, -12.0, -14.0, -16.0]).N
    c = sampled_check_multi(design, N, rate=1000.0, quantize=256.0)
    assert c.outcome != "diverges" and c.passed and c.diverged == 0
    d = np.linalg.pinv(plant.C) @ np.ones(plant.m)
    r = simulate_multi(design, N, x0=-0.05 * d, xh0=-0.05 * 1.5 / 1.57 * d, t_end=10.0, dt=1e-4, rate=1000.0,
                       quantize=256.0, record_every=100000)  # fmt: skip
    y = np.abs(r.sample_y).max(axis=1)  # the measured outputs, one row per sample (1 kHz)
    assert r.diverged_at is None and y.shape[0] == 10001
    last, before = y[7500:].max(), y[5000:7500].max()
    assert r.final_position_error > 2 * 0.05  # |y(T)|: what the rule before called grown
    assert last <= before + Q256 and y[2000:].max() < 8 * Q256  # measured: bounded, a few counts
    assert c.final_counts[0] > 2 * 0.05 / Q256  # the final error over twice the start, reported


def test_issue22_item4_an_unstable_sampled_loop_is_still_diverges(plant, r50, capsys):
    """At 10 Hz: Table II's gains (p = 1) and the two-mass R = 50 design (p = 2); their runs leave the
    divergence bound (the simulator stops them), and the verdict says DIVERGES."""
    from frictobs import rotating_arm
    from frictobs.analysis.sampled_multi import sampled_check_multi
    from frictobs.simulation import Sampling, simulate
    from frictobs.simulation.multi import simulate_multi

    arm = rotating_arm()
    code, _, err = run(capsys, "verify", "--lambda", "-2.572", "--k", "98", "--L", "100", "80", "--N", "-8",
                       "-0.9", "--rate", "10")  # fmt: skip
    assert code == 1 and "DIVERGING when sampled at 10 Hz" in err and "3 diverged" in err
    from frictobs.model.paper import NOMINAL_K, NOMINAL_L
    from frictobs.model.problem import Gains

    g = Gains(L=NOMINAL_L, k=NOMINAL_K, N=np.array([-8.0, -0.9]))
    r = simulate(
        arm, gains=g, x0=[0.5, 0.0], xhat0=[0.5 * 1.5 / 1.57, 0.0], T=10.0, sampling=Sampling(rate=10.0)
    )
    assert r.metrics.diverged
    design, N = r50
    c = sampled_check_multi(design, N, rate=10.0)
    assert c.outcome == "diverges" and not c.passed and c.diverged >= 1
    d = np.linalg.pinv(plant.C) @ np.ones(plant.m)
    left = [simulate_multi(design, N, x0=y0 * d, xh0=y0 * 1.5 / 1.57 * d, t_end=10.0, dt=1e-4, rate=10.0,
                           record_every=100000).diverged_at for y0 in (-1.57, 0.5, -0.05)]  # fmt: skip
    assert sum(t is not None for t in left) == c.diverged


# -- tradeoff --plant FILE --rate ------------------------------------------------------------------
def _front(rows: list[tuple[float, float]]) -> set[int]:
    """The Pareto front of (beta, gamma), larger beta and smaller gamma better, by brute force."""
    out = set()
    for i, (b, g) in enumerate(rows):
        if not any((b2 >= b and g2 <= g) and (b2 > b or g2 < g) for j, (b2, g2) in enumerate(rows) if j != i):
            out.add(i)
    return out


def test_issue22_item4_tradeoff_at_a_rate_ranks_the_settling_rows(plant):
    """At 12 Hz the R = 5 design diverges and R = 20, 50 settle: each row's verdict is
    sampled_check_multi's for the curve's N (poles -10 .. -16 for max_pole_radius 50), the front is
    the Pareto front of the settling rows alone, and with two of them there is no knee."""
    from frictobs.analysis.sampled_multi import sampled_check_multi
    from frictobs.analysis.tradeoff_multi import tradeoff_multi
    from frictobs.synthesis.multi_feedback import default_poles_multi, place_multi

    curve = tradeoff_multi(plant, radii=[5.0, 20.0, 50.0], max_pole_radius=50.0, rate=12.0)
    N = place_multi(plant, default_poles_multi(plant.n, 10.0)).N
    assert np.array_equal(curve.N, N)
    verdicts = []
    for p in curve.points:
        c = sampled_check_multi(p.design, N, rate=12.0)
        assert c.to_dict() == p.check.to_dict()  # the row is the verdict of its gains
        verdicts.append(c.outcome)
    assert verdicts == ["diverges", "settles", "settles"]  # regression pin (simulated)
    settling = [i for i, v in enumerate(verdicts) if v == "settles"]
    local = _front([(curve.points[i].beta, curve.points[i].gamma) for i in settling])
    assert set(curve.front) == {settling[j] for j in local}
    assert curve.knee is None and "only 2 design(s) settle at 12 Hz" in curve.ranking_note
    row = curve.points[0].to_dict()
    c0 = curve.points[0].check
    assert row["sampled"] == "diverges" and row["hunting_runs"] == f"{c0.hunting + c0.diverged}/3"
    from frictobs.plotting.tradeoff_multi import plot_tradeoff_multi

    fig = plot_tradeoff_multi(curve)  # the row that does not settle is marked, in every panel
    for ax in fig.axes[:4]:
        label = "runs do not settle at 12 Hz (simulated)"
        (marked,) = [ln for ln in ax.get_lines() if ln.get_label() == label]
        assert list(marked.get_ydata()) == [curve.points[0].beta]
    assert "settle at 12 Hz" in fig._suptitle.get_text()


def test_issue22_item4_tradeoff_cli_rate_quantize_text_json_csv(capsys, plant):
    argv = ["tradeoff", "--plant", str(TWO_MASS), "--max-pole-radius", "100", "--points", "3",
            "--rate", "5000", "--quantize", "16384"]  # fmt: skip
    code, out, _ = run(capsys, *argv)
    assert code == 0
    lines = out.splitlines()
    assert "sampled hunting final_1 final_2 rev/s_1 rev/s_2   |u|_1   |u|_2" in lines[1]
    assert any(s.startswith("  front        only designs whose runs settle at 5000 Hz") for s in lines)
    assert "the sampled columns are simulated, not proven" in lines[-1]
    code, out, _ = run(capsys, *argv, "--json")
    data = json.loads(out)
    assert code == 0 and data["rate"] == 5000.0 and data["quantize"] == 16384.0
    for p in data["points"]:
        s = p["sampled_check"]
        assert p["sampled"] in ("ok", "hunts", "diverges") and s["simulated"] is True
        assert p["final_error_counts"] == pytest.approx([e / s["quantum"] for e in s["final_error"]])
        assert s["quantum"] == pytest.approx(2 * math.pi / 16384)
    code, out, _ = run(capsys, *argv, "--csv")
    rows = list(csv.reader(io.StringIO(out)))
    assert rows[0][-8:] == ["sampled", "hunting_runs", "final_error_counts_1", "final_error_counts_2",
                            "reversals_per_second_1", "reversals_per_second_2", "runs_peak_torque_1",
                            "runs_peak_torque_2"]  # fmt: skip
    assert len(rows) == 4 and all(len(r) == len(rows[0]) for r in rows)
    # several radii: the curve's N has the poles -R/5 (1, 1.2, ...) of the largest, as p = 1's
    code, out, _ = run(capsys, "tradeoff", "--plant", str(TWO_MASS), "--max-pole-radius", "5", "20", "50",
                       "--rate", "12", "--json")  # fmt: skip
    N = np.asarray(json.loads(out)["N"])
    poles = np.sort(np.linalg.eigvals(plant.A + plant.B @ N).real)
    assert code == 0 and np.allclose(poles, [-16.0, -14.0, -12.0, -10.0], rtol=1e-9)
    code, _, err = run(capsys, "tradeoff", "--plant", str(TWO_MASS), "--quantize", "256")
    assert code == 2 and "--quantize describes the sampled measurement: give --rate too" in err
    code, _, err = run(capsys, "tradeoff", "--plant", str(TWO_MASS), "--rate", "5000", "--scheme", "zoh")
    assert code == 2 and "--scheme: for plants with one friction element only" in err


# -- sweep --plant FILE --rate --quantize --------------------------------------------------------
def test_issue22_item4_sweep_sampled_fs2(capsys, plant):
    """Fs[2] over 0.5..0.7 at 5 kHz with 2^14 counts, T = 2 s: per run the hunting and the final
    counts; run 0's counts recounted from its own simulation (its design and N made here)."""
    from frictobs.simulation.multi import simulate_multi
    from frictobs.sweep.multi import vary_elements
    from frictobs.synthesis.multi import synthesize_multi
    from frictobs.synthesis.multi_feedback import default_poles_multi, place_multi

    argv = ["sweep", "--plant", str(TWO_MASS), "--vary", "Fs[2]=0.5:0.7:3", "--max-pole-radius", "50",
            "--max-k", "100", *START, "--T", "2", "--rate", "5000", "--quantize", "16384"]  # fmt: skip
    code, out, _ = run(capsys, *argv, "--json")
    assert code == 0
    runs = json.loads(out)["runs"]
    q = 2 * math.pi / 16384
    run0 = vary_elements(plant, {"Fs[2]": 0.5})
    d = synthesize_multi(run0, max_pole_radius=50.0, max_k=100.0)
    N = place_multi(run0, default_poles_multi(plant.n, 10.0)).N
    x0, xh0 = [-1.57, 0, -1.2, 0], [-1.5, 0, -1.25, 0]
    r = simulate_multi(
        d, N, x0=x0, xh0=xh0, t_end=2.0, dt=1e-4, rate=5000.0, quantize=16384.0, record_every=20000
    )
    assert runs["final_counts[1]"][0] == pytest.approx(abs(r.final_output[0]) / q, rel=1e-9)
    assert runs["final_counts[2]"][0] == pytest.approx(abs(r.final_output[1]) / q, rel=1e-9)
    assert runs["hunting[1]"][0] == float(r.elements[0].hunting)
    assert runs["envelope_proven"] == [0.0, 0.0, 0.0]  # an encoder: not proven
    code, out, _ = run(capsys, *argv)
    assert "hunting[1]  hunting[2]  final_counts[1]  final_counts[2]" in out
    assert "with the controller sampled at 5000 Hz (implicit scheme, 16384 counts per revolution" in out
    assert "envelope     not proven for these sampled runs (quantised measurements" in out
    code, _, err = run(capsys, *argv[:-4], "--quantize", "16384")
    assert code == 2 and "--quantize describes the sampled measurement: give --rate too" in err


# -- verify --plant FILE --rate ---------------------------------------------------------------------
def test_issue22_item4_verify_rate_gives_the_sampled_verdict(capsys, r50):
    from frictobs.analysis.sampled_multi import sampled_check_multi

    design, N = r50
    gains = ["--k", *_flat(design.K), "--L", *_flat(design.L)]
    argv = ["verify", "--plant", str(TWO_MASS), *gains, "--N", *_flat(N)]
    code, out, _ = run(capsys, *argv, "--rate", "5000", "--quantize", "16384", "--json")
    data = json.loads(out)
    expect = sampled_check_multi(design, N, rate=5000.0, quantize=16384.0)
    assert code == 0 and data["sampled"] == json.loads(json.dumps(expect.to_dict()))
    code, out, _ = run(capsys, *argv, "--rate", "10")
    line = next(s for s in out.splitlines() if s.startswith("  sampled"))
    assert code == 1 and line.startswith("  sampled      DIVERGES at 10 Hz, implicit scheme")
    code, _, err = run(capsys, "verify", "--plant", str(TWO_MASS), *gains, "--rate", "5000")
    assert code == 2 and "--rate: the sampled verdict runs the closed loop: give --N (p x n) too" in err
    code, _, err = run(capsys, *argv, "--rate", "5000", "--gear-ratio", "2")
    assert code == 2 and "--gear-ratio: for plants with one friction element only" in err


def _sweep_runs(capsys, *extra: str) -> dict:
    argv = ["sweep", "--plant", str(TWO_MASS), "--vary", "Fs[2]=0.5:0.7:2", "--max-pole-radius", "50",
            "--max-k", "100", *START, "--T", "1", "--rate", "1000", "--quantize", "4096",
            "--json"]  # fmt: skip
    code, out, _ = run(capsys, *argv, *extra)
    assert code == 0
    return json.loads(out)


def test_issue22_item4_sweep_scheduler_threads_same_table(capsys):
    """The p-element runs as chunks of the p = 1 schedulers: threads give the inline table."""
    inline = _sweep_runs(capsys)
    threads = _sweep_runs(capsys, "--scheduler", "threads", "--workers", "2")
    assert threads["runs"] == inline["runs"] and threads["summary"] == inline["summary"]
    code, _, err = run(capsys, "sweep", "--plant", str(TWO_MASS), "--vary", "Fs[2]=0.5:0.7:2", *START,
                       "--scheduler", "nowhere")  # fmt: skip
    assert code == 2 and "unknown scheduler 'nowhere'" in err


@pytest.mark.slow
def test_issue22_item4_sweep_scheduler_processes_same_table(capsys):
    """On a local Dask cluster (the task pickles to the worker processes): the inline table."""
    pytest.importorskip("dask.distributed")
    inline = _sweep_runs(capsys)
    procs = _sweep_runs(capsys, "--scheduler", "processes", "--workers", "2")
    assert procs["runs"] == inline["runs"] and procs["summary"] == inline["summary"]
