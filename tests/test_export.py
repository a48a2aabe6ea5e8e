"""The exported controller: the simulator's sampled controller, step for step, in Python, JSON and C.

The reference run is the simulator's 5 kHz loop with the 2e4-count encoder over 10 s (50,001
samples, Fig. 4's initial state): its recorded measurements are fed to the exported controller,
whose torques must be the torques the simulator applied. The discretisation is re-derived
independently ((Phi - I) L = Ao Gam for the ZOH), and the step is re-computed from scratch with
eq. (11) written out in numpy with the friction model's vectorised branches (not the kernel's
branch formula).
"""

from __future__ import annotations

import json
import shutil
import subprocess

import numpy as np
import pytest
from scipy.linalg import expm

from frictobs.controller.discrete import discrete_controller
from frictobs.errors import InputError
from frictobs.io.c_header import c_header
from frictobs.io.export import export_dict, load_controller
from frictobs.model.paper import FIG4_XHAT0
from frictobs.simulation import Compensation, Integrator, Sampling, simulate_design

from .cli_runner import run, run_usage
from .sim_designs import arm_design

RATE = 5000.0


@pytest.fixture(scope="module")
def design(arm):
    return arm_design(arm, 98.0, (100.0, 80.0))  # Table II's gains, certified by hand


@pytest.fixture(scope="module")
def lab_run(design):
    """The simulator's 5 kHz quantised run (50,001 samples)."""
    r = simulate_design(design, sampling=Sampling(rate=RATE, quantize=20000), T=10.0)
    assert r.y_meas.shape == (50001, 1)
    return r


@pytest.fixture(scope="module")
def design_file(design, tmp_path_factory):
    path = tmp_path_factory.mktemp("export") / "design.json"
    path.write_text(design.to_json())
    return path


