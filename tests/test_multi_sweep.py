"""``frictobs sweep --plant FILE`` for p friction elements: a grid (``--vary 'NAME[i]=LO:HI:N'``)
or Monte Carlo draws (``--monte-carlo N --spread 'NAME[i]=REL' --seed S``).

The references share no code with frictobs:

* lambda_i of each run: the minimum slope of the Stribeck curve (eq. 3, delta = 1) on a dense
  geometric grid of speeds, by finite differences in numpy;
* beta of each run: a separately written diagonal-multiplier LMI (cvxpy, P >= I, no margin variable,
  no scaling, a fixed margin on the strict inequalities, its own bisection from the pole radius),
  on the two-mass drive written here from its stated parameters;
* the inertia axis J[i]: the two-mass drive's A and B with that inertia, written here;
* the Monte Carlo draws: numpy's Generator of SeedSequence([seed, j]) called here on the plant
  file's stated nominal values; a drawn run against the same values run as a grid point.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from frictobs.errors import InputError
from frictobs.model.multi import load_multi_plant
from frictobs.sweep.multi import (
    ElementAxis,
    parse_element_axis,
    parse_element_spread,
    sweep_multi,
    vary_elements,
)

from .cli_runner import run
from .reference_multi import reference_beta

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
TWO_MASS = EXAMPLES / "two_mass.toml"
TWO_JOINT = EXAMPLES / "two_joint_stage.toml"
START = ["--x0", "-1.57", "0", "-1.2", "0", "--xhat0", "-1.5", "0", "-1.25", "0"]
LIMITS = ["--max-pole-radius", "50", "--max-k", "100"]
# the two-mass drive's stated parameters (examples/two_mass.toml)
JM, JL, KS, DS, BM, BL = 0.01, 0.05, 20.0, 0.02, 0.005, 0.02


def _drive(Jm: float = JM) -> tuple[np.ndarray, ...]:
    A = np.array([[0.0, 1.0, 0.0, 0.0], [-KS / Jm, -(DS + BM) / Jm, KS / Jm, DS / Jm],
                  [0.0, 0.0, 0.0, 1.0], [KS / JL, DS / JL, -KS / JL, -(DS + BL) / JL]])  # fmt: skip
    B = np.array([[0.0, 0.0], [1.0 / Jm, 0.0], [0.0, 0.0], [0.0, 1.0 / JL]])
    C = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]])
    E = np.array([[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]])
    return A, B, C, E


def _min_slope(Fs: float, Fc: float, vs: float) -> float:
    """min dF/dv of F(v) = Fc + (Fs - Fc) exp(-v / vs), v > 0: the largest drop per unit speed
    between neighbours of a dense geometric grid (the difference F(v2) - F(v1) formed as
    (Fs - Fc) exp(-v1 / vs) expm1(-(v2 - v1) / vs), free of cancellation)."""
    v = np.geomspace(1e-9 * vs, 50.0 * vs, 400_001)
    dv = np.diff(v)
    dF = (Fs - Fc) * np.exp(-v[:-1] / vs) * np.expm1(-dv / vs)
    return float(np.min(dF / dv))


def test_issue22_item4_sweep_of_Fs2_moves_lambda_and_beta_as_computed_independently(tmp_path, capsys):
    out_csv = tmp_path / "runs.csv"
    argv = ["sweep", "--plant", str(TWO_MASS), "--vary", "Fs[2]=0.5:0.7:3", *LIMITS, *START, "--T", "1"]
    code, out, err = run(capsys, *argv, "--json", "--out", str(out_csv))
    assert code == 0 and err == ""
    got = json.loads(out)
    runs, summary = got["runs"], got["summary"]
    assert got["units"] == ["rotary", "rotary"] and got["axes"][0]["element"] == 2
    assert runs["Fs[2]"] == pytest.approx([0.5, 0.6, 0.7], abs=1e-15)
    assert runs["status"] == ["designed"] * 3 and summary["designed"] == 3
    A, B, C, E = _drive()
    refs = []
    for j, Fs in enumerate((0.5, 0.6, 0.7)):
        lam1, lam2 = _min_slope(0.12, 0.09, 0.05), _min_slope(Fs, 0.4, 0.1)
        assert runs["lambda[1]"][j] == pytest.approx(lam1, rel=1e-6)
        assert runs["lambda[2]"][j] == pytest.approx(lam2, rel=1e-6)
        refs.append(reference_beta(A, B, C, E, [lam1, lam2], 50.0, 100.0))
    beta = np.array(runs["beta"])
    np.testing.assert_allclose(beta, refs, rtol=5e-3)  # the package's search and the reference's agree
    assert refs[2] < 0.98 * refs[0] and beta[2] < 0.98 * beta[0]  # a steeper drop: a slower observer
    assert np.all(beta < 50.0)  # the pole disk's closed-form bound
    assert summary["beta_min"] == min(beta) and summary["beta_max"] == max(beta)
    el = summary["elements"]
    assert [e["element"] for e in el] == [1, 2]
    assert el[1]["lambda_min"] == min(runs["lambda[2]"]) and el[1]["lambda_max"] == max(runs["lambda[2]"])
    assert summary["envelope_respected"] and max(runs["envelope_ratio"]) <= 1.0  # proven, checked
    header = out_csv.read_text().splitlines()[0].split(",")
    assert {"Fs[2]", "lambda[2]", "beta", "stuck_time[2]", "final_stuck[1]"} <= set(header)
    code, out, err = run(capsys, *argv)
    assert code == 0
    assert "grid Fs[2] 0.5..0.7 (3)" in out and "element 2    lambda -3..-1 N m s/rad" in out
    row = next(line for line in out.splitlines() if line.split()[:2] == ["2", "0.7"])
    assert f"{beta[2]:.6g}" in row


@pytest.mark.parametrize(
    "vary, message",
    [
        ("Fs[3]=0.5:0.7:3", "has no element 3: it has p = 2 friction elements"),
        ("Fs[0]=0.5:0.7:3", "the element index must be a whole number >= 1"),
        ("Fx[1]=0.5:0.7:3", "unknown parameter 'Fx'"),
        ("Fs=0.5:0.7:3", "takes axes NAME[i]=LO:HI:N"),
        ("comp.Fs[1]=0.5:0.7:3", "unknown parameter 'comp.Fs'"),
        ("Fc[1]=0.05:0.15:2", "the run with Fc[1] = 0.15: element 1's friction"),
        ("lambda[2]=-3:-1:2", "set lambda_2 <= -2"),
    ],
)
def test_issue22_item4_sweep_refuses_bad_axes_with_one_line(capsys, vary, message):
    code, out, err = run(capsys, "sweep", "--plant", str(TWO_MASS), "--vary", vary, *START)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert message in err


def test_issue22_item4_sweep_options_of_the_other_kind_refused(capsys):
    code, out, err = run(
        capsys, "sweep", "--plant", str(TWO_MASS), "--vary", "Fs[2]=0.5:0.7:3", *START, "--noise", "0.001"
    )  # --rate: tests/test_multi_downstream.py
    assert code == 2 and "--noise: for sweeps of plants with one friction element only" in err
    code, out, err = run(capsys, "sweep", "--plant", str(TWO_MASS), "--vary", "Fs[2]=0.5:0.7:3")
    assert code == 2 and "give its start --x0 and --xhat0 (4 numbers each" in err
    code, out, err = run(capsys, "sweep", "--vary", "scale=0.5:1.5:3", "--max-k", "5")
    assert code == 2 and out == ""
    assert "--max-k: for a sweep of a plant file with several friction elements" in err


def test_issue22_item4_inertia_and_lambda_axes():
    plant = load_multi_plant(TWO_MASS)
    A, B, _, _ = _drive(Jm=0.02)
    varied = vary_elements(plant, {"J[1]": 0.02})
    np.testing.assert_allclose(varied.A, A, rtol=1e-14)
    np.testing.assert_allclose(varied.B, B, rtol=1e-14)
    assert varied.lambdas.tolist() == plant.lambdas.tolist()
    lowered = vary_elements(plant, {"lambda[2]": -2.5, "Fs[1]": 0.15})
    assert lowered.lambdas[1] == -2.5 and lowered.lambdas[0] == pytest.approx(_min_slope(0.15, 0.09, 0.05))
    with pytest.raises(InputError, match=r"driven by element\(s\) \[2\] too"):
        vary_elements(load_multi_plant(TWO_JOINT), {"J[1]": 0.2})
    with pytest.raises(InputError, match="has no element 3"):
        sweep_multi(plant, [parse_element_axis("vs[3]=0.1:0.2:2")], x0=np.zeros(4), xh0=np.zeros(4))
    with pytest.raises(InputError, match="beyond the run budget"):
        sweep_multi(plant, [parse_element_axis("vs[1]=0.1:0.2:20")], x0=np.zeros(4), xh0=np.zeros(4),
                    max_runs=10)  # fmt: skip


def test_issue22_item4_lambda_axis_is_the_run_lambda(capsys):
    plant = load_multi_plant(TWO_MASS)
    start = dict(x0=[-1.57, 0.0, -1.2, 0.0], xh0=[-1.5, 0.0, -1.25, 0.0], T=0.1)
    result = sweep_multi(plant, [parse_element_axis("lambda[1]=-1:-0.6:2")], **start)
    assert result.columns["lambda[1]"].tolist() == [-1.0, -0.6]
    assert list(result.columns).count("lambda[1]") == 1 and result.summary.elements[0].lambda_min == -1.0
    code, out, err = run(capsys, "sweep", "--plant", str(TWO_MASS), "--vary", "lambda[1]=-1:-0.6:2", *START,
                         "--T", "0.1")  # fmt: skip
    assert code == 0 and err == ""
    head = next(line for line in out.splitlines() if line.split()[:1] == ["run"])
    assert head.split().count("lambda[1]") == 1


# -- Monte Carlo over per-element spreads ------------------------------------------------------------
# the nominal values the draws scale, as the plant file states them (examples/two_mass.toml)
FS2, FC2, VS1 = 0.6, 0.4, 0.05
SHORT = dict(x0=[-1.57, 0.0, -1.2, 0.0], xh0=[-1.5, 0.0, -1.25, 0.0], T=0.05, max_pole_radius=50.0,
             max_k=100.0)  # fmt: skip


def _reference_draws(seed: int, runs: int, rels: list[float], nominal: list[float]) -> np.ndarray:
    """Run j's values, nominal * (1 + REL u) with u = uniform(-1, 1) of the generator of
    SeedSequence([seed, j]), one draw per spread in the order given."""
    out = []
    for j in range(runs):
        u = np.random.default_rng(np.random.SeedSequence([seed, j])).uniform(-1.0, 1.0, size=len(rels))
        out.append([n * (1.0 + r * x) for n, r, x in zip(nominal, rels, u, strict=True)])
    return np.array(out)


def _monte_carlo(runs: int, *, seed: int = 7, **extra):
    plant = load_multi_plant(TWO_MASS)
    spreads = [parse_element_spread("Fs[2]=0.05"), parse_element_spread("vs[1]=0.1")]
    return sweep_multi(plant, monte_carlo=runs, spreads=spreads, seed=seed, **SHORT, **extra)


def test_monte_carlo_draws_equal_a_separately_seeded_draw_and_set_lambda():
    result = _monte_carlo(3)
    ref = _reference_draws(7, 3, [0.05, 0.1], [FS2, VS1])
    cols = result.columns
    assert result.labels == ("Fs[2]", "vs[1]") and cols["run"].tolist() == [0, 1, 2]
    np.testing.assert_array_equal(cols["Fs[2]"], ref[:, 0])
    np.testing.assert_array_equal(cols["vs[1]"], ref[:, 1])
    assert np.all(np.abs(ref[:, 0] / FS2 - 1.0) <= 0.05) and np.all(np.abs(ref[:, 1] / VS1 - 1.0) <= 0.1)
    for j in range(3):  # each drawn run's lambda_i: its drawn curve's minimum slope
        assert cols["lambda[1]"][j] == pytest.approx(_min_slope(0.12, 0.09, ref[j, 1]), rel=1e-6)
        assert cols["lambda[2]"][j] == pytest.approx(_min_slope(ref[j, 0], FC2, 0.1), rel=1e-6)
    assert result.summary.designed == 3 and list(cols["status"]) == ["designed"] * 3
    law = result.to_dict(runs=False)["monte_carlo"]
    assert law["seed"] == 7 and law["runs"] == 3
    assert [(s["label"], s["rel"], s["nominal"]) for s in law["spreads"]] == [("Fs[2]", 0.05, FS2),
                                                                             ("vs[1]", 0.1, VS1)]  # fmt: skip


def test_a_drawn_run_equals_its_values_run_as_a_grid_point_bit_for_bit():
    drawn = _monte_carlo(2)
    plant = load_multi_plant(TWO_MASS)
    j = 1
    axes = [ElementAxis(n, e, float(drawn.columns[f"{n}[{e}]"][j]), float(drawn.columns[f"{n}[{e}]"][j]), 1)
            for n, e in (("Fs", 2), ("vs", 1))]  # fmt: skip
    grid = sweep_multi(plant, axes, **SHORT)
    assert set(grid.columns) == set(drawn.columns)
    for name, col in grid.columns.items():
        if name == "run":
            continue
        a, b = col[0], drawn.columns[name][j]
        assert a == b or (a != a and b != b), name  # equal, or both NaN (not simulated)


def test_monte_carlo_rows_do_not_depend_on_the_run_count_the_chunk_or_the_scheduler():
    three = _monte_carlo(3, chunk=2, scheduler="threads", workers=2)
    two = _monte_carlo(2)
    assert three.chunk == 2 and two.chunk == 1 and three.scheduler == "threads"
    for name, col in two.columns.items():
        np.testing.assert_array_equal(col, three.columns[name][:2], err_msg=name)


def test_an_invalid_draw_refuses_the_sweep_naming_it(capsys):
    # Fc[2] = 0.4 (1 + 0.9 u) exceeds Fs[2] = 0.6 when u > 5/9: the first such draw is named
    ref = _reference_draws(0, 20, [0.9], [FC2])[:, 0]
    first = int(np.flatnonzero(ref > FS2)[0])
    code, out, err = run(capsys, "sweep", "--plant", str(TWO_MASS), "--monte-carlo", "20", "--spread",
                         "Fc[2]=0.9", *START, "--T", "0.05")  # fmt: skip
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert f"Monte Carlo draw {first} of 20 (--seed 0) makes no valid plant" in err
    assert f"Fc[2] = {ref[first]:g}" in err and "Fs must be at least Fc" in err


@pytest.mark.parametrize(
    "spread, message",
    [
        ("Fx[1]=0.05", "unknown parameter 'Fx'"),
        ("Fs[3]=0.05", "has no element 3: it has p = 2 friction elements"),
        ("Fs[0]=0.05", "the element index must be a whole number >= 1"),
        ("Fs[1]=-0.05", "the relative spread REL must be a number in (0, 1)"),
        ("Fs[1]=nan", "the relative spread REL must be a number in (0, 1)"),
        ("Fs[1]=1.5", "the relative spread REL must be a number in (0, 1)"),
        ("Fs[1]=x", "REL must be a number"),
        ("Fv[1]=0.1", "Fv[1] is 0 in 'two-mass drive', which a relative spread leaves at 0"),
        ("5", "give each spread as NAME[i]=REL"),
    ],
)
def test_bad_spreads_are_refused_with_one_line(capsys, spread, message):
    code, out, err = run(capsys, "sweep", "--plant", str(TWO_MASS), "--monte-carlo", "2", "--spread", spread,
                         *START, "--T", "0.05")  # fmt: skip
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert message in err


@pytest.mark.parametrize(
    "argv, message",
    [
        (("--monte-carlo", "2"), "--monte-carlo N needs --spread NAME[i]=REL"),
        (("--vary", "Fs[2]=0.5:0.7:2", "--spread", "Fs[1]=0.05"), "--spread applies to --monte-carlo N"),
        (("--vary", "Fs[2]=0.5:0.7:2", "--monte-carlo", "2"), "give either --vary"),
        (("--monte-carlo", "2", "--spread", "Fs[1]=0.05", "--spread", "Fs[1]=0.1"), "spread twice"),
        (("--monte-carlo", "2", "--spread", "Fs[1]=0.05", "--seed", "-1"), "--seed must be >= 0"),
    ],
)
def test_monte_carlo_specs_refused_with_one_line(capsys, argv, message):
    code, out, err = run(capsys, "sweep", "--plant", str(TWO_MASS), *argv, *START, "--T", "0.05")
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert message in err


def test_a_p1_sweep_refuses_an_element_spread(capsys):
    code, out, err = run(capsys, "sweep", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9",
                         "--monte-carlo", "2", "--spread", "Fs[1]=0.05")  # fmt: skip
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "a p = 1 sweep takes one --spread PCT" in err


def test_cli_monte_carlo_writes_its_draws_to_json_csv_and_the_figure(tmp_path, capsys):
    csv, png = tmp_path / "runs.csv", tmp_path / "sweep.png"
    argv = ["sweep", "--plant", str(TWO_MASS), "--monte-carlo", "2", "--spread", "Fs[2]=0.05", "--spread",
            "vs[1]=0.1", "--seed", "7", *LIMITS, *START, "--T", "0.05", "--chunk", "2"]  # fmt: skip
    code, out, err = run(
        capsys, *argv, "--json", "--out", str(csv), "--plot", str(png), "--progress", "lines"
    )
    assert code == 0 and "frictobs sweep (inline): 2 of 2 runs (100.0 %)" in err
    got = json.loads(out)
    ref = _reference_draws(7, 2, [0.05, 0.1], [FS2, VS1])
    assert got["kind"] == "p-element Monte Carlo" and got["axes"] == [] and got["chunk"] == 2
    assert got["monte_carlo"]["seed"] == 7 and got["monte_carlo"]["law"].startswith("nominal * (1 + REL")
    assert got["runs"]["Fs[2]"] == ref[:, 0].tolist() and got["runs"]["vs[1]"] == ref[:, 1].tolist()
    rows = [line.split(",") for line in csv.read_text().splitlines()]
    k = rows[0].index("Fs[2]")
    assert [float(r[k]) for r in rows[1:]] == ref[:, 0].tolist()  # CSV writes the values exactly
    assert {"final_y[1]", "final_y[2]", "stick_events[2]"} <= set(rows[0])
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    code, out, err = run(capsys, *argv)
    assert code == 0
    assert out.splitlines()[0].startswith(
        "frictobs sweep: 2 runs, Monte Carlo (Fs[2] = 0.6 (1 + 0.05 U(-1, 1)), vs[1] = 0.05 "
        "(1 + 0.1 U(-1, 1)), independent per parameter and run; seed 7)"
    )


def test_the_figure_of_a_grid_is_written_and_labelled(tmp_path):
    from frictobs.plotting.sweep_multi import parameter_unit, plot_sweep_multi

    plant = load_multi_plant(TWO_MASS)
    result = sweep_multi(plant, [parse_element_axis("Fs[2]=0.5:0.7:2")], **SHORT)
    path = plot_sweep_multi(result, path=tmp_path / "grid.png")
    assert path.read_bytes()[:4] == b"\x89PNG"
    assert [parameter_unit(plant, n) for n in ("Fs[2]", "vs[1]", "lambda[1]", "J[1]", "scale[2]")] == [
        "N m", "rad/s", "N m s/rad", "kg m^2", "-"]  # fmt: skip
    lin = load_multi_plant(EXAMPLES / "xy_stage.toml")
    assert parameter_unit(lin, "Fc[1]") == "N" and parameter_unit(lin, "vs[2]") == "m/s"
