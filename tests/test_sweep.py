"""Sweeps: parameters, specs, margins, the table, and the sweep against single runs.

The expected values are derived independently: the arm with another inertia is built by
``rotating_arm(inertia=J)`` (eq. 27), not by the sweep's row scaling; every run of a sweep is
compared with its own ``simulate`` run (the single-run kernel, not the batch kernel); margins
are checked on hand-made verdict arrays whose answer is read off by eye.
"""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest

from frictobs import rotating_arm
from frictobs.errors import InputError
from frictobs.model.friction import FrictionModel
from frictobs.model.paper import NOMINAL_K, NOMINAL_L, NOMINAL_N
from frictobs.model.problem import Gains
from frictobs.simulation import Sampling, simulate
from frictobs.sweep import Axis, SweepSpec, apply, margin, nominal_value, parse_axis, sweep
from frictobs.sweep.table import table_csv

from .cli_runner import run, run_usage

GAINS = Gains(L=NOMINAL_L, k=NOMINAL_K, N=NOMINAL_N)
LAB = Sampling(rate=5000, quantize=20000)
TABLE_II = ("--k", "98", "--L", "100", "80", "--N", "-8", "-0.9")


# -- parameters -----------------------------------------------------------------------------
def test_inertia_gives_the_arm_of_eq_27_with_that_inertia(arm):
    sim, friction, comp = apply(arm, arm.friction, {"J": 0.05})
    ref = rotating_arm(inertia=0.05)
    np.testing.assert_allclose(sim.A, ref.A, rtol=1e-15, atol=0)
    np.testing.assert_allclose(sim.B, ref.B, rtol=1e-15, atol=0)
    assert friction == arm.friction and comp == arm.friction
    assert nominal_value("J", arm, arm.friction) == pytest.approx(0.026, rel=1e-15)


def test_scale_multiplies_fs_and_fc_of_both_branches_and_branch_names_set_one(arm):
    _, f, _ = apply(arm, arm.friction, {"scale": 0.5})
    assert (f.positive.Fs, f.positive.Fc, f.negative.Fs, f.negative.Fc) == pytest.approx(
        (0.285, 0.195, 0.255, 0.19), rel=1e-15
    )
    assert f.positive.vs == 0.07 and f.negative.vs == 0.08
    _, f, c = apply(arm, arm.friction, {"Fs-": 0.6, "comp.vs": 0.1})
    assert f.negative.Fs == 0.6 and f.positive.Fs == 0.57
    assert c.positive.vs == 0.1 and c.negative.vs == 0.1 and f.positive.vs == 0.07


def test_nominal_of_an_unsigned_name_needs_equal_branches(arm):
    assert nominal_value("Fs", arm, arm.friction) is None  # 0.57 and 0.51 (Table I)
    assert nominal_value("Fs+", arm, arm.friction) == 0.57
    assert nominal_value("delta", arm, arm.friction) == 1.0
    assert nominal_value("comp.scale", arm, arm.friction) == 1.0


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("mass=1:2:3", "unknown sweep parameter 'mass'"),
        ("scale=1.5:0.5:3", "LO = 1.5 is above HI = 0.5"),
        ("scale=0.5:1.5:0", "N must be an integer >= 1"),
        ("scale=0.5:1.5:2.5", "N must be a whole number"),
        ("scale=0.5:1.5", "NAME=LO:HI:N"),
        ("scale=a:1:3", "must be numbers"),
        ("scale=0.5:1.5:1", "one value"),
    ],
)
def test_bad_axes_are_refused_with_the_reason(text, match):
    with pytest.raises(InputError, match=match):
        parse_axis(text)


def test_an_invalid_friction_point_is_refused_before_any_run(arm):
    spec = SweepSpec(axes=(Axis("Fc+", 0.3, 0.7, 3),))  # Fc+ = 0.7 > Fs+ = 0.57
    with pytest.raises(InputError, match="Fs must be at least Fc"):
        sweep(arm, spec, gains=GAINS, T=0.01)


# -- specs ----------------------------------------------------------------------------------
def test_grid_runs_in_c_order_last_axis_fastest():
    spec = SweepSpec(axes=(Axis("scale", 0.5, 1.5, 3), Axis("J", 0.02, 0.03, 2)))
    assert spec.size == 6 and spec.shape == (3, 2)
    got = [spec.values(i, None) for i in range(6)]
    want = [(s, j) for s in (0.5, 1.0, 1.5) for j in (0.02, 0.03)]
    np.testing.assert_allclose([(g["scale"], g["J"]) for g in got], want, rtol=1e-15, atol=0)


