"""Issue 22, item 4: friction elements without an actuator (a two-mass drive with one motor).

What is checked, and against what:

* plant files with ``actuated = false``: the round trip and the bad files (clear errors);
* N through the actuated columns only: its unactuated rows exactly zero, eig(A + B N) the
  requested poles (numpy), an uncontrollable (A, B_act) refused with the reason;
* the closed-loop certificate for the unactuated frictions: (P, Theta_u) re-derived with plain
  numpy (eigenvalues of P and of -(P Acl + Acl'P + 2 a P), the equality B_u'P = Theta_u E_u),
  and its a against a separately written cvxpy bisection (no frictobs code) on a seeded plant;
* the one-motor drive is provably not certifiable: Acl not Hurwitz, and the equilibria
  x = (A + B N)^-1 B_u f with the load stuck (E_u x = 0), both derived here with numpy;
* the simulation and the controller: u of the load exactly 0 at every step, the kernel's torques
  = the controller's, the C header's = the controller's, bit for bit; the run with compensation
  ends closer than without (simulated);
* the export keeps the mask and refuses a tampered one.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest

from frictobs.checks.multi import theorem2_multi
from frictobs.cli import main
from frictobs.controller.multi import multi_discrete_controller
from frictobs.errors import FrictobsError, InputError, PlantFileError, StructureError
from frictobs.io.c_header_multi import multi_c_header
from frictobs.io.export_multi import load_multi_controller, write_multi_controller
from frictobs.model.multi import MultiPlant, load_multi_plant, two_mass_drive
from frictobs.simulation.multi import simulate_multi
from frictobs.synthesis.closed_loop_multi import closed_loop_certificate
from frictobs.synthesis.multi import synthesize_multi
from frictobs.synthesis.multi_feedback import place_multi
from tests.c_runner import MULTI_MAIN, compile_and_run

ROOT = Path(__file__).resolve().parents[1]
ONE_MOTOR = ROOT / "examples" / "two_mass_one_motor.toml"
POLES = [-10.0, -12.0, -14.0, -16.0]
X0 = [-1.57, 0.0, -1.2, 0.0]
XH0 = [-1.5, 0.0, -1.25, 0.0]
RATE = 5000.0

MAIN = MULTI_MAIN


@pytest.fixture(scope="module")
def drive():
    plant = two_mass_drive(actuated="motor")
    design = synthesize_multi(plant, decay_fraction=0.5)
    return plant, design, place_multi(plant, POLES)


# -- the plant ----------------------------------------------------------------------------------------
def test_issue22_item4_actuated_plant_file_round_trip():
    plant = load_multi_plant(ONE_MOTOR)
    assert plant.actuated == (True, False)
    assert plant.actuated_indices == (0,) and plant.unactuated_indices == (1,)
    ref = two_mass_drive(actuated="motor")
    for key in ("A", "B", "C", "E", "lambdas"):
        assert np.allclose(
            getattr(plant, key), getattr(ref, key), rtol=1e-14, atol=0
        )  # the file rounds 0.02/0.05
    data = plant.to_dict()
    assert data["actuated"] == [True, False]
    back = MultiPlant.from_dict(json.loads(json.dumps(data)))
    assert back.actuated == (True, False) and back.to_dict() == data
    # a fully actuated plant writes no key (the two-actuator files are unchanged)
    assert "actuated" not in two_mass_drive().to_dict()
    assert two_mass_drive().actuated == (True, True)


def _file(tmp_path: Path, edit) -> Path:
    text = ONE_MOTOR.read_text()
    path = tmp_path / "bad.toml"
    path.write_text(edit(text))
    return path


@pytest.mark.parametrize(
    ("edit", "error", "words"),
    [
        (lambda t: t.replace("actuated = false", 'actuated = "no"'), PlantFileError, "true or false"),
        (
            lambda t: t.replace("vs = 0.05         # rad/s", "vs = 0.05\nactuated = false"),
            StructureError,
            "no element as actuated",
        ),
        (
            lambda t: t.replace('name = "two-mass drive (one motor)"', "actuated = [true, false]"),
            PlantFileError,
            "in one place",
        ),
    ],
)
def test_issue22_item4_actuated_bad_files_are_refused(tmp_path, edit, error, words):
    with pytest.raises(error, match=words):
        load_multi_plant(_file(tmp_path, edit))


def test_issue22_item4_actuated_bad_arguments():
    d = two_mass_drive().to_dict()
    with pytest.raises(InputError, match="one boolean per element"):
        MultiPlant(A=d["A"], B=d["B"], C=d["C"], E=d["E"], lambdas=d["lambdas"], actuated=(True,))
    with pytest.raises(InputError, match="actuated"):
        two_mass_drive(actuated="load")
    with pytest.raises(PlantFileError, match="2 booleans"):
        MultiPlant.from_dict({**d, "actuated": [1, 0]})


# -- N ------------------------------------------------------------------------------------------------
def test_issue22_item4_actuated_N_rows_of_unactuated_elements_are_zero(drive):
    plant, _design, fb = drive
    assert np.all(fb.N[1] == 0.0) and np.any(fb.N[0] != 0.0)
    got = np.sort_complex(np.linalg.eigvals(plant.A + plant.B @ fb.N))
    assert np.allclose(got, np.sort_complex(np.array(POLES, dtype=complex)), rtol=1e-6)
    assert theorem2_multi(plant, fb.N).passed
    # a nonzero row of an unactuated element fails Theorem 2's check and is refused by the simulator
    bad = np.array(fb.N)
    bad[1, 0] = 1e-3
    report = theorem2_multi(plant, bad)
    assert not report.passed and any("unactuated" in f for f in report.failures)


def test_issue22_item4_actuated_uncontrollable_pair_is_refused():
    # two uncoupled masses: (A, B) is controllable, (A, b_1) is not
    A = [[0, 1, 0, 0], [0, -0.5, 0, 0], [0, 0, 0, 1], [0, 0, 0, -0.4]]
    B = [[0, 0], [100, 0], [0, 0], [0, 20]]
    plant = MultiPlant(A=A, B=B, C=[[1, 0, 0, 0], [0, 0, 1, 0]], E=[[0, 1, 0, 0], [0, 0, 0, 1]],
                       lambdas=[-0.6, -2.0], actuated=(True, False))  # fmt: skip
    with pytest.raises(StructureError, match=r"\(A, B_act\).*not controllable"):
        place_multi(plant, POLES)


# -- the closed-loop certificate ---------------------------------------------------------------------
def _seeded_plant() -> MultiPlant:
    """A seeded random plant (n = 3, p = 2, element 2 unactuated, lambdas > 0) whose closed loop
    with the poles below has a certificate (the seed was chosen so)."""
    rng = np.random.default_rng(8)
    A, B, E = rng.standard_normal((3, 3)), rng.standard_normal((3, 2)), rng.standard_normal((2, 3))
    for i in range(2):
        if E[i] @ B[:, i] < 0:
            E[i] = -E[i]
    return MultiPlant(
        A=A, B=B, C=rng.standard_normal((1, 3)), E=E, lambdas=[0.5, 0.3], actuated=(True, False)
    )


SEEDED_POLES = [-2.0, -2.5, -3.0]


def _reference_a(Acl, Bu, Eu, hi, *, steps=16):
    """Largest a in (0, hi) at which P > 0, theta >= 0, B_u'P = diag(theta) E_u,
    P Acl + Acl'P + 2 a P < 0 is feasible (cvxpy, own bisection; P >= 1e-7 I, tr P = 1)."""
    n, pu = Bu.shape

    def feasible(a):
        P = cp.Variable((n, n), symmetric=True)
        th = cp.Variable(pu)
        cons = [P >> 1e-7 * np.eye(n), th >= 0, cp.trace(P) == 1, cp.diag(th) @ Eu == Bu.T @ P,
                P @ Acl + Acl.T @ P + 2 * a * P << -1e-7 * np.eye(n)]  # fmt: skip
        prob = cp.Problem(cp.Minimize(0), cons)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            try:
                prob.solve(solver="CLARABEL")
            except cp.error.SolverError:
                return False
        return prob.status == cp.OPTIMAL

    lo, up = 0.0, hi
    for _ in range(steps):
        mid = 0.5 * (lo + up)
        if feasible(mid):
            lo = mid
        else:
            up = mid
    return lo