def test_the_zoh_matrices_solve_the_observer_equation_over_one_period(design):
    """exp(Ao Ts) by scipy directly, and Ao Gam = (Phi - I) L (Gam = int exp(Ao s) ds L)."""
    ctl = discrete_controller(design, RATE)
    p = design.plant
    Ao = p.A + p.B @ design.N - design.L @ p.C
    Ts = 1.0 / RATE
    np.testing.assert_allclose(ctl.Phi, expm(Ao * Ts), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(Ao @ ctl.Gam, (ctl.Phi - np.eye(2)) @ design.L, rtol=1e-10, atol=1e-14)
    assert ctl.Ts == Ts and ctl.rate == RATE


def test_step_is_the_simulators_controller_bit_for_bit(design, lab_run):
    """Fed the recorded (quantised) measurements, step returns the recorded torques exactly."""
    r = lab_run
    ctl = discrete_controller(design, RATE, xh0=r.xhat[0])
    u = ctl.run(r.y_meas[:, 0])
    assert np.array_equal(u, r.u), float(np.max(np.abs(u - r.u)))
    assert np.unique(np.sign(np.diff(r.y_meas[:, 0]))).size == 3  # the encoder counts move both ways


def test_step_is_the_pure_python_kernels_controller_as_well(design):
    """The fallback kernel (no numba) applies the same torques."""
    s = Sampling(rate=RATE, quantize=20000)
    r = simulate_design(design, sampling=s, T=0.2, integrator=Integrator(backend="python"))
    ctl = discrete_controller(design, RATE, xh0=r.xhat[0])
    assert np.array_equal(ctl.run(r.y_meas[:, 0]), r.u)


def test_step_against_an_independent_numpy_recomputation(design, lab_run):
    """The same torques from numpy alone: z and N xh from the recorded observer state, the
    compensation of eq. (11) written out with the branches' vectorised ``magnitude``, u = N xh + F(z)."""
    r = lab_run
    p = design.plant
    fr = p.friction
    z = r.xhat @ p.E.ravel() + design.k[0] * (r.y_meas[:, 0] - r.xhat @ p.C.ravel())
    ulin = r.xhat @ design.N.ravel()
    at_zero = np.clip(ulin, -fr.negative.Fs, fr.positive.Fs)
    w = np.where(z > 0, fr.positive.magnitude(z), np.where(z < 0, -fr.negative.magnitude(-z), at_zero))
    u_ref = ulin + w
    ctl = discrete_controller(design, RATE, xh0=r.xhat[0])
    u = ctl.run(r.y_meas[:, 0])
    assert np.max(np.abs(u - u_ref) / np.maximum(np.abs(u_ref), 1e-3)) < 1e-9
    assert np.mean(z == 0.0) < 0.01 and np.mean(z > 0) > 0.05 and np.mean(z < 0) > 0.05  # all branches


def test_a_deadzone_and_a_gain_match_the_simulator_with_the_same_remedies(design):
    comp = Compensation(gain=0.9, deadzone=0.02)
    r = simulate_design(design, sampling=Sampling(rate=RATE, quantize=20000), T=2.0, compensation=comp)
    ctl = discrete_controller(design, RATE, xh0=r.xhat[0], compensation_gain=0.9, deadzone=0.02)
    assert np.array_equal(ctl.run(r.y_meas[:, 0]), r.u)


def test_json_reloads_bit_for_bit(design, lab_run, design_file, tmp_path, capsys):
    out = tmp_path / "ctl.json"
    x0 = [str(v) for v in FIG4_XHAT0]
    code, text, err = run(
        capsys, "export", "--design", str(design_file), "--rate", "5000", "--format", "json",
        "--out", str(out), "--xhat0", *x0,
    )  # fmt: skip
    assert code == 0, err
    assert "sampled      ok" in text
    data = json.loads(out.read_text())
    assert data["certificate"]["sampled_check"]["verdict"] == "ok"
    assert any("sampling at 5000 Hz" in s for s in data["certificate"]["does_not_cover"])
    assert np.array(data["N"]).shape == (1, 2) and np.array(data["Gam"]).shape == (2, 1)
    assert len(data["k"]) == 1 and data["certificate"]["beta"] == design.beta
    loaded = load_controller(out)
    direct = discrete_controller(design, RATE, xh0=FIG4_XHAT0)
    ys = lab_run.y_meas[:, 0]
    assert np.array_equal(loaded.Phi, direct.Phi) and np.array_equal(loaded.Gam, direct.Gam)
    assert np.array_equal(loaded.run(ys), direct.run(ys))
    assert np.array_equal(loaded.run(ys), lab_run.u)


def test_c_header_compiles_and_matches_step(design, lab_run, tmp_path):
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine: the header cannot be compiled here")
    r = lab_run
    ctl = discrete_controller(design, RATE, xh0=r.xhat[0])
    data = export_dict(design, ctl)
    header = c_header(ctl, summary="a summary line")
    assert [ln for ln in header.splitlines() if ln.startswith("#include")] == ["#include <math.h>"]
    assert "malloc" not in header
    (tmp_path / "ctl.h").write_text(header)
    (tmp_path / "main.c").write_text(
        '#include <stdio.h>\n#include "ctl.h"\n'
        "int main(void)\n{\n    frictobs_state s;\n    double y;\n    frictobs_reset(&s);\n"
        '    while (scanf("%lf", &y) == 1) printf("%.17g\\n", frictobs_step(&s, y));\n    return 0;\n}\n'
    )
    exe = tmp_path / "ctl"
    cmd = [cc, "-std=c99", "-Wall", "-Werror", "-O2", "main.c", "-o", str(exe), "-lm"]
    res = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    ys = r.y_meas[:, 0]
    feed = "\n".join(f"{v:.17g}" for v in ys) + "\n"
    res = subprocess.run([str(exe)], input=feed, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    u_c = np.array([float(v) for v in res.stdout.split()])
    assert u_c.size == ys.size >= 50000
    u_py = ctl.run(ys)
    scale = np.maximum(np.abs(u_py), 1e-300)
    assert np.max(np.abs(u_c - u_py) / scale) <= 1e-12
    assert np.max(np.abs(u_c - r.u) / np.maximum(np.abs(r.u), 1e-300)) <= 1e-12
    assert data["rate"] == RATE


def test_cli_c_to_stdout_and_errors(design_file, capsys, tmp_path):
    code, text, err = run(capsys, "export", "--design", str(design_file), "--rate", "5000", "--format", "c")
    assert code == 0, err
    assert "double frictobs_step(frictobs_state *s, double y)" in text
    assert "#define FROBS_POS_FS 0.56999999999999995" in text  # Table I's Fs+ = 0.57 to %.17g
    code, _, err = run(capsys, "export", "--design", str(design_file), "--rate", "-5", "--format", "c")
    assert code == 2 and "rate" in err and len(err.strip().splitlines()) == 1
    code, _, err = run(capsys, "export", "--design", str(design_file), "--rate", "3", "--format", "json")
    assert code == 1 and "when sampled" in err and "nothing written" in err
    code, _, err = run(
        capsys, "export", "--design", str(tmp_path / "none.json"), "--rate", "5000", "--format", "c"
    )
    assert code == 2 and "none.json" in err
    code, _, err = run(
        capsys, "export", "--design", str(design_file), "--rate", "5000", "--format", "c", "--xhat0", "1"
    )
    assert code == 2 and "--xhat0 needs 2 numbers" in err
    code, _, err = run_usage(
        capsys, "export", "--design", str(design_file), "--rate", "5000", "--format", "h"
    )
    assert code == 2


def test_bad_inputs_are_clear_errors(design, tmp_path):
    with pytest.raises(InputError, match="rate"):
        discrete_controller(design, 0.0)
    with pytest.raises(InputError, match="Design"):
        discrete_controller("design.json", RATE)
    ctl = discrete_controller(design, RATE)
    with pytest.raises(InputError, match="1 measured value"):
        ctl.step([0.1, 0.2])
    with pytest.raises(InputError, match="finite"):
        ctl.step(float("nan"))
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "something else"}')
    with pytest.raises(InputError, match="not a frictobs controller file"):
        load_controller(bad)


def _compile_and_run(tmp_path, header: str, main: str, feed: str) -> np.ndarray:
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine: the header cannot be compiled here")
    (tmp_path / "ctl.h").write_text(header)
    (tmp_path / "main.c").write_text(main)
    cmd = [cc, "-std=c99", "-Wall", "-Werror", "-O2", "main.c", "-o", "ctl", "-lm"]
    res = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    res = subprocess.run([str(tmp_path / "ctl")], input=feed, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    return np.array([float(v) for v in res.stdout.split()])


def test_c_header_with_two_outputs_and_other_stribeck_forms(tmp_path):
    """m = 2 (``const double y[2]``), a rational branch with delta = 2 (pow) and an exp branch
    with delta = 1.5, against step on random measurements."""
    from frictobs.model.friction import FrictionModel, StribeckBranch

    rng = np.random.default_rng(3)
    friction = FrictionModel.asymmetric(
        StribeckBranch(Fs=0.6, Fc=0.4, vs=0.05, delta=2.0, Fv=0.01, form="rational"),
        StribeckBranch(Fs=0.5, Fc=0.3, vs=0.09, delta=1.5, Fv=0.0, form="exp"),
    )
    from frictobs.controller.discrete import DiscreteController

    ctl = DiscreteController(
        rate=1000.0, Phi=[[0.99, 0.001, 0.0], [-0.02, 0.98, 0.001], [0.0, -0.01, 0.97]],
        Gam=rng.normal(size=(3, 2)) * 0.01, C=[[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]], E=[[0.0, 1.0, 0.0]],
        k=[30.0, -2.0], N=[[-5.0, -0.5, 0.1]], friction=friction, xh0=[0.1, 0.0, -0.2],
    )  # fmt: skip
    ys = rng.normal(scale=0.05, size=(4000, 2))
    u_py = ctl.run(ys)
    main = (
        '#include <stdio.h>\n#include "ctl.h"\n'
        "int main(void)\n{\n    frictobs_state s;\n    double y[2];\n    frictobs_reset(&s);\n"
        '    while (scanf("%lf %lf", &y[0], &y[1]) == 2) printf("%.17g\\n", frictobs_step(&s, y));\n'
        "    return 0;\n}\n"
    )
    feed = "\n".join(f"{a:.17g} {b:.17g}" for a, b in ys) + "\n"
    u_c = _compile_and_run(tmp_path, c_header(ctl), main, feed)
    assert u_c.size == ys.shape[0]
    assert np.max(np.abs(u_c - u_py) / np.maximum(np.abs(u_py), 1e-300)) <= 1e-12
    ctl.reset()
    z = []
    for y in ys:  # the friction argument at each sample: both branches are exercised
        xh = ctl.state
        z.append(float(ctl.E[0] @ xh + ctl.k @ (y - ctl.C @ xh)))
        ctl.step(y)
    z = np.array(z)
    assert np.sum(z > 0) > 100 and np.sum(z < 0) > 100


def test_cli_ignore_sampled_check_records_the_verdict_and_bad_out(design_file, capsys, tmp_path):
    out = tmp_path / "slow.json"
    argv = ("export", "--design", str(design_file), "--rate", "3", "--format", "json", "--out", str(out))
    code, _, err = run(capsys, *argv, "--ignore-sampled-check")
    assert code == 0, err
    data = json.loads(out.read_text())
    assert data["certificate"]["sampled_check"]["verdict"] == "unstable"
    assert not data["certificate"]["sampled_check"]["passed"]
    code, _, err = run(
        capsys, "export", "--design", str(design_file), "--rate", "5000", "--format", "c",
        "--out", str(tmp_path / "no" / "such" / "dir" / "ctl.h"),
    )  # fmt: skip
    assert code == 2 and "cannot write controller file" in err and len(err.strip().splitlines()) == 1


def test_two_prefixed_controllers_in_one_translation_unit(design, lab_run, design_file, tmp_path, capsys):
    """``--prefix``: two headers (the design at 5 kHz and at 2 kHz) included in one C file
    compile together, and each returns its own controller's torques."""
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine: the header cannot be compiled here")
    ys = lab_run.y_meas[:5000]
    fast, slow = discrete_controller(design, RATE), discrete_controller(design, 2000.0)
    (tmp_path / "a.h").write_text(c_header(fast, prefix="axis1"))
    (tmp_path / "b.h").write_text(c_header(slow, prefix="axis2"))
    main = (
        '#include <stdio.h>\n#include "a.h"\n#include "b.h"\n'
        "int main(void)\n{\n    axis1_state a;\n    axis2_state b;\n    double y;\n"
        "    axis1_reset(&a);\n    axis2_reset(&b);\n"
        '    while (scanf("%lf", &y) == 1) printf("%.17g %.17g\\n", axis1_step(&a, y), axis2_step(&b, y));\n'
        "    return 0;\n}\n"
    )  # fmt: skip
    (tmp_path / "main.c").write_text(main)
    res = subprocess.run([cc, "-std=c99", "-Wall", "-Werror", "-O2", "main.c", "-o", "two", "-lm"],
                         cwd=tmp_path, capture_output=True, text=True)  # fmt: skip
    assert res.returncode == 0, res.stderr
    feed = "\n".join(f"{v:.17g}" for v in ys[:, 0]) + "\n"
    res = subprocess.run([str(tmp_path / "two")], input=feed, capture_output=True, text=True, timeout=60)
    got = np.array([[float(v) for v in line.split()] for line in res.stdout.splitlines()])
    assert np.array_equal(got[:, 0], fast.run(ys)) and np.array_equal(got[:, 1], slow.run(ys))
    assert not np.array_equal(got[:, 0], got[:, 1])
    header = c_header(fast, prefix="axis1")
    assert "frictobs_" not in header and "FROBS_" not in header and "AXIS1_PHI" in header
    for bad in ("1axis", "a-b", "", "x" * 40):
        with pytest.raises(InputError, match="C prefix"):
            c_header(fast, prefix=bad)
    code, _, err = run(capsys, "export", "--design", str(design_file), "--rate", "5000",
                         "--format", "c", "--prefix", "9x")  # fmt: skip
    assert code == 2 and err.count("\n") == 1 and "C prefix" in err
    code, _, err = run(capsys, "export", "--design", str(design_file), "--rate", "5000",
                         "--format", "json", "--prefix", "axis1")  # fmt: skip
    assert code == 2 and "--format c" in err