def test_monte_carlo_run_i_depends_on_seed_and_index_only(arm):
    few = SweepSpec(monte_carlo=3, spread=0.2, seed=7)
    many = SweepSpec(monte_carlo=500, spread=0.2, seed=7)
    assert [few.values(i, arm.friction) for i in range(3)] == [many.values(i, arm.friction) for i in range(3)]
    other = SweepSpec(monte_carlo=3, spread=0.2, seed=8)
    assert few.values(0, arm.friction) != other.values(0, arm.friction)
    draws = np.array([list(many.values(i, arm.friction).values()) for i in range(500)])
    nominal = np.array([0.57, 0.39, 0.07, 0.51, 0.38, 0.08])  # Fs, Fc, vs per branch (Table I)
    ratio = draws / nominal
    assert ratio.min() >= 0.8 - 1e-12 and ratio.max() <= 1.2 + 1e-12
    # uniform on [0.8, 1.2] (Fs, vs): mean 1, standard deviation 0.4 / sqrt(12); 500 draws
    for j in (0, 2, 3, 5):
        assert abs(ratio[:, j].mean() - 1.0) < 4 * 0.1155 / np.sqrt(500)
        assert ratio[:, j].std() == pytest.approx(0.4 / np.sqrt(12), rel=0.12)


def test_from_fit_draws_are_the_fit_law_shifted_onto_the_plant():
    from frictobs.identification import draw_frictions

    cov = np.diag([1e-4, 4e-5, 1e-6, 1e-6, 0.0]).tolist()
    branch = {"Fs": 0.5, "Fc": 0.35, "vs": 0.07, "Fv": 0.08, "delta": 1.0, "form": "exp",
              "covariance": {"parameters": ["Fs", "Fc", "vs", "Fv", "delta"], "matrix": cov}}  # fmt: skip
    fit = {"positive": branch, "negative": branch}
    model = FrictionModel.stribeck(Fs=0.5, Fc=0.35, vs=0.07, Fv=0.08)
    plant = rotating_arm(friction=model, viscous_in_A=0.0)  # the plant's friction is the fit's estimate
    spec = SweepSpec(monte_carlo=4, fit=fit, seed=3)
    drawn = draw_frictions(fit, 4, seed=3)  # the same (seed, index) generators
    for i in range(4):
        v = spec.values(i, plant.friction)
        d = drawn[i]
        got = (v["Fs+"], v["Fc+"], v["vs+"], v["Fv+"], v["Fs-"], v["Fc-"])
        want = (d.positive.Fs, d.positive.Fc, d.positive.vs, d.positive.Fv, d.negative.Fs, d.negative.Fc)
        assert got == pytest.approx(want, rel=1e-14, abs=1e-15)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({}, "exactly one"),
        ({"axes": (Axis("scale", 1, 1, 1),), "monte_carlo": 3}, "exactly one"),
        ({"monte_carlo": 3}, "`spread` or `fit`"),
        ({"monte_carlo": 3, "spread": 1.5}, "spread must be in"),
        ({"axes": (Axis("J", 1, 2, 2), Axis("J", 1, 2, 2))}, "varied twice"),
        ({"axes": (Axis("J", 1, 2, 2),), "spread": 0.1}, "apply to `monte_carlo`"),
    ],
)
def test_bad_specs_are_refused(kwargs, match):
    with pytest.raises(InputError, match=match):
        SweepSpec(**kwargs)


