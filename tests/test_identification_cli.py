"""frictobs fit: bad data (one line, exit 2), the text and JSON output, figures, plant files, and
the whole path fit -> plant file -> synthesize -> verify.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from frictobs.cli import main
from frictobs.errors import AssumptionError, DataError
from frictobs.identification import fit_friction, synthetic_experiment, write_friction_csv
from frictobs.model.friction import FrictionModel, StribeckBranch
from frictobs.model.paper import TABLE_I
from frictobs.model.plant import load_plant

from .cli_runner import run
from .friction_cases import EXAMPLE, SIDES, frictobs_subprocess

#: The inertia and name that `fit --out` needs: the paper's arm.
ARM = ("--inertia", "0.026", "--name", "1-DOF rotating arm (eq. 27)")


def test_coulomb_data_give_no_stribeck_drop(tmp_path, capsys):
    model = FrictionModel(StribeckBranch(Fs=0.4, Fc=0.4, Fv=0.05), StribeckBranch(Fs=0.3, Fc=0.3, Fv=0.06))
    v, t = synthetic_experiment(model, seed=0, noise=0.002)
    write_friction_csv(tmp_path / "coulomb.csv", v, t)
    code, out, err = run(capsys, *["fit", str(tmp_path / "coulomb.csv")])
    assert code == 0 and "not identifiable" in out
    assert err.startswith("frictobs fit: warning: negative velocities: no Stribeck drop found")
    fit = fit_friction(v, t)
    for side in SIDES:
        b = getattr(fit, side)
        assert b.value("Fs") - b.value("Fc") < 0.01
    drop_free = [s for s in SIDES if "Fs" in getattr(fit, s).at_bound]
    for s in drop_free:
        b = getattr(fit, s)
        assert math.isnan(b.stderr["vs"]) and b.sector_constant == b.value("Fv")
        assert any(s in w and "not identifiable" in w for w in fit.warnings)
    assert abs(fit.sector_constant - 0.05) < 0.2


# -- bad data through the CLI: exit code 2, one line, no traceback -----------------------------
def _write(tmp_path, text, name="d.csv"):
    p = tmp_path / name
    p.write_text(text, encoding="utf-8")
    return str(p)


def _rows(v, t):
    return "velocity,torque\n" + "".join(f"{a},{b}\n" for a, b in zip(v, t, strict=True))


BAD = {
    "too_few_points": (
        lambda: _rows([-0.1, -0.5, -1, -2, 0.1, 0.5, 1.0], [-0.5, -0.4, -0.45, -0.5, 0.5, 0.4, 0.45]),
        "needs at least 5 points",
    ),
    "only_positive": (lambda: _rows(np.geomspace(0.01, 1, 20), np.full(20, 0.4)), "only positive velocities"),
    "only_negative": (
        lambda: _rows(-np.geomspace(0.01, 1, 20), np.full(20, -0.4)),
        "only negative velocities",
    ),
    "nan": (lambda: "velocity,torque\n0.1,0.5\n-0.1,nan\n", "line 3: torque is 'nan'"),
    "inf": (lambda: "velocity,torque\ninf,0.5\n-0.1,-0.5\n", "line 2: velocity is 'inf'"),
    "missing_column": (lambda: "v,tau\n0.1,0.5\n", "column(s) ['velocity', 'torque'] missing"),
    "missing_torque": (lambda: "velocity,force\n0.1,0.5\n", "found columns ['velocity', 'force']"),
    "non_numeric": (
        lambda: "velocity,torque\n0.1,0.5\n-0.1,0,5\n0.2,abc\n",
        "torque cell 'abc' is not a number",
    ),
    "empty_cell": (lambda: "velocity,torque\n0.1,\n", "torque cell '' is not a number"),
    "short_row": (lambda: "velocity,torque\n0.1\n", "line 2: 1 cell(s)"),
    "zero_only": (lambda: _rows([0.0] * 6, [0.1, -0.2, 0.3, 0.0, 0.1, 0.2]), "all 6 rows have velocity 0"),
    "header_only": (lambda: "velocity,torque\n", "no data rows"),
    "empty_file": (lambda: "", "the file is empty"),
    "wrong_sign": (
        lambda: _rows(
            np.r_[-np.geomspace(0.01, 1, 10), np.geomspace(0.01, 1, 10)],
            np.r_[np.full(10, 0.4), np.full(10, -0.4)],
        ),
        "flip its sign",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_data_is_one_line_exit_2(tmp_path, capsys, case):
    make, expected = BAD[case]
    path = _write(tmp_path, make())
    code, out, err = run(capsys, *["fit", path])
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1 and err.startswith("frictobs fit: error: "), err
    assert "Traceback" not in err
    assert expected in err, err


def test_unreadable_files_are_one_line_exit_2(tmp_path, capsys):
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"\xff\xfe\x00\x81velocity")
    for path, expected in (
        (tmp_path / "absent.csv", "cannot read data file"),
        (tmp_path, "is a folder, not a regular file"),  # a directory
        (binary, "not a UTF-8 text file"),
    ):
        code, out, err = run(capsys, *["fit", str(path)])
        assert code == 2 and out == ""
        assert err.count("\n") == 1 and expected in err and "Traceback" not in err, err


def test_bad_options_exit_2(tmp_path, capsys):
    code, _, err = run(capsys, *["fit", str(EXAMPLE), "--delta", "0.5"])
    assert code == 2 and "Assumption 1" in err and err.count("\n") == 1
    with pytest.raises(SystemExit) as exc:
        main(["fit", str(EXAMPLE), "--delta", "2", "--free-delta"])
    assert exc.value.code == 2
    assert capsys.readouterr().err.count("\n") == 1
    code, _, err = run(
        capsys, *["fit", str(EXAMPLE), *ARM, "--out", str(tmp_path / "no" / "such" / "dir.toml")]
    )
    assert code == 2 and "cannot write plant file" in err and err.count("\n") == 1
    with pytest.raises(AssumptionError):
        fit_friction([1, 2], [1, 2], delta=0.9)
    with pytest.raises(DataError, match="velocity has 2 entries but torque has 3"):
        fit_friction([1, 2], [1, 2, 3])


# -- CLI output -------------------------------------------------------------------------------
def test_cli_json_reports_each_parameter_per_sign(capsys):
    code, out, err = run(capsys, *["fit", str(EXAMPLE), "--json"])
    assert code == 0 and err == ""
    d = json.loads(out)
    fit = fit_friction(*synthetic_experiment(TABLE_I, seed=0))
    for side in SIDES:
        for p in ("Fs", "Fc", "vs", "Fv", "delta"):
            assert d[side][p] == pytest.approx(getattr(getattr(fit, side).branch, p), rel=1e-4)
            assert p in d[side]["stderr"]
        assert d[side]["stderr"]["delta"] is None  # fixed: no standard error (null)
        assert d[side]["stderr"]["Fs"] > 0 and d[side]["rms"] > 0
    assert d["lambda"] == pytest.approx(fit.sector_constant, rel=1e-3)
    assert d["lambda_stderr"] > 0 and d["lambda_ci"][0] < d["lambda"] < d["lambda_ci"][1]
    assert d["lambda_side"] == "positive"
    assert d["n_points"] == 80 and d["loss"] == "linear" and d["delta"] == "fixed"


def test_cli_text_table_and_free_delta_rational(capsys):
    code, out, _ = run(capsys, *["fit", str(EXAMPLE)])
    assert code == 0
    assert "v > 0 (eq. 30)" in out and "v < 0 (eq. 29)" in out
    row = next(line for line in out.splitlines() if line.strip().startswith("Fs [N m]"))
    assert "+/-" in row
    code, out, _ = run(
        capsys, "fit", str(EXAMPLE), "--free-delta", "--form", "rational", "--loss", "soft_l1", "--json"
    )
    d = json.loads(out)
    assert code == 0 and d["delta"] == "free" and d["form"] == "rational" and d["loss"] == "soft_l1"
    assert d["positive"]["delta"] >= 1.0 and d["positive"]["f_scale"] > 0


def test_cli_plot_writes_png(tmp_path, capsys):
    png = tmp_path / "fig3.png"
    code, out, _ = run(capsys, *["fit", str(EXAMPLE), "--plot", str(png)])
    assert code == 0 and f"wrote figure {png}" in out
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000


def test_cli_does_not_import_heavy_modules_for_help():
    code = (
        "import sys, frictobs.cli as c; c.build_parser(); "
        "print(any(m in sys.modules for m in ('scipy.optimize', 'matplotlib')))"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert res.stdout.strip() == "False"


# -- the whole path: fit, plant file, synthesise, verify ---------------------------------------
def test_fit_plant_file_synthesize_verify(tmp_path, capsys):
    from frictobs.checks.verification import verify
    from frictobs.synthesis.observer import synthesize

    plant_file = tmp_path / "arm_fitted.toml"
    code, out, _ = run(
        capsys, *["fit", str(EXAMPLE), *ARM, "--loss", "huber", "--out", str(plant_file), "--json"]
    )
    assert code == 0
    d = json.loads(out)
    plant = load_plant(plant_file)
    fit = fit_friction(*synthetic_experiment(TABLE_I, seed=0), loss="huber")
    assert plant.sector_constant == pytest.approx(d["lambda_plant"], rel=1e-9)
    assert plant.sector_constant == pytest.approx(fit.plant_sector_constant[0], rel=1e-4)
    assert plant.A[1, 1] == pytest.approx(-d["viscous_in_A"] / 0.026)

    # CLI: synthesize from the plant file, then verify the gains it printed
    code, out, err = run(capsys, *["synthesize", "--plant", str(plant_file), "--json"])
    assert code == 0, err
    design = json.loads(out)
    assert design["lambda"] == pytest.approx(plant.sector_constant)
    k, L, N = np.ravel(design["k"]), np.ravel(design["L"]), np.ravel(design["N"])
    argv = [
        "verify",
        "--plant",
        str(plant_file),
        "--k",
        *map(str, k.tolist()),
        "--L",
        *map(str, L.tolist()),
        "--N",
        *map(str, N.tolist()),
    ]
    code, out, err = run(capsys, *[*argv, "--json"])
    assert code == 0, err
    report = json.loads(out)
    assert report["theorem1"] and report["theorem2"] and report["passed"]

    # Python API on the same plant
    des = synthesize(plant)
    assert des.verify().passed
    ver = verify(plant, k=des.k, L=des.L, N=des.N)
    assert ver.passed
    # the gains tolerate the fitted lambda minus three standard errors of it
    assert ver.lambda_robust <= plant.sector_constant - 3 * d["lambda_plant_stderr"]


# -- atomic output: a failed write keeps the previous file ------------------------------------
@pytest.mark.parametrize(
    ("option", "name", "fsize", "what"),
    [("--out", "arm_fitted.toml", 200, "plant file"), ("--plot", "fit.png", 4096, "figure")],
)
def test_failed_write_keeps_the_previous_file(tmp_path, option, name, fsize, what):
    """Under RLIMIT_FSIZE the new file cannot be written: one line, exit 2, old file intact."""
    target = tmp_path / name
    first = frictobs_subprocess("fit", str(EXAMPLE), *ARM, option, str(target))
    assert first.returncode == 0, first.stderr
    before = target.read_bytes()
    other = tmp_path / "other.csv"
    write_friction_csv(other, *synthetic_experiment(TABLE_I, seed=3))
    res = frictobs_subprocess("fit", str(other), *ARM, option, str(target), fsize=fsize)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr == f"frictobs fit: error: cannot write {what} {str(target)!r}: File too large\n"
    assert target.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([name, "other.csv"])  # no temporary file


def test_identified_fit_says_so(capsys):
    code, out, err = run(capsys, "fit", str(EXAMPLE))
    assert code == 0 and err == ""
    assert "  identified: every interval is narrower than its value" in out
