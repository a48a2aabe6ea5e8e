"""Reference tracking with feedforward (issue 20, item 3).

References share no code with the package: the trajectories' values are worked out by hand; the
feedforward of the arm is J a_r + Fv v_r from the paper's numbers; a friction-free arm is stepped
here with its own zero-order holds (scipy's expm on matrices built in this file), and its
tracking error against a ramp is the exact steady state of that linear discrete loop, solved
with numpy; the observer error of the continuous loop is expm((A - L C) t) e0; the metrics are
recomputed with numpy from the recorded series; the C header is compiled and fed the recorded
measurements and reference samples.
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest
from scipy.linalg import expm

from frictobs.controller.discrete import DiscreteController, discrete_controller
from frictobs.controller.reference import Reference
from frictobs.controller.tracking import feedforward, reference_torque, reference_torques, sample_reference
from frictobs.errors import DataError, InputError
from frictobs.io.c_header import c_header
from frictobs.model.friction import FrictionModel, StribeckBranch
from frictobs.model.paper import ARM_INERTIA, TABLE_I
from frictobs.model.plant import Plant, rotating_arm
from frictobs.model.problem import Gains
from frictobs.simulation import Recording, Sampling, simulate, simulate_design

from .c_runner import compile_and_run
from .cli_runner import run
from .sim_designs import arm_design

RATE = 5000.0
COUNTS = 20000.0


@pytest.fixture(scope="module")
def table2(arm):
    """Table II's observer (k = 98, L = [100, 80]) with a faster N = [-12.48, -1.065] (the poles -24,
    -20 of the default design), certified by hand (no solver)."""
    return arm_design(arm, 98.0, (100.0, 80.0), N=(-12.48, -1.065))


def _frictionless_arm() -> Plant:
    zero = StribeckBranch(Fs=0.0, Fc=0.0, vs=1.0, delta=2.0, Fv=0.0)
    J, fv = ARM_INERTIA, 0.3
    return Plant(A=[[0.0, 1.0], [0.0, -fv / J]], B=[[0.0], [1.0 / J]], C=[[1.0, 0.0]], E=[[0.0, 1.0]],
                 friction=FrictionModel(zero, zero), name="frictionless arm")  # fmt: skip


# -- the reference and the feedforward ------------------------------------------------------------
def test_issue20_item3_references_take_their_hand_computed_values():
    # S-curve of 0.5 rad, V = 0.5 rad/s, ACC = 2 rad/s^2: accelerate 0.25 s, cruise 0.75 s, brake 0.25 s
    p, v, a = Reference.parse("scurve:0.5,0.5,2").evaluate([0.1, 0.5, 1.2, 2.0])
    assert np.allclose(p, [0.01, 0.0625 + 0.125, 0.5 - 0.0025, 0.5], rtol=0, atol=1e-15)
    assert np.allclose(v, [0.2, 0.5, 0.1, 0.0], rtol=0, atol=1e-15)
    assert np.array_equal(a, [2.0, 0.0, -2.0, 0.0])
    # a short move never reaches V: triangular velocity, peak sqrt(A ACC) at sqrt(A / ACC)
    p, v, _ = Reference.scurve(-0.02, 1.0, 2.0).evaluate([0.1, 0.2])
    assert np.allclose(p, [-0.01, -0.02], atol=1e-15) and np.allclose(v, [-0.2, 0.0], atol=1e-15)
    # triangle between -0.1 and 0.1 at 0.2 rad/s (period 2 s), from 0 upwards
    p, v, a = Reference.triangle(0.1, 0.2).evaluate([0.25, 0.75, 1.75, 2.25])
    assert np.allclose(p, [0.05, 0.05, -0.05, 0.05], atol=1e-15)
    assert np.array_equal(v, [0.2, -0.2, 0.2, 0.2]) and not a.any()
    p, v, _ = Reference.parse("ramp:-0.3").evaluate([0.0, 2.0])
    assert np.array_equal(p, [0.0, -0.6]) and np.array_equal(v, [-0.3, -0.3])
    assert Reference.parse("step:0.4").start() == (0.0, 0.0)
    assert Reference.parse("triangle:0.1,0.2").start() == (0.0, 0.2)


def test_issue20_item3_reversals_and_their_windows_are_found():
    arm = rotating_arm()
    t = np.arange(0, 20001) / RATE  # 4 s
    smp = sample_reference(Reference.triangle(0.1, 0.2, reversal_window=0.05), arm, [-12.0, -1.0], t)
    assert smp.reversals == 4  # at 0.5, 1.5, 2.5, 3.5 s
    inside = t[smp.after_reversal]
    for t_rev in (0.5, 1.5, 2.5, 3.5):
        near = inside[(inside >= t_rev - 1e-9) & (inside <= t_rev + 0.06)]
        assert near.min() == pytest.approx(t_rev, abs=1.0 / RATE) and near.max() <= t_rev + 0.05 + 1e-12
    assert smp.moving.all()


def test_issue20_item3_feedforward_of_the_arm_is_inertia_times_acceleration_plus_viscous():
    arm = rotating_arm()
    fv = min(TABLE_I.positive.Fv, TABLE_I.negative.Fv)
    p, v, a = Reference.scurve(0.5, 0.5, 2.0).evaluate(np.linspace(0, 1.5, 31))
    uff = feedforward(arm, np.column_stack([p, v]), np.column_stack([v, a]))
    assert np.allclose(uff, ARM_INERTIA * a + fv * v, rtol=1e-13, atol=1e-15)
    N = [-12.48, -1.065]
    rho = reference_torques(np.array(N), np.column_stack([p, v]), uff)
    for i in range(p.size):  # the vectorised sums are the scalar ones, bit for bit
        assert rho[i] == reference_torque(N, [p[i], v[i]], uff[i])
        assert rho[i] == pytest.approx(uff[i] - (N[0] * p[i] + N[1] * v[i]), rel=1e-15, abs=1e-16)


def test_issue20_item3_bad_references_get_clear_errors(tmp_path):
    for bad, match in (
        ("scurve:0.5,0", "scurve takes 3"), ("scurve:0,1,1", "must not be 0"),
        ("scurve:1,-1,2", "V must be > 0"), ("triangle:0.1,0", "V must be > 0"),
        ("ramp:x", "must be numbers"), ("sine:1", "not understood"), ("step:nan", "finite"),
        (3.0, "Reference or a text"),
    ):  # fmt: skip
        with pytest.raises(InputError, match=match):
            Reference.parse(bad)
    with pytest.raises(InputError, match="reversal_window"):
        Reference.triangle(0.1, 0.2, reversal_window=0.0)
    f = tmp_path / "ref.csv"
    for text, match in (
        ("t,x_r\n0,0\n0,1\n", "strictly increasing"), ("t,x_r\n0,0\n1,a\n", "line 3"),
        ("0,0,0,0,0\n", "5 columns"), ("# only a comment\n", "no rows"),
        ("0,0\n1,1,1\n", "the first row has 2"),
    ):  # fmt: skip
        f.write_text(text)
        with pytest.raises(DataError, match=match):
            Reference.parse(str(f))
    with pytest.raises(DataError, match="cannot read"):
        Reference.parse(str(tmp_path / "missing.csv"))
    other = Plant(A=[[-1.0, 1.0], [0.0, -2.0]], B=[[0.0], [1.0]], C=[[1.0, 0.0]], E=[[0.0, 1.0]],
                  friction=TABLE_I)  # fmt: skip
    with pytest.raises(InputError, match="state is \\(position, velocity\\)"):
        sample_reference(Reference.ramp(1.0), other, [1.0, 1.0], np.zeros(3))


def test_issue20_item3_csv_table_interpolates_and_differentiates(tmp_path):
    t = np.linspace(0.0, 1.5, 1501)
    p = Reference.scurve(0.5, 0.5, 2.0).evaluate(t)[0]
    f = tmp_path / "move.csv"
    f.write_text("# a move\nt,x_r\n" + "".join(f"{a_:.17g},{b:.17g}\n" for a_, b in zip(t, p, strict=True)))
    ref = Reference.parse(str(f))
    tt = np.array([0.1005, 0.6, 1.1])
    pt, vt, _ = ref.evaluate(tt)
    p0, v0, _ = Reference.scurve(0.5, 0.5, 2.0).evaluate(tt)
    assert np.allclose(pt, p0, atol=2e-7) and np.allclose(vt, v0, atol=2e-3)
    pt, vt, at = ref.evaluate([-1.0, 5.0])  # outside the table: the end positions at rest
    assert np.allclose(pt, [0.0, 0.5], atol=1e-12) and not vt.any() and not at.any()
    full = tmp_path / "full.csv"
    full.write_text("0,0,1,0\n1,1,1,0\n")
    assert np.array_equal(Reference.parse(str(full)).evaluate([0.5])[1], [1.0])


# -- the closed loop against independent references -------------------------------------------------
def _zoh(A, B, h):
    M = np.zeros((A.shape[0] + B.shape[1],) * 2)
    M[: A.shape[0], : A.shape[0]], M[: A.shape[0], A.shape[0] :] = A * h, B * h
    ex = expm(M)
    return ex[: A.shape[0], : A.shape[0]], ex[: A.shape[0], A.shape[0] :]


def test_issue20_item3_linear_ramp_error_is_the_exact_discrete_steady_state_and_the_stepping_matches():
    """A friction-free arm, sampled at 1 kHz without compensation (F = 0): the loop is linear,
    x_{k+1} = Phi x + Gam u, u = N xh + rho, xh_{k+1} = Phio xh + Gamo y + GamBo rho, and a ramp's
    error tends to the fixed point of the deviation dynamics (computed here with numpy)."""
    plant = _frictionless_arm()
    A, B, C = plant.A, plant.B, plant.C
    L = np.array([[60.0], [900.0]])
    N = np.array([[-15.0, -2.0]])
    V, Ts = 0.3, 1e-3
    r = simulate(plant, gains=Gains(L=L, k=[50.0], N=N), reference=Reference.ramp(V), T=3.0,
                 sampling=Sampling(rate=1000.0, scheme="zoh"), compensation=False)  # fmt: skip
    assert r.setup.reference["kind"] == "ramp" and np.array_equal(r.x[0], [0.0, V])
    # a separately written stepping of the same loop
    Phi, Gam = _zoh(A, B, Ts)
    Ao = A + B @ N - L @ C
    Phio, Gamo = _zoh(Ao, L, Ts)
    _, GamBo = _zoh(Ao, B, Ts)
    fv = -A[1, 1] * ARM_INERTIA
    x, xh = np.array([0.0, V]), np.array([0.0, V])
    xs = []
    for k in range(r.t.size):
        xr = np.array([V * k * Ts, V])
        rho = fv * V - (N @ xr).item()
        xs.append(x.copy())
        u = (N @ xh).item() + rho
        x, xh = Phi @ x + Gam.ravel() * u, Phio @ xh + Gamo.ravel() * (C @ x).item() + GamBo.ravel() * rho
    xs = np.array(xs)
    assert np.max(np.abs(xs - r.x)) < 1e-11
    # the exact steady state of the deviations d = x - x_r, q = xh - x_r: [d; q] = M [d; q] + f
    xr0, xr1 = np.array([0.0, V]), np.array([V * Ts, V])
    M = np.block([[Phi, Gam @ N], [Gamo @ C, Phio]])
    f_obs = Phio @ xr0 + Gamo.ravel() * (C @ xr0).item() + GamBo.ravel() * (fv * V - (N @ xr0).item()) - xr1
    f_pl = Phi @ xr0 + Gam.ravel() * fv * V - xr1  # zero: x_r is a trajectory of the plant
    assert np.max(np.abs(f_pl)) < 1e-15
    dq = np.linalg.solve(np.eye(4) - M, np.concatenate([f_pl, f_obs]))
    e_end = r.tracking_error[-1]
    assert abs(dq[0]) > 1e-5  # a real lag of the held measurement, not zero by symmetry
    assert e_end == pytest.approx(dq[0], rel=1e-6)
    t = r.metrics.tracking
    assert t.reversals == 0 and t.reversal_error is None and t.stuck_time == 0.0


def test_issue20_item3_observer_error_is_unchanged_by_the_reference():
    """Continuous time, friction-free: e' = (A - L C) e whatever the torque (eq. 13 has no u)."""
    plant = _frictionless_arm()
    L = np.array([[60.0], [900.0]])
    gains = Gains(L=L, k=[50.0], N=[[-15.0, -2.0]])
    x0, xh0 = [0.01, 0.3], [0.0, 0.25]
    rec = Recording(every=100)
    ref = simulate(plant, gains=gains, reference="triangle:0.1,0.3", x0=x0, xhat0=xh0, T=2.0, recording=rec,
                   compensation=False)  # fmt: skip
    reg = simulate(plant, gains=gains, x0=x0, xhat0=xh0, T=2.0, recording=rec, compensation=False)
    Aeo = plant.A - L @ plant.C
    e0 = np.subtract(x0, xh0)
    closed = np.array([expm(Aeo * t) @ e0 for t in ref.t])
    assert np.max(np.abs(ref.e - closed)) < 1e-9 * np.abs(e0).max()
    assert np.max(np.abs(ref.e - reg.e)) < 1e-12
    assert np.max(np.abs(ref.x - reg.x)) > 0.05  # while the plants moved differently


