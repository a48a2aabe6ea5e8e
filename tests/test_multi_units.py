"""Units of the p-element outputs (issue 22, item 4): a linear plant's synthesize, verify,
simulate, export and figures in m, m/s, N, N s/m, 1/s and counts per metre, no rad or N m; the
rotary two-mass drive's strings unchanged; the units of each output derived from the positions
it measures (module :mod:`frictobs.model.multi_units`).

The expected numbers are closed forms written here: the XY stage's matrices from its stated
masses and viscous coefficients, its lambdas -(Fs - Fc)/vs (eq. 5 for an exp Stribeck curve with
delta = 1 and no viscous part in the friction), one count of a linear scale 1 / (counts per metre).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

from frictobs.analysis.noise_multi import noise_gain_multi
from frictobs.errors import InputError
from frictobs.model.multi import load_multi_plant
from frictobs.model.multi_units import (
    counts_unit,
    noise_gain_unit,
    output_quantum,
    output_units,
    position_unit,
    units_dict,
)

from .cli_runner import run

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
XY = EXAMPLES / "xy_stage.toml"
TWO_MASS = EXAMPLES / "two_mass.toml"

#: A rotary unit anywhere in a linear plant's output is wrong.
ROTARY_UNIT = re.compile(r"\brad\b|rad/s|N m\b|kg m\^2|counts/rev|per revolution")
#: The start of the XY stage's runs: X 20 mm and Y 10 mm from the set-point, the observer 1 mm off.
START = ("--x0", "-0.02", "0", "0.01", "0", "--xhat0", "-0.019", "0", "0.011", "0")

MIXED = """\
name = "mixed stage"
units = ["rotary", "linear"]
A = [[0.0, 1.0, 0.0, 0.0], [0.0, -0.5, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, -10.0]]
B = [[0.0, 0.0], [100.0, 0.0], [0.0, 0.0], [0.0, 0.3333333333333333]]
C = [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]]
E = [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]

[[friction]]
Fs = 0.12
Fc = 0.09
vs = 0.05

[[friction]]
Fs = 15.0
Fc = 10.5
vs = 0.003
"""


def _strings(obj, path=""):
    """Every (path, string) of a JSON object."""
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _strings(v, f"{path}/{k}")
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _strings(v, f"{path}[{i}]")
    elif isinstance(obj, str):
        yield path, obj


def _rotary_strings(obj) -> list[tuple[str, str]]:
    return [(p, s) for p, s in _strings(obj) if ROTARY_UNIT.search(s)]


@pytest.fixture(scope="module")
def xy():
    return load_multi_plant(XY)


@pytest.fixture(scope="module")
def xy_design(tmp_path_factory):
    """The XY stage's design file (synthesize --plant --out), written once."""
    from frictobs.cli import main

    path = tmp_path_factory.mktemp("xy") / "xy.json"
    assert main(["synthesize", "--plant", str(XY), "--out", str(path), "--json"]) == 0
    return path


