"""``frictobs sweep --design D.json`` for a p-element design: the design's L, K and N on every run of
a grid or of Monte Carlo draws about its plant, each run's certificate and simulation.

The references share no code with frictobs:

* each run's lambda_i: the closed form -(Fs - Fc) / vs of the exponential Stribeck curve (its
  steepest descent, at v = 0; Fv = 0 in examples/two_mass.toml);
* a certificate (P, Theta, beta) at a run's lambdas: decided here by numpy eigenvalues of P and
  of -(P M + M'P + 2 beta P) with M = A - L C - B Lambda H formed here, and B'P = Theta H
  (:func:`_own_check`, as tests/test_multi.py's);
* beta of a re-certified run is at most -max Re eig M (the LMI makes M + beta I Hurwitz),
  computed here;
* a drawn run's simulation: its drawn values written into a copy of the plant file, read back
  and simulated alone with ``simulate_multi``; the drawn values from numpy's Generator of
  SeedSequence([seed, j]) called here.
"""

from __future__ import annotations

import json
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from frictobs.cli._multi_simulate import multi_design_from_dict
from frictobs.model.multi import load_multi_plant
from frictobs.simulation.multi import simulate_multi
from frictobs.sweep.multi_design import run_certificate, sweep_multi_design
from frictobs.sweep.multi_draws import parse_element_spread
from frictobs.sweep.multi_params import parse_element_axis, vary_elements

from .cli_runner import run

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
TWO_MASS = EXAMPLES / "two_mass.toml"
START = ["--x0", "-1.57", "0", "-1.2", "0", "--xhat0", "-1.5", "0", "-1.25", "0"]
SHORT = dict(x0=[-1.57, 0.0, -1.2, 0.0], xh0=[-1.5, 0.0, -1.25, 0.0], T=0.05)
# the plant file's frictions: (Fs, Fc, vs) of the motor bearing and of the load guide
FRICTION = ((0.12, 0.09, 0.05), (0.6, 0.4, 0.1))


def _lambda(Fs: float, Fc: float, vs: float) -> float:
    return -(Fs - Fc) / vs


def _own_check(plant, lambdas, L, K, P, theta, beta):
    """Plain-numpy decision of a certificate at ``lambdas``: B'P = Theta H, theta > 0, P > 0 and
    -(PM + M'P + 2 beta P) > 0 (in the coordinates of P's diagonal). Returns M."""
    A, B, C, E = plant.A, plant.B, plant.C, plant.E
    H = E - K @ C
    M = A - L @ C - B @ np.diag(lambdas) @ H
    P = 0.5 * (P + P.T)
    scale = np.linalg.norm(np.abs(B).T @ np.abs(P)) + np.linalg.norm(
        np.diag(theta) @ (np.abs(E) + np.abs(K) @ np.abs(C))
    )
    assert np.linalg.norm(B.T @ P - np.diag(theta) @ H) <= 1e-9 * scale
    assert np.min(theta) > 0
    d = 1.0 / np.sqrt(np.diag(P))
    assert np.linalg.eigvalsh(P * d[:, None] * d[None, :])[0] > 1e-12
    Q = -(P @ M + M.T @ P + 2 * beta * P) * d[:, None] * d[None, :]
    assert np.linalg.eigvalsh(0.5 * (Q + Q.T))[0] > 0
    return M


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("design") / "d.json"
    code = run_quiet("synthesize", "--plant", str(TWO_MASS), "--max-pole-radius", "50", "--max-k", "100",
                     "--out", str(path))  # fmt: skip
    assert code == 0
    return path


def run_quiet(*argv: str) -> int:
    from frictobs.cli import main

    return main(list(argv))


@pytest.fixture(scope="module")
def given(design_file):
    data = json.loads(design_file.read_text(encoding="utf-8"))
    return multi_design_from_dict(data), np.array(data["feedback"]["N"])


