"""Issue 19, items 2 and 3: the implicit (backward-Euler, set-valued) controller scheme and its
discrete certificate.

References share no code with frictobs: ``tests/independent_implicit.py`` (numpy inverse,
Stribeck branches written out, bisection on v), closed forms, and the simulator's recorded run.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from frictobs.controller.compensation import friction_rows
from frictobs.controller.discrete import discrete_controller
from frictobs.controller.implicit import (
    branch_margins,
    contraction_factor,
    implicit_certificate,
    implicit_matrices,
    implicit_step,
    inclusion,
)
from frictobs.errors import InputError, StructureError
from frictobs.model.friction import FrictionModel, StribeckBranch
from frictobs.model.paper import FIG4_XHAT0
from frictobs.simulation import Compensation, Integrator, Sampling, simulate_design

from . import independent_implicit as ind
from .cli_runner import run, run_usage
from .sim_designs import arm_design

RATE = 5000.0


@pytest.fixture(scope="module")
def design(arm):
    return arm_design(arm, 98.0, (100.0, 80.0))  # Table II's gains, certified by hand


@pytest.fixture(scope="module")
def fast_design(arm):
    return arm_design(arm, 150.0, (200.0, 5000.0))


@pytest.fixture(scope="module")
def implicit_run(design):
    """The simulator's 5 kHz quantised run with the implicit scheme (50,001 samples)."""
    s = Sampling(rate=RATE, quantize=20000, scheme="implicit")
    return simulate_design(design, sampling=s, T=10.0)


def _arrays(design, h):
    p = design.plant
    return p.A, p.B, p.C, p.E, design.L, design.k, h