# -- margins --------------------------------------------------------------------------------
def test_margin_of_one_axis_is_the_contiguous_range_around_nominal():
    ax = Axis("scale", 0.5, 1.5, 11)  # 0.5, 0.6, ..., 1.5
    ok = np.array([1, 0, 1, 1, 1, 1, 1, 1, 0, 1, 1], dtype=bool)
    m = margin([ax], ok, {"scale": 1.0})
    assert (m.low["scale"], m.high["scale"]) == pytest.approx((0.7, 1.2))
    assert (m.failure_below["scale"], m.failure_above["scale"]) == pytest.approx((0.6, 1.3))
    m = margin([ax], np.ones(11, dtype=bool), {"scale": 1.0})
    assert m.failure_below["scale"] is None and m.failure_above["scale"] is None
    ok[5] = False
    assert margin([ax], ok, {"scale": 1.0}).low["scale"] is None
    # a nominal value between grid points needs both neighbours
    ax2 = Axis("scale", 0.55, 1.45, 10)
    m = margin([ax2], np.array([0, 0, 0, 1, 1, 1, 1, 0, 0, 0], dtype=bool), {"scale": 1.0})
    assert (m.low["scale"], m.high["scale"]) == pytest.approx((0.85, 1.15))
    assert not margin([ax2], np.ones(10, dtype=bool), {"scale": 2.0}).defined
    assert not margin([Axis("Fs", 0.4, 0.6, 3)], np.ones(3, dtype=bool), {"Fs": None}).defined


def test_margin_of_two_axes_is_the_largest_mismatch_below_the_closest_failure():
    a, b = Axis("scale", 0.8, 1.2, 5), Axis("comp.scale", 0.8, 1.2, 5)
    ok = np.zeros((5, 5), dtype=bool)
    ok[1:4, 1:4] = True  # every run with mismatch <= 0.1
    ok[3, 3] = False  # except (1.1, 1.1)
    m = margin([a, b], ok.ravel(), {"scale": 1.0, "comp.scale": 1.0})
    assert m.radius == pytest.approx(0.0)  # the failures at mismatch 0.1 leave only the centre
    ok[3, 3] = True
    m = margin([a, b], ok.ravel(), {"scale": 1.0, "comp.scale": 1.0})
    assert m.radius == pytest.approx(0.1)
    assert m.low == pytest.approx({"scale": 0.9, "comp.scale": 0.9})
    assert m.closest_failure == pytest.approx({"scale": 0.8, "comp.scale": 0.8})


# -- the sweep against single runs ----------------------------------------------------------
def test_every_run_equals_its_own_simulate_run_bit_for_bit(arm):
    spec = SweepSpec(axes=(Axis("scale", 0.8, 1.2, 3), Axis("comp.Fs+", 0.5, 0.6, 2)))
    res = sweep(arm, spec, gains=GAINS, sampling=LAB, T=0.4, chunk=4)
    assert list(res.columns["run"]) == list(range(6))
    for i in range(6):
        v = spec.values(i, arm.friction)
        _, f, c = apply(arm, arm.friction, v)
        plant = arm.__class__(A=arm.A, B=arm.B, C=arm.C, E=arm.E, friction=f, name=arm.name)
        from frictobs.simulation import Compensation

        r = simulate(plant, gains=GAINS, model=arm, sampling=LAB, T=0.4, compensation=Compensation(model=c))
        m = r.metrics
        assert res.columns["steady_state_error"][i] == m.steady_state_error
        assert res.columns["final_window_error"][i] == m.final_window_error
        assert res.columns["peak_torque"][i] == m.peak_torque
        assert res.columns["hunting"][i] == m.hunting.hunting
        assert res.columns["limit_cycle"][i] == m.limit_cycle


def test_the_table_does_not_depend_on_the_chunk_size(arm):
    spec = SweepSpec(monte_carlo=7, spread=0.2, seed=1)
    a = sweep(arm, spec, gains=GAINS, sampling=LAB, T=0.3, chunk=7)
    b = sweep(arm, spec, gains=GAINS, sampling=LAB, T=0.3, chunk=2)
    assert table_csv(a.columns) == table_csv(b.columns)


def test_csv_round_trips_bit_for_bit(arm, tmp_path):
    from frictobs.sweep.table import write_table

    spec = SweepSpec(axes=(Axis("scale", 0.9, 1.1, 3),))
    res = sweep(arm, spec, gains=GAINS, sampling=LAB, T=0.3)
    path = write_table(str(tmp_path / "t.csv"), res.columns)
    rows = list(csv.DictReader(io.StringIO(path.read_text())))
    for j, row in enumerate(rows):
        assert float(row["final_window_error"]) == res.columns["final_window_error"][j]
        assert float(row["scale"]) == res.columns["scale"][j]
        assert row["within"] == str(bool(res.columns["within"][j]))