def test_a_run_at_or_above_the_designs_lambdas_is_covered_with_its_beta_exactly(given):
    """Fs[2] = 0.5 (lambda_2 = -1 > -2) and the nominal 0.6 (lambda_2 = -2): both covered; the
    design's own (P, Theta) passes the eigenvalue check here at the run's lambdas too."""
    design, N = given
    result = sweep_multi_design(design, [parse_element_axis("Fs[2]=0.5:0.6:2")], N=N, **SHORT)
    cols = result.columns
    assert list(cols["status"]) == ["covered", "covered"]
    assert cols["beta"].tolist() == [design.beta, design.beta]
    np.testing.assert_array_equal(cols["theta[1]"], design.theta[0])
    for j, Fs in enumerate((0.5, 0.6)):
        lam = [_lambda(*FRICTION[0]), _lambda(Fs, *FRICTION[1][1:])]
        assert cols["lambda[2]"][j] == pytest.approx(lam[1], rel=1e-12)
        assert lam[1] >= design.plant.lambdas[1] - 1e-12
        _own_check(design.plant, lam, design.L, design.K, design.P, design.theta, design.beta)
    s = result.summary
    assert (s.covered, s.recertified, s.not_certified, s.design_beta) == (2, 0, 0, design.beta)
    # the envelope is proven for the nominal run only: the other runs the design's controller (its
    # friction models) against another plant, a mismatch no certificate covers
    assert s.envelope_proven == 1 and list(cols["envelope_proven"]) == [0.0, 1.0] and s.theorem2


def test_a_run_below_the_designs_lambda_gets_a_certificate_checked_here(given):
    """Fs[2] = 0.63 (lambda_2 = -2.3 < -2): not covered; verify_multi's (P, Theta) passes the
    eigenvalue check at lambda_2 = -2.3 and its beta is below -max Re eig M."""
    design, N = given
    result = sweep_multi_design(design, [parse_element_axis("Fs[2]=0.63:0.63:1")], N=N, **SHORT)
    cols = result.columns
    assert cols["status"][0] == "re-certified" and cols["reason"][0] == ""
    plant = vary_elements(design.plant, {"Fs[2]": 0.63})
    cert = run_certificate(design, plant)
    lam = [_lambda(*FRICTION[0]), _lambda(0.63, *FRICTION[1][1:])]
    assert lam[1] < design.plant.lambdas[1]
    M = _own_check(plant, lam, design.L, design.K, cert.design.P, cert.design.theta, cert.design.beta)
    assert cols["beta"][0] == cert.design.beta  # the table's beta is that certificate's
    assert 0 < cols["beta"][0] < -np.max(np.linalg.eigvals(M).real)
    print(f"design beta {design.beta:.6g}, re-certified at lambda_2 = -2.3: {cols['beta'][0]:.6g} 1/s")
    assert result.summary.beta_min == result.summary.beta_max == cols["beta"][0]


def test_a_run_whose_M_is_not_hurwitz_is_not_certified_and_said_proven(given):
    """Fs[2] = 1.5 (lambda_2 = -11): M, formed here, has an eigenvalue in the right half plane,
    so no certificate exists; the run is still simulated, its envelope not proven."""
    design, N = given
    lam = [_lambda(*FRICTION[0]), _lambda(1.5, *FRICTION[1][1:])]
    H = design.plant.E - design.K @ design.plant.C
    M = design.plant.A - design.L @ design.plant.C - design.plant.B @ np.diag(lam) @ H
    assert np.max(np.linalg.eigvals(M).real) > 0
    result = sweep_multi_design(design, [parse_element_axis("Fs[2]=1.5:1.5:1")], N=N, **SHORT)
    cols = result.columns
    assert cols["status"][0] == "not certified" and cols["reason"][0].startswith("proven: no certificate")
    assert np.isnan(cols["beta"][0]) and cols["envelope_proven"][0] == 0.0
    assert np.isfinite(cols["final_position_error"][0])
    assert result.summary.not_certified == result.summary.not_certified_proven == 1


