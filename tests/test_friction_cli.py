"""frictobs friction: lambda by closed form and numerically with warnings, the Fig. 3-like
figure (also from the Python API), and atomic figure files."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from frictobs.errors import InputError
from frictobs.identification import FrictionData, read_friction_csv
from frictobs.model.friction import rho_exponential, sigma_rational
from frictobs.model.paper import ARM_FV_IN_A, TABLE_I
from frictobs.model.plant import rotating_arm
from frictobs.plotting.identification import plot_friction

from .cli_runner import run
from .friction_cases import EXAMPLE, frictobs_subprocess

ARM_TOML = Path(__file__).resolve().parents[1] / "examples" / "arm.toml"
PNG = b"\x89PNG\r\n\x1a\n"


def test_large_delta_numeric_agrees_and_nothing_leaks_to_stderr():
    """--delta 1e6: the closed form -(Fs - Fc)/vs * rho(1e6) = -5.00316e5; a fixed grid gave -215
    and numpy overflow warnings; the zoom gives the same value and stderr stays empty."""
    res = frictobs_subprocess(
        "friction",
        "--model",
        "stribeck-exp",
        "--Fs",
        "1.5",
        "--Fc",
        "0.14",
        "--vs",
        "1",
        "--delta",
        "1e6",
        "--json",
    )
    assert res.returncode == 0 and res.stderr == ""
    d = json.loads(res.stdout)
    want = -rho_exponential(1e6) * 1.36
    assert d["lambda"] == pytest.approx(want, rel=1e-12)
    assert d["lambda"] == pytest.approx(-5.00316e5, rel=1e-5)
    assert d["lambda_numeric"] == pytest.approx(want, rel=1e-6)
    assert d["numeric_resolved"] is True and d["warnings"] == []


@pytest.mark.parametrize(("Fs", "vs"), [("1", "1e-300"), ("1e300", "1"), ("1e-300", "1e300")])
def test_extreme_numbers_print_no_numpy_warnings(Fs, vs):
    res = frictobs_subprocess("friction", "--model", "stribeck-rational", "--Fs", Fs, "--Fc", "0", "--vs", vs,
                              "--delta", "100", "--json")  # fmt: skip
    assert res.returncode == 0 and res.stderr == ""
    d = json.loads(res.stdout)
    assert d["lambda"] == pytest.approx(-sigma_rational(100.0) * float(Fs) / float(vs), rel=1e-12)
    assert d["lambda_numeric"] == pytest.approx(d["lambda"], rel=1e-6)


def test_overflowing_lambda_is_refused():
    """sigma(100) = 25.0 (eq. 7) times Fs = 1e308 overflows: one line, exit 2, no warnings."""
    res = frictobs_subprocess("friction", "--model", "stribeck-rational", "--Fs", "1e308", "--Fc", "0",
                              "--vs", "1", "--delta", "100")  # fmt: skip
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.count("\n") == 1 and "lambda of this branch overflows" in res.stderr


def test_unresolvable_delta_warns_with_numbers(capsys):
    argv = (
        "friction",
        "--model",
        "stribeck-exp",
        "--Fs",
        "0.57",
        "--Fc",
        "0.39",
        "--vs",
        "0.07",
        "--delta",
        "1e8",
    )
    code, out, err = run(capsys, *argv)
    assert code == 0
    assert out.startswith("lambda = -9.45976e+07 N m s/rad   (closed form")
    lines = err.splitlines()
    assert len(lines) == 2 and all(line.startswith("frictobs friction: warning: ") for line in lines)
    assert "cannot be computed reliably" in lines[0] and "vs/delta = 7e-10 rad/s" in lines[0]
    assert "disagree by" in lines[1] and "trust the closed form" in lines[1]
    code, out, _ = run(capsys, *argv, "--json")
    d = json.loads(out)
    assert d["numeric_resolved"] is False and len(d["warnings"]) == 2


def test_asymmetric_plant_and_its_branches(capsys):
    code, out, err = run(capsys, "friction", "--plant", str(ARM_TOML), "--json")
    assert code == 0 and err == ""
    d = json.loads(out)
    # the plant's element keeps Fv+ - Fv- = 0.003 on the positive branch (section V.B)
    assert d["lambda"] == pytest.approx(-0.18 / 0.07 + 0.003, rel=1e-12)
    assert d["branches"]["negative"]["lambda"] == pytest.approx(-0.13 / 0.08, rel=1e-12)
    assert d["lambda_numeric"] == pytest.approx(d["lambda"], rel=1e-6)


@pytest.mark.parametrize(
    ("argv", "match"),
    [
        (("--model", "coulomb", "--Fc", "0.3", "--Fs", "0.5"), "--model coulomb takes --Fc and --Fv only"),
        (("--model", "stribeck-exp", "--Fc", "0.3"), "needs --Fs"),
        (("--plant", str(ARM_TOML), "--Fs", "0.5"), "--plant takes its friction from the file"),
        (("--model", "coulomb", "--Fc", "0.3", "--data", str(EXAMPLE)), "give --plot FILE.png as well"),
        (("--model", "stribeck-exp", "--Fs", "0.5", "--Fc", "0.3", "--vs", "0"), "vs must be positive"),
        (("--model", "coulomb", "--Fc", "0.3", "--plot", "x.unknown"), "unknown format 'unknown'"),
    ],
)
def test_bad_input_is_one_line_exit_2(capsys, tmp_path, monkeypatch, argv, match):
    monkeypatch.chdir(tmp_path)
    code, out, err = run(capsys, "friction", *argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("frictobs friction: error: ") and match in err
    assert list(tmp_path.iterdir()) == []  # nothing written, no temporary file left


def test_plot_of_the_arm_with_measured_points(capsys, tmp_path):
    """The Fig. 3 set-up: the arm's element plus the viscous part A holds, and the data."""
    png = tmp_path / "fig3.png"
    code, out, err = run(
        capsys, "friction", "--plant", str(ARM_TOML), "--plot", str(png), "--data", str(EXAMPLE)
    )
    assert code == 0 and err == "" and f"wrote figure {png}" in out
    data = png.read_bytes()
    assert data[:8] == PNG and len(data) > 30_000