# -- the command ----------------------------------------------------------------------------
def test_cli_grid_summary_json_and_files(capsys, tmp_path):
    out_csv, png = tmp_path / "s.csv", tmp_path / "s.png"
    code, out, err = run(
        capsys, "sweep", *TABLE_II, "--vary", "scale=0.9:1.1:3", "--rate", "5000", "--quantize", "20000",
        "--T", "0.3", "--json", "--out", str(out_csv), "--plot", str(png),
    )  # fmt: skip
    assert code == 0, err
    data = json.loads(out)
    s = data["summary"]
    assert s["runs"] == 3 and data["runs"]["run"] == [0, 1, 2]
    r = data["runs"]
    ok = [  # within: not diverged, not hunting (issue 21 item 5), error within the tolerance
        e <= 1e-3 and not d and not h
        for e, d, h in zip(r["final_window_error"], r["diverged"], r["hunting"], strict=True)
    ]
    assert s["within"] == sum(ok) and data["runs"]["within"] == ok
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert out_csv.read_text().splitlines()[0].startswith("run,scale,verdict,within,")
    assert err == ""  # no progress bar on a non-terminal


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (("--vary", "mass=1:2:3"), "unknown sweep parameter 'mass'"),
        (("--vary", "scale=2:1:3"), "LO = 2 is above HI = 1"),
        (("--vary", "scale=1:2:0"), "N must be an integer >= 1"),
        (("--vary", "scale=1:2:3", "--scheduler", "tcp://nowhere"), "unknown scheduler 'tcp://nowhere'"),
        (("--vary", "scale=1:2:3", "--scheduler", "cluster"), "unknown scheduler 'cluster'"),
        (("--vary", "scale=1:2:3", "--out", "t.xlsx"), "must end in .csv or .parquet"),
        (("--monte-carlo", "3"), "exactly one of --spread PCT or --from-fit"),
        (("--monte-carlo", "3", "--spread", "150"), "percentage in (0, 100)"),
        ((), "nothing to sweep"),
    ],
)
def test_cli_bad_specs_give_one_line_and_exit_2(capsys, argv, match):
    code, out, err = run(capsys, "sweep", *TABLE_II, *argv, "--T", "0.1")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("frictobs sweep: error: ") and match in err, err


def test_cli_parquet_without_pyarrow_suggests_csv(capsys, tmp_path):
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        code, _, err = run(
            capsys, "sweep", *TABLE_II, "--vary", "scale=1:1:1", "--out", str(tmp_path / "t.parquet")
        )
        assert code == 2 and "pyarrow" in err and ".csv" in err
        assert list(tmp_path.iterdir()) == []
    else:
        pytest.skip("pyarrow is installed: parquet is written")


def test_cli_monte_carlo_count_must_be_a_positive_integer(capsys):
    code, _, err = run_usage(capsys, "sweep", *TABLE_II, "--monte-carlo", "0", "--spread", "10")
    assert code == 2 and "whole number >= 1" in err


# -- progress bars --------------------------------------------------------------------------
def _stderr_on_a_terminal(code: str) -> str:
    """What ``python -c code`` writes to stderr when stderr is a terminal (a pseudo-terminal)."""
    import fcntl
    import os
    import pty
    import struct
    import subprocess
    import sys
    import termios

    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, 100, 0, 0))  # 24 x 100 characters
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=slave)
    os.close(slave)
    chunks = []
    while True:
        try:
            data = os.read(master, 4096)
        except OSError:  # the terminal closed: the child exited
            break
        if not data:
            break
        chunks.append(data)
    proc.wait(timeout=120)
    os.close(master)
    assert proc.returncode == 0
    return b"".join(chunks).decode(errors="replace")


def test_progress_bars_on_a_terminal_only():
    pytest.importorskip("tqdm")
    pytest.importorskip("pty")
    batch = (
        "import frictobs; from frictobs.simulation import perturbed_frictions, simulate_batch; "
        "from frictobs.model.problem import Gains; arm = frictobs.rotating_arm(); "
        "simulate_batch(arm, gains=Gains(L=[[100], [80]], k=[98], N=[[-8, -0.9]]), "
        "frictions=perturbed_frictions(arm.friction, 4), T=1.0, progress=True)"
    )
    assert "simulate_batch (4 runs)" in _stderr_on_a_terminal(batch)
    cli = "import sys; from frictobs.cli import main; sys.exit(main({}))"
    argv = ["sweep", *TABLE_II, "--vary", "scale=0.9:1.1:3", "--T", "0.2"]
    assert "frictobs sweep (inline)" in _stderr_on_a_terminal(cli.format(argv))
    assert _stderr_on_a_terminal(cli.format([*argv, "--quiet"])) == ""
    assert _stderr_on_a_terminal(cli.format([*argv, "--json"])) == ""