def test_issue20_item3_theorem1_envelope_holds_along_a_triangle_with_stiction(table2):
    r = simulate_design(table2, reference="triangle:0.05,0.2", T=2.0, x0=[0.0, 0.2], xhat0=[0.02, 0.0])
    m = r.metrics
    assert m.envelope_ok is True and m.envelope_not_checked == ""
    bound = table2.alpha * np.linalg.norm([0.02 - 0.0, 0.2]) * np.exp(-table2.beta * r.t)
    assert np.all(np.linalg.norm(r.e, axis=1) <= bound * (1 + 1e-9) + 1e-12)  # numpy, from the series
    assert m.tracking.reversals == 4 and m.tracking.max_error < 0.05


def test_issue20_item3_metrics_are_the_recorded_series_recomputed(table2):
    ref = Reference.triangle(0.05, 0.2, reversal_window=0.08)
    for comp in (True, False):
        r = simulate_design(table2, reference=ref, T=1.0, sampling=Sampling(rate=RATE, quantize=COUNTS),
                            compensation=comp)  # fmt: skip
        assert r.setup.record_every == 1
        e = r.tracking_error[:-1]  # samples t_k < T
        t = r.metrics.tracking
        assert t.max_error == np.max(np.abs(e))
        assert t.rms_error == pytest.approx(math.sqrt(np.mean(e * e)), rel=1e-12)
        vr = r.x_ref[:-1, 1]
        rev_t = r.t[1:-1][np.sign(vr[1:]) != np.sign(vr[:-1])]
        win = np.zeros(e.size, bool)
        for tr in rev_t:
            win |= (r.t[:-1] >= tr - 1e-12) & (r.t[:-1] - tr <= 0.08)
        assert t.reversals == rev_t.size == 2 and t.reversal_error == np.max(np.abs(e[win]))
        stuck = np.count_nonzero((r.mode[:-1] == 0) & (vr != 0.0)) / RATE
        # the kernel counts the mode at the start of each sample; the record the mode after it
        assert abs(t.stuck_time - stuck) <= 3.0 / RATE + 1e-12
    assert t.stuck_time > 0.2  # without compensation the arm sticks at the reversals