# --- item 2: the step ------------------------------------------------------------------------------
def test_item2_matrices_are_the_backward_euler_of_the_observer(design):
    """G (I - h (A - L C)) = I, GB = h G B, GL = h G L, H = E - k C, b = H GB, against numpy.inv."""
    h = 1.0 / RATE
    mats = implicit_matrices(*_arrays(design, h))
    p = design.plant
    Ginv = np.linalg.inv(np.eye(2) - h * (p.A - design.L @ p.C))
    np.testing.assert_allclose(mats.G, Ginv, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(mats.GB, h * Ginv @ p.B.ravel(), rtol=1e-12)
    np.testing.assert_allclose(mats.GL, h * Ginv @ design.L, rtol=1e-12)
    np.testing.assert_array_equal(mats.H, [-98.0, 1.0])  # E - k C of the arm
    assert mats.b == pytest.approx(float(mats.H @ (h * Ginv @ p.B.ravel())), rel=1e-12)
    # T(1/h) = H (I/h - M)^-1 B = b / (1 + lambda b) (DESIGN.md section 7), M = A - L C - lambda B H
    lam = design.lam
    M = p.A - design.L @ p.C - lam * p.B @ mats.H[None, :]
    T = float(mats.H @ np.linalg.solve(np.eye(2) / h - M, p.B.ravel()))
    assert pytest.approx(mats.b / (1.0 + lam * mats.b), rel=1e-10) == T


def test_item2_inclusion_solves_the_set_valued_equation(arm):
    """Random a and b: v = a - b f to rounding and f in F(v) (stick: v = 0, f within
    [-Fs-, Fs+]), equal to the independent bisection on v."""
    rng = np.random.default_rng(19)
    fr = arm.friction
    rows = friction_rows(fr)
    pos, neg = ind.branches(fr)
    a = rng.choice([-1.0, 1.0], 4000) * 10.0 ** rng.uniform(-8, 2, 4000)
    b = 10.0 ** rng.uniform(-6, np.log10(0.38), 4000)  # 1 + b lambda > 0 needs b < 1 / 2.572
    vs, fs = [], []
    for ai, bi in zip(a, b, strict=True):
        c0, c1 = branch_margins(fr, bi)
        v, f = inclusion(rows, ai, bi, 1.0 / bi, 1.0 / c0, 1.0 / c1)
        vs.append(v)
        fs.append(f)
    v, f = np.array(vs), np.array(fs)
    v_ref, f_ref, stick = ind.solve_inclusion(a, b, pos, neg)
    assert 0.2 < stick.mean() < 0.8  # both cases sampled
    np.testing.assert_array_equal(v == 0.0, stick)
    assert np.all(f[stick] <= fr.positive.Fs) and np.all(f[stick] >= -fr.negative.Fs)
    slide = ~stick
    F = ind.friction_value(v[slide], pos, neg)
    assert np.max(np.abs(f[slide] - F) / np.abs(F)) < 1e-9  # f = F(v) on its branch
    assert np.max(np.abs(v - (a - b * f)) / np.abs(a)) < 1e-12
    np.testing.assert_allclose(v, v_ref, rtol=1e-9, atol=1e-14 * np.abs(a).max())
    np.testing.assert_allclose(f, f_ref, rtol=1e-9)


def test_item2_kernel_torque_equals_python_step_bit_for_bit_over_a_5khz_run(design, implicit_run):
    """Fed the recorded (quantised) measurements, the implicit step returns the simulator's torques
    exactly, over 10 s at 5 kHz with the 2e4-count encoder."""
    r = implicit_run
    ctl = discrete_controller(design, RATE, xh0=FIG4_XHAT0, scheme="implicit")
    assert ctl.scheme == "implicit"
    u = ctl.run(r.y_meas[:, 0])
    assert u.size == 50001
    assert np.array_equal(u, r.u), float(np.max(np.abs(u - r.u)))
    # the observer stuck and slid both ways; the run is the implicit one (the ZOH torques differ)
    assert np.mean(r.v_hat == 0.0) > 0.2 and np.any(r.v_hat > 0) and np.any(r.v_hat < 0)
    zoh = discrete_controller(design, RATE, xh0=FIG4_XHAT0, scheme="zoh").run(r.y_meas[:, 0])
    assert not np.array_equal(zoh, u)


def test_item2_pure_python_kernel_is_the_same_step(design):
    s = Sampling(rate=RATE, quantize=20000, scheme="implicit")
    r = simulate_design(design, sampling=s, T=0.2, integrator=Integrator(backend="python"))
    ctl = discrete_controller(design, RATE, xh0=FIG4_XHAT0, scheme="implicit")
    assert np.array_equal(ctl.run(r.y_meas[:, 0]), r.u)


def test_item2_step_against_the_independent_numpy_map(design, implicit_run):
    """The recorded observer states and torques from the independent numpy step, sample by sample
    (fed the recorded xh_{k-1}, y_k and u_{k-1})."""
    r = implicit_run
    p = design.plant
    pos, neg = ind.branches(p.friction)
    xh_prev = np.vstack([FIG4_XHAT0, r.xhat[:-1]])
    u_prev = np.concatenate([[0.0], r.u[:-1]])
    xh, v, f, stick = ind.observer_step(p.A, p.B, p.C, p.E, design.L, design.k, 1.0 / RATE, xh_prev,
                                        r.y_meas, u_prev, pos, neg)  # fmt: skip
    scale = np.abs(r.xhat).max(axis=0)
    assert np.max(np.abs(xh - r.xhat) / scale) < 1e-9
    theta = ind.stuck_rate(p.A, p.C, design.L, 1.0 / RATE)
    w = ind.compensation(f, v, u_prev, xh_prev, design.N, theta, 1.0, pos, neg)
    u_ref = xh @ design.N.ravel() + w
    assert np.max(np.abs(u_ref - r.u)) < 1e-9 * np.abs(r.u).max()
    assert np.array_equal(stick, r.v_hat == 0.0)


def test_item2_a_chunked_run_and_a_batch_member_match_the_single_run(design, monkeypatch):
    """The held torque is carried across chunks (carry CA_U_PREV): a run cut into chunks of 777
    steps is the run in one piece, bit for bit, and so is each member of a batch."""
    from frictobs.simulation import _driver, simulate_batch

    s = Sampling(rate=RATE, quantize=20000, scheme="implicit")
    whole = simulate_design(design, sampling=s, T=1.0)
    monkeypatch.setattr(_driver, "CHUNK_WORK", 777)
    cut = simulate_design(design, sampling=s, T=1.0)
    assert np.array_equal(cut.u, whole.u) and np.array_equal(cut.xhat, whole.xhat)
    monkeypatch.undo()
    batch = simulate_batch(design.plant, gains=design.gains, frictions=[design.plant.friction] * 2,
                           sampling=s, T=1.0, x0=whole.x[0], xhat0=FIG4_XHAT0)  # fmt: skip
    assert np.all(batch.steady_state_error == whole.metrics.steady_state_error)


def test_item2_no_hunting_on_table2_at_5khz_where_zoh_hunts(design):
    """The issue's measurement, reproduced: Table II at 5 kHz with 2e4 counts hunts under ZOH and
    settles under the implicit scheme, to within one count."""
    out = {}
    for scheme in ("zoh", "implicit"):
        r = simulate_design(design, sampling=Sampling(rate=RATE, quantize=20000, scheme=scheme), T=10.0)
        out[scheme] = r.metrics
    q = 2 * math.pi / 20000
    assert out["zoh"].hunting.hunting and out["zoh"].hunting.torque_reversals >= 10
    assert not out["implicit"].hunting.hunting and out["implicit"].hunting.encoder_flips == 0
    assert out["implicit"].steady_state_error <= 0.5 * q * (1 + 1e-9)


def test_item2_bad_input_is_a_clear_error(design, arm):
    with pytest.raises(InputError, match="scheme must be one of"):
        Sampling(rate=RATE, scheme="tustin")
    with pytest.raises(InputError, match="scheme must be one of"):
        discrete_controller(design, RATE, scheme="euler")
    with pytest.raises(InputError, match="`deadzone` must be 0"):
        simulate_design(design, sampling=Sampling(rate=RATE, scheme="implicit"), T=0.1,
                        compensation=Compensation(deadzone=0.01))  # fmt: skip
    with pytest.raises(InputError, match="`deadzone` must be 0"):
        discrete_controller(design, RATE, scheme="implicit", deadzone=0.01)
    # b <= 0: gains for which T is not SPR (b computed independently first)
    L = np.array([[-100.0], [80.0]])
    h = 0.01
    Ginv = np.linalg.inv(np.eye(2) - h * (arm.A - L @ arm.C))
    assert (np.array([-98.0, 1.0]) @ (h * Ginv @ arm.B.ravel())) < 0
    with pytest.raises(StructureError, match="not SPR"):
        implicit_matrices(arm.A, arm.B, arm.C, arm.E, L, [98.0], h)
    # 1 + b lambda <= 0: a compensator friction far steeper than the certified one, at 10 Hz
    steep = FrictionModel(StribeckBranch(Fs=5.0, Fc=0.1, vs=0.001))
    with pytest.raises(InputError, match="1 \\+ b lambda"):
        simulate_design(design, sampling=Sampling(rate=10.0, scheme="implicit"), T=1.0,
                        compensation=Compensation(model=steep))  # fmt: skip
    b10 = implicit_matrices(*_arrays(design, 0.1)).b
    assert 1.0 + b10 * steep.positive.sector_constant() <= 0.0


def test_item2_cli_simulate_and_sweep_take_the_scheme(tmp_path, capsys, design):
    code, out, err = run(capsys, "simulate", "--rate", "5000", "--quantize", "20000", "--scheme", "implicit",
                         "--T", "2")  # fmt: skip
    assert code == 0, err
    assert "implicit scheme" in out and "hunting                     no" in out
    code, out, err = run_usage(capsys, "simulate", "--rate", "5000", "--scheme", "tustin")
    assert code == 2 and "tustin" in err
    code, out, err = run(capsys, "simulate", "--rate", "5000", "--scheme", "implicit", "--deadzone", "0.01",
                         "--T", "0.1")  # fmt: skip
    assert code == 2 and err.count("\n") == 1 and "--deadzone must be 0" in err and "Traceback" not in err
    path = tmp_path / "d.json"
    path.write_text(design.to_json())
    sweep = ("sweep", "--design", str(path), "--rate", "5000", "--quantize", "20000", "--monte-carlo", "4",
             "--spread", "5", "--T", "2", "--json")  # fmt: skip
    code, out, err = run(capsys, *sweep, "--scheme", "implicit")
    assert code == 0, err
    data = json.loads(out)
    assert data["scheme"] == "implicit"
    code, out, err = run(capsys, *sweep, "--scheme", "zoh")
    zoh = json.loads(out)
    errors = [[w["steady_state_error"] for w in d["summary"]["worst"]] for d in (data, zoh)]
    assert errors[0] != errors[1]  # the scheme reached the sweep's runs


# --- item 3: the discrete certificate ---------------------------------------------------------------
RATES = np.logspace(1.0, 6.0, 11)  # 10 Hz to 1 MHz
PAIRS = 10_000


def _random_pairs(rng, design, h, count):
    """Plant and observer states, the held torque: velocities log-uniform over 1e-9..10 rad/s
    (to 1e3 rad/s at 10 Hz; both signs) so that plant and observer stick, slide, and switch at
    every rate."""
    k = float(design.k[0])
    top = 1.0 + max(0.0, math.log10(h * 1e3))  # slow rates stick wide: faster states slide there
    x1 = rng.uniform(-2.0, 2.0, count)
    x2 = rng.choice([-1.0, 1.0], count) * 10.0 ** rng.uniform(-9.0, top, count)
    xh1 = x1 + rng.normal(0.0, 1e-3, count) * 10.0 ** rng.uniform(-6.0, 0.0, count)
    vh = rng.choice([-1.0, 1.0], count) * 10.0 ** rng.uniform(-9.0, top, count)
    xh2 = vh - k * (x1 - xh1)  # the friction argument E xh + k (y - C xh) = vh
    u = rng.uniform(-3.0, 3.0, count)
    return np.column_stack([x1, x2]), np.column_stack([xh1, xh2]), u


@pytest.mark.parametrize("which", ["table2", "fast"])
def test_item3_contraction_of_the_implicit_error_map_on_random_set_valued_pairs(design, fast_design, which):
    """V(e+) <= V(e) / (1 + 2 beta h), V = e'Pe, on 1e4 random pairs per rate, 10 Hz to 1 MHz: the
    plant stepped by the independent backward Euler, the observer by frictobs' implicit step (and
    by the independent numpy map: the same e+); friction values anywhere in the set-valued graph,
    stiction included. Zero violations."""
    d = design if which == "table2" else fast_design
    p = d.plant
    P, beta = d.certificate.P, d.beta
    pos, neg = ind.branches(p.friction)
    rows = friction_rows(p.friction)
    rng = np.random.default_rng(1900 + (which == "fast"))
    worst = 0.0
    for rate in RATES:
        h = 1.0 / rate
        x, xh, u = _random_pairs(rng, d, h, PAIRS)
        xp, _, _, pstick = ind.plant_step(p.A, p.B, p.E, h, x, u, pos, neg)
        y = xp @ p.C.T
        mats = implicit_matrices(*_arrays(d, h))
        G, GB, GL, H = mats.flat()
        c0, c1 = branch_margins(p.friction, mats.b)
        kv, N = d.k.tolist(), d.N.ravel().tolist()
        xo = [0.0, 0.0]
        xh_new = np.empty_like(xh)
        vh_new = np.empty(PAIRS)
        for i in range(PAIRS):
            consts = (mats.b, 1.0 / mats.b, 1.0 / c0, 1.0 / c1, mats.theta, 1.0)
            _, _, vh_new[i] = implicit_step(G, GB, GL, H, kv, N, rows, *consts, xh[i].tolist(), y[i].tolist(),
                                            float(u[i]), xo)  # fmt: skip
            xh_new[i] = xo
        xh_ref, _, _, ostick = ind.observer_step(p.A, p.B, p.C, p.E, d.L, d.k, h, xh, y, u, pos, neg)
        assert np.max(np.abs(xh_new - xh_ref) / (1.0 + np.abs(xh_ref))) < 1e-8
        assert np.array_equal(vh_new == 0.0, ostick)
        # every combination of the set-valued graph is sampled at this rate
        for case in (pstick & ostick, pstick & ~ostick, ~pstick & ostick, ~pstick & ~ostick):
            assert case.mean() >= 0.0005, (rate, case.mean())  # at least 5 pairs of each
        e, ep = x - xh, xp - xh_new
        V = np.einsum("ij,jk,ik->i", e, P, e)
        Vp = np.einsum("ij,jk,ik->i", ep, P, ep)
        factor = contraction_factor(beta, h)
        assert factor == 1.0 / (1.0 + 2.0 * beta * h)
        slack = Vp - factor * V
        # rounding allowance: e = x - xh is a difference of states, each rounded to ~eps |x|, so
        # with delta = 64 eps (|x| + |xh| + |x+| + |xh+|) V moves by 2 |P| |e| delta + |P| delta^2
        size = np.abs(x).max(1) + np.abs(xh).max(1) + np.abs(xp).max(1) + np.abs(xh_new).max(1)
        delta = 64 * 2.2e-16 * size
        Pn = np.linalg.norm(P, 2)
        ne = np.linalg.norm(e, axis=1) + np.linalg.norm(ep, axis=1)
        tol = 1e-12 * V + 2 * Pn * ne * delta + Pn * delta**2
        assert np.count_nonzero(slack > tol) == 0, (rate, float(np.max(slack / V)))
        # the check can fail: the same factor in the Euclidean norm (P replaced by I) is violated
        E2, Ep2 = np.einsum("ij,ij->i", e, e), np.einsum("ij,ij->i", ep, ep)
        wrong = Ep2 - factor * E2
        assert np.count_nonzero(wrong > 1e-9 * E2) > 0, rate
        worst = max(worst, float(np.max((slack - tol) / V)))
    assert worst <= 0.0


def test_item3_synthesize_and_verify_report_the_factor_and_its_scope(capsys, design):
    p = design.plant
    cert = implicit_certificate(p.A, p.B, p.C, p.E, design.L, design.k, beta=design.beta, lam=design.lam,
                                rate=RATE)  # fmt: skip
    assert cert.factor == pytest.approx(1.0 / (1.0 + 2.0 * design.beta / RATE), rel=1e-15)
    assert cert.margin == pytest.approx(1.0 + design.lam * cert.b, rel=1e-15) and cert.margin > 0
    code, out, err = run(capsys, "verify", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9",
                         "--rate", "5000")  # fmt: skip
    assert code == 0, err
    line = next(ln for ln in out.splitlines() if ln.startswith("  implicit"))
    beta = float(next(ln for ln in out.splitlines() if ln.startswith("  certificate")).split("beta = ")[1]
                 .split(":")[0])  # fmt: skip
    factor = float(line.split(") = ")[1].split(" V(e)")[0])
    assert factor == pytest.approx(1.0 / (1.0 + 2.0 * beta / 5000.0), rel=1e-8)
    scope = next(ln for ln in out.splitlines() if ln.strip().startswith("scope"))
    assert "input-to-state" in scope and "error map" in scope
    code, out, err = run(capsys, "verify", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9",
                         "--rate", "5000", "--json")  # fmt: skip
    data = json.loads(out)
    assert data["implicit_certificate"]["factor"] == pytest.approx(factor, rel=1e-8)


# --- item 2: the export of the implicit scheme (C header and JSON) ----------------------------------
def _compile(tmp_path, header: str, flags: tuple[str, ...], prefix: str = "frictobs"):
    import shutil
    import subprocess

    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine: the header cannot be compiled here")
    (tmp_path / "ctl.h").write_text(header)
    (tmp_path / "main.c").write_text(
        '#include <stdio.h>\n#include <stdlib.h>\n#include "ctl.h"\n'
        f"int main(void)\n{{\n    {prefix}_state s;\n    double y;\n    {prefix}_reset(&s);\n"
        f'    while (scanf("%lf", &y) == 1) printf("%.17g\\n", {prefix}_step(&s, y));\n    return 0;\n}}\n'
    )
    cmd = [cc, *flags, "-Wall", "-Wextra", "-pedantic", "-Werror", "-O2", "main.c", "-o", "ctl", "-lm"]
    res = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr

    def run_c(ys):
        feed = "\n".join(f"{v:.17g}" for v in ys) + "\n"
        out = subprocess.run([str(tmp_path / "ctl")], input=feed, capture_output=True, text=True, timeout=60)
        assert out.returncode == 0, out.stderr
        return np.array([float(v) for v in out.stdout.split()])

    return run_c


@pytest.mark.parametrize("flags", [("-std=c99",), ("-std=gnu99", "-ffp-contract=off", "-D_GNU_SOURCE")])
def test_item2_c_header_of_the_implicit_scheme_equals_step_and_simulator_bit_for_bit(
    design, implicit_run, tmp_path, flags
):
    from frictobs.io.c_header import c_header

    r = implicit_run
    ctl = discrete_controller(design, RATE, xh0=FIG4_XHAT0, scheme="implicit")
    header = c_header(ctl, summary="implicit test")
    assert "frictobs_inclusion_" in header and "FROBS_PHI" not in header
    run_c = _compile(tmp_path, header, flags)
    ys = r.y_meas[:, 0]
    u_c = run_c(ys)
    assert u_c.size == ys.size == 50001
    assert np.array_equal(u_c, ctl.run(ys)), float(np.max(np.abs(u_c - ctl.run(ys))))
    assert np.array_equal(u_c, r.u)


def test_item2_implicit_header_with_a_prefix_and_a_rational_two_sided_friction(arm, tmp_path):
    """Another friction form (rational, delta = 2, viscous) and a prefix: still the step's torques."""
    from frictobs.io.c_header import c_header
    from frictobs.model.plant import Plant

    fr = FrictionModel(StribeckBranch(Fs=0.5, Fc=0.35, vs=0.1, delta=2.0, Fv=0.01, form="rational"),
                       StribeckBranch(Fs=0.45, Fc=0.3, vs=0.05, delta=1.5, Fv=0.0, form="exp"))  # fmt: skip
    plant = Plant(A=arm.A, B=arm.B, C=arm.C, E=arm.E, friction=fr, name="rational arm")
    d = arm_design(plant, 98.0, (100.0, 80.0))
    s = Sampling(rate=2000.0, quantize=20000, scheme="implicit")
    r = simulate_design(d, sampling=s, T=3.0)
    ctl = discrete_controller(d, 2000.0, xh0=FIG4_XHAT0, scheme="implicit")
    u_py = ctl.run(r.y_meas[:, 0])
    assert np.array_equal(u_py, r.u)
    run_c = _compile(tmp_path, c_header(ctl, prefix="axis1"), ("-std=c99",), prefix="axis1")
    u_c = run_c(r.y_meas[:, 0])
    # pow() of the C library may differ from numpy's in the last bit for delta != 1
    assert np.max(np.abs(u_c - u_py) / np.maximum(np.abs(u_py), 1e-300)) <= 1e-12
    assert np.any(r.v_hat > 0) and np.any(r.v_hat < 0) and np.any(r.v_hat == 0)


def test_item2_json_of_the_implicit_scheme_reloads_bit_for_bit(design, implicit_run, tmp_path, capsys):
    from frictobs.io.export import load_controller

    path = tmp_path / "d.json"
    path.write_text(design.to_json())
    out = tmp_path / "ctl.json"
    code, text, err = run(capsys, "export", "--design", str(path), "--rate", "5000", "--format", "json",
                          "--scheme", "implicit", "--out", str(out), "--xhat0", "-1.5", "0")  # fmt: skip
    assert code == 0, err
    assert "implicit scheme" in text
    data = json.loads(out.read_text())
    assert data["scheme"] == "implicit" and set(data["implicit"]) == {"h", "G", "GB", "GL", "H", "b", "theta"}
    imp = data["certificate"]["implicit_certificate"]
    assert imp["factor"] == pytest.approx(1.0 / (1.0 + 2.0 * design.beta / RATE), rel=1e-15)
    loaded = load_controller(out)
    assert loaded.scheme == "implicit"
    ys = implicit_run.y_meas[:, 0]
    assert np.array_equal(loaded.run(ys), implicit_run.u)
    data["implicit"]["G"] = [[1.0, 0.0]]
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(data))
    with pytest.raises(InputError, match=r"implicit\.G"):
        load_controller(bad)


