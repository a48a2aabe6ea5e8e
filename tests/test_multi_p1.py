"""Issue 22 item 4: p = 1 unchanged, the scalar multiplier on the command line, units per element.

What is proven, re-derived and pinned here:

* a p = 1 MultiPlant takes the p = 1 design path: ``synthesize_multi`` returns exactly the numbers
  of ``frictobs.synthesize`` (beta, L, k, P, alpha, bit for bit) on the arm (the paper's lambda and
  its model's), the example plant files (the arm, the linear axis) and a flexible arm of the
  benchmarks, with Theta = [1] (the p = 1 certificate is normalised by B'P = H), and the
  certificate is re-checked here in plain numpy; ``verify_multi`` returns ``frictobs.verify``'s
  certificate bit for bit;
* a p = 1 plant file in the p-element layout (one ``[[friction]]`` table) through
  ``synthesize --plant`` gives the JSON numbers of the p = 1 file through the p = 1 path;
* a regression pin (labelled): ``frictobs synthesize --lambda -2.572 --json`` prints the numbers
  the package printed before issue 22's work (run on that commit; package values);
* ``--multiplier scalar``: the scalar multiplier is a restriction of the diagonal one, so its beta
  is at most the diagonal's (to the bisection's tolerance, rtol 1e-3), on the two-mass drive and
  the two-joint stage, printed and in the JSON; refused for a p = 1 plant;
* units per element: the plant file's ``units`` (plant-wide, per ``[[friction]]`` table), the JSON
  round trip, the text in each element's units, bad names refused with the key named.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import frictobs
from frictobs.bench._plants import flexible_arm
from frictobs.errors import InputError, PlantFileError
from frictobs.model.multi import MultiPlant, load_multi_plant
from frictobs.model.paper import NOMINAL_K, NOMINAL_L
from frictobs.model.plant import load_plant
from frictobs.synthesis.multi import synthesize_multi, verify_multi

from .cli_runner import run

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
TWO_MASS = EXAMPLES / "two_mass.toml"
TWO_JOINT = EXAMPLES / "two_joint_stage.toml"
PAPER_LAMBDA = -2.572


def _numpy_recheck(plant, L, K, P, theta, beta, *, radius=None, kmax=None) -> None:
    """Plain numpy (no package code): P > 0, theta > 0, B'P = Theta (E - K C), PM + M'P + 2 beta P < 0
    with M = A - L C - B Lambda H (in the coordinates D P D, D = diag(P)^-1/2), the limits."""
    A, B, C, E = (np.asarray(getattr(plant, k), dtype=float) for k in ("A", "B", "C", "E"))
    L, K, P, theta = (np.asarray(v, dtype=float) for v in (L, K, P, theta))
    H = E - K @ C
    M = A - L @ C - B @ np.diag(plant.lambdas) @ H
    assert np.all(theta > 0)
    scale = np.abs(B).max() * np.abs(P).max()
    assert np.abs(B.T @ P - np.diag(theta) @ H).max() <= 1e-9 * scale
    d = 1.0 / np.sqrt(np.diag(P))
    assert np.linalg.eigvalsh(P * d[:, None] * d[None, :])[0] > 0
    Q = (P @ M + M.T @ P + 2 * beta * P) * d[:, None] * d[None, :]
    assert np.linalg.eigvalsh(0.5 * (Q + Q.T))[-1] < 0
    if radius is not None:
        assert np.max(np.abs(np.linalg.eigvals(M))) < radius
    if kmax is not None:
        assert np.max(np.abs(K)) <= kmax


def _p1_cases():
    arm = frictobs.rotating_arm()
    flex = flexible_arm(1, 0)
    return [
        ("arm, paper lambda", arm, PAPER_LAMBDA),
        ("arm, its model's lambda", arm, None),
        ("examples/arm.toml", load_plant(EXAMPLES / "arm.toml"), None),
        ("examples/linear_axis.toml", load_plant(EXAMPLES / "linear_axis.toml"), None),
        ("flexible arm (1 mode)", flex.plant, flex.lam),
    ]


@pytest.mark.parametrize("label, plant, lam", _p1_cases(), ids=lambda v: v if isinstance(v, str) else "")
@pytest.mark.parametrize("fraction", [1.0, 0.9])
def test_issue22_item4_p1_synthesize_multi_is_synthesize_bit_for_bit(label, plant, lam, fraction):
    one = frictobs.synthesize(plant, lam=lam, decay_fraction=fraction)
    multi = synthesize_multi(MultiPlant.from_plant(plant, lam), decay_fraction=fraction)
    assert multi.beta == one.beta and multi.alpha == one.alpha
    assert np.array_equal(multi.L, one.gains.L) and np.array_equal(multi.K, one.gains.k[None, :])
    assert np.array_equal(multi.P, one.certificate.P) and multi.theta.tolist() == [1.0]
    assert multi.plant.units == (plant.units,)
    expected_bound = None if one.upper_bound is None else one.upper_bound.value
    assert multi.upper_bound == expected_bound
    assert multi.recheck().passed  # check_multi on the p = 1 certificate
    _numpy_recheck(multi.plant, multi.L, multi.K, multi.P, multi.theta, multi.beta, radius=100.0, kmax=1000.0)


def test_issue22_item4_p1_verify_multi_is_verify_bit_for_bit():
    """Table II's gains on the arm: the certificate of frictobs.verify (at 0.9 of the exact rate),
    its exact supremum as the proven bound; the p-element LMI stays reachable (formulation)."""
    arm = frictobs.rotating_arm()
    L, k = np.array(NOMINAL_L, dtype=float), np.ravel(NOMINAL_K).astype(float)
    one = frictobs.verify(arm, k=k, L=L, lam=PAPER_LAMBDA)
    multi = verify_multi(MultiPlant.from_plant(arm, PAPER_LAMBDA), L, k[None, :])
    assert multi.beta == one.certificate.beta and np.array_equal(multi.P, one.certificate.P)
    assert multi.upper_bound == one.beta_sup and multi.theta.tolist() == [1.0]
    assert multi.beta == pytest.approx(0.9 * one.beta_sup, rel=1e-12)
    _numpy_recheck(multi.plant, L, k[None, :], multi.P, multi.theta, multi.beta)
    lmi = verify_multi(MultiPlant.from_plant(arm, PAPER_LAMBDA), L, k[None, :], formulation="multi")
    assert one.certificate.beta < lmi.beta <= one.beta_sup  # the bisection's point, nearer the supremum
    with pytest.raises(InputError, match="formulation must be 'auto'"):
        synthesize_multi(MultiPlant.from_plant(arm), formulation="single")


def test_issue22_item4_p1_plant_file_in_the_multi_layout_gives_the_p1_numbers(tmp_path, capsys):
    text = (EXAMPLES / "arm.toml").read_text()
    assert text.count("[friction]\n") == 1
    multi_file = tmp_path / "arm_multi.toml"
    multi_file.write_text(text.replace("[friction]\n", "[[friction]]\n"))
    code, out, err = run(capsys, "synthesize", "--plant", str(multi_file), "--json")
    assert code == 0 and err == ""
    got = json.loads(out)
    assert len(got["plant"]["lambdas"]) == 1 and got["multiplier"] == "diagonal"  # the p-element command
    code, out, err = run(capsys, "synthesize", "--plant", str(EXAMPLES / "arm.toml"), "--json")
    assert code == 0
    ref = json.loads(out)
    assert got["beta"] == ref["beta"] and got["alpha"] == ref["alpha"] and got["P"] == ref["P"]
    assert got["L"] == ref["L"] and got["K"] == [ref["k"]] and got["theta"] == [1.0]
    assert got["feedback"]["N"] == ref["N"]  # the same default poles -20, -24


def test_issue22_item4_regression_pin_arm_synthesis_before_issue22(capsys):
    """Regression pin (package values, not independent): the numbers `frictobs synthesize --lambda
    -2.572 --json` printed on the last commit before issue 22's work; the p = 1 path is unchanged."""
    code, out, _err = run(capsys, "synthesize", "--lambda", "-2.572", "--json")
    assert code == 0
    got = json.loads(out)
    pinned = {
        "beta": 99.93196740850206,
        "k": [195.845533416334],
        "L": [[295.8034896435602], [18986.13971233758]],
        "N": [[-12.480000000000004, -1.0650000000000002]],
        "alpha": 17212.312008061526,
    }  # regression pin
    for key, value in pinned.items():
        np.testing.assert_allclose(got[key], value, rtol=1e-12, atol=0, err_msg=key)


