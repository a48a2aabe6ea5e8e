"""Issue 22 items 1 and 5: plant files with p friction elements, ``synthesize --plant FILE`` for
p > 1, and the two examples (two-mass drive, two-joint arm).

What is proven, re-derived and pinned here:

* the example files against their stated parameters, re-derived here: the two-mass drive's
  matrices against ``two_mass_drive()`` and the two-joint arm's A and B against its inertia matrix
  inverted in closed form (2 x 2, no package code); each lambda_i against -(Fs - Fc)/vs (eq. 6);
* the file layer: to_dict / from_dict / JSON round trips give the same plant; bad files are
  refused with the key named; a p = 1 file gives ``MultiPlant.from_plant`` of its plant;
* the command line: the p > 1 design's beta equals ``synthesize_multi`` on the same plant, its
  JSON certificate passes ``check_multi`` and a plain-numpy re-check written here (eigenvalues
  of P and of -(PM + M'P + 2 beta P), B'P = Theta H, Theta diagonal positive), and eig(A + B N)
  are the stated default poles; p = 1-only options are refused with one line;
* ``verify`` for p > 1: the gains of a design certified at beta get a certificate of at least that
  rate (up to the bisection's tolerance) and below -max Re eig M (numpy), re-checked here.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from frictobs.checks.multi import check_multi
from frictobs.errors import InputError, PlantFileError, StructureError
from frictobs.model.multi import MultiPlant, load_multi_plant, two_mass_drive
from frictobs.model.plant import load_plant
from frictobs.synthesis.multi import synthesize_multi
from frictobs.synthesis.multi_feedback import place_multi

from .cli_runner import run

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
TWO_MASS = EXAMPLES / "two_mass.toml"
TWO_JOINT = EXAMPLES / "two_joint_stage.toml"

MATRICES = """\
A = [[0.0, 1.0, 0.0, 0.0], [-2000.0, -2.5, 2000.0, 2.0], [0.0, 0.0, 0.0, 1.0], [400.0, 0.4, -400.0, -0.8]]
B = [[0.0, 0.0], [100.0, 0.0], [0.0, 0.0], [0.0, 20.0]]
C = [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]]
E = [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
"""
ELEMENT = "\n[[friction]]\nFs = 0.12\nFc = 0.09\nvs = 0.05\n"


def _write(tmp_path: Path, text: str, name: str = "plant.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _numpy_recheck(plant: MultiPlant, L, K, P, theta, beta: float) -> None:
    """The certificate of the p-element observer re-checked with plain numpy (no package code):
    P > 0, theta > 0, B'P = Theta (E - K C), PM + M'P + 2 beta P < 0 with M = A - L C - B Lambda H."""
    A, B, C, E = (np.asarray(getattr(plant, k)) for k in ("A", "B", "C", "E"))
    L, K, P, theta = (np.asarray(v, dtype=float) for v in (L, K, P, theta))
    H = E - K @ C
    M = A - L @ C - B @ np.diag(plant.lambdas) @ H
    assert np.all(theta > 0)
    assert np.allclose(P, P.T, rtol=0, atol=1e-12 * np.abs(P).max())
    assert np.linalg.eigvalsh(P)[0] > 0
    scale = np.abs(B).max() * np.abs(P).max()
    assert np.abs(B.T @ P - np.diag(theta) @ H).max() <= 1e-9 * scale
    Q = P @ M + M.T @ P + 2 * beta * P
    assert np.linalg.eigvalsh(0.5 * (Q + Q.T))[-1] < 0


# -- the example files against their stated parameters ----------------------------------------
def test_issue22_item1_two_mass_file_is_the_two_mass_drive():
    got, ref = load_multi_plant(TWO_MASS), two_mass_drive()
    for key in ("A", "B", "C", "E"):
        np.testing.assert_allclose(getattr(got, key), getattr(ref, key), rtol=1e-15, atol=0)
    # eq. (6) for delta = 1: lambda = -(Fs - Fc) / vs of each element
    np.testing.assert_allclose(got.lambdas, [-(0.12 - 0.09) / 0.05, -(0.6 - 0.4) / 0.1], rtol=1e-12)
    assert got.frictions == ref.frictions and got.name == "two-mass drive"


def test_issue22_item1_two_joint_file_matches_its_stated_parameters():
    m1, l1, m2, l2 = 2.0, 0.3, 1.0, 0.25
    I1, I2 = m1 * l1**2 / 12, m2 * l2**2 / 12
    a = I1 + m1 * l1**2 / 4 + I2 + m2 * (l1**2 + l2**2 / 4)  # elbow at 90 degrees: cos q2 = 0
    b = d = I2 + m2 * l2**2 / 4
    det = a * d - b * b
    Minv = np.array([[d, -b], [-b, a]]) / det  # the 2 x 2 inverse in closed form
    np.testing.assert_allclose(Minv, [[20 / 3, -20 / 3], [-20 / 3, 164 / 3]], rtol=1e-13)
    D = np.diag([0.01, 0.005])
    plant = load_multi_plant(TWO_JOINT)
    np.testing.assert_allclose(plant.B[[1, 3]], Minv, rtol=1e-13)
    np.testing.assert_allclose(plant.A[[1, 3]][:, [1, 3]], -Minv @ D, rtol=1e-13)
    np.testing.assert_array_equal(plant.A[[0, 2]], [[0, 1, 0, 0], [0, 0, 0, 1]])
    np.testing.assert_array_equal(plant.A[:, [0, 2]], 0.0)  # no spring, no gravity
    np.testing.assert_allclose(plant.lambdas, [-(0.5 - 0.35) / 0.08, -(0.2 - 0.15) / 0.05], rtol=1e-12)


# -- the file layer ----------------------------------------------------------------------------
def test_issue22_item1_file_round_trip():
    plant = load_multi_plant(TWO_MASS)
    data = plant.to_dict()
    again = MultiPlant.from_dict(json.loads(json.dumps(data)))
    assert again.to_dict() == data
    without = MultiPlant.from_dict({**data, "frictions": None})  # lambdas only: designable, not simulable
    assert without.frictions is None
    np.testing.assert_array_equal(without.lambdas, plant.lambdas)


def test_issue22_item1_lambda_given_per_element(tmp_path, capsys):
    text = "name = 'given'\n" + MATRICES + ELEMENT + "lambda = -0.8\n" + ELEMENT.replace("0.12", "0.13")
    path = _write(tmp_path, text)
    plant = load_multi_plant(path)
    code, out, _ = run(capsys, "synthesize", "--plant", str(path), "--max-pole-radius", "20")
    assert code == 0 and "lambdas      [-0.8, -0.8] N m s/rad (element(s) [1] given in the plant file" in out
    # element 1 given (-0.8, below its model's -0.6: allowed), element 2 from its model: -(0.13 - 0.09)/0.05
    np.testing.assert_allclose(plant.lambdas, [-0.8, -0.8], rtol=1e-12)
    with pytest.raises(StructureError, match=r"element 1 .* sector constant -0\.6"):
        load_multi_plant(_write(tmp_path, MATRICES + ELEMENT + "lambda = -0.5\n" + ELEMENT))


def test_issue22_item1_p1_file_gives_from_plant():
    arm = EXAMPLES / "arm.toml"
    got, ref = load_multi_plant(arm), MultiPlant.from_plant(load_plant(arm))
    assert got.to_dict() == ref.to_dict() and got.p == 1
    # the arm's lambda: the positive branch's -(Fs - Fc)/vs + Fv (eq. 6, Table I, Fv+ - Fv- = 0.003)
    assert got.lambdas[0] == pytest.approx(-(0.57 - 0.39) / 0.07 + 0.003, rel=1e-12)


@pytest.mark.parametrize(
    ("text", "error", "match"),
    [
        (MATRICES + ELEMENT, PlantFileError, r"B has 2 columns .* 1 \[\[friction\]\] table"),
        (MATRICES + "\n[friction]\nFs = 0.1\nFc = 0.1\nvs = 0.1\n", PlantFileError,
         "'friction' is one table"),
        (MATRICES + "max_torque = 3.0\n" + ELEMENT * 2, PlantFileError, r"\['max_torque'\] exist for p = 1"),
        (MATRICES + ELEMENT + ELEMENT.replace("0.12", "true"), InputError,
         r"friction\[1\] \(element 2\).*Fs"),
        (MATRICES + ELEMENT + "lambda = '-1'\n" + ELEMENT, PlantFileError,
         r"friction\[0\].*lambda must be a (real )?number"),
        (MATRICES.replace("E = ", "F = ") + ELEMENT * 2, PlantFileError, "lacks E"),
        (MATRICES + "lambdas = [-1.0]\n", PlantFileError, "lambdas must be a list of 2 numbers"),
        (MATRICES + "lambdas = [-1.0, -1.0]\n" + ELEMENT + "lambda = -1.0\n" + ELEMENT, PlantFileError,
         "given both"),
        (MATRICES, PlantFileError, "no friction elements"),
        (MATRICES.replace("[0.0, 20.0]]", "[0.0, -20.0]]") + ELEMENT * 2, StructureError,
         r"element\(s\) \[2\]"),
    ],
)  # fmt: skip
def test_issue22_item1_bad_files_refused_with_field_named(tmp_path, capsys, text, error, match):
    path = _write(tmp_path, text)
    with pytest.raises(error, match=match):
        load_multi_plant(path)
    code, out, err = run(capsys, "synthesize", "--plant", str(path))
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and str(path) in err


# -- the command line --------------------------------------------------------------------------
def test_issue22_item1_cli_synthesize_p2_matches_synthesize_multi(tmp_path, capsys):
    out_file = tmp_path / "design.json"
    code, out, err = run(capsys, "synthesize", "--plant", str(TWO_MASS), "--json", "--out", str(out_file))
    assert code == 0 and err == ""
    got = json.loads(out)
    assert json.loads(out_file.read_text()) == got
    ref = synthesize_multi(load_multi_plant(TWO_MASS))
    assert got["status"] == "ok" and got["beta"] == pytest.approx(ref.beta, rel=1e-12)
    assert got["multiplier"] == "diagonal" and got["recheck_passed"] is True
    plant = MultiPlant.from_dict(got["plant"])
    args = (got["L"], got["K"], got["P"], got["theta"], got["beta"])
    assert check_multi(plant, *args, max_pole_radius=100.0, max_k=1000.0).passed
    _numpy_recheck(plant, *args)
    N = np.asarray(got["feedback"]["N"])
    poles = np.sort(np.linalg.eigvals(plant.A + plant.B @ N).real)
    np.testing.assert_allclose(poles, [-32.0, -28.0, -24.0, -20.0], rtol=1e-9)  # -R/5 (1, 1.2, 1.4, 1.6)
    assert got["feedback"]["theorem2_passed"] is True


def test_issue22_item5_two_joint_example_synthesised(tmp_path, capsys):
    out_file = tmp_path / "design.json"
    code, out, err = run(capsys, "synthesize", "--plant", str(TWO_JOINT), "--max-pole-radius", "50",
                         "--out", str(out_file))  # fmt: skip
    assert code == 0 and err == ""
    assert (
        "p = 2 friction elements" in out and "verification (numpy, independent of the solver): PASSED" in out
    )
    assert "default poles -R/5" in out and "Theorem 2: PASSED" in out
    got = json.loads(out_file.read_text())
    assert 0 < got["beta"] < 50.0  # the pole disk's closed-form bound
    assert f"beta = {got['beta']:.6g} 1/s" in out
    plant = MultiPlant.from_dict(got["plant"])
    _numpy_recheck(plant, got["L"], got["K"], got["P"], got["theta"], got["beta"])
    assert (
        np.max(
            np.abs(
                np.linalg.eigvals(
                    np.asarray(plant.A)
                    - np.asarray(got["L"]) @ plant.C
                    - plant.B @ plant.Lambda @ (plant.E - np.asarray(got["K"]) @ plant.C)
                )
            )
        )
        < 50
    )
    poles = np.sort(np.linalg.eigvals(plant.A + plant.B @ np.asarray(got["feedback"]["N"])).real)
    np.testing.assert_allclose(poles, [-16.0, -14.0, -12.0, -10.0], rtol=1e-9)  # -50/5 (1, ..., 1.6)


@pytest.mark.parametrize(
    "argv",
    [
        ("--gear-ratio", "2"),  # --rate and --quantize: the sampled verdict, tests/test_multi_sampled.py
        ("--lambda", "-1"),
        ("--no-knee",),
        ("--estimate-load",),
        ("--plot", "x.png"),
        ("--scheme", "zoh"),
    ],
)
def test_issue22_item1_p1_only_options_refused(capsys, argv):
    code, out, err = run(capsys, "synthesize", "--plant", str(TWO_MASS), *argv)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1
    assert argv[0] in err and "one friction element only" in err and "p = 2" in err


def test_issue22_item1_cli_verify_p2_recovers_a_design(capsys):
    design = synthesize_multi(load_multi_plant(TWO_MASS), decay_fraction=0.5)
    N = place_multi(design.plant, [-10.0, -12.0, -14.0, -16.0]).N
    flat = lambda x: [repr(float(v)) for v in np.ravel(x)]  # noqa: E731
    argv = ["verify", "--plant", str(TWO_MASS), "--k", *flat(design.K), "--L", *flat(design.L)]
    code, out, err = run(capsys, *argv, "--N", *flat(N), "--json")
    assert code == 0 and err == ""
    got = json.loads(out)
    assert got["status"] == "ok" and got["recheck_passed"] and got["theorem2_passed"]
    plant = MultiPlant.from_dict(got["plant"])
    _numpy_recheck(plant, got["L"], got["K"], got["P"], got["theta"], got["beta"])
    M = (
        plant.A
        - np.asarray(got["L"]) @ plant.C
        - plant.B @ plant.Lambda @ (plant.E - np.asarray(got["K"]) @ plant.C)
    )
    abscissa = np.max(np.linalg.eigvals(M).real)
    # the LMI makes M + beta I Hurwitz; the given gains were certified at design.beta (up to the
    # bisection's rtol 1e-3, and verify has no pole-disk constraint)
    assert design.beta * (1 - 2e-3) <= got["beta"] < -abscissa
    assert got["upper_bound"] == pytest.approx(-abscissa, rel=1e-12)
    short = ["verify", "--plant", str(TWO_MASS), "--k", *flat(design.K)[:3], "--L", *flat(design.L)]
    code, out, err = run(capsys, *short)  # K one number short
    assert code == 2 and out == "" and "--k takes 2*2 = 4 numbers" in err
    code, out, err = run(capsys, *argv, "--gear-ratio", "2")  # --rate: tests/test_multi_downstream.py
    assert code == 2 and "--gear-ratio: for plants with one friction element only" in err


@pytest.mark.parametrize("command", ["friction"])  # simulate takes it: tests/test_multi_sampled.py
def test_issue22_item1_p1_commands_refuse_a_p2_file(capsys, command):
    code, out, err = run(capsys, command, "--plant", str(TWO_MASS))
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert "several friction elements" in err and "load_multi_plant" in err
    with pytest.raises(PlantFileError, match="several friction elements"):
        load_plant(TWO_MASS)


@pytest.mark.parametrize(
    "old, new, words",
    [
        ("Fc = 0.4", "Fc = 0.9", "Fs must be at least Fc"),
        ("vs = 0.1", "vs = 0.1\nfoo = 3", "unknown key(s) ['foo']"),
        ("Fc = 0.4", "Fc = inf", "must be finite"),
        ("Fs = 0.6", 'Fs = "a"', "must be a number"),
    ],
)
def test_a_bad_friction_table_names_its_file_and_element_once(tmp_path, capsys, old, new, words):
    text = TWO_MASS.read_text()
    assert text.count(old) == 1
    bad = tmp_path / "bad_drive.toml"
    bad.write_text(text.replace(old, new))
    code, out, err = run(capsys, "synthesize", "--plant", str(bad))
    assert code != 0 and out == "" and err.count("\n") == 1 and words in err
    assert err.count("bad_drive.toml") == 1 and "(element 2)" in err