@pytest.mark.parametrize("limit", [None, 0.7])
@pytest.mark.parametrize("scheme", ["zoh", "implicit"])
def test_issue20_item3_kernel_step_and_c_header_agree_bit_for_bit_on_a_5khz_tracking_run(
    table2, scheme, limit, tmp_path
):
    from frictobs.analysis.torque import limited_design

    d = limited_design(table2, limit)
    ref = Reference.triangle(0.05, 0.2)
    samp = Sampling(rate=RATE, quantize=COUNTS, scheme=scheme)
    r = simulate_design(d, reference=ref, T=1.0, sampling=samp)
    assert r.metrics.tracking.reversals == 2 and r.metrics.tracking.max_error < 0.02
    assert (r.metrics.time_saturated > 0.0) == (limit is not None)  # the limited run saturates
    smp = sample_reference(ref, d.plant, d.N.ravel(), r.t)
    assert np.array_equal(smp.xr, r.x_ref)
    ctl = discrete_controller(d, RATE, xh0=r.setup.xhat0, scheme=scheme, tracking=True)
    ys = r.y_meas[:, 0]
    u_py = ctl.run(ys, xr=smp.xr, uff=smp.uff)
    assert np.array_equal(u_py[:-1], r.u[:-1])  # the kernel's torque, bit for bit
    again = DiscreteController.from_dict(json.loads(json.dumps(ctl.to_dict())))
    assert again.tracking and np.array_equal(again.run(ys, xr=smp.xr, uff=smp.uff), u_py)
    main = (
        '#include <stdio.h>\n#include "ctl.h"\n'
        "int main(void)\n{\n    frictobs_state s;\n    double y, xr[2], uff;\n    frictobs_reset(&s);\n"
        '    while (scanf("%lf %lf %lf %lf", &y, &xr[0], &xr[1], &uff) == 4)\n'
        '        printf("%.17g\\n", frictobs_step(&s, y, xr, uff));\n    return 0;\n}\n'
    )
    feed = "".join(
        f"{a:.17g} {b:.17g} {c:.17g} {d:.17g}\n" for a, (b, c), d in zip(ys, smp.xr, smp.uff, strict=True)
    )
    u_c = compile_and_run(tmp_path, c_header(ctl), main, feed, extra=("-ffp-contract=off",))
    assert np.array_equal(u_c, u_py)


