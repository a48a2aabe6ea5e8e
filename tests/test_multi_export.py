"""Issue 22 item 4: export of the p-element controller (JSON, C header) and controller_system.

What is proven, re-derived and pinned here:

* the JSON file: the loaded controller runs the original's torques bit for bit over a 5 kHz run
  of the two-mass drive; its step matrices, kappa, the stuck rate and the per-sample factor are
  re-derived here with plain numpy from the plant and gains in the file (closed forms of the
  module docs); a tampered file (a matrix entry, kappa, P, the frictions, Ts, the format) is
  refused with a clear error;
* the C header, compiled with ``cc -std=c99 -O2 -ffp-contract=off`` and fed the run's
  measurements, returns the Python controller's torques bit for bit (max |difference| 0.0 over
  5001 samples), without a limit and with a saturating per-element limit; the run passes through
  stuck and sliding samples of both elements (counted here), so both branches of the step run;
* controller_system(design, N, rate=...) under control.input_output_response gives
  MultiDiscreteController.run's torques bit for bit;
* the CLI: ``export --plant FILE --json --header`` writes both with the sampled verdict (simulated,
  its peak torques at the limits given), the p = 1-only options are refused
  with one line (exit 2), a p = 1 plant file keeps the p = 1 export byte for byte, and a design
  file of another plant or a tampered design file is refused.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from frictobs.analysis.sampled_multi import sampled_check_multi
from frictobs.cli import main
from frictobs.controller.multi import MultiControllerState, MultiDiscreteController, multi_discrete_controller
from frictobs.errors import CertificateError, InputError
from frictobs.interop.control import controller_system
from frictobs.io.c_header_multi import multi_c_header
from frictobs.io.export_multi import (
    MULTI_FORMAT,
    load_multi_controller,
    multi_export_dict,
    multi_summary_lines,
    write_multi_controller,
)
from frictobs.model.multi import two_mass_drive
from frictobs.simulation.multi import simulate_multi
from frictobs.synthesis.multi import synthesize_multi
from frictobs.synthesis.multi_feedback import place_multi
from tests.c_runner import MULTI_MAIN, compile_and_run

ROOT = Path(__file__).resolve().parents[1]
POLES = [-10.0, -12.0, -14.0, -16.0]
X0 = [-1.57, 0.0, -1.2, 0.0]
XH0 = [-1.5, 0.0, -1.25, 0.0]
RATE = 5000.0
#: A saturating limit per element (asymmetric pairs): the unlimited run peaks at 5.2 and 17 N m.
LIMIT = [(-1.0, 1.5), (-4.0, 3.0)]

MAIN = MULTI_MAIN


@pytest.fixture(scope="module")
def drive():
    plant = two_mass_drive()
    design = synthesize_multi(plant, decay_fraction=0.5)
    return plant, design, place_multi(plant, POLES)


@pytest.fixture(scope="module", params=[None, "limit"])
def run(request, drive):
    """A 1 s, 5 kHz sampled run with a 2^14-count encoder (dt = Ts): its measurements, and the
    controller that produced them."""
    _plant, design, fb = drive
    limit = LIMIT if request.param else None
    r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=1.0, dt=1.0 / RATE, rate=RATE, quantize=2**14,
                       max_torque=limit, backend="python")  # fmt: skip
    ctl = multi_discrete_controller(design, fb, RATE, xh0=XH0, max_torque=limit)
    return ctl, r.sample_y, limit


def _feed(ys: np.ndarray) -> str:
    return "\n".join(" ".join(f"{v:.17g}" for v in row) for row in ys) + "\n"


def _states(ctl, ys):
    state = ctl.initial_state()
    out = []
    for y in ys:
        state, _ = ctl.advance(state, y)
        out.append(state)
    return out


# -- JSON -------------------------------------------------------------------------------------------
def test_issue22_item4_json_round_trip_runs_bit_for_bit(drive, run, tmp_path):
    plant, design, _fb = drive
    ctl, ys, limit = run
    path = write_multi_controller(tmp_path / "ctl.json", design, ctl)
    back = load_multi_controller(path)
    assert np.array_equal(back.run(ys), ctl.run(ys))
    data = json.loads(path.read_text())
    assert data["format"] == MULTI_FORMAT
    # the numbers re-derived with numpy from the module docs' closed forms
    A, B, C, E, L, K = plant.A, plant.B, plant.C, plant.E, design.L, design.K
    Ts = 1.0 / RATE
    Go = np.linalg.inv(np.eye(4) - Ts * (A - L @ C))
    H = E - K @ C
    Wo = Ts * H @ Go @ B
    assert np.allclose(data["Go"], Go, rtol=1e-12, atol=1e-14)
    assert np.allclose(data["Wo"], Wo, rtol=1e-10, atol=1e-18)
    lam = np.array([-(0.12 - 0.09) / 0.05, -(0.6 - 0.4) / 0.1])  # the frictions' slopes (plant file)
    d = np.diag(Wo)
    lip = np.maximum(1.0 / d, np.maximum(0.0, -lam) / (1.0 + d * lam))
    # the sweep's factor in the max-norm weighted by powers of two: for p = 2 the best of
    # max(T_12 r, T_21 / r) over r = 2^k (and r = 1)
    t12, t21 = lip[0] * abs(Wo[0, 1]), lip[1] * abs(Wo[1, 0])
    kappa = min(max(t12 * 2.0**k, t21 * 2.0**-k) for k in range(-60, 61))
    cert = data["certificate"]
    assert cert["inclusion_at_Ts"]["kappa"] == pytest.approx(kappa, rel=1e-9)
    assert 0.0 < kappa < 1.0
    assert data["theta"] == pytest.approx(
        min(1.0, Ts * 2.0 * max(abs(np.linalg.eigvals(A - L @ C)))), rel=1e-12
    )
    assert cert["sampled_contraction"]["factor"] == pytest.approx(
        1.0 / (1.0 + 2.0 * design.beta * Ts), rel=1e-15
    )
    # the certificate in the file, re-checked here: Theta diagonal positive, B'P = Theta H, the LMI
    P, th = np.array(cert["P"]), np.array(cert["Theta"])
    assert np.all(th > 0) and cert["recheck_passed"] is True
    assert np.allclose(B.T @ P, np.diag(th) @ H, rtol=1e-6, atol=1e-9 * np.abs(B.T @ P).max())
    M = A - L @ C - B @ np.diag(plant.lambdas) @ H
    S = P @ M + M.T @ P + 2.0 * cert["beta"] * P
    assert np.max(np.linalg.eigvalsh(0.5 * (S + S.T))) <= 1e-9 * np.abs(S).max()
    assert data["max_torque"] == (None if limit is None else [list(v) for v in limit])


def _tampered(path: Path, tmp_path: Path, edit) -> Path:
    data = json.loads(path.read_text())
    edit(data)
    out = tmp_path / "tampered.json"
    out.write_text(json.dumps(data))
    return out


@pytest.mark.parametrize(
    ("edit", "error", "words"),
    [
        (lambda d: d["Go"][1].__setitem__(0, d["Go"][1][0] * (1 + 1e-6)), InputError, "Go differs"),
        (lambda d: d["GBo"][1].__setitem__(0, d["GBo"][1][0] + 1e-3), InputError, "GBo differs"),
        (lambda d: d.__setitem__("kappa", d["kappa"] / 2), InputError, "kappa"),
        (lambda d: d.__setitem__("theta", d["theta"] * 0.5), InputError, "theta differs"),
        (lambda d: d["frictions"][0]["positive"].__setitem__("Fs", 0.2), InputError, "frictions differ"),
        (lambda d: d.__setitem__("Ts", 1e-3), InputError, "Ts"),
        (lambda d: d.__setitem__("format", "frictobs discrete controller 1"), InputError, "not a frictobs"),
        (lambda d: d["certificate"].update(beta=d["certificate"]["beta"] * 3), CertificateError, "re-check"),
        (lambda d: d["certificate"]["P"][0].__setitem__(0, -1.0), CertificateError, "re-check"),
        (lambda d: d.pop("plant"), InputError, "lacks ['plant']"),
        (lambda d: d.update(N=(-np.array(d["N"])).tolist()), CertificateError, "Theorem 2"),
    ],
)  # fmt: skip
def test_issue22_item4_a_tampered_file_is_refused(drive, tmp_path, edit, error, words):
    _plant, design, fb = drive
    ctl = multi_discrete_controller(design, fb, RATE)
    path = write_multi_controller(tmp_path / "ctl.json", design, ctl)
    load_multi_controller(path)  # the untouched file loads
    with pytest.raises(error, match=None) as exc:
        load_multi_controller(_tampered(path, tmp_path, edit))
    assert words in str(exc.value)


# -- C header -----------------------------------------------------------------------------------------
def test_issue22_item4_c_header_gives_the_python_torques_bit_for_bit(drive, run, tmp_path):
    _plant, design, _fb = drive
    ctl, ys, limit = run
    header = multi_c_header(ctl, summary="\n".join(multi_summary_lines(multi_export_dict(design, ctl))))
    got = compile_and_run(tmp_path, header, MAIN, _feed(ys), extra=("-ffp-contract=off",)).reshape(-1, 2)
    want = ctl.run(ys)
    assert got.shape == (5001, 2)
    assert float(np.max(np.abs(got - want))) == 0.0 and np.array_equal(got, want)
    # both branches of the step ran for both elements, and the limit bit when given
    z = np.array([s.z for s in _states(ctl, ys)])
    assert np.all((z == 0.0).sum(axis=0) > 100) and np.all((z != 0.0).sum(axis=0) > 100)
    if limit is not None:
        lo, hi = np.array(limit).T
        assert np.all(((want == lo) | (want == hi)).sum(axis=0) > 10)
        assert np.all(want >= lo) and np.all(want <= hi)


def test_issue22_item4_c_header_prefix_and_comment(drive, tmp_path):
    _plant, design, fb = drive
    ctl = multi_discrete_controller(design, fb, RATE)
    header = multi_c_header(ctl, prefix="drive")
    assert "drive_step(drive_state *s, const double y[DRIVE_M], double u[DRIVE_P])" in header
    assert "frictobs_" not in header and "FROBS_" not in header
    assert "static const double DRIVE_FR[DRIVE_P][2][6]" in header
    main_c = MAIN.replace("frictobs_", "drive_").replace("FROBS_", "DRIVE_")
    got = compile_and_run(tmp_path, header, main_c, "0.01 -0.02\n0.0 0.0\n", extra=("-ffp-contract=off",))
    assert np.array_equal(got.reshape(-1, 2), ctl.run([[0.01, -0.02], [0.0, 0.0]]))
    with pytest.raises(InputError, match="reserved"):
        multi_c_header(ctl, prefix="M")
    with pytest.raises(InputError, match="MultiDiscreteController"):
        multi_c_header(design)


def test_issue22_item4_c_header_without_compensation_and_a_hostile_name(run, tmp_path):
    ctl, ys, _limit = run
    data = {**ctl.to_dict(), "compensation": False, "name": "drive */ int evil; /* ??/\n#define X"}
    bare = MultiDiscreteController.from_dict(data)
    header = multi_c_header(bare)
    assert "#define FROBS_COMPENSATION 0" in header and "evil;" in header
    assert "*/ int evil" not in header and "??/" not in header and "\n#define X" not in header
    got = compile_and_run(tmp_path, header, MAIN, _feed(ys[:2000]), extra=("-ffp-contract=off",))
    assert np.array_equal(got.reshape(-1, 2), bare.run(ys[:2000]))
    assert not np.array_equal(bare.run(ys[:2000]), ctl.run(ys[:2000]))  # the compensation mattered


# -- controller_system --------------------------------------------------------------------------------
def test_issue22_item4_controller_system_is_the_controller_bit_for_bit(drive, run):
    control = pytest.importorskip("control")
    _plant, design, fb = drive
    _ctl, ys, limit = run
    ys = ys[:1500]
    sys = controller_system(design, fb, rate=RATE, max_torque=limit)
    assert sys.ninputs == 2 and sys.noutputs == 2 and sys.nstates == 4 + 4 * 2 and sys.dt == 1.0 / RATE
    ctl0 = multi_discrete_controller(design, fb, RATE, max_torque=limit)  # xh0 = 0, the system's X0 below
    T = np.arange(len(ys)) / RATE
    res = control.input_output_response(sys, T, U=ys.T, X0=np.concatenate(ctl0.initial_state()))
    assert np.array_equal(res.outputs.T, ctl0.run(ys))
    state = MultiControllerState(*np.split(res.states[:, -1], np.cumsum([4, 2, 2, 2])))
    assert np.array_equal(state.xh, _states(ctl0, ys[:-1])[-1].xh)


def test_issue22_item4_controller_system_bad_arguments(drive):
    _plant, design, fb = drive
    with pytest.raises(InputError, match="rate"):
        controller_system(design, fb)
    with pytest.raises(InputError, match="`N`"):
        controller_system(design, rate=RATE)
    with pytest.raises(InputError, match="tracking"):
        controller_system(design, fb, rate=RATE, tracking=True)
    with pytest.raises(InputError, match="zoh"):
        controller_system(design, fb, rate=RATE, scheme="zoh")


# -- CLI -------------------------------------------------------------------------------------------------
def _design_file(drive, path: Path) -> Path:
    """The design file synthesize --plant FILE --out writes (its layout), of the fixture's design."""
    _plant, design, fb = drive
    out = {"status": "ok", **design.to_dict(), "feedback": {**fb.to_dict(), "theorem2_passed": True}}
    path.write_text(json.dumps(out))
    return path