def test_a_drawn_run_equals_its_plant_simulated_alone_bit_for_bit(given, tmp_path):
    design, N = given
    spreads = [parse_element_spread("Fs[2]=0.05"), parse_element_spread("Fs[1]=0.05")]
    result = sweep_multi_design(design, N=N, monte_carlo=2, spreads=spreads, seed=3, **SHORT)
    cols = result.columns
    text = TWO_MASS.read_text(encoding="utf-8")
    for j in range(2):
        u = np.random.default_rng(np.random.SeedSequence([3, j])).uniform(-1.0, 1.0, size=2)
        fs2, fs1 = float(0.6 * (1 + 0.05 * u[0])), float(0.12 * (1 + 0.05 * u[1]))
        assert (cols["Fs[2]"][j], cols["Fs[1]"][j]) == (fs2, fs1)
        edited = re.sub(r"^Fs = 0\.12 ", f"Fs = {fs1!r} ", text, flags=re.M)
        edited = re.sub(r"^Fs = 0\.6$", f"Fs = {fs2!r}", edited, flags=re.M)
        path = tmp_path / f"run{j}.toml"
        path.write_text(edited, encoding="utf-8")
        plant = load_multi_plant(path)
        assert plant.frictions[0].positive.Fs == fs1 and plant.frictions[1].positive.Fs == fs2
        cert = run_certificate(design, plant)
        alone = simulate_multi(design, N, x0=SHORT["x0"], xh0=SHORT["xh0"], t_end=SHORT["T"], dt=1e-4,
                               record_every=1, plant=plant)  # fmt: skip
        assert [cols[f"final_y[{i + 1}]"][j] for i in range(2)] == alone.final_output.tolist()
        assert cols["final_position_error"][j] == alone.final_position_error
        assert cols["envelope_ratio"][j] == alone.envelope_ratio
        for i, el in enumerate(alone.elements):
            got = [cols[f"{k}[{i + 1}]"][j] for k in ("stuck_time", "stick_events", "slip_events",
                                                      "final_velocity")]  # fmt: skip
            assert got == [el.stuck_time, el.stick_events, el.slip_events, el.final_velocity]
        assert cert.status in ("covered", "re-certified") and not alone.envelope_proven
        # the controller keeps the design's friction models: a controller given the run's own
        # (the design re-based on the run's plant) estimates another friction and moves otherwise
        matched = simulate_multi(replace(design, plant=plant), N, x0=SHORT["x0"], xh0=SHORT["xh0"],
                                 t_end=SHORT["T"], dt=1e-4, record_every=1)  # fmt: skip
        assert not np.array_equal(matched.fh, alone.fh)


def test_the_table_does_not_depend_on_the_chunk_or_the_scheduler(given):
    design, N = given
    spreads = [parse_element_spread("Fs[2]=0.05")]
    one = sweep_multi_design(design, N=N, monte_carlo=2, spreads=spreads, **SHORT)
    two = sweep_multi_design(design, N=N, monte_carlo=2, spreads=spreads, chunk=2, scheduler="threads",
                             workers=2, **SHORT)  # fmt: skip
    for name, col in one.columns.items():
        np.testing.assert_array_equal(col, two.columns[name], err_msg=name)


def test_cli_prints_the_certificates_and_writes_the_table(design_file, capsys, tmp_path):
    csv, png = tmp_path / "runs.csv", tmp_path / "runs.png"
    code, out, err = run(capsys, "sweep", "--design", str(design_file), "--vary", "Fs[2]=0.5:0.63:2",
                         *START, "--T", "0.05", "--out", str(csv), "--plot", str(png))  # fmt: skip
    assert code == 0, err
    lines = out.splitlines()
    assert lines[0].startswith(
        f"frictobs sweep: 2 runs, grid Fs[2] 0.5..0.63 (2), of the design {design_file}"
    )
    assert any(
        ln.startswith("  covered      1 of 2: every lambda_i at or above the design's") for ln in lines
    )
    assert any(ln.startswith("  re-certified 1 of 2:") and "(proven)" in ln for ln in lines)
    assert "  not certified 0 of 2" in lines
    head = csv.read_text(encoding="utf-8").splitlines()[0].split(",")
    assert head[:4] == ["run", "Fs[2]", "status", "reason"] and "envelope_proven" in head
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, out, err = run(capsys, "sweep", "--design", str(design_file), "--vary", "Fs[2]=1.5:1.5:1",
                         *START, "--T", "0.05", "--json", "--rate", "5000")  # fmt: skip
    assert code == 0, err
    data = json.loads(out)
    assert data["kind"] == "p-element design grid" and data["runs"]["status"] == ["not certified"]
    assert data["summary"]["not_certified_proven"] == 1 and data["runs"]["envelope_proven"] == [0.0]