def test_issue20_item3_tracking_controller_at_a_zero_reference_is_the_regulator(table2):
    ys = np.concatenate([np.linspace(-0.5, 0.0, 400), np.zeros(100)])
    for scheme in ("zoh", "implicit"):
        plain = discrete_controller(table2, RATE, scheme=scheme).run(ys)
        tr = discrete_controller(table2, RATE, scheme=scheme, tracking=True)
        assert np.array_equal(tr.run(ys, xr=np.zeros((ys.size, 2)), uff=np.zeros(ys.size)), plain)
    h = c_header(discrete_controller(table2, RATE))
    assert "uff" not in h and "FROBS_GAMB" not in h  # the regulator's header is unchanged
    with pytest.raises(InputError, match="built without tracking"):
        discrete_controller(table2, RATE).step(0.0, reference=([0.0, 0.0], 0.0))
    with pytest.raises(InputError, match="2 finite x_r"):
        discrete_controller(table2, RATE, tracking=True).step(0.0, reference=([0.0], 0.0))


def test_issue20_item3_controller_system_takes_the_reference_input(table2):
    pytest.importorskip("control")
    ref = Reference.scurve(0.2, 0.4, 4.0)
    t = np.arange(600) / RATE
    smp = sample_reference(ref, table2.plant, table2.N.ravel(), t)
    ys = np.round(smp.xr[:, 0] * 0.97 / 3e-4) * 3e-4  # a lagging, quantised position
    for scheme in ("zoh", "implicit"):  # the implicit system's states: xh, u_prev, rho_prev
        sys_ = table2.controller_system(rate=RATE, scheme=scheme, tracking=True)
        assert sys_.ninputs == 4 and sys_.input_labels == ["y", "xr[0]", "xr[1]", "uff"]
        x = np.zeros(sys_.nstates)
        u_sys = []
        for y, xr, uff in zip(ys, smp.xr, smp.uff, strict=True):
            inp = np.array([y, *xr, uff])
            u_sys.append(float(sys_._out(0.0, x, inp)[0]))
            x = sys_._rhs(0.0, x, inp)
        ctl = discrete_controller(table2, RATE, scheme=scheme, tracking=True)
        assert np.array_equal(np.array(u_sys), ctl.run(ys, xr=smp.xr, uff=smp.uff)), scheme
    # continuous time: xh' = (A + B N - L C) xh + L y + B rho, written out here
    cont = table2.controller_system(tracking=True)
    p, N = table2.plant, table2.N
    xh, y, xr, uff = np.array([0.01, 0.2]), 0.013, np.array([0.02, 0.25]), 0.3
    rho = uff - (N @ xr).item()
    want = (p.A + p.B @ N - table2.L @ p.C) @ xh + table2.L.ravel() * y + p.B.ravel() * rho
    got = cont._rhs(0.0, xh, np.array([y, *xr, uff]))
    assert np.allclose(got, want, rtol=1e-13, atol=1e-12)