def test_item2_the_servo_at_5khz_settles_with_the_implicit_scheme_and_hunts_with_zoh():
    """The issue's servo (J = 2.5e-4, A = [[0, 1], [0, -7.2]], B = [[0], [4000]], Fs 0.080 / 0.075,
    Fc 0.050 / 0.046, vs 0.02 / 0.025), certified with max_k = 2e4 and pole radius 1000: at 5 kHz
    with 2e4 counts the ZOH scheme hunts from every start, the implicit scheme from none and
    ends within half a count."""
    import frictobs
    from frictobs.model.plant import Plant
    from frictobs.simulation import simulate

    fr = FrictionModel(
        StribeckBranch(Fs=0.080, Fc=0.050, vs=0.02), StribeckBranch(Fs=0.075, Fc=0.046, vs=0.025)
    )
    plant = Plant(
        A=[[0.0, 1.0], [0.0, -7.2]], B=[[0.0], [4000.0]], C=[[1.0, 0.0]], E=[[0.0, 1.0]], friction=fr
    )
    design = frictobs.synthesize(plant, max_k=20000.0, max_pole_radius=1000.0)
    assert design.recheck().passed
    q = 2 * math.pi / 20000
    rng = np.random.default_rng(19)
    for _ in range(4):
        x0 = [rng.uniform(-math.pi / 2, math.pi / 2), rng.uniform(-1.0, 1.0)]
        m = {}
        for scheme in ("zoh", "implicit"):
            s = Sampling(rate=RATE, quantize=20000, scheme=scheme)
            m[scheme] = simulate(
                plant, gains=design.gains, x0=x0, xhat0=[0.0, 0.0], T=2.0, sampling=s
            ).metrics
        assert m["zoh"].hunting.hunting and m["zoh"].hunting.torque_reversals >= 100  # ~ 280 per s
        assert not m["implicit"].hunting.hunting and m["implicit"].hunting.encoder_flips == 0
        assert m["implicit"].steady_state_error <= 0.5 * q


