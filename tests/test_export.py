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

from .c_runner import compile_and_run
from .cli_runner import run, run_usage
from .sim_designs import arm_design

RATE = 5000.0


@pytest.fixture(scope="module")
def design(arm):
    return arm_design(arm, 98.0, (100.0, 80.0))  # Table II's gains, certified by hand


@pytest.fixture(scope="module")
def lab_run(design):
    """The simulator's 5 kHz quantised run (50,001 samples)."""
    r = simulate_design(design, sampling=Sampling(rate=RATE, quantize=20000, scheme="zoh"), T=10.0)
    assert r.y_meas.shape == (50001, 1)
    return r


@pytest.fixture(scope="module")
def design_file(design, tmp_path_factory):
    path = tmp_path_factory.mktemp("export") / "design.json"
    path.write_text(design.to_json())
    return path


def test_the_zoh_matrices_solve_the_observer_equation_over_one_period(design):
    """exp(Ao Ts) by scipy directly, and Ao Gam = (Phi - I) L (Gam = int exp(Ao s) ds L)."""
    ctl = discrete_controller(design, RATE, scheme="zoh")
    p = design.plant
    Ao = p.A + p.B @ design.N - design.L @ p.C
    Ts = 1.0 / RATE
    np.testing.assert_allclose(ctl.Phi, expm(Ao * Ts), rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(Ao @ ctl.Gam, (ctl.Phi - np.eye(2)) @ design.L, rtol=1e-10, atol=1e-14)
    assert ctl.Ts == Ts and ctl.rate == RATE


def test_step_is_the_simulators_controller_bit_for_bit(design, lab_run):
    """Fed the recorded (quantised) measurements, step returns the recorded torques exactly."""
    r = lab_run
    ctl = discrete_controller(design, RATE, scheme="zoh", xh0=r.xhat[0])
    u = ctl.run(r.y_meas[:, 0])
    assert np.array_equal(u, r.u), float(np.max(np.abs(u - r.u)))
    assert np.unique(np.sign(np.diff(r.y_meas[:, 0]))).size == 3  # the encoder counts move both ways


def test_step_is_the_pure_python_kernels_controller_as_well(design):
    """The fallback kernel (no numba) applies the same torques."""
    s = Sampling(rate=RATE, quantize=20000, scheme="zoh")
    r = simulate_design(design, sampling=s, T=0.2, integrator=Integrator(backend="python"))
    ctl = discrete_controller(design, RATE, scheme="zoh", xh0=r.xhat[0])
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
    ctl = discrete_controller(design, RATE, scheme="zoh", xh0=r.xhat[0])
    u = ctl.run(r.y_meas[:, 0])
    assert np.max(np.abs(u - u_ref) / np.maximum(np.abs(u_ref), 1e-3)) < 1e-9
    assert np.mean(z == 0.0) < 0.01 and np.mean(z > 0) > 0.05 and np.mean(z < 0) > 0.05  # all branches


def test_a_deadzone_and_a_gain_match_the_simulator_with_the_same_remedies(design):
    comp = Compensation(gain=0.9, deadzone=0.02)
    r = simulate_design(
        design, sampling=Sampling(rate=RATE, quantize=20000, scheme="zoh"), T=2.0, compensation=comp
    )
    ctl = discrete_controller(design, RATE, scheme="zoh", xh0=r.xhat[0], compensation_gain=0.9, deadzone=0.02)
    assert np.array_equal(ctl.run(r.y_meas[:, 0]), r.u)


def test_json_reloads_bit_for_bit(design, lab_run, design_file, tmp_path, capsys):
    out = tmp_path / "ctl.json"
    x0 = [str(v) for v in FIG4_XHAT0]
    code, text, err = run(
        capsys, "export", "--design", str(design_file), "--rate", "5000", "--format", "json",
        "--out", str(out), "--xhat0", *x0, "--scheme", "zoh",
    )  # fmt: skip
    assert code == 0, err
    assert "sampled      ok" in text
    data = json.loads(out.read_text())
    assert data["certificate"]["sampled_check"]["verdict"] == "ok"
    assert any("sampling at 5000 Hz" in s for s in data["certificate"]["does_not_cover"])
    assert np.array(data["N"]).shape == (1, 2) and np.array(data["Gam"]).shape == (2, 1)
    assert len(data["k"]) == 1 and data["certificate"]["beta"] == design.beta
    loaded = load_controller(out)
    direct = discrete_controller(design, RATE, scheme="zoh", xh0=FIG4_XHAT0)
    ys = lab_run.y_meas[:, 0]
    assert np.array_equal(loaded.Phi, direct.Phi) and np.array_equal(loaded.Gam, direct.Gam)
    assert np.array_equal(loaded.run(ys), direct.run(ys))
    assert np.array_equal(loaded.run(ys), lab_run.u)


def test_c_header_compiles_and_matches_step(design, lab_run, tmp_path):
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine: the header cannot be compiled here")
    r = lab_run
    ctl = discrete_controller(design, RATE, scheme="zoh", xh0=r.xhat[0])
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
    ctl = discrete_controller(design, RATE, scheme="zoh")
    with pytest.raises(InputError, match="1 measured value"):
        ctl.step([0.1, 0.2])
    with pytest.raises(InputError, match="finite"):
        ctl.step(float("nan"))
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "something else"}')
    with pytest.raises(InputError, match="not a frictobs controller file"):
        load_controller(bad)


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
    u_c = compile_and_run(tmp_path, c_header(ctl), main, feed)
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
    argv = ("export", "--design", str(design_file), "--rate", "3", "--format", "json", "--out", str(out),
            "--scheme", "zoh")  # fmt: skip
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
    fast, slow = (
        discrete_controller(design, RATE, scheme="zoh"),
        discrete_controller(design, 2000.0, scheme="zoh"),
    )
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