# -- the comparison: compensation against none and against velocity feedback only -----------------
def test_issue20_item3_compensation_removes_the_quadrant_glitch_that_the_others_show(table2):
    samp = Sampling(rate=RATE, quantize=COUNTS, scheme="zoh")  # the velocity-only one is a ZOH controller
    ref = Reference.triangle(0.05, 0.2)
    runs = {
        "comp": simulate_design(table2, reference=ref, T=1.0, sampling=samp),
        "none": simulate_design(table2, reference=ref, T=1.0, sampling=samp, compensation=False),
        "velocity": simulate_design(table2, reference=ref, T=1.0, sampling=samp, compensation=False,
                                    feedback="difference"),
    }  # fmt: skip
    t = {k: r.metrics.tracking for k, r in runs.items()}
    assert runs["velocity"].setup.feedback == "difference"
    assert t["comp"].reversal_error < 0.3 * min(t["none"].reversal_error, t["velocity"].reversal_error)
    assert t["comp"].rms_error < 0.3 * min(t["none"].rms_error, t["velocity"].rms_error)
    assert t["comp"].stuck_time < 0.01 < t["none"].stuck_time
    with pytest.raises(InputError, match="without compensation"):
        simulate_design(table2, reference=ref, T=0.1, sampling=samp, feedback="difference")
    with pytest.raises(InputError, match="give a rate"):
        simulate_design(table2, reference=ref, T=0.1, compensation=False, feedback="difference")