def test_issue22_item4_actuated_closed_loop_certificate_rederived_and_against_a_reference():
    plant = _seeded_plant()
    fb = place_multi(plant, SEEDED_POLES, certify=True)
    cert = fb.closed_loop
    assert cert.certified and cert.a > 0 and not cert.proven_not_certifiable
    # re-derived here: Acl, the equality and the two eigenvalue conditions
    Bu, Eu = plant.B[:, [1]], plant.E[[1]]
    Acl = plant.A + plant.B @ fb.N - Bu * 0.3 @ Eu
    P, theta, a = cert.P, cert.theta, cert.a
    assert theta.shape == (1,) and theta[0] > 0
    assert np.linalg.norm(Bu.T @ P - theta[0] * Eu) <= 1e-9 * np.linalg.norm(Bu) * np.linalg.norm(P)
    assert np.min(np.linalg.eigvalsh(P)) > 0
    Q = P @ Acl + Acl.T @ P + 2 * a * P
    assert np.max(np.linalg.eigvalsh(0.5 * (Q + Q.T))) < 0
    # the upper end: -max Re eig Acl (the LMI makes Acl + a I Hurwitz) bounds a
    hi = -float(np.max(np.linalg.eigvals(Acl).real))
    assert a < hi
    ref = _reference_a(Acl, Bu, Eu, hi)
    assert ref > 0
    assert 0.98 * ref <= a <= 1.01 * ref, (a, ref)