def test_issue22_item4_cli_export_plant_writes_json_and_header(drive, tmp_path, capsys):
    _plant, design, fb = drive
    shutil.copy(ROOT / "examples" / "two_mass.toml", tmp_path / "two_mass.toml")
    dfile = _design_file(drive, tmp_path / "design.json")
    js, hh = tmp_path / "c.json", tmp_path / "c.h"
    code = main(["export", "--plant", str(tmp_path / "two_mass.toml"), "--design", str(dfile),
                 "--rate", "5000", "--max-torque", "1", "3", "--json", str(js), "--header", str(hh),
                 "--prefix", "axes", "--quantize", "16384"])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0, out
    assert f"wrote {js} (JSON, {js.stat().st_size} bytes)" in out
    assert f"wrote {hh} (C99 header, {hh.stat().st_size} bytes)" in out
    assert "torque limit [-1, 1], [-3, 3] N m" in out and "re-check passed" in out
    # the sampled verdict, recorded as simulated: its encoder quantum is 2 pi / 16384
    assert "  sampled      OK at 5000 Hz, implicit scheme, quantum 0.0003835 rad" in out
    check = json.loads(js.read_text())["certificate"]["sampled_check"]
    assert check["simulated"] is True and check["quantum"] == pytest.approx(2 * np.pi / 16384, rel=1e-15)
    assert check["outcome"] == "settles" and check["peak_torque"] == pytest.approx([1.0, 3.0], rel=1e-12)
    ctl = load_multi_controller(js)
    want = multi_discrete_controller(design, fb, RATE, max_torque=[1.0, 3.0])
    ys = np.array([[0.01, -0.02], [0.0, 0.003], [-0.1, 0.2]])
    assert np.array_equal(ctl.run(ys), want.run(ys))
    check = sampled_check_multi(design, fb, rate=RATE, quantize=16384, max_torque=[1.0, 3.0])
    summary = "\n".join(multi_summary_lines(multi_export_dict(design, want, sampled=check)))
    assert hh.read_text() == multi_c_header(want, summary=summary, prefix="axes")


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--deadzone", "0.01"], "--deadzone: for plants with one friction element only"),
        (["--compensation-gain", "0.5"], "--compensation-gain: for plants"),
        (["--format", "c"], "--format: for plants"),
        (["--scheme", "zoh"], "scheme 'zoh' is for plants with one friction element only"),
        (
            ["--max-torque", "1", "2", "3"],
            "--max-torque takes 1 number U (every element [-U, U]), 2 numbers (U_i per element) or 4",
        ),
        (["--xhat0", "1", "2"], "--xhat0 needs 4 numbers"),
    ],
)
def test_issue22_item4_cli_refuses_what_does_not_apply_with_one_line(drive, tmp_path, capsys, extra, words):
    dfile = _design_file(drive, tmp_path / "design.json")
    plant_file = str(ROOT / "examples" / "two_mass.toml")
    args = ["export", "--plant", plant_file, "--design", str(dfile), "--rate", "5000",
            "--json", str(tmp_path / "c.json"), *extra]  # fmt: skip
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and words in err, err
    assert not (tmp_path / "c.json").exists()