#: The edits of a design file that its re-check or its reader refuses.
EDITS = {
    "tampered P": lambda d: d["P"][0].__setitem__(0, 1.0),
    "tampered theta": lambda d: d["theta"].__setitem__(0, 2 * d["theta"][0]),
    "no N": lambda d: d.pop("feedback"),
}


def _edited(design_file: Path, tmp_path: Path, case: str) -> Path:
    data = json.loads(design_file.read_text(encoding="utf-8"))
    EDITS[case](data)
    out = tmp_path / "edited.json"
    out.write_text(json.dumps(data), encoding="utf-8")
    return out


def _p1_design(tmp_path: Path) -> Path:
    from frictobs import rotating_arm

    from .sim_designs import arm_design, design_json

    path = tmp_path / "p1.json"
    path.write_text(design_json(arm_design(rotating_arm(), 150.0, (200.0, 5000.0))), encoding="utf-8")
    return path


@pytest.mark.parametrize(
    "case, code, words",
    [
        ("p1 design", 2, "a design for one friction element; 'two-mass drive' has p = 2"),
        ("other plant", 2, "--plant with a p-element --design: the sweep varies the design's own plant"),
        ("same plant", 2, "--plant with a p-element --design"),
        ("tampered P", 1, "fails its re-check"),
        ("tampered theta", 1, "fails its re-check"),
        ("no N", 2, "has no feedback N"),
        ("design option", 2, "--max-k: not for a sweep of a given design of 'two-mass drive' (p = 2)"),
        ("no start", 2, "give its start --x0 and --xhat0 (4 numbers each)"),
    ],
)
def test_refusals_are_one_line_with_a_nonzero_exit(design_file, tmp_path, capsys, case, code, words):
    grid = ["--vary", "Fs[2]=0.5:0.6:2"]
    design = ["--design", str(design_file)]
    if case in EDITS:
        argv = ["--design", str(_edited(design_file, tmp_path, case)), *grid, *START]
    else:
        argv = {
            "p1 design": ["--plant", str(TWO_MASS), "--design", str(_p1_design(tmp_path)), *grid, *START],
            "other plant": [*design, "--plant", str(EXAMPLES / "two_joint_stage.toml"), *grid, *START],
            "same plant": [*design, "--plant", str(TWO_MASS), *grid, *START],
            "design option": [*design, *grid, *START, "--max-k", "5"],
            "no start": [*design, *grid],
        }[case]
    got, out, err = run(capsys, "sweep", *argv)
    assert got == code and out == "" and len(err.strip().splitlines()) == 1, err
    assert words in err


def test_an_inertia_run_is_never_covered_and_its_certificate_is_checked_here(given):
    """J[2] = 0.06 (the load inertia 0.05 raised): A and B change, so the design's certificate
    says nothing of it even at the design's lambdas; the re-certified (P, Theta) passes the
    eigenvalue check here with A and B written from the drive's stated parameters."""
    design, N = given
    result = sweep_multi_design(design, [parse_element_axis("J[2]=0.06:0.06:1")], N=N, **SHORT)
    assert result.columns["status"][0] != "covered"
    Jl, ks, ds, bl = 0.06, 20.0, 0.02, 0.02
    A = design.plant.A.copy()
    A[3] = [ks / Jl, ds / Jl, -ks / Jl, -(ds + bl) / Jl]
    B = design.plant.B.copy()
    B[3, 1] = 1.0 / Jl
    plant = vary_elements(design.plant, {"J[2]": 0.06})
    np.testing.assert_allclose(plant.A, A, rtol=1e-14)
    np.testing.assert_allclose(plant.B, B, rtol=1e-14)
    cert = run_certificate(design, plant)
    assert cert.status == result.columns["status"][0] == "re-certified"
    _own_check(plant, design.plant.lambdas, design.L, design.K, cert.design.P, cert.design.theta,
               cert.design.beta)  # fmt: skip
    assert result.columns["beta"][0] == cert.design.beta