def test_issue22_item4_actuated_one_motor_drive_is_provably_not_certifiable(drive):
    plant, _design, fb = drive
    cert = closed_loop_certificate(plant, fb.N)
    assert not cert.certified and cert.proven_not_certifiable and cert.P is None
    assert "proven" in cert.reason and cert.upper_bound <= 0
    # re-derived: the load's Stribeck slope (lambda_2 = -2 N m s/rad, -lambda_2 / Jl = 40 1/s of
    # negative damping) makes Acl unstable with these poles
    Bu, Eu = plant.B[:, [1]], plant.E[[1]]
    Acl = plant.A + plant.B @ fb.N - Bu * plant.lambdas[1] @ Eu
    assert np.max(np.linalg.eigvals(Acl).real) > 0
    # and for every N: x = (A + B N)^-1 B_u f has E_u x = 0, so it is an equilibrium with the load
    # stuck (|f| <= Fs); the LMI's equality gives x'(P Acl + Acl'P) x = 0 there, so no a > 0
    x = np.linalg.solve(plant.A + plant.B @ fb.N, Bu[:, 0])
    assert abs(float((Eu @ x)[0])) <= 1e-12 * np.linalg.norm(x) and abs(x[2]) > 0
    assert any(abs(z) < 1e-6 for z in cert.zeros)
    # the rest set's extent per output, re-derived: f = +-Fs_2 = 0.6 N m at the load
    x_rest = x * 0.6
    assert np.allclose(plant.A @ x_rest + plant.B @ (fb.N @ x_rest) - Bu[:, 0] * 0.6, 0.0, atol=1e-12)
    assert np.allclose(cert.rest, np.abs(plant.C @ x_rest), rtol=1e-12)
    assert cert.rest[1] > 0.2  # the load can rest 0.26 rad away (proven lower bound of the worst case)


def test_issue22_item4_actuated_zero_at_the_origin_alone_is_proven():
    # N placed here (scipy) for Acl itself, so that Acl is Hurwitz: the equilibria of the stuck
    # load remain, and the zero at s = 0 refuses every a > 0 without a solve
    from scipy.signal import place_poles

    plant = two_mass_drive(actuated="motor")
    Bu, Eu = plant.B[:, [1]], plant.E[[1]]
    Abar_u = plant.A - Bu * plant.lambdas[1] @ Eu
    N = np.zeros((2, 4))
    N[0] = -place_poles(Abar_u, plant.B[:, [0]], POLES).gain_matrix[0]
    Acl = plant.A + plant.B @ N - Bu * plant.lambdas[1] @ Eu
    assert np.max(np.linalg.eigvals(Acl).real) < 0
    cert = closed_loop_certificate(plant, N)
    assert cert.proven_not_certifiable and "zero" in cert.reason and cert.solves == 0