def test_issue19_item2_table2_at_20khz_hunts_with_a_one_sample_stuck_compensation_and_not_with_theta(
    design, monkeypatch
):
    """The 20 kHz hunting of the implicit scheme, reproduced and removed: with the stuck
    compensation taking the observer's stiction estimate in one sample (theta = 1, the gain 1 / h
    integrator) Table II hunts at 20 kHz with the 2e4-count encoder; with theta = h omega,
    omega = 2 rho(A - L C), it settles within half a count."""
    from frictobs.controller import implicit

    rate, q = 20000.0, 2 * math.pi / 20000
    rho = float(np.max(np.abs(np.linalg.eigvals(design.plant.A - design.L @ design.plant.C))))
    mats = implicit_matrices(*_arrays(design, 1.0 / rate))
    assert mats.theta == pytest.approx(2.0 * rho / rate, rel=1e-12) and mats.theta < 0.02
    s = Sampling(rate=rate, quantize=20000, scheme="implicit")
    x0 = [0.6, -0.4]
    settled = simulate_design(design, sampling=s, T=10.0, x0=x0).metrics
    monkeypatch.setattr(implicit, "STUCK_BANDWIDTH", math.inf)
    assert implicit_matrices(*_arrays(design, 1.0 / rate)).theta == 1.0
    hunting = simulate_design(design, sampling=s, T=10.0, x0=x0).metrics
    assert hunting.hunting.hunting and hunting.hunting.torque_reversals / hunting.window >= 3.0
    assert not settled.hunting.hunting and settled.hunting.torque_reversals == 0
    assert settled.steady_state_error <= 0.5 * q