def test_simulate_batch_progress_true_off_a_terminal_prints_nothing(arm, capsys):
    from frictobs.simulation import perturbed_frictions, simulate_batch

    fr = perturbed_frictions(arm.friction, 3)
    a = simulate_batch(arm, gains=GAINS, frictions=fr, T=0.2, progress=True)
    b = simulate_batch(arm, gains=GAINS, frictions=fr, T=0.2)
    assert capsys.readouterr().err == ""
    assert a.steady_state_error.tolist() == b.steady_state_error.tolist()


def test_cli_monte_carlo_from_a_fit_and_the_figures(capsys, tmp_path):
    from pathlib import Path

    data = Path(__file__).resolve().parents[1] / "examples" / "arm_friction.csv"
    code, fit_json, err = run(capsys, "fit", str(data), "--json")
    assert code == 0, err
    fit_path = tmp_path / "fit.json"
    fit_path.write_text(fit_json)
    mc_png, heat_png = tmp_path / "mc.png", tmp_path / "heat.png"
    code, out, err = run(
        capsys, "sweep", *TABLE_II, "--monte-carlo", "3", "--from-fit", str(fit_path), "--rate", "5000",
        "--T", "0.2", "--plot", str(mc_png), "--json",
    )  # fmt: skip
    assert code == 0, err
    runs = json.loads(out)["runs"]
    assert runs["run"] == [0, 1, 2] and "Fv+" in runs and "delta-" in runs
    spec = SweepSpec(monte_carlo=3, fit=json.loads(fit_json), seed=0)
    assert runs["Fs+"] == [spec.values(i, rotating_arm().friction)["Fs+"] for i in range(3)]
    code, out, err = run(
        capsys, "sweep", *TABLE_II, "--vary", "J=0.02:0.03:2", "--vary", "comp.scale=0.9:1.1:2",
        "--T", "0.2", "--plot", str(heat_png),
    )  # fmt: skip
    assert code == 0, err
    assert "4 runs, grid J 0.02..0.03 (2) x comp.scale 0.9..1.1 (2)" in out
    for png in (mc_png, heat_png):
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cli_design_file_equals_its_gains_and_a_failing_design_exits_1(capsys, tmp_path):
    from .sim_designs import arm_design, broken_design, design_json

    design = arm_design(rotating_arm(), 150.0, (200.0, 5000.0))
    good, bad = tmp_path / "design.json", tmp_path / "broken.json"
    good.write_text(design_json(design), encoding="utf-8")
    bad.write_text(design_json(broken_design(rotating_arm())), encoding="utf-8")
    common = ("--vary", "comp.scale=0.9:1.1:3", "--rate", "5000", "--T", "0.3", "--json")
    code, out, err = run(capsys, "sweep", "--design", str(good), *common)
    assert code == 0, err
    gains = [str(x) for x in (*design.k, "--L", *design.L.ravel(), "--N", *design.N.ravel())]
    code2, out2, err2 = run(capsys, "sweep", "--k", *gains, *common)
    assert code2 == 0, err2
    assert json.loads(out)["runs"] == json.loads(out2)["runs"]
    code, out, err = run(capsys, "sweep", "--design", str(bad), *common)
    assert code == 1 and out == "" and "re-check" in err and err.count("\n") == 1
    code, _, err = run(capsys, "sweep", "--design", str(good), "--k", "98", *common)
    assert code == 2 and "not both" in err


