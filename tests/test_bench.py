"""Regression benchmarks (issue: accuracy against the paper, speed against baselines, `frictobs bench`).

The harness runs small subsets here; injected faults (a wrong sign in the LMI, a wrong sign in
the sector constant, a slowed solve path) must make the comparison with the committed
baseline fail, through the library and through the CLI.
"""

from __future__ import annotations

import inspect
import json
from pathlib import Path

import pytest

from frictobs import bench
from frictobs.bench import (
    AccuracyCase,
    BenchReport,
    SpeedCase,
    SpeedUnit,
    cases,
    compare,
    load_report,
    run_cases,
    time_interleaved,
    within,
)

from .cli_runner import run, run_usage

BASELINE = Path(__file__).resolve().parents[1] / "benchmarks" / "baseline.json"


@pytest.fixture(scope="module")
def baseline() -> BenchReport:
    return load_report(BASELINE)


@pytest.fixture(scope="module")
def subset() -> BenchReport:
    """The paper's numbers, the arm's closed-form syntheses, one random plant, identification."""
    chosen = cases(
        "quick", select=["paper.*", "synthesis.arm.*", "synthesis.random.n3s9.*", "identification.*"]
    )
    return run_cases(chosen)


# -- the harness itself --------------------------------------------------------------------------
def test_within_checks():
    assert within(1.0005, 1.0, "close", 1e-3, 0.0)
    assert not within(1.002, 1.0, "close", 1e-3, 0.0)
    assert within(1.002, 1.0, "close", 0.0, 3e-3)
    assert within(0.5, 1e-3, "at_most", 0.0, 0.0) is False
    assert within(1e-17, 1e-9, "at_most", 0.0, 0.0)
    assert within(0.36, 0.29, "at_least", 0.0, 0.0)
    assert not within(0.2, 0.29, "at_least", 0.0, 0.0)
    assert not within(float("nan"), 0.0, "close", 1.0, 1.0)
    with pytest.raises(ValueError, match="check must be one of"):
        AccuracyCase("x.y", lambda ctx: 0.0, 0.0, check="roughly")  # type: ignore[arg-type]


def test_time_interleaved_rotates_the_order_and_warms_up():
    calls = []
    units = [
        {"a": lambda i=i: calls.append(("a", i)), "b": lambda i=i: calls.append(("b", i))} for i in range(2)
    ]
    t = time_interleaved(units, repeats=2, warmup=1)
    assert calls[:4] == [("a", 0), ("b", 0), ("a", 1), ("b", 1)]  # warm-up
    assert calls[4:8] == [("a", 0), ("b", 0), ("a", 1), ("b", 1)]  # repeat 0: a first
    assert calls[8:] == [("b", 0), ("a", 0), ("b", 1), ("a", 1)]  # repeat 1: b first
    assert len(t.seconds["a"]) == 2 and len(t.seconds["a"][0]) == 2
    assert t.median_total("a") >= 0


def test_the_quick_selection_and_the_committed_baseline_agree(baseline):
    quick = {c.name for c in cases("quick")}
    assert baseline.mode == "quick"
    assert set(baseline.names) == quick, (
        "regenerate benchmarks/baseline.json (python benchmarks/run.py --update)"
    )
    full = {c.name for c in cases("full")}
    assert quick < full
    groups = {c.group for c in cases("quick")}
    assert {"paper", "synthesis", "identification", "verification", "simulation"} <= groups
    assert all(r.passed is not False and r.error is None for r in baseline.accuracy)
    assert all(r.ratio is not None and r.ratio > 0 for r in baseline.speed)


def test_subset_passes_its_references_and_against_itself(subset):
    assert subset.passed, subset.failures
    by_name = {r.name: r for r in subset.accuracy}
    assert by_name["paper.table_ii.bound_plus"].value == pytest.approx(95.7473, abs=1e-4)
    assert by_name["synthesis.arm.k200.beta"].reference == pytest.approx(200 - 2.493 / 0.026)
    assert by_name["synthesis.arm.r1.beta"].value >= 0.99
    assert by_name["synthesis.random.n3s9.beta"].status == "recorded"  # judged against a baseline
    again = BenchReport.from_dict(json.loads(subset.to_json()))
    assert again.names == subset.names
    assert compare(subset, again).passed


def test_subset_passes_against_the_committed_baseline(subset, baseline):
    c = compare(subset, baseline, skipped=set(baseline.names) - set(subset.names))
    assert c.passed, c.failures
    assert c.row("synthesis.random.n3s9.beta").status == "ok"  # judged against the baseline's value
    strict = compare(subset, baseline)  # nothing declared skipped: the others are missing
    assert not strict.passed
    assert strict.row("simulation.one").status == "missing"