def test_issue22_item4_cli_refuses_another_plants_or_a_tampered_design(drive, tmp_path, capsys):
    dfile = _design_file(drive, tmp_path / "design.json")
    stage = str(ROOT / "examples" / "two_joint_stage.toml")
    assert main(["export", "--plant", stage, "--design", str(dfile), "--rate", "5000", "--json",
                 str(tmp_path / "c.json")]) == 2  # fmt: skip
    assert "was made for another plant" in capsys.readouterr().err
    data = json.loads(dfile.read_text())
    data["beta"] *= 3.0
    dfile.write_text(json.dumps(data))
    assert main(["export", "--plant", str(ROOT / "examples" / "two_mass.toml"), "--design", str(dfile),
                 "--rate", "5000", "--header", str(tmp_path / "c.h")]) == 1  # fmt: skip
    err = capsys.readouterr().err
    assert "fails its re-check" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "c.h").exists()


def test_issue22_item4_cli_p1_plant_file_keeps_the_p1_export(tmp_path, capsys):
    dfile = tmp_path / "d.json"
    assert main(["synthesize", "--out", str(dfile)]) == 0
    a, b = tmp_path / "a.h", tmp_path / "b.h"
    common = ["export", "--design", str(dfile), "--rate", "5000", "--format", "c"]
    assert main([*common, "--out", str(a)]) == 0
    assert main([*common, "--out", str(b), "--plant", str(ROOT / "examples" / "arm.toml")]) == 0
    assert a.read_bytes() == b.read_bytes()
    capsys.readouterr()
    assert main([*common, "--json", str(tmp_path / "c.json")]) == 2
    assert "--json: for a --plant file with p friction elements" in capsys.readouterr().err
    assert main([*common, "--out", str(b), "--quantize", "20000"]) == 2
    assert "--quantize: for a --plant file with p friction elements" in capsys.readouterr().err
    assert main(["export", "--rate", "5000", "--format", "c"]) == 2
    assert "required: --design FILE" in capsys.readouterr().err
    lin = str(ROOT / "examples" / "linear_axis.toml")
    assert main([*common, "--out", str(b), "--plant", lin]) == 2
    assert "is not the plant of the design file" in capsys.readouterr().err