def test_an_inline_sweep_imports_no_dask():
    import subprocess
    import sys

    code = (
        "import sys; from frictobs.cli import main; "
        "main(['sweep', '--k', '98', '--L', '100', '80', '--N', '-8', '-0.9', '--vary', 'scale=1:1:1', "
        "'--T', '0.1', '--quiet']); "
        "print(sorted(m for m in sys.modules if m.split('.')[0] in ('dask', 'distributed', 'tqdm')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_bench_progress_bar_on_a_terminal_only():
    pytest.importorskip("tqdm")
    pytest.importorskip("pty")
    cli = "import sys; from frictobs.cli import main; sys.exit(main({}))"
    argv = ["bench", "--case", "paper.table_i*"]
    assert "frictobs bench" in _stderr_on_a_terminal(cli.format(argv))
    assert _stderr_on_a_terminal(cli.format([*argv, "--json"])) == ""


def test_a_result_rechecks_and_a_tampered_table_does_not(arm):
    from dataclasses import replace

    res = sweep(arm, SweepSpec(axes=(Axis("scale", 0.9, 1.1, 3),)), gains=GAINS, sampling=LAB, T=0.3)
    assert res.recheck() == []
    cols = dict(res.columns)
    assert not res.columns["within"].any()  # 0.3 s: no run has settled yet
    cols["final_window_error"] = cols["final_window_error"] * 0.0  # every run within the tolerance
    assert any("within column" in f for f in replace(res, columns=cols).recheck())
    cols = dict(res.columns)
    cols["run"] = cols["run"][::-1].copy()
    assert replace(res, columns=cols).recheck() == ["the run column is not 0..2 in order"]


def test_cli_remedies_and_noise_reach_every_run(capsys):
    """--noise, --compensation-gain and --deadzone: each run equals its own simulate run with the
    same remedy and the noise seed (--seed, run index)."""
    from frictobs.simulation import Compensation

    code, out, err = run(
        capsys, "sweep", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9", "--vary", "scale=1:1.05:2",
        "--rate", "5000", "--T", "0.5", "--noise", "1e-4", "--deadzone", "0.02",
        "--compensation-gain", "0.95", "--seed", "3", "--scheme", "zoh", "--json",
    )  # fmt: skip
    assert code == 0, err
    report = json.loads(out)
    assert (report["noise"], report["compensation_gain"], report["deadzone"]) == (1e-4, 0.95, 0.02)
    runs = report["runs"]
    arm = rotating_arm()
    for i, scale in enumerate((1.0, 1.05)):
        _, f, _ = apply(arm, arm.friction, {"scale": scale})
        plant = arm.__class__(A=arm.A, B=arm.B, C=arm.C, E=arm.E, friction=f, name=arm.name)
        r = simulate(
            plant, gains=GAINS, model=arm, T=0.5,
            sampling=Sampling(rate=5000, noise=1e-4, seed=(3, i), scheme="zoh"),
            compensation=Compensation(gain=0.95, deadzone=0.02),
        )  # fmt: skip
        assert runs["final_window_error"][i] == r.metrics.final_window_error
        assert runs["peak_torque"][i] == r.metrics.peak_torque
    plain = simulate(arm, gains=GAINS, model=arm, T=0.5, sampling=Sampling(rate=5000, scheme="zoh"))
    assert runs["peak_torque"][0] != plain.metrics.peak_torque  # the options did change the run
    code, out, err = run(capsys, "sweep", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9",
                         "--vary", "scale=1:1.05:2", "--noise", "1e-4")  # fmt: skip
    assert code == 2 and err.count("\n") == 1 and "--noise needs --rate" in err
    code, out, err = run(capsys, "sweep", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9",
                         "--vary", "scale=1:1.05:2", "--rate", "5000", "--T", "0.2",
                         "--deadzone", "0.02", "--scheme", "zoh")  # fmt: skip
    assert code == 0 and "dead-zone 0.02 rad/s (outside Theorem 1)" in out


# -- issue 18 item 14: a run budget, lazy chunks, the --out folder checked first ------------
def test_item14_a_huge_grid_is_refused_by_the_run_budget_before_anything_is_built(arm):
    import tracemalloc

    spec = SweepSpec(axes=(Axis("scale", 0.9, 1.1, 10**9),))
    tracemalloc.start()
    try:
        with pytest.raises(InputError, match=r"1e\+09 runs .* beyond the run budget `max_runs` = 1e\+06"):
            sweep(arm, spec, gains=GAINS, T=0.1)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    # before: the 31 250 000 chunk tuples alone took 2.7 GB; the refusal allocates next to nothing
    assert peak < 20e6, peak
    with pytest.raises(InputError, match=r"max_runs must be an integer >= 1"):
        sweep(arm, SweepSpec(axes=(Axis("scale", 0.9, 1.1, 3),)), gains=GAINS, max_runs=True)


def test_item14_the_run_budget_is_inclusive_and_the_spans_are_lazy(arm):
    from frictobs.sweep import chunk_spans

    spec = SweepSpec(axes=(Axis("scale", 0.9, 1.1, 3), Axis("Fv", 0.0, 0.01, 2)))
    assert len(sweep(arm, spec, gains=GAINS, T=0.05, max_runs=6)) == 6
    with pytest.raises(InputError, match=r"6 runs \(3 x 2\), beyond the run budget `max_runs` = 5"):
        sweep(arm, spec, gains=GAINS, T=0.05, max_runs=5)
    spans = chunk_spans(10**12, 32)  # a list of these would not fit in any memory
    assert len(spans) == 31_250_000_000 and spans[-1] == (10**12 - 32, 10**12)
    assert spans[123_456_789] == (123_456_789 * 32, 123_456_790 * 32)
    for size, chunk in ((0, 3), (1, 3), (7, 3), (9, 3), (10, 1), (5, 8)):
        expected, a = [], 0  # the spans written out by hand: [a, min(a + chunk, size))
        while a < size:
            expected.append((a, min(a + chunk, size)))
            a += chunk
        assert list(chunk_spans(size, chunk)) == expected


def test_item14_an_axis_value_is_linspace_bit_for_bit_without_building_the_axis():
    rng = np.random.default_rng(14)
    for _ in range(300):
        low = float(rng.normal() * 10.0 ** rng.integers(-5, 5))
        count = int(rng.integers(2, 200))
        width = 0.0 if rng.random() < 0.1 else abs(rng.normal()) * 10.0 ** rng.integers(-320, 5)
        axis = Axis("scale", low, low + width, count)
        ref = np.linspace(axis.low, axis.high, count)
        assert [axis.value(i) for i in range(count)] == ref.tolist()
    huge = Axis("scale", 0.9, 1.1, 10**9)
    assert huge.value(0) == 0.9 and huge.value(10**9 - 1) == 1.1
    assert huge.value(5 * 10**8) == pytest.approx(0.9 + 0.2 * 5e8 / (1e9 - 1), rel=1e-15)


@pytest.mark.parametrize(
    "argv",
    [
        ("--vary", "scale=0.9:1.1:1e9"),
        ("--monte-carlo", "1e12", "--spread", "10"),
        ("--vary", "scale=0.9:1.1:1e5", "--vary", "Fv=0:0.01:1e5"),
    ],
)
def test_item14_cli_a_sweep_beyond_the_budget_is_one_line_naming_max_runs(capsys, argv):
    code, out, err = run(capsys, "sweep", *TABLE_II, *argv, "--T", "0.1", "--quiet")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "beyond the run budget --max-runs 1e+06; raise --max-runs or sweep fewer runs" in err


def test_item14_cli_max_runs_raises_the_budget(capsys):
    code, out, err = run(
        capsys, "sweep", *TABLE_II, "--vary", "scale=0.9:1.1:3", "--T", "0.05", "--max-runs", "2"
    )
    assert code == 2 and "3 runs (3), beyond the run budget --max-runs 2" in err
    code, out, err = run(
        capsys, "sweep", *TABLE_II, "--vary", "scale=0.9:1.1:3", "--T", "0.05", "--max-runs", "3", "--json"
    )
    assert code == 0 and json.loads(out)["spec"]["runs"] == 3


@pytest.mark.parametrize("where", ["missing-folder/t.csv", "folder.csv"])
def test_item14_cli_an_unwritable_out_is_found_before_the_sweep(capsys, tmp_path, monkeypatch, where):
    import frictobs.sweep

    (tmp_path / "folder.csv").mkdir()
    target = tmp_path / where

    def never(*args, **kwargs):
        raise AssertionError("the sweep ran although its --out cannot be written")

    monkeypatch.setattr(frictobs.sweep, "sweep", never)
    code, out, err = run(capsys, "sweep", *TABLE_II, "--vary", "scale=0.9:1.1:3", "--out", str(target))
    assert code == 2 and out == "" and err.count("\n") == 1
    assert f"cannot write the sweep table {str(target)!r}" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder.csv"]