def test_plot_friction_api_draws_both_branches_and_the_stiction_bar():
    arm = rotating_arm()
    data = read_friction_csv(EXAMPLE)
    fig = plot_friction(arm.friction, extra_viscous=ARM_FV_IN_A, data=data)
    ax = fig.get_axes()[0]
    lines = {line.get_label(): line for line in ax.get_lines()}
    pos, neg = lines["model F(v)"], lines["model F(v), v < 0"]
    # the element plus Fv- v is the full Table I friction (eq. 28-30 with Fv)
    np.testing.assert_allclose(pos.get_ydata(), TABLE_I.force(pos.get_xdata()), rtol=1e-12)
    np.testing.assert_allclose(neg.get_ydata(), TABLE_I.force(neg.get_xdata()), rtol=1e-12)
    assert np.all(pos.get_xdata() > 0) and np.all(neg.get_xdata() < 0)
    bar = lines["stiction [-Fs-, Fs+]"]
    np.testing.assert_array_equal(bar.get_xdata(), [0.0, 0.0])
    np.testing.assert_array_equal(bar.get_ydata(), [-0.51, 0.57])
    meas = lines["measurement"]
    np.testing.assert_array_equal(meas.get_xdata(), data.velocity)
    assert ax.get_xlim()[1] == pytest.approx(1.05 * 2.0)  # the data's range
    assert "lambda+ = -2.568, lambda- = -1.625" in ax.get_title()
    assert len(ax.child_axes) == 1  # |v| <= 5 vs enlarged: vmax = 2 > 20 vs = 1.6


def test_plot_friction_symmetric_model_and_errors(tmp_path):
    from frictobs.model.friction import FrictionModel

    m = FrictionModel.stribeck(Fs=0.5, Fc=0.3, vs=0.1, delta=2, form="rational")
    fig = plot_friction(m, path=tmp_path / "f.svg")
    assert (tmp_path / "f.svg").read_text().lstrip().startswith("<?xml")
    ax = fig.get_axes()[0]
    assert ax.get_xlim()[1] == pytest.approx(1.05)  # default: 10 vs
    # sigma(2) = 3 sqrt(3) / 8 (eq. 7): lambda = -0.6495 * 0.2 / 0.1
    assert f"lambda = {-3 * math.sqrt(3) / 8 * 2:.4g}" in ax.get_title() and not ax.child_axes
    with pytest.raises(InputError, match=r"\(K, 2\)"):
        plot_friction(m, data=np.zeros(3))
    with pytest.raises(InputError, match="FrictionModel"):
        plot_friction("coulomb")
    with pytest.raises(InputError, match="vmax must be a positive number"):
        plot_friction(m, vmax=-1.0)
    pts = FrictionData(velocity=[0.1, -0.1], torque=[0.4, -0.4])
    line = next(
        x for x in plot_friction(m, data=pts).get_axes()[0].get_lines() if x.get_label() == "measurement"
    )
    assert line.get_ydata().tolist() == [0.4, -0.4]
    assert math.isclose(plot_friction(m, data=pts).get_axes()[0].get_xlim()[1], 0.105)


def test_figure_write_failure_keeps_the_previous_file(tmp_path):
    """A file-size limit makes the write of the PNG fail: one line, exit 2, old file intact."""
    png = tmp_path / "fig3.png"
    first = frictobs_subprocess("friction", "--plant", str(ARM_TOML), "--plot", str(png))
    assert first.returncode == 0, first.stderr
    before = png.read_bytes()
    other = ("--model", "stribeck-exp", "--Fs", "0.5", "--Fc", "0.3", "--vs", "0.1")
    res = frictobs_subprocess("friction", *other, "--plot", str(png), fsize=4096)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr == f"frictobs friction: error: cannot write figure {str(png)!r}: File too large\n"
    assert png.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig3.png"]  # no temporary file left