def test_issue19_item3_controller_system_runs_the_implicit_step_bit_for_bit_with_and_without_the_limit(
    design, implicit_run
):
    """python-control's run of ``controller_system(rate)`` (the implicit scheme, the default)
    returns the torques of ``DiscreteController`` (implicit) and of the simulator to the last
    bit: over 1 s of the recorded 5 kHz run (no limit) and over a run of the design limited to
    1 N m, which saturates for hundreds of samples (the observer fed the applied torque)."""
    control = pytest.importorskip("control")
    from frictobs.analysis.torque import limited_design

    K = 5001
    T = np.arange(K) / RATE
    ys = implicit_run.y_meas[:K, 0]
    sys_ = design.controller_system(RATE)
    assert sys_.nstates == 3 and sys_.dt == 1.0 / RATE
    resp = control.input_output_response(sys_, T, U=ys, X0=[*FIG4_XHAT0, 0.0])
    ctl = discrete_controller(design, RATE, xh0=FIG4_XHAT0, scheme="implicit")
    assert np.array_equal(resp.outputs, ctl.run(ys))
    assert np.array_equal(resp.outputs, implicit_run.u[:K])
    ctl.run(ys[:-1])  # the state at the last sample: the observer's after K - 1 steps, and u_prev
    assert np.array_equal(resp.states[:2, -1], ctl.state) and resp.states[2, -1] == resp.outputs[-2]

    limited = limited_design(design, 1.0)
    s = Sampling(rate=RATE, quantize=20000, scheme="implicit")
    r = simulate_design(limited, sampling=s, T=1.0)
    u_sys = control.input_output_response(
        limited.controller_system(RATE, scheme="implicit"), T, U=r.y_meas[:, 0], X0=[*FIG4_XHAT0, 0.0]
    ).outputs
    assert np.sum(np.abs(u_sys) == 1.0) > 100 and np.max(np.abs(u_sys)) == 1.0
    assert np.array_equal(u_sys, discrete_controller(limited, RATE, xh0=FIG4_XHAT0).run(r.y_meas[:, 0]))
    assert np.array_equal(u_sys, r.u)
    # the ZOH scheme stays available, and differs; a scheme needs a rate
    zoh = control.input_output_response(design.controller_system(RATE, scheme="zoh"), T, U=ys, X0=FIG4_XHAT0)
    assert zoh.states.shape[0] == 2 and not np.array_equal(zoh.outputs, resp.outputs)
    with pytest.raises(InputError, match="without rate"):
        design.controller_system(scheme="implicit")