# -- the example ------------------------------------------------------------------------------
def test_issue22_item4_units_xy_stage_matches_its_stated_parameters(xy):
    """A and B from M_X = 8 + 3 kg, M_Y = 3 kg, Fv_X = 50, Fv_Y = 30 N s/m; lambda_i = -(Fs - Fc)/vs."""
    MX, MY, FvX, FvY = 11.0, 3.0, 50.0, 30.0
    A = np.zeros((4, 4))
    A[0, 1] = A[2, 3] = 1.0
    A[1, 1], A[3, 3] = -FvX / MX, -FvY / MY
    B = np.zeros((4, 2))
    B[1, 0], B[3, 1] = 1.0 / MX, 1.0 / MY
    np.testing.assert_allclose(xy.A, A, rtol=1e-15, atol=0)
    np.testing.assert_allclose(xy.B, B, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(xy.C, [[1, 0, 0, 0], [0, 0, 1, 0]])
    np.testing.assert_array_equal(xy.E, [[0, 1, 0, 0], [0, 0, 0, 1]])
    assert xy.units == ("linear", "linear")
    np.testing.assert_allclose(xy.lambdas, [-(25 - 17.5) / 0.002, -(15 - 10.5) / 0.003], rtol=1e-12)
    for f, (fs, vs) in zip(xy.frictions, ((25.0, 0.002), (15.0, 0.003)), strict=True):
        for branch in (f.positive, f.negative):
            assert (branch.Fs, branch.Fc, branch.vs) == (fs, 0.7 * fs, vs)
            assert 10 <= branch.Fs <= 30 and 1e-3 <= branch.vs <= 5e-3  # linear guides' ranges
    assert 20 <= FvX <= 60 and 20 <= FvY <= 60


# -- the units of each output -----------------------------------------------------------------
def test_issue22_item4_units_outputs_follow_the_positions_they_measure(tmp_path, xy):
    assert [u.position for u in output_units(xy)] == ["m", "m"]
    assert position_unit(xy) == "m" and noise_gain_unit(xy) == "m/s per m"
    assert counts_unit(xy) == "counts per metre"
    assert output_quantum(xy, 1e6) == 1e-6  # a 1 um scale
    two = load_multi_plant(TWO_MASS)
    assert position_unit(two) == "rad" and noise_gain_unit(two) == "rad/s per rad"
    assert output_quantum(two, 20000) == pytest.approx(2 * np.pi / 20000, rel=1e-15)
    path = tmp_path / "mixed.toml"
    path.write_text(MIXED)
    mixed = load_multi_plant(path)
    # y1 reads x1, whose derivative is v1 (rotary); y2 reads x3, whose derivative is v2 (linear)
    assert [u.system for u in output_units(mixed)] == ["rotary", "linear"]
    assert position_unit(mixed) == "units of y"
    assert noise_gain_unit(mixed) == "units of v per unit of y"
    assert noise_gain_unit(mixed, 1) == "m/s per unit of y"
    with pytest.raises(InputError, match="not all of one system"):
        counts_unit(mixed)
    # an output reading both elements' positions has no unit of its own
    both = path.with_name("both.toml")
    both.write_text(MIXED.replace("C = [[1.0, 0.0, 0.0, 0.0],", "C = [[1.0, 0.0, 1.0, 0.0],"))
    assert output_units(load_multi_plant(both))[0] is None
    table = units_dict(mixed)
    assert table["system"] == "mixed" and table["outputs"] == ["rad", "m"]
    assert [e["force"] for e in table["elements"]] == ["N m", "N"]


def test_issue22_item4_units_noise_gain_json(xy):
    design_K = np.diag([400.0, 500.0])
    design_L = np.array([[500.0, 0], [4e4, 0], [0, 600.0], [0, 5e4]])
    g = noise_gain_multi(xy, design_L, design_K).to_dict()
    assert g["units"] == {"gamma": "m/s per m", "frequency": "1/s"}
    assert [e["units"]["gamma"] for e in g["elements"]] == ["m/s per m"] * 2
    two = load_multi_plant(TWO_MASS)
    from frictobs.synthesis.multi import synthesize_multi

    d = synthesize_multi(two, max_pole_radius=20.0, max_k=1000.0)
    g2 = noise_gain_multi(two, d.L, d.K).to_dict()
    assert g2["units"] == {"gamma": "rad/s per rad", "frequency": "rad/s"}  # unchanged


# -- synthesize and verify --------------------------------------------------------------------
def test_issue22_item4_units_synthesize_text_and_json(capsys, xy_design):
    code, out, err = run(capsys, "synthesize", "--plant", str(XY))
    assert code == 0, err
    assert ROTARY_UNIT.findall(out) == [], out
    assert "lambdas      [-3750, -1500] N s/m" in out
    assert "observer poles |s| < 100 1/s" in out
    assert re.search(r"noise gain   gamma = [\d.]+ m/s per m", out)
    assert re.search(r"max \|eig M\| \[1/s\]: [\d.]+ \(needs < 100\)", out)
    data = json.loads(xy_design.read_text())
    assert _rotary_strings(data) == []
    u = data["units"]
    assert (u["position"], u["velocity"], u["force"], u["viscous"], u["frequency"]) == (
        "m", "m/s", "N", "N s/m", "1/s",
    )  # fmt: skip
    assert u["gamma"] == data["noise_gain"]["units"]["gamma"] == "m/s per m"


def test_issue22_item4_units_synthesize_force_limits_in_newtons(capsys):
    code, out, err = run(capsys, "synthesize", "--plant", str(XY), "--max-torque", "300", "100", *START)
    assert code == 0, err
    assert ROTARY_UNIT.findall(out) == [], out
    assert "  force limit  [-300, 300], [-100, 100] N per element" in out
    assert re.search(r"proven peak force per element from the start <= \[[\d.e+, ]+\] N ", out)


def test_issue22_item4_units_verify_text_and_json(capsys, xy_design):
    data = json.loads(xy_design.read_text())
    gains = ["--k", *map(str, np.ravel(data["K"])), "--L", *map(str, np.ravel(data["L"]))]
    code, out, err = run(capsys, "verify", "--plant", str(XY), *gains)
    assert code == 0, err
    assert ROTARY_UNIT.findall(out) == [], out
    assert "N s/m" in out and "m/s per m" in out
    code, out, err = run(capsys, "verify", "--plant", str(XY), *gains, "--json")
    assert code == 0, err
    got = json.loads(out)
    assert _rotary_strings(got) == [] and got["units"]["position"] == "m"


# -- simulate ---------------------------------------------------------------------------------
def test_issue22_item4_units_simulate_counts_per_metre(capsys, xy_design):
    """--quantize 1e6 on a linear plant: one count is 1e-6 m (not 2 pi 1e-6), the final counts are
    |y(T)| / 1e-6, the forces in N."""
    argv = ("simulate", "--design", str(xy_design), *START, "--T", "0.5", "--rate", "2000",
            "--quantize", "1e6", "--max-torque", "200", "60")  # fmt: skip
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    assert ROTARY_UNIT.findall(out) == [], out
    assert "quantum 1e-06 m (1e+06 counts/m per output)" in out
    assert "  force limit  [-200, 200], [-60, 60] N (per element; the observer is fed the applied force)" in (
        out
    )
    assert re.search(r"final error      \|y\(T\)\| = \[[\de.+-]+, [\de.+-]+\] m = \[", out)
    assert len(re.findall(r"peak force [\d.]+ N, ", out)) == 2
    code, out, err = run(capsys, *argv, "--json")
    assert code == 0, err
    got = json.loads(out)
    assert _rotary_strings(got) == []
    r = got["runs"][0]
    assert r["quantum"] == pytest.approx(1e-6, rel=1e-12)
    np.testing.assert_allclose(r["final_counts"], np.abs(r["final_output"]) / 1e-6, rtol=1e-9)
    u = got["units"]
    assert u["outputs"] == ["m", "m"] and u["runs"]["quantum"] == "m"
    assert u["runs"]["elements"]["peak_torque"] == ["N", "N"]


def test_issue22_item4_units_sampled_verdict_counts_per_metre(capsys):
    """synthesize --rate --quantize 1e6 on the linear stage: the runs of the sampled verdict read
    one count as 1e-6 m, and the verdict speaks of metres and newtons."""
    argv = ("synthesize", "--plant", str(XY), "--rate", "5000", "--quantize", "1e6", "--json")
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    s = json.loads(out)["sampled"]
    assert s["quantum"] == pytest.approx(1e-6, rel=1e-12)
    np.testing.assert_allclose(s["final_counts"], np.asarray(s["final_error"]) / 1e-6, rtol=1e-9)
    assert s["units"]["quantum"] == "m" and s["force_units"] == ["N", "N"]
    code, out, err = run(capsys, *argv[:-1])
    assert code == 0, err
    line = next(ln for ln in out.splitlines() if ln.strip().startswith("sampled"))
    assert "quantum 1e-06 m" in line and "peak force per element" in line and "] N," in line
    assert not re.search(r"\brad\b|N m", line), line


def test_issue22_item4_units_simulate_figure_in_metres_and_newtons(xy_design):
    from frictobs.cli._multi_simulate import multi_design_from_dict
    from frictobs.plotting.multi import plot_multi
    from frictobs.simulation.multi import simulate_multi

    data = json.loads(xy_design.read_text())
    design = multi_design_from_dict(data)
    r = simulate_multi(design, data["feedback"]["N"], x0=[-0.02, 0, 0.01, 0], xh0=[-0.019, 0, 0.011, 0],
                       t_end=0.05, dt=1e-4)  # fmt: skip
    fig = plot_multi([r], units=design.plant)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels[:4] == ["position y = C x [m]", "position error |y| [m]", "velocity v = E x [m/s]",
                          "applied force u [N]"]  # fmt: skip
    rotary = [ax.get_ylabel() for ax in plot_multi([r]).axes]  # no plant: the rotary labels
    assert rotary[:4] == ["position y = C x [rad]", "position error |y| [rad]", "velocity v = E x [rad/s]",
                          "applied torque u [N m]"]  # fmt: skip


def test_issue22_item4_units_quantize_refused_for_outputs_of_both_systems(capsys, tmp_path):
    path = tmp_path / "mixed.toml"
    path.write_text(MIXED)
    code, _, err = run(capsys, "simulate", "--plant", str(path), "--x0", "0.1", "0", "0.01", "0",
                       "--T", "0.01", "--rate", "1000", "--quantize", "1000")  # fmt: skip
    assert code != 0
    line = err.strip()
    assert "\n" not in line and "not all of one system" in line and "Traceback" not in err


# -- export -----------------------------------------------------------------------------------
def test_issue22_item4_units_export_json_and_text(capsys, tmp_path, xy_design):
    target, header = tmp_path / "xy_ctl.json", tmp_path / "xy_ctl.h"
    code, out, err = run(capsys, "export", "--design", str(xy_design), "--rate", "5000", "--quantize", "1e6",
                         "--json", str(target), "--header", str(header))  # fmt: skip
    assert code == 0, err
    data = json.loads(target.read_text())
    assert data["units"] == {"rate": "Hz", "Ts": "s", "u": "N", "y": "m", "z": "m/s", "lambda": "N s/m",
                             "beta": "1/s", "max_torque": "N"}  # fmt: skip
    assert ROTARY_UNIT.findall(out) == [], out
    assert "  force limit  none" in out
    text = header.read_text()  # its comments too: forces in N, the friction arguments in m/s
    assert "[N]" in text and "[m/s]" in text and ROTARY_UNIT.findall(text) == [], ROTARY_UNIT.findall(text)


# -- the rotary two-mass drive: unchanged -----------------------------------------------------
def test_issue22_item4_units_two_mass_outputs_unchanged(capsys, tmp_path):
    code, out, err = run(capsys, "synthesize", "--plant", str(TWO_MASS), "--max-pole-radius", "20",
                         "--out", str(tmp_path / "tm.json"))  # fmt: skip
    assert code == 0, err
    assert "lambdas      [-0.6, -2] N m s/rad" in out and "observer poles |s| < 20 rad/s" in out
    assert re.search(r"noise gain   gamma = [\d.]+ rad/s per rad", out)
    assert re.search(r"max \|eig M\| \[rad/s\]: ", out)
    code, out, err = run(capsys, "simulate", "--design", str(tmp_path / "tm.json"), "--x0", "0.5", "0",
                         "0.5", "0", "--T", "0.2", "--rate", "1000", "--quantize", "20000",
                         "--max-torque", "5")  # fmt: skip
    assert code == 0, err
    assert "rad (20000 counts/rev per output)" in out
    assert "  torque limit [-5, 5], [-5, 5] N m (per element; the observer is fed the applied torque)" in out
    assert re.search(r"\|y\(T\)\| = \[[\de.+-]+, [\de.+-]+\] rad", out)
    assert "peak torque" in out and " N m, saturated" in out


def test_issue22_item4_units_tradeoff_text_and_json(capsys):
    """The p-element trade-off curve of the linear stage speaks of m, N s/m and m/s per m."""
    code, out, err = run(capsys, "tradeoff", "--plant", str(XY), "--points", "3", "--json")
    assert code == 0, err
    units = json.loads(out)["units"]
    assert units["gamma"] == "m/s per m" and units["radius"] == "1/s"
    code, out, err = run(capsys, "tradeoff", "--plant", str(XY), "--points", "3")
    assert code == 0, err
    assert "lambdas [-3750, -1500] N s/m" in out and not re.search(r"\brad\b|N m", out), out
