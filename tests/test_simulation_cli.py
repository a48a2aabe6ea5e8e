"""`frictobs simulate`: defaults, designs (re-checked), remedies, budgets, divergence, files, Ctrl-C."""

from __future__ import annotations

import json
import math
import os
import resource
import signal
import subprocess

import pytest

from frictobs import rotating_arm
from frictobs.model.paper import (
    ENCODER_COUNTS,
    FIG4_X0,
    FIG4_XHAT0,
    HARDWARE_ERROR_UNCOMPENSATED,
    NOMINAL_K,
    NOMINAL_L,
    NOMINAL_N,
    SAMPLE_RATE,
)

from .cli_runner import command, last_line, run, run_usage, signal_when_running
from .friction_cases import LIMITED_ENV
from .sim_designs import arm_design, broken_design, design_json

LAB = ("--rate", f"{SAMPLE_RATE:g}", "--quantize", f"{ENCODER_COUNTS:g}")
LAB_ZOH = (*LAB, "--scheme", "zoh")  # the ZOH controller, which hunts (the default scheme does not)
SYNTHESIZED = ("--k", "195.8", "--L", "295.7", "18985", "--N", "-12.48", "-1.065")


def simulate(capsys, *argv):
    return run(capsys, "simulate", *argv)


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("design") / "design.json"
    path.write_text(design_json(arm_design(rotating_arm(), 150.0, (200.0, 5000.0))), encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def broken_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("broken") / "broken.json"
    path.write_text(design_json(broken_design(rotating_arm())), encoding="utf-8")
    return path


def test_defaults_reproduce_fig4(capsys):
    code, out, err = simulate(capsys, "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["compensation"] is True and data["units"]["steady_state_error"] == "rad"
    assert data["steady_state_error"] < 1e-9 and data["certified"] is None and data["diverged"] is False
    s = data["setup"]
    assert (
        s["k"] == list(NOMINAL_K) and s["L"] == [list(r) for r in NOMINAL_L] and s["N"] == list(NOMINAL_N[0])
    )
    assert s["x0"] == list(FIG4_X0) and s["xhat0"] == list(FIG4_XHAT0) and s["T"] == 10.0
    code, out, _ = simulate(capsys, "--no-compensation", "--json")
    assert code == 0 and json.loads(out)["steady_state_error"] > HARDWARE_ERROR_UNCOMPENSATED
    code, out, _ = simulate(capsys, *LAB)
    assert code == 0 and "sampled at 5000 Hz" in out and "steady-state error" in out


def test_hunting_is_reported(capsys):
    code, out, err = simulate(capsys, *SYNTHESIZED, *LAB_ZOH, "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["hunting"]["hunting"] is True and data["at_rest"] is True and data["limit_cycle"] is False
    assert data["hunting"]["counts_visited"] == 2 and data["units"]["hunting.frequency"] == "Hz"
    code, out, _ = simulate(capsys, *SYNTHESIZED, *LAB_ZOH)
    assert "hunting                     YES: torque reverses sign" in out
    # the default (implicit) scheme: at rest within half a count, no torque reversal
    code, out, err = simulate(capsys, *SYNTHESIZED, *LAB, "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["setup"]["scheme"] == "implicit" and data["hunting"]["hunting"] is False
    assert data["hunting"]["torque_reversals"] == 0 and data["at_rest"] is True
    assert data["steady_state_error"] <= 0.5 * 2 * math.pi / ENCODER_COUNTS


def test_a_design_file_is_rechecked_simulated_and_written(capsys, tmp_path, design_file):
    csv_path, png, env = tmp_path / "run.csv", tmp_path / "fig4.png", tmp_path / "env.png"
    files = ("--csv", str(csv_path), "--plot", str(png), "--envelope-plot", str(env))
    code, out, err = simulate(capsys, "--design", str(design_file), "--T", "2", "--json", *files)
    assert code == 0, err
    data = json.loads(out)
    assert data["certified"] is True and data["envelope_ok"] is True and "uncertified" not in data
    assert data["setup"]["k"] == [150.0] and data["compared"]["compensation"] is False
    rows = csv_path.read_text().splitlines()
    assert (
        rows[0].startswith("t,x1,x2,xhat1,xhat2,y1,y_meas1,u,friction,v_hat,mode")
        and len(rows) == 2 / 1e-4 + 2
    )
    for p in (png, env):
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, out, _ = simulate(capsys, "--design", str(design_file), "--T", "1")
    assert "certificate  design re-checked independently of the solver: passed" in out


def test_a_failing_design_is_refused_unless_uncertified(capsys, tmp_path, broken_file):
    code, out, err = simulate(capsys, "--design", str(broken_file), "--T", "0.5")
    assert code == 1 and out == "" and err.count("\n") == 1
    assert "re-check" in err and "--uncertified" in err
    csv_path = tmp_path / "run.csv"
    code, out, err = simulate(
        capsys, "--design", str(broken_file), "--T", "0.5", "--uncertified", "--csv", str(csv_path)
    )
    assert code == 0, err
    assert "UNCERTIFIED design (failed its re-check" in out and "envelope (eq. 15) not checked" in out
    assert csv_path.read_text().startswith("# UNCERTIFIED design")
    code, out, _ = simulate(capsys, "--design", str(broken_file), "--T", "0.5", "--uncertified", "--json")
    data = json.loads(out)
    assert data["certified"] is False and data["uncertified"].startswith("UNCERTIFIED")


def test_remedies_are_options_with_their_scope_stated(capsys):
    code, out, err = simulate(capsys, *SYNTHESIZED, *LAB_ZOH, "--deadzone", "0.02", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["hunting"]["hunting"] is False and data["remedies"]["deadzone"] == 0.02
    assert "outside Theorem 1" in data["remedies"]["scope"]
    code, out, _ = simulate(capsys, *SYNTHESIZED, *LAB_ZOH, "--compensation-gain", "0.9")
    assert "remedies     compensation gain c = 0.9 (outside Theorem 1" in out


def test_duration_is_run_whole_and_said(capsys):
    code, out, _ = simulate(capsys, "--rate", "7000", "--T", "0.0301")
    assert code == 0 and "T = 0.0301429 s (requested 0.0301 s; a whole number of samples)" in out
    code, out, _ = simulate(capsys, "--T", "0.5")
    assert "requested" not in out


def test_recording_budget_thins_the_series(capsys, tmp_path):
    path = tmp_path / "thin.csv"
    code, out, _ = simulate(capsys, "--T", "2", "--max-samples", "1000", "--csv", str(path))
    assert code == 0 and "recording    one sample in 21 (recording budget" in out
    assert len(path.read_text().splitlines()) <= 1001


def test_divergence_is_detected_reported_and_exit_1(capsys):
    code, out, err = simulate(capsys, "--N", "8", "0.9", "--json")
    assert code == 1, err
    data = json.loads(out)
    assert data["diverged"] is True and data["diverged_at"] < 1.0 and data["steps"] < 10_000
    code, out, _ = simulate(capsys, "--N", "8", "0.9")
    assert code == 1 and "DIVERGED at t =" in out
    assert max(len(word) for word in out.split()) < 25  # every number of bounded width


@pytest.mark.parametrize(
    "argv,needle",
    [
        (("--L", "1", "2", "3"), "L must have shape (2, 1)"),
        (("--design", "missing.json"), "cannot read design file"),
        (("--quantize", "20000"), "give a sample rate"),
        (("--T", "-1"), "T = -1 s is shorter than one integration step"),
        (("--T", "1e-9"), "T = 1e-09 s is shorter than one integration step (dt = 0.0001 s)"),
        (("--rate", "1e-6", "--T", "1"), "shorter than one sample period (1 / rate = 1e+06 s"),
        (("--T", "1e6"), "needs 1e+10 integration steps"),
        (("--T", "1e6"), "raise --max-steps, or shorten T"),
        (("--T", "20", "--max-steps", "1e5"), "beyond the work budget of 1e+05 steps"),
        (("--dt", "0.05", "--T", "1"), "not unique"),
        (("--x0", "1", "2", "3"), "x0 must have 2 entries"),
        (("--compensation-gain", "2"), "0 < c <= 1, received 2.0"),
        (("--deadzone", "-1"), "deadzone must be non-negative"),
        (("--uncertified",), "--uncertified applies to a design"),
        (("--envelope-plot", "e.png"), "--envelope-plot needs --design FILE"),
        (("--T", "0.1", "--plot", "fig.xyz"), "unknown format 'xyz'"),
        (("--T", "0.1", "--csv", "no/such/dir/run.csv"), "cannot write CSV file"),
    ],
)
def test_bad_input_is_one_line_and_exit_code_2(capsys, argv, needle):
    code, out, err = simulate(capsys, *argv)
    assert code == 2 and out == ""
    assert needle in err and err.count("\n") == 1 and err.startswith("frictobs simulate: error:"), err


@pytest.mark.parametrize("argv", [("--max-steps", "0"), ("--max-samples", "1.5"), ("--T", "nan")])
def test_bad_numbers_are_usage_errors(capsys, argv):
    code, _, err = run_usage(capsys, "simulate", *argv)
    assert code == 2 and err.count("\n") == 1 and "Traceback" not in err


def test_design_with_gains_is_refused(capsys, design_file):
    code, _, err = simulate(capsys, "--design", str(design_file), "--k", "90")
    assert code == 2 and "not both" in err


def test_other_plants_need_their_gains_and_initial_state(capsys, tmp_path):
    plant = tmp_path / "three.toml"
    plant.write_text(
        'A = [[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-1.0, -2.0, -3.0]]\nB = [[0.0], [0.0], [1.0]]\n'
        'C = [[1.0, 0.0, 0.0]]\nE = [[0.0, 0.0, 1.0]]\n[friction]\nmodel = "coulomb"\nFc = 0.1\n',
        encoding="utf-8",
    )  # fmt: skip
    code, _, err = simulate(capsys, "--plant", str(plant))
    assert code == 2 and "--k is needed" in err
    code, _, err = simulate(
        capsys, "--plant", str(plant), "--k", "5", "--L", "3", "3", "1", "--N", "-1", "-1", "-1"
    )
    assert code == 2 and "x0 is needed" in err and "n = 3" in err


# -- processes: write failures and Ctrl-C --------------------------------------------------------------
def _cli(*argv: str) -> list[str]:
    return command("simulate", *argv)


def test_a_failed_write_keeps_the_previous_file_and_is_one_line(tmp_path):
    csv_path, png = tmp_path / "run.csv", tmp_path / "fig.png"
    csv_path.write_text("previous csv\n")
    png.write_bytes(b"previous png")

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    # the same run once without the limit, so that numba's cache of its kernel is written (under
    # the limit a cold cache fails first, with its own one-line error: the next test)
    warm = subprocess.run(_cli("--T", "1"), capture_output=True, text=True, timeout=900)
    assert warm.returncode == 0, warm.stderr
    for argv in (("--csv", str(csv_path)), ("--plot", str(png))):
        proc = subprocess.run(
            _cli("--T", "1", *argv),
            capture_output=True,
            text=True,
            preexec_fn=limit,
            timeout=300,
            env=LIMITED_ENV,  # no bytecode written under the limit (a truncated .pyc breaks imports)
        )
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr
        assert "cannot write" in proc.stderr and "File too large" in proc.stderr
    assert csv_path.read_text() == "previous csv\n" and png.read_bytes() == b"previous png"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fig.png", "run.csv"]  # no temporary left


def test_numba_unable_to_write_its_cache_is_one_line(tmp_path):
    """A cold numba cache on a full disk (here RLIMIT_FSIZE = 20 kB: the kernel's cache files are
    larger): exit 2 and one line naming NUMBA_CACHE_DIR, not numba's traceback."""

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    env = {**LIMITED_ENV, "NUMBA_CACHE_DIR": str(tmp_path / "cold-cache")}
    proc = subprocess.run(
        _cli("--T", "1"), capture_output=True, text=True, preexec_fn=limit, timeout=900, env=env
    )
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.count("\n") == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "numba could not write its cache" in proc.stderr and "NUMBA_CACHE_DIR" in proc.stderr


def test_item17_ctrl_c_during_the_first_compilation_stops_promptly(tmp_path):
    # a cold numba cache: the kernel is compiled in this run (tens of seconds of C++ code); the
    # command announces it, and Ctrl-C then stops it without waiting for the compiler
    csv_path = tmp_path / "run.csv"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cold-cache")}
    proc = subprocess.Popen(
        _cli("--T", "1e6", "--max-steps", "1e11", "--progress", "lines", "--csv", str(csv_path)),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    out, err, latency = signal_when_running(proc, signal.SIGINT, marker="compiling the simulation kernel")
    assert proc.returncode == 130 and last_line(err) == "frictobs: interrupted\n" and out == ""
    assert latency < 15.0, latency  # the compiler alone runs for tens of seconds
    assert not csv_path.exists()


def test_ctrl_c_stops_a_long_run_promptly_and_writes_nothing(tmp_path):
    csv_path, png = tmp_path / "run.csv", tmp_path / "fig.png"
    csv_path.write_text("previous csv\n")
    # 1e10 integration steps (minutes on any machine): the run cannot end before the signal,
    # which is sent once the command reports progress inside it (after numba's compilation)
    proc = subprocess.Popen(
        _cli("--T", "1e6", "--max-steps", "1e11", "--progress", "lines", "--csv", str(csv_path),
             "--plot", str(png)),
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    out, err, latency = signal_when_running(proc, signal.SIGINT, unit="step")
    assert proc.returncode == 130 and last_line(err) == "frictobs: interrupted\n" and out == ""
    assert latency < 15.0, latency  # chunks of ~0.04 s: generous for a loaded machine
    assert csv_path.read_text() == "previous csv\n" and not png.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.csv"]