# --- issue 18, items 11 and 12: nothing injects into the header, and every header compiles -------

#: The compile matrix of item 12: each with -Wall -Wextra -pedantic -Werror.
STANDARDS = (("-std=c99",), ("-std=gnu99", "-D_GNU_SOURCE"))
STRICT = ("-Wall", "-Wextra", "-pedantic", "-Werror", "-O2")
#: Included before the header: a clash with any of their names breaks the build.
SYSTEM_HEADERS = ("math.h", "stdio.h", "stdlib.h", "string.h", "errno.h", "stdint.h", "inttypes.h",
                  "float.h", "ctype.h", "signal.h", "locale.h", "fenv.h", "limits.h")  # fmt: skip

#: Plant names that try to leave the header's comment (item 11): the issue's line splice
#: through ``*\`` + newline + ``/``, a plain ``*/``, the trigraph ``??/`` (a backslash in C99),
#: CR LF and CR splices, a directive after a newline, and a comment that nests.
HOSTILE_NAMES = (
    "arm *\\\n/ static int injected_by_name = 1; /*",
    "arm */ static int injected_by_name = 1; /*",
    "arm *??/\n/ static int injected_by_name = 1; /*",
    "arm *\\\r\n/ static int injected_by_name = 1; /*",
    "arm *\\\r/ static int injected_by_name = 1; /*",
    "arm\n*/\n#define frictobs_step(s, y) injected_by_name\nstatic int injected_by_name = 1;\n/*",
    "arm * / */ /* */ static int injected_by_name = 1; /* \u2217/ \x00 \x0b",
)


def _cc(
    tmp_path, header: str, main: str, flags: tuple[str, ...], *, name: str = "ctl"
) -> subprocess.CompletedProcess:
    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine: the header cannot be compiled here")
    (tmp_path / f"{name}.h").write_text(header, encoding="utf-8")
    includes = "".join(f"#include <{h}>\n" for h in SYSTEM_HEADERS)
    (tmp_path / f"{name}.c").write_text(includes + f'#include "{name}.h"\n' + main)
    cmd = [cc, *flags, *STRICT, f"{name}.c", "-o", name, "-lm"]
    return subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)