def test_issue22_item4_cli_writes_both_files_or_neither(drive, tmp_path, capsys):
    dfile = _design_file(drive, tmp_path / "design.json")
    js, folder = tmp_path / "c.json", tmp_path / "a_folder"
    folder.mkdir()
    code = main(["export", "--plant", str(ROOT / "examples" / "two_mass.toml"), "--design", str(dfile),
                 "--rate", "5000", "--json", str(js), "--header", str(folder)])  # fmt: skip
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "directory" in err, err
    assert not js.exists() and set(tmp_path.iterdir()) == {dfile, folder}  # no temporary file left


def test_issue22_item4_cli_a_p_element_design_file_alone_exports_its_own_plant(drive, tmp_path, capsys):
    dfile = _design_file(drive, tmp_path / "design.json")
    a, b = tmp_path / "a.h", tmp_path / "b.h"
    common = ["export", "--design", str(dfile), "--rate", "5000"]
    assert main([*common, "--header", str(a)]) == 0
    assert main([*common, "--header", str(b), "--plant", str(ROOT / "examples" / "two_mass.toml")]) == 0
    assert a.read_bytes() == b.read_bytes()
    assert "wrote" in capsys.readouterr().out
    assert main([*common, "--format", "c"]) == 2  # a p = 1 option, refused for it
    assert "--format: for plants with one friction element only" in capsys.readouterr().err