def test_issue19_item2_the_default_is_implicit_and_the_420_hz_design_settles_with_it(arm, capsys):
    """The default scheme, chosen by ``benchmarks/bench_schemes.py``, is the implicit one, for
    discrete_controller, Sampling, controller_system and the command line. The R = 1000 design
    whose ZOH loop diverges at 420 Hz (tests/test_sampled.py) settles with it from the ZOH
    test's start (simulated), and ``synthesize --rate 420`` says so, naming the scheme and that
    its runs, not the linear loops, decide."""
    import frictobs
    from frictobs.controller.discrete import DEFAULT_SCHEME
    from frictobs.model.paper import PAPER_LAMBDA

    assert DEFAULT_SCHEME == "implicit"
    d = frictobs.synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=1000.0, binding=False)
    assert discrete_controller(d, 420.0).scheme == "implicit" == Sampling(rate=420.0).scheme
    zoh = simulate_design(d, sampling=Sampling(rate=420.0, scheme="zoh"), T=10.0).metrics
    implicit = simulate_design(d, sampling=Sampling(rate=420.0), T=10.0).metrics
    assert zoh.diverged and not implicit.diverged and implicit.steady_state_error < 1e-9
    argv = ("synthesize", "--lambda", "-2.572", "--max-pole-radius", "1000", "--rate", "420", "--no-knee")
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    line = next(ln for ln in out.splitlines() if ln.lstrip().startswith("sampled"))
    assert "OK at 420 Hz, implicit scheme: its simulated runs decide" in line and "all settle" in line


def test_issue19_item2_the_noise_rms_line_says_it_is_the_zoh_controllers(capsys):
    """The predicted noise RMS is that of the ZOH controller's linear loop: with the default
    (implicit) scheme the line says the implicit scheme's is not known, with ``--scheme zoh``
    it says nothing more; the predicted value is the same."""
    base = ("verify", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9", "--rate", "5000",
            "--quantize", "20000")  # fmt: skip
    lines = {}
    for extra in ((), ("--scheme", "zoh")):
        code, out, err = run(capsys, *base, *extra)
        assert code == 0, err
        lines[extra] = next(ln for ln in out.splitlines() if ln.lstrip().startswith("noise RMS"))
    assert lines[()].endswith("; the ZOH controller's loop: not known for the implicit scheme)")
    assert "not known" not in lines[("--scheme", "zoh")]
    assert lines[()].split("(|k|")[0] == lines[("--scheme", "zoh")].split("(|k|")[0]
    code, out, err = run(capsys, *base, "--json")
    assert code == 0, err
    lab = json.loads(out)["lab"]
    assert lab["noise_rms"]["controller_scheme"] == "zoh" and lab["sampled"]["scheme"] == "implicit"