def test_issue22_item4_actuated_certificate_bad_arguments(drive):
    plant, _design, fb = drive
    with pytest.raises(InputError, match="every element"):
        closed_loop_certificate(two_mass_drive(), place_multi(two_mass_drive(), POLES).N)
    bad = np.array(fb.N)
    bad[1, 1] = 1.0
    with pytest.raises(InputError, match="must be zero"):
        closed_loop_certificate(plant, bad)


# -- the simulation, the controller and C ------------------------------------------------------------
def test_issue22_item4_actuated_simulation_load_torque_zero_and_compensation_helps(drive):
    _plant, design, fb = drive
    runs = [
        simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=4.0, dt=1e-4, compensation=c) for c in (True, False)
    ]
    for r in runs:
        assert np.all(r.u[:, 1] == 0.0)  # exactly, every recorded step
        assert r.elements[1].actuated is False and r.elements[1].to_dict()["peak_torque"] is None
        assert r.elements[0].peak_torque > 0 and r.elements[0].to_dict()["peak_torque"] > 0
    # simulated: with the motor's friction compensated the drive ends closer (the load's is not)
    assert runs[0].final_position_error < runs[1].final_position_error
    bad = np.array(fb.N)
    bad[1, 0] = 1.0
    with pytest.raises(InputError, match="unactuated"):
        simulate_multi(design, bad, x0=X0, xh0=XH0, t_end=0.01)


@pytest.fixture(scope="module")
def sampled(drive):
    _plant, design, fb = drive
    r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=0.6, dt=1.0 / RATE, rate=RATE, quantize=2**14,
                       backend="python")  # fmt: skip
    return r, multi_discrete_controller(design, fb, RATE, xh0=XH0)


def test_issue22_item4_actuated_kernel_is_the_controller_bit_for_bit(drive, sampled):
    _plant, design, fb = drive
    r, ctl = sampled
    assert ctl.actuated == (True, False)
    assert np.all(r.sample_u[:, 1] == 0.0) and np.any(r.sample_u[:, 0] != 0.0)
    assert np.array_equal(ctl.run(r.sample_y), r.sample_u)
    fast = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=0.6, dt=1.0 / RATE, rate=RATE, quantize=2**14,
                          backend="numba")  # fmt: skip
    assert np.array_equal(fast.sample_u, r.sample_u)
    # the load's friction is estimated by the observer all the same
    assert np.any(np.array([s for s in ctl.run(r.sample_y)[:, 0]]) != 0.0)


def test_issue22_item4_actuated_c_header_is_the_controller_bit_for_bit(sampled, tmp_path):
    r, ctl = sampled
    header = multi_c_header(ctl)
    assert "FROBS_ACTUATED[2] = {1, 0}" in header
    feed = "\n".join(" ".join(f"{v:.17g}" for v in row) for row in r.sample_y) + "\n"
    got = compile_and_run(tmp_path, header, MAIN, feed, extra=("-ffp-contract=off",)).reshape(-1, 2)
    want = ctl.run(r.sample_y)
    assert np.array_equal(got, want) and np.all(got[:, 1] == 0.0)


def test_issue22_item4_actuated_export_keeps_and_checks_the_mask(drive, tmp_path):
    _plant, design, fb = drive
    ctl = multi_discrete_controller(design, fb, RATE, xh0=XH0)
    path = write_multi_controller(tmp_path / "ctl.json", design, ctl)
    back = load_multi_controller(path)
    assert back.actuated == (True, False)
    data = json.loads(path.read_text())
    assert any("no actuator" in s for s in data["certificate"]["does_not_cover"])
    data["actuated"] = [True, True]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(InputError, match="actuated mask"):
        load_multi_controller(bad)
    with pytest.raises(InputError, match="must be zero"):
        multi_discrete_controller(design, np.ones((2, 4)), RATE)