# -- the command line ---------------------------------------------------------------------------------
def test_issue20_item3_cli_simulate_reports_the_tracking_error(capsys, tmp_path):
    d = tmp_path / "d.json"
    d.write_text(arm_design(rotating_arm(), 98.0, (100.0, 80.0), N=(-12.48, -1.065)).to_json())
    code, out, err = run(capsys, "simulate", "--design", str(d), "--rate", "5000", "--quantize", "20000",
                         "--reference", "triangle:0.05,0.2", "--T", "0.6", "--compare", "--json",
                         "--progress", "off")  # fmt: skip
    assert code == 0, err
    data = json.loads(out)
    assert data["tracking"]["reversals"] == 1 and data["setup"]["reference"]["kind"] == "triangle"
    assert data["compared"]["compensation"] is False and data["velocity_feedback_only"]["tracking"]
    assert data["units"]["tracking.max_error"] == "rad"
    code, out, err = run(capsys, "simulate", "--design", str(d), "--reference", "scurve:0.1,0.5,2",
                         "--T", "0.3", "--progress", "off")  # fmt: skip
    assert code == 0 and "tracking scurve:0.1,0.5,2 (simulated)" in out and "steady-state error" not in out
    for argv, match in (
        (["--reference", "sine:1"], "not understood"), (["--compare"], "give --reference"),
        (["--velocity-feedback-only"], "give --rate"),
    ):  # fmt: skip
        code, out, err = run(capsys, "simulate", "--design", str(d), "--T", "0.1", *argv)
        assert code == 2 and match in err and "Traceback" not in err and len(err.strip().splitlines()) == 1


def test_issue20_item3_sweep_with_a_reference_has_the_tracking_columns(table2, capsys):
    from frictobs.sweep import SweepSpec, parse_axis, sweep

    spec = SweepSpec(axes=(parse_axis("scale=1:1.5:2"),))
    res = sweep(table2.plant, spec, gains=table2.gains, T=0.4, reference=Reference.triangle(0.02, 0.2),
                sampling=Sampling(rate=2000.0), progress=False)  # fmt: skip
    cols = res.columns
    assert cols["tracking_max_error"].shape == (2,)
    single = simulate(table2.plant, gains=table2.gains, reference=Reference.triangle(0.02, 0.2), T=0.4,
                      sampling=Sampling(rate=2000.0))  # fmt: skip
    t = single.metrics.tracking
    # the nominal member (scale 1) is the single run, bit for bit; 1.5 times the friction tracks worse
    assert cols["tracking_max_error"][0] == t.max_error and cols["tracking_rms_error"][0] == t.rms_error
    assert cols["tracking_reversal_error"][0] == t.reversal_error
    assert cols["tracking_rms_error"][1] > cols["tracking_rms_error"][0]
    code, out, err = run(capsys, "sweep", "--k", "98", "--L", "100", "80", "--N", "-12.48", "-1.065",
                         "--vary", "scale=1:1.5:2", "--T", "0.4", "--rate", "2000",
                         "--reference", "triangle:0.02,0.2", "--quiet")  # fmt: skip
    assert code == 0, err
    assert "following triangle:0.02,0.2" in out
    assert f"tracking     error max over runs {max(cols['tracking_max_error']):.3e} rad" in out