def _step_program(prefix: str = "frictobs") -> str:
    return (
        f"int main(void)\n{{\n    {prefix}_state s;\n    double y;\n    {prefix}_reset(&s);\n"
        f'    while (scanf("%lf", &y) == 1) printf("%.17g\\n", {prefix}_step(&s, y));\n    return 0;\n}}\n'
    )


def _run_program(tmp_path, name: str, ys) -> np.ndarray:
    feed = "\n".join(f"{v:.17g}" for v in ys) + "\n"
    res = subprocess.run([str(tmp_path / name)], input=feed, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    return np.array([float(v) for v in res.stdout.split()])


@pytest.mark.parametrize("hostile", HOSTILE_NAMES)
def test_item11_a_hostile_plant_name_injects_nothing_into_the_header(design, tmp_path, hostile):
    """The name goes into the comment reduced to safe characters: a program that uses the
    injected symbol does not compile ('undeclared'), the same program without it compiles
    strictly in both standards, and the object file defines no such symbol (nm)."""
    import dataclasses

    ctl = dataclasses.replace(discrete_controller(design, RATE, scheme="zoh"), name=hostile)
    header = c_header(ctl, summary="line one\nline two */ int injected_by_summary = 2; /* \\")
    comment = header[: header.index("*/") + 2]
    assert comment.count("/*") == 1 and "\\" not in comment and "??" not in comment
    assert all(c == "\n" or " " <= c <= "~" for c in comment)
    plant_lines = [ln for ln in header.splitlines() if ln.startswith(" * plant: ")]
    assert len(plant_lines) == 1 and plant_lines[0].startswith(" * plant: arm")
    for flags in STANDARDS:
        res = _cc(
            tmp_path, header, "int main(void) { return injected_by_name + injected_by_summary; }\n", flags
        )
        assert res.returncode != 0 and "injected_by_name" in res.stderr and "undeclared" in res.stderr
        assert "injected_by_summary" in res.stderr
        res = _cc(tmp_path, header, _step_program(), flags)
        assert res.returncode == 0, res.stderr
    nm = shutil.which("nm")
    if nm is not None:
        obj = subprocess.run([nm, str(tmp_path / "ctl")], capture_output=True, text=True, check=True).stdout
        assert "injected" not in obj


def test_item11_an_ordinary_name_keeps_its_characters(design):
    import dataclasses

    ctl = discrete_controller(design, RATE, scheme="zoh")
    assert " * plant: 1-DOF rotating arm (eq. 27, Table I)\n" in c_header(ctl)
    odd = dataclasses.replace(ctl, name="axis #2 [left], 50% <gear> {a|b} 'x' \"y\" @lab")
    assert f" * plant: {odd.name}\n" in c_header(odd)
    assert " * plant: arm_1_2_3\n" in c_header(dataclasses.replace(ctl, name="arm*1?2\\3"))


def test_item11_a_hostile_name_through_the_cli(arm, tmp_path, capsys):
    """The issue's plant name, from a design file to `frictobs export --format c --out`."""
    import dataclasses

    named = dataclasses.replace(arm, name=HOSTILE_NAMES[0])
    path = tmp_path / "d.json"
    path.write_text(arm_design(named, 98.0, (100.0, 80.0)).to_json())
    out = tmp_path / "ctl.h"
    code, _, err = run(
        capsys, "export", "--design", str(path), "--rate", "5000", "--format", "c", "--out", str(out)
    )
    assert code == 0, err
    for flags in STANDARDS:
        res = _cc(
            tmp_path, out.read_text(), "int main(void) { return injected_by_name; }\n", flags, name="cli"
        )
        assert res.returncode != 0 and "injected_by_name" in res.stderr


def _subnormal_vs_controller(design, *, Fs: float):
    import dataclasses

    from frictobs.model.friction import FrictionModel, StribeckBranch

    branch = StribeckBranch(Fs=Fs, Fc=0.39, vs=1e-320, delta=1.0, Fv=0.0, form="exp")
    ctl = discrete_controller(design, RATE, scheme="zoh")
    return dataclasses.replace(ctl, friction=FrictionModel.asymmetric(branch, branch))


@pytest.mark.parametrize("Fs", [0.39, 0.57])
def test_item12_a_subnormal_vs_gives_a_header_that_compiles_and_matches_step(design, lab_run, tmp_path, Fs):
    """vs = 1e-320: 1 / vs overflows to inf (as in the simulator's kernel). The header writes
    it as HUGE_VAL (it printed ``inf``, which does not compile) and returns step's torques bit
    for bit, with Fs = Fc (the shape unused) and with Fs > Fc (exp(-inf) = 0)."""
    ctl = _subnormal_vs_controller(design, Fs=Fs)
    header = c_header(ctl)
    assert "#define FROBS_POS_IVS HUGE_VAL " in header and " inf" not in header
    ys = lab_run.y_meas[:3000, 0]
    u_py = ctl.run(ys)
    for flags in STANDARDS:
        res = _cc(tmp_path, header, _step_program(), flags)
        assert res.returncode == 0, res.stderr
        assert np.array_equal(_run_program(tmp_path, "ctl", ys), u_py)


def test_item12_the_default_and_prefixed_headers_compile_in_the_matrix(design, lab_run, tmp_path):
    ys = lab_run.y_meas[:2000, 0]
    ctl = discrete_controller(design, RATE, scheme="zoh")
    u_py = ctl.run(ys)
    for prefix in ("frictobs", "axis1", "Motor", "mx", "E_", "F"):
        header = c_header(ctl, prefix=prefix)
        for flags in STANDARDS:
            res = _cc(tmp_path, header, _step_program(prefix), flags)
            assert res.returncode == 0, (prefix, flags, res.stderr)
            assert np.array_equal(_run_program(tmp_path, "ctl", ys), u_py)


@pytest.mark.parametrize(
    ("prefix", "clash"),
    [("M", "M_E"), ("m", "M_E"), ("FP", "FP_N"), ("DBL", "DBL_N"), ("Eaxis", "EAXIS_N"), ("isa", "isa_step"),
     ("INT8", "INT8_C"), ("LC", "LC_N"), ("SIG", "SIG_N"), ("strx", "strx_step"), ("FE", "FE_N")],
)  # fmt: skip
def test_item12_a_prefix_whose_names_are_reserved_is_refused(design, prefix, clash):
    """``clash`` is a name the header would define under ``prefix`` (seen under the harmless
    prefix zq) and a reserved one; the prefix is refused with the name and where it is reserved."""
    import re

    ctl = discrete_controller(design, RATE, scheme="zoh")
    seen = ("ZQ_" if clash.isupper() else "zq_") + clash.split("_", 1)[1]
    assert re.search(rf"\b{seen}\b", c_header(ctl, prefix="zq")), seen
    names = f"({re.escape(prefix)}|{re.escape(prefix.upper())})"
    pattern = rf"prefix {prefix!r} gives the C name {names}_\w*, reserved by"
    with pytest.raises(InputError, match=pattern):
        c_header(ctl, prefix=prefix)


def test_item12_math_h_defines_M_E_under_gnu99_so_prefix_M_cannot_compile(tmp_path):
    """Why ``M`` is refused (independent of frictobs): <math.h> defines M_E under
    -std=gnu99 -D_GNU_SOURCE, and a header with ``static const double M_E[2]`` fails there."""
    main = "int main(void) { return 0; }\n"
    clash = "static const double M_E[2] = {0.0, 1.0};\n"
    assert _cc(tmp_path, clash, main, STANDARDS[1]).returncode != 0
    assert _cc(tmp_path, "", "int main(void) { return M_E > 2.7 ? 0 : 1; }\n", STANDARDS[1]).returncode == 0


def test_item12_cli_prefix_M_is_one_line_and_exit_2(design_file, capsys):
    code, out, err = run(capsys, "export", "--design", str(design_file), "--rate", "5000", "--format", "c",
                         "--prefix", "M")  # fmt: skip
    assert code == 2 and out == "" and err.count("\n") == 1 and "M_" in err and "<math.h>" in err