#: A ``main.c`` printing per sample the step's return value (the sweeps, negated when unconverged)
#: and the p torques.
SWEEPS_MAIN = r"""#include <stdio.h>
#include "ctl.h"
int main(void)
{
    frictobs_state s;
    double y[FROBS_M], u[FROBS_P];
    int i;
    frictobs_reset(&s);
    for (;;) {
        for (i = 0; i < FROBS_M; ++i)
            if (scanf("%lf", &y[i]) != 1) return 0;
        printf("%d\n", frictobs_step(&s, y, u));
        for (i = 0; i < FROBS_P; ++i) printf("%.17g\n", u[i]);
    }
}
"""


def test_gauss_seidel_two_joint_stage_header_bit_for_bit_with_its_sweeps(tmp_path):
    # the two-joint stage at 5 kHz (kappa = 0.989 at Ts unweighted, 0.487 in the weighted norm), the
    # start of bench_multi_header.py, 1 s: the header's torques and sweep counts are Python's, and
    # every sample converges (unweighted, the observer stalled in rounding at sample 4623)
    from frictobs.controller.multi import multi_step, sweep_cap
    from frictobs.model.multi import load_multi_plant

    plant = load_multi_plant(ROOT / "examples" / "two_joint_stage.toml")
    design = synthesize_multi(plant, decay_fraction=0.5)
    fb = place_multi(plant, POLES)
    r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=1.0, dt=1.0 / RATE, rate=RATE, quantize=2**14)
    ctl = multi_discrete_controller(design, fb, RATE, xh0=XH0)
    header = multi_c_header(ctl)
    assert ctl.sweep_cap == sweep_cap(ctl.kappa) < 200 and ctl.sweep_weights.tolist() in (
        [1.0, 0.25],
        [0.25, 1.0],
    )
    assert f"#define FROBS_MAXSWEEPS {ctl.sweep_cap} " in header and "#define FROBS_NOISE_SWEEPS 2 " in header
    wto = header.split("FROBS_WTO[2] = {", 1)[1].split("}", 1)[0]
    assert [float(v) for v in wto.split(",")] == ctl.sweep_weights.tolist()
    out = compile_and_run(tmp_path, header, SWEEPS_MAIN, _feed(r.sample_y), extra=("-ffp-contract=off",))
    out = out.reshape(-1, 3)
    xh, fh, z, w, u = (np.array(a) for a in ctl.initial_state())
    its = []
    for y in r.sample_y:
        it, ok = multi_step(*ctl.kernel_arguments(), xh, fh, z, w, u, np.array(y), np.zeros(2), np.zeros(4),
                            np.zeros(2), False, np.zeros(2))  # fmt: skip
        its.append(it if ok else -it)
    want = ctl.run(r.sample_y)
    assert np.array_equal(out[:, 1:], want) and np.array_equal(want, r.sample_u)
    assert np.array_equal(out[:, 0], its)
    assert min(its) > 0 and max(its) < 25