@pytest.mark.parametrize("path", [TWO_MASS, TWO_JOINT], ids=["two-mass", "two-joint"])
def test_issue22_item4_scalar_multiplier_certifies_at_most_the_diagonal(path, capsys):
    got = {}
    for multiplier in ("diagonal", "scalar"):
        code, out, err = run(capsys, "synthesize", "--plant", str(path), "--multiplier", multiplier, "--json")
        assert code == 0 and err == ""
        got[multiplier] = json.loads(out)
        assert got[multiplier]["multiplier"] == multiplier and got[multiplier]["recheck_passed"]
        d = got[multiplier]
        _numpy_recheck(MultiPlant.from_dict(d["plant"]), d["L"], d["K"], d["P"], d["theta"], d["beta"],
                       radius=100.0, kmax=1000.0)  # fmt: skip
    theta = got["scalar"]["theta"]
    assert theta[0] == theta[1] > 0
    # a scalar Theta is a diagonal one: at most the diagonal's rate, up to the bisection's rtol 1e-3
    assert got["scalar"]["beta"] <= got["diagonal"]["beta"] * (1 + 1e-3)
    code, out, err = run(capsys, "synthesize", "--plant", str(path), "--multiplier", "scalar")
    assert code == 0 and "(scalar: Theta = theta I, one for all elements)" in out
    assert f"beta = {got['scalar']['beta']:.6g} 1/s" in out