def test_a_raising_case_and_a_disagreeing_speed_case_are_errors():
    def boom(ctx):
        raise RuntimeError("broken")

    speed = SpeedCase(
        "speed.disagree",
        path="one",
        baseline="two",
        units=lambda ctx: [SpeedUnit("u", lambda: 1, lambda: 2)],
        repeats=(1, 1),
        agree=lambda a, b: None if a == b else "differ",
    )
    rep = run_cases([AccuracyCase("fake.boom", boom, 1.0), speed])
    assert not rep.passed
    assert rep.accuracy[0].status == "error" and "broken" in rep.accuracy[0].error
    assert rep.speed[0].status == "error" and "differ" in rep.speed[0].error


# -- injected faults -----------------------------------------------------------------------------
def _patched_margin_lmi(old: str, new: str):
    """frictobs.synthesis.lmi.margin_lmi compiled from its source with one edit."""
    import frictobs.synthesis.lmi as lmi

    src = inspect.getsource(lmi.margin_lmi)
    assert src.count(old) == 1
    namespace = dict(vars(lmi))
    exec(compile(src.replace(old, new), "<margin_lmi with a wrong sign>", "exec"), namespace)
    return namespace["margin_lmi"]


def test_wrong_sign_in_the_lmi_fails_the_comparison_through_the_cli(capsys, monkeypatch):
    argv = ("bench", "--case", "synthesis.arm.k200.*", "synthesis.random.n3s9.*", "--compare", str(BASELINE))
    code, out, err = run(capsys, *argv)
    assert code == 0, out + err
    # eq. (18b) as B'P = t E + kappa C instead of t E - kappa C, i.e. H = E + k C
    wrong = _patched_margin_lmi('t * par["Es"] + kappa @ par["Cs"]', 't * par["Es"] - kappa @ par["Cs"]')
    import frictobs.synthesis.solve

    monkeypatch.setitem(
        frictobs.synthesis.solve._BUILDERS, "margin", (wrong, frictobs.synthesis.solve._BUILDERS["margin"][1])
    )
    code, out, err = run(capsys, *argv)
    assert code == 1
    assert "FAILED against the baseline" in out
    assert "synthesis.arm.k200.beta: InfeasibleError" in out


def test_wrong_sign_in_the_sector_constant_trips_its_tolerance(monkeypatch, baseline):
    from frictobs.model.friction import StribeckBranch, rho_exponential

    def wrong(self):  # the viscous term with the wrong sign
        return -rho_exponential(self.delta) * (self.Fs - self.Fc) / self.vs - self.Fv

    monkeypatch.setattr(StribeckBranch, "sector_constant", wrong)
    rep = run_cases(
        cases("quick", select=["paper.lambda_*", "paper.table_i.*", "identification.table_i.lambda"])
    )
    status = {r.name: r.status for r in rep.accuracy}
    assert status["paper.lambda_plus"] == "ok"  # the Stribeck part alone has no viscous term
    assert status["paper.table_i.lambda_numeric"] == "FAIL"  # closed form against the numeric minimum
    c = compare(rep, baseline, skipped=set(baseline.names) - set(rep.names))
    assert not c.passed
    assert any("paper.table_i.lambda_numeric" in f for f in c.failures)


def test_slowed_solve_path_fails_the_speed_comparison_through_the_cli(capsys, monkeypatch, baseline):
    from frictobs.synthesis.solve import LMISolver

    argv = (
        "bench",
        "--case",
        "synthesis.compile_once",
        "--repeats",
        "1",
        "--compare",
        str(BASELINE),
        "--json",
    )
    original = LMISolver._run

    def slow(self, coords, b, options):
        # the direct path does its solve 20 times: a slowdown in proportion to the work, so that
        # it shows whatever the load on the machine (a fixed sleep vanishes on a busy one)
        if self.path == "direct":
            for _ in range(19):
                original(self, coords, b, options)
        return original(self, coords, b, options)

    monkeypatch.setattr(LMISolver, "_run", slow)
    code, out, _ = run(capsys, *argv)
    assert code == 1
    data = json.loads(out)
    row = next(r for r in data["comparison"]["rows"] if r["name"] == "synthesis.compile_once")
    assert row["status"] == "FAIL" and "fell below" in row["message"]
    assert row["current"] < row["baseline"] / 3
    assert baseline.speed[0].name == "synthesis.compile_once"


