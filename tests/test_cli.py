"""The `frictobs` command: outputs, JSON, exit codes, one-line errors (issue: certified synthesis)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from frictobs.synthesis.design import Design

from .cli_runner import run, run_usage
from .independent import independent_check


def test_synthesize_summary(capsys):
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572")
    assert code == 0, err
    for needle in (
        "beta",
        "alpha",
        "binding      max_pole_radius",
        "supremum under the limits < 100, closed form",
        "verification",
        "PASSED",
        "k = [",
        "N = [",
    ):
        assert needle in out
    assert "FAIL" not in out


def test_synthesize_json_is_a_verified_design(capsys):
    code, out, _ = run(capsys, "synthesize", "--lambda", "-2.572", "--max-pole-radius", "50", "--json")
    assert code == 0
    data = json.loads(out)
    for key in ("A", "B", "C", "E", "lambda", "L", "k", "N", "P", "beta", "alpha", "limits", "verification"):
        assert key in data
    assert (
        data["status"] == "ok"
        and data["upper_bound"]["value"] == 50.0
        and data["binding"] == "max_pole_radius"
    )
    assert data["lambda"] == -2.572
    assert data["limits"] == {"max_pole_radius": 50.0, "max_k": 1000.0}
    assert data["verification"]["passed"] is True
    # within 1 % of the supremum r = 50 of the arm's disk LMI
    assert 0.99 * 50 < data["beta"] < 50
    problems = independent_check(
        data["A"],
        data["B"],
        data["C"],
        data["E"],
        data["lambda"],
        data["L"],
        data["k"],
        data["P"],
        data["beta"],
    )
    assert problems == []
    d = Design.from_dict(data)
    assert d.verify().passed


def test_synthesize_from_plant_file_and_poles(capsys, tmp_path, arm):
    path = tmp_path / "arm.toml"
    path.write_text(arm.to_toml())
    code, out, _ = run(capsys, "synthesize", "--plant", str(path), "--poles", "-10+5j", "-10-5j", "--json")
    assert code == 0
    data = json.loads(out)
    np.testing.assert_allclose(sorted(p[1] for p in data["controller_poles"]), [-5.0, 5.0], atol=1e-9)
    assert data["lambda"] == pytest.approx(arm.sector_constant)


def test_verify_nominal_gains_exit_0(capsys):
    code, out, _ = run(
        capsys, "verify", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9", "--lambda", "-2.572"
    )
    assert code == 0
    assert "Theorem 1    yes" in out and "Theorem 2    yes" in out


def test_verify_json_and_failures(capsys):
    code, out, _ = run(capsys, "verify", "--k", "98", "--L", "97", "80", "--lambda", "-2.572", "--json")
    assert code == 1
    data = json.loads(out)
    assert data["theorem1"] is False and data["spr"]["is_spr"] is False
    code, _, _ = run(
        capsys, "verify", "--k", "98", "--L", "100", "80", "--N", "8", "-0.9", "--lambda", "-2.572"
    )
    assert code == 1


def test_friction_command(capsys):
    code, out, _ = run(
        capsys,
        "friction",
        "--model",
        "stribeck-exp",
        "--Fs",
        "0.57",
        "--Fc",
        "0.39",
        "--vs",
        "0.07",
        "--json",
    )
    assert code == 0
    data = json.loads(out)
    assert data["lambda"] == pytest.approx(-2.5714, abs=1e-4)
    assert data["lambda_numeric"] == pytest.approx(-2.5714, abs=1e-4)


BAD_INPUT = [
    (("synthesize", "--lambda", "nan"), 2, "finite"),
    (("synthesize", "--max-k", "90", "--max-pole-radius", "1e9"), 1, "below what SPR needs"),
    (("synthesize", "--max-k", "1e308"), 2, "double precision"),
    (("synthesize", "--lambda", "-1e308"), 2, "double precision"),
    (("synthesize", "--poles", "-1e200", "-2e200"), 2, "double precision"),
    (("synthesize", "--max-pole-radius", "-5"), 2, "positive"),
    (("synthesize", "--poles", "-1", "1"), 2, "negative real part"),
    (("synthesize", "--plant", "/nonexistent/plant.toml"), 2, "cannot read plant file"),
    (("verify", "--k", "98", "--L", "100"), 2, "L must have shape"),
    (("verify", "--k", "98", "0", "--L", "100", "80"), 2, "k must have 1 entries"),
    (("verify", "--k", "98", "--L", "100", "nan"), 2, "finite"),
    (
        ("friction", "--model", "stribeck-exp", "--Fs", ".5", "--Fc", ".3", "--vs", "1", "--delta", "0.5"),
        2,
        "Assumption 1",
    ),
    (("friction", "--model", "coulomb"), 2, "needs --Fc"),
]


@pytest.mark.parametrize(("argv", "code", "match"), BAD_INPUT, ids=[" ".join(a) for a, _, _ in BAD_INPUT])
def test_bad_input_one_line_and_exit_code(capsys, argv, code, match):
    try:
        got, _, err = run(capsys, *argv)
    except SystemExit as exc:  # argparse type errors
        got, err = exc.code, capsys.readouterr().err
    assert got == code
    assert match in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err


def test_unknown_option_and_missing_command(capsys):
    code, _, err = run_usage(capsys, "synthesize", "--bogus")
    assert code == 2 and "unrecognized arguments: --bogus" in err
    assert len(err.strip().splitlines()) == 1
    code, _, err = run_usage(capsys, "nosuchcommand")
    assert code == 2


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("A = [[0, 1], [0, -3.0]]\nB = [[0], [38.0]]\nC = [[0, 1]]\nE = [[0, 1]]\n", "not observable"),
        ("A = [[0, 1], [0, -3.0]]\nB = [[0], [38.0]]\nC = [[1, 0, 0]]\nE = [[0, 1]]\n", "C must have shape"),
        ("this is = not toml [", "not valid TOML"),
    ],
)
def test_bad_plant_files_through_cli(capsys, tmp_path, text, match):
    path = tmp_path / "p.toml"
    path.write_text(text)
    code, _, err = run(capsys, "synthesize", "--plant", str(path), "--lambda", "-1")
    assert code == 2 and match in err and len(err.strip().splitlines()) == 1


def test_console_script_help_is_fast_and_lists_commands():
    res = subprocess.run(
        [sys.executable, "-m", "frictobs.cli", "--help"], capture_output=True, text=True, check=True
    )
    for name in ("synthesize", "verify", "friction"):
        assert name in res.stdout
    # heavy modules stay unimported for --help
    probe = subprocess.run(
        [
            sys.executable,
            "-c",
            "import sys, frictobs.cli as c; c.build_parser(); "
            "print(sorted(m for m in ('cvxpy', 'control', 'matplotlib', 'numba') if m in sys.modules))",
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert probe.stdout.strip() == "[]"


@pytest.mark.parametrize(
    ("argv", "beta_over"),
    [
        (("--lambda", "0"), 100.0),
        (("--lambda", "0.5", "--max-pole-radius", "1000", "--max-k", "1e5"), 1000.0),
        (("--lambda", "-10", "--max-pole-radius", "10"), 10.0),
        (("--lambda", "-2.572", "--max-pole-radius", "1"), 1.0),
    ],
)
def test_synthesize_reaches_the_supremum_the_old_search_missed(capsys, argv, beta_over):
    """Requests the first release answered 89 % of the supremum, or refused ("radius >= 18.7
    needed"): each has certified designs within 1 % of the disk radius."""
    code, out, err = run(capsys, "synthesize", *argv, "--json")
    assert code == 0, err
    data = json.loads(out)
    assert 0.99 * beta_over <= data["beta"] < beta_over
    assert data["upper_bound"]["value"] == pytest.approx(beta_over)


def test_lambda_minus_1000_with_wide_limits(capsys):
    code, out, err = run(
        capsys, "synthesize", "--lambda", "-1000", "--max-k", "1e5", "--max-pole-radius", "1e6", "--json"
    )
    assert code == 0, err
    sup = 1e5 + (-1000 + 0.079) / 0.026  # |k| <= K binds: K + (lambda + Fv)/J
    assert 0.99 * sup <= json.loads(out)["beta"] < sup


def test_infeasible_json_is_one_object(capsys):
    code, out, err = run(capsys, "synthesize", "--max-k", "90", "--max-pole-radius", "1e9", "--json")
    assert code == 1
    data = json.loads(out)
    assert data["status"] == "infeasible" and "below what SPR needs" in data["reason"]
    assert len(err.strip().splitlines()) == 1


def test_synthesize_out_writes_the_design_atomically(capsys, tmp_path):
    path = tmp_path / "design.json"
    code, out, _ = run(capsys, "synthesize", "--max-pole-radius", "50", "--out", str(path))
    assert code == 0 and "wrote the design" in out
    from frictobs.synthesis.design import load_design

    assert load_design(path).recheck().passed
    assert not list(tmp_path.glob(".design.json.*"))  # no temporary file left behind


def test_python_dash_m_frictobs_is_the_frictobs_command():
    """``python -m frictobs`` runs the same command as ``python -m frictobs.cli`` (a bad option:
    the one-line message and exit 2 of the command line)."""
    a = subprocess.run(
        [sys.executable, "-m", "frictobs", "synthesize", "--no-such"], capture_output=True, text=True
    )
    b = subprocess.run(
        [sys.executable, "-m", "frictobs.cli", "synthesize", "--no-such"], capture_output=True, text=True
    )
    assert a.returncode == b.returncode == 2
    assert a.stderr == b.stderr and "--no-such" in a.stderr and "Traceback" not in a.stderr