def test_issue22_item4_verify_takes_the_multiplier_and_p1_refuses_it(capsys):
    design = synthesize_multi(load_multi_plant(TWO_MASS), decay_fraction=0.5)
    flat = lambda x: [repr(float(v)) for v in np.ravel(x)]  # noqa: E731
    argv = ["verify", "--plant", str(TWO_MASS), "--k", *flat(design.K), "--L", *flat(design.L)]
    code, out, err = run(capsys, *argv, "--multiplier", "scalar", "--json")
    assert code == 0
    got = json.loads(out)
    assert got["multiplier"] == "scalar" and got["theta"][0] == got["theta"][1] and got["recheck_passed"]
    for command in (["synthesize"], ["verify", "--k", "98", "--L", "100", "80"]):
        code, out, err = run(capsys, *command, "--multiplier", "scalar")
        assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
        assert "--multiplier: for plant files with several friction elements" in err


MIXED = """\
name = "drive on a linear guide"
units = "linear"
A = [[0.0, 1.0, 0.0, 0.0], [-2000.0, -2.5, 2000.0, 2.0], [0.0, 0.0, 0.0, 1.0], [400.0, 0.4, -400.0, -0.8]]
B = [[0.0, 0.0], [100.0, 0.0], [0.0, 0.0], [0.0, 20.0]]
C = [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 1.0, 0.0]]
E = [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]

[[friction]]
units = "rotary"
Fs = 0.12
Fc = 0.09
vs = 0.05

[[friction]]
Fs = 0.6
Fc = 0.4
vs = 0.1
"""


def test_issue22_item4_units_per_element(tmp_path, capsys):
    path = tmp_path / "mixed.toml"
    path.write_text(MIXED)
    plant = load_multi_plant(path)
    assert plant.units == ("rotary", "linear")
    assert [u.viscous for u in plant.element_units] == ["N m s/rad", "N s/m"]
    again = MultiPlant.from_dict(json.loads(json.dumps(plant.to_dict())))
    assert again.units == plant.units and plant.to_dict()["units"] == ["rotary", "linear"]
    assert "units" not in load_multi_plant(TWO_MASS).to_dict()  # rotary: not written, as for p = 1
    code, out, err = run(capsys, "synthesize", "--plant", str(path), "--max-pole-radius", "50")
    assert code == 0
    assert "lambdas      [-0.6 N m s/rad, -2 N s/m]" in out
    linear = tmp_path / "linear.toml"
    linear.write_text(MIXED.replace('units = "rotary"\n', ""))
    code, out, err = run(capsys, "synthesize", "--plant", str(linear), "--max-pole-radius", "50")
    assert code == 0 and "lambdas      [-0.6, -2] N s/m" in out and "|s| < 50 1/s" in out
    bad = tmp_path / "bad.toml"
    bad.write_text(MIXED.replace('units = "rotary"', 'units = "furlong"'))
    with pytest.raises(PlantFileError, match=r"friction\[0\] \(element 1\): units must be one of"):
        load_multi_plant(bad)
    code, out, err = run(capsys, "synthesize", "--plant", str(bad))
    assert code == 2 and "furlong" in err and len(err.strip().splitlines()) == 1
    with pytest.raises(InputError, match="one of them per element"):
        MultiPlant(A=plant.A, B=plant.B, C=plant.C, E=plant.E, lambdas=plant.lambdas, units=("linear",))
    # a p = 1 linear plant keeps its units through from_plant and the p = 1 design path
    axis = load_plant(EXAMPLES / "linear_axis.toml")
    assert MultiPlant.from_plant(axis).units == ("linear",)


def test_issue22_item4_p1_falls_back_to_the_multi_lmi_when_check_multi_cannot_confirm(monkeypatch):
    """check_multi has no exact-arithmetic fallback (the p = 1 re-check has): should it refuse the
    p = 1 certificate (here made to, for Theta = [1] exactly), the p-element LMI is searched and its
    own re-checked design returned, at the p = 1 rate to the search tolerance."""
    import frictobs.synthesis.multi as multi_module
    from frictobs.checks.certificate import CertificateReport, Check

    real = multi_module.check_multi

    def refusing(plant, L, K, P, theta, beta, **kw):
        if np.asarray(theta, dtype=float).tolist() == [1.0]:
            return CertificateReport((Check("refused for the test", False, 0.0, "true"),))
        return real(plant, L, K, P, theta, beta, **kw)

    monkeypatch.setattr(multi_module, "check_multi", refusing)
    arm = frictobs.rotating_arm()
    one = frictobs.synthesize(arm, lam=PAPER_LAMBDA)
    d = synthesize_multi(MultiPlant.from_plant(arm, PAPER_LAMBDA))
    assert d.theta.tolist() != [1.0] and abs(d.beta / one.beta - 1) <= 1.5e-3
    monkeypatch.undo()
    assert d.recheck().passed
    _numpy_recheck(d.plant, d.L, d.K, d.P, d.theta, d.beta, radius=100.0, kmax=1000.0)