def test_issue22_item4_actuated_torque_limits_refused_clearly(drive):
    from frictobs.analysis.torque_multi import feedback_for_limit_multi

    _plant, design, _fb = drive
    with pytest.raises(FrictobsError, match="no input"):
        feedback_for_limit_multi(design, max_torque=[5.0, 5.0], x0=X0, xhat0=XH0, poles=POLES)


def test_issue22_item4_actuated_cli_simulate_says_no_actuator(capsys):
    start = ["--x0", *map(str, X0), "--xhat0", *map(str, XH0)]
    code = main(["simulate", "--plant", str(ONE_MOTOR), "--T", "0.5", *start])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "no actuator (u = 0)" in out
    assert "A + B N Hurwitz: yes" in out and "Theorem 2: PASSED" not in out


def test_issue22_item4_actuated_cli_synthesize_and_verify_report_the_closed_loop(drive, capsys):
    _plant, design, fb = drive
    poles = ["--poles", *map(str, POLES)]
    assert main(["synthesize", "--plant", str(ONE_MOTOR), "--max-pole-radius", "50", *poles, "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    loop = data["feedback"]["closed_loop"]
    assert loop["proven_not_certifiable"] and not loop["certified"] and data["feedback"]["N"][1] == [0.0] * 4
    num = lambda a: [repr(float(v)) for v in np.ravel(a)]  # noqa: E731
    gains = ["--k", *num(design.K), "--L", *num(design.L)]
    assert main(["verify", "--plant", str(ONE_MOTOR), *gains, "--N", *num(fb.N)]) == 0
    out = capsys.readouterr().out
    assert "A + B N Hurwitz: yes" in out and "not certifiable at any a > 0 (proven)" in out
    assert "Theorem 2" not in out
    bad = np.array(fb.N)
    bad[1, 1] = 1e-3
    assert main(["verify", "--plant", str(ONE_MOTOR), *gains, "--N", *num(bad)]) == 1
    assert "FAILED N's rows of the unactuated element(s) 2 zero" in capsys.readouterr().out


def test_issue22_item4_actuated_sampled_verdict_says_an_element_has_no_torque():
    """The sampled verdict of a drive with an unactuated load names no torque for it (not 0 N m)."""
    from frictobs.analysis.sampled_multi import MultiSampledCheck

    check = MultiSampledCheck(
        rate=5000.0, quantum=None, outcome="settles", runs=3, diverged=0, hunting=0, T=10.0, dt=1e-4,
        starts=(-1.57, 0.5, -0.05), final_error=(1e-3, 2e-3), reversals_per_second=(0.0, 0.0),
        peak_torque=(16.4, 0.0), hunting_elements=(), kappa_observer=1e-6, force_units=("N m", "N m"),
        actuated=(True, False),
    )  # fmt: skip
    assert "peak torque per element [16.4, none (no actuator)] N m" in check.describe()
    data = check.to_dict()
    assert data["peak_torque"] == [16.4, None] and data["actuated"] == [True, False]


def test_issue22_item4_actuated_figure_names_the_load_without_drawing_a_torque(drive):
    from frictobs.plotting.multi import plot_multi

    _plant, design, fb = drive
    r = simulate_multi(design, fb, x0=[-0.2, 0.0, -0.1, 0.0], xh0=[-0.2, 0.0, -0.1, 0.0], t_end=0.2, dt=1e-3)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the observer starts exact (e = 0): no log axis limit of 0
        fig = plot_multi([r], elements=("motor", "load"))
    ax_u = fig.axes[3]
    drawn = [ln.get_label() for ln in ax_u.get_lines() if len(ln.get_xdata())]
    named = [ln.get_label() for ln in ax_u.get_lines() if not len(ln.get_xdata())]
    assert drawn == ["motor, with compensation"] and named == ["load: no actuator"]
    assert np.all(r.u[:, 1] == 0.0)  # the load has no input