# -- user plants -----------------------------------------------------------------------------------
def test_user_plant_is_recorded_then_kept_under_regression(capsys, tmp_path, arm):
    plant = tmp_path / "lab arm.toml"
    plant.write_text(arm.to_toml())
    base = tmp_path / "lab.json"
    code, out, err = run(capsys, "bench", "--plant", str(plant), "--case", "plant:*", "--out", str(base))
    assert code == 0, err
    assert "plant:lab_arm.beta" in out and "recorded" in out
    data = json.loads(base.read_text())
    names = [r["name"] for r in data["accuracy"]]
    assert names == [
        "plant:lab_arm.lambda",
        "plant:lab_arm.lambda_numeric",
        "plant:lab_arm.beta",
        "plant:lab_arm.certified",
        "plant:lab_arm.solves",
    ]
    code, out, _ = run(capsys, "bench", "--plant", str(plant), "--case", "plant:*", "--compare", str(base))
    assert code == 0 and "PASSED" in out
    # a design that got 5 % slower than the lab recorded fails
    for r in data["accuracy"]:
        if r["name"] == "plant:lab_arm.beta":
            r["value"] *= 1.05
    base.write_text(json.dumps(data))
    code, out, _ = run(capsys, "bench", "--plant", str(plant), "--case", "plant:*", "--compare", str(base))
    assert code == 1 and "plant:lab_arm.beta" in out and "drifted" in out
    # forgetting --plant in the lab's CI is a failure, not a silent pass
    code, out, _ = run(capsys, "bench", "--case", "paper.lambda_plus", "--compare", str(base))
    assert code == 0  # a chosen subset: the rest is skipped
    rep = run_cases(cases("quick", select=["paper.lambda_plus"]))
    assert not compare(rep, load_report(base), skipped=bench.all_case_names()).passed


# -- bad input -------------------------------------------------------------------------------------
def test_bad_input_exits_2_with_one_line(capsys, tmp_path):
    bad_json = tmp_path / "bad.json"
    bad_json.write_text("{")
    other = tmp_path / "other.json"
    other.write_text('{"format": 99}')
    entry = tmp_path / "entry.json"
    entry.write_text(json.dumps({"format": 1, "mode": "quick", "accuracy": [{"value": 1}], "speed": []}))
    binary = tmp_path / "binary.json"
    binary.write_bytes(b"\xff\xfe{")
    committed = json.loads(BASELINE.read_text())
    nulls = []
    for kind, key in (("accuracy", "value"), ("speed", "ratio")):
        data = json.loads(BASELINE.read_text())
        data[kind][0][key] = None  # a null that would silently disable the check
        nulls.append((tmp_path / f"null_{kind}.json", f"{kind} case {committed[kind][0]['name']!r}"))
        nulls[-1][0].write_text(json.dumps(data))
    no_friction = tmp_path / "nofriction.toml"
    no_friction.write_text(
        "A = [[0.0, 1.0], [0.0, -1.0]]\nB = [[0.0], [1.0]]\nC = [[1.0, 0.0]]\nE = [[0.0, 1.0]]\n"
    )
    for argv, needle in (
        (("--compare", str(tmp_path / "missing.json")), "cannot read baseline file"),
        (("--compare", str(bad_json)), "is not valid JSON"),
        (("--compare", str(other)), "not a frictobs bench report"),
        (("--compare", str(entry)), "malformed entry"),
        (("--compare", str(binary)), "is not UTF-8 text"),
        (("--compare", str(nulls[0][0])), nulls[0][1] + " has value null and no error"),
        (("--compare", str(nulls[1][0])), nulls[1][1] + " has ratio null and no error"),
        (("--case", "no.such.case"), "no case matches"),
        (("--plant", str(no_friction)), "has no friction model"),
        (("--plant", str(tmp_path / "missing.toml")), "cannot read plant file"),
    ):
        code, _, err = run(capsys, "bench", *argv)
        assert code == 2, (argv, err)
        assert needle in err and err.count("\n") == 1 and "Traceback" not in err
    for argv in (("--ratio-factor", "0.5"), ("--repeats", "0"), ("--quick", "--full")):
        code, _, err = run_usage(capsys, "bench", *argv)
        assert code == 2 and err.count("\n") == 1


def test_list_and_json(capsys):
    code, out, _ = run(capsys, "bench", "--full", "--list")
    assert code == 0 and "speed    synthesis.solver" in out and "identification.table_i_outliers.Fs+" in out
    code, out, _ = run(capsys, "bench", "--case", "paper.lambda_minus", "--json")
    assert code == 0
    data = json.loads(out)
    assert data["mode"] == "quick" and data["accuracy"][0]["value"] == pytest.approx(-1.625)