def test_issue20_item3_csv_series_end_with_the_reference(table2, tmp_path):
    r = simulate_design(table2, reference="ramp:0.1", T=0.05)
    path = r.write_csv(tmp_path / "run.csv")
    header = path.read_text().splitlines()[0].split(",")
    assert header[-3:] == ["mode", "x_ref1", "x_ref2"]
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert np.array_equal(data[:, -2:], r.x_ref) and np.array_equal(data[:, -2], 0.1 * r.t)


@pytest.mark.parametrize("scheme", [None, "zoh", "implicit"])
def test_issue20_item3_a_zero_reference_is_the_regulation_run_bit_for_bit(scheme):
    """Through the tracking path (rho = 0 at every sample) the run is the regulation run, to the
    last bit (continuous mode and both sampled schemes)."""
    arm = rotating_arm()
    gains = Gains(L=[[100.0], [80.0]], k=[98.0], N=[[-12.48, -1.065]])
    samp = None if scheme is None else Sampling(rate=RATE, quantize=COUNTS, scheme=scheme)
    start = {"x0": [-0.3, 0.0], "xhat0": [-0.29, 0.0], "T": 0.5, "sampling": samp}
    reg = simulate(arm, gains=gains, **start)
    zero = simulate(arm, gains=gains, reference="step:0", **start)
    assert (
        np.array_equal(reg.x, zero.x)
        and np.array_equal(reg.xhat, zero.xhat)
        and np.array_equal(reg.u, zero.u)
    )
    assert zero.metrics.tracking.max_error == np.max(np.abs(reg.x[:-1, 0])) and reg.metrics.tracking is None


@pytest.mark.slow
def test_issue20_item3_default_design_triangle_and_scurve_at_5khz(capsys, tmp_path):
    """The issue's runs: `synthesize --lambda -2.572` (the solver), a +-0.1 rad, 0.2 rad/s
    triangle and a 0.5 rad S-curve at 5 kHz with 2e4 counts; the compensated controller tracks
    several times better than both comparisons (simulated)."""
    design = tmp_path / "arm.json"
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572", "--no-knee", "--out", str(design))
    assert code == 0, err
    # (scheme, max-error ratio, stuck-time ceiling [s]): the implicit scheme's stuck observer ramps
    # its compensation through a reversal at the rate theta, the ZOH one in a sample
    cases = (("zoh", 0.2, 0.01), ("implicit", 0.3, 0.05))
    for (ref, T), (scheme, ratio, stuck) in itertools.product(
        (("triangle:0.1,0.2", "4"), ("scurve:0.5,0.5,2", "3")), cases
    ):
        code, out, err = run(capsys, "simulate", "--design", str(design), "--rate", "5000", "--quantize",
                             "20000", "--reference", ref, "--T", T, "--compare", "--json", "--progress",
                             "off", "--scheme", scheme)  # fmt: skip
        assert code == 0, err
        data = json.loads(out)
        mine, none, vel = (
            data["tracking"],
            data["compared"]["tracking"],
            data["velocity_feedback_only"]["tracking"],
        )
        assert mine["max_error"] < ratio * min(none["max_error"], vel["max_error"]), (ref, scheme)
        assert mine["rms_error"] < 0.1 * min(none["rms_error"], vel["rms_error"]), (ref, scheme)
        assert mine["stuck_time"] < stuck < min(none["stuck_time"], vel["stuck_time"]), (ref, scheme)
