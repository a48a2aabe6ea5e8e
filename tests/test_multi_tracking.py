"""Issue 22 item 4: tracking a reference with p friction elements (issue 20 item 3 for p > 1).

What is proven, re-derived and pinned here:

* the reference state and the feedforward of the XY stage against their closed forms written
  here from the plant file's stated parameters (x_r = [p_X, v_X, p_Y, v_Y], u_ff = M a + Fv v per
  axis), the reference torques rho = u_ff - N x_r with numpy, the residual 0;
* the observer error unchanged by a reference: friction-free, the recorded e equals the
  backward-Euler error map (I - h (A - L C))^-k e0 (numpy), with and without a reference, while
  the plants moved differently, and approaches expm((A - L C) t) e0; with stiction, every recorded
  step obeys e+ = (I - h (A - L C))^-1 (e - h B (f - fh)), in which u does not appear;
* the simulation kernel's sampled torques against MultiDiscreteController.step(y,
  reference=(x_r, u_ff)) on the run's own measurements, bit for bit (both backends);
* the tracking metrics re-counted from a run recorded at every step;
* the XY stage following a triangle (X +-10 mm at 20 mm/s) and an S-curve (Y 5 mm), compensated
  against not, continuous and at 5 kHz behind 1 um scales (simulated; regression pins);
* the refusals (a plant whose reference state is not defined, wrong counts, bad samples).
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from scipy.linalg import expm

from frictobs.controller.multi import multi_discrete_controller
from frictobs.controller.multi_tracking import reference_map, sample_multi_reference
from frictobs.errors import InputError
from frictobs.io.c_header_multi import multi_c_header
from frictobs.model.friction import FrictionModel
from frictobs.model.multi import load_multi_plant, two_mass_drive
from frictobs.simulation.multi import simulate_multi
from frictobs.synthesis.multi import synthesize_multi
from frictobs.synthesis.multi_feedback import default_poles_multi, place_multi
from tests.c_runner import MULTI_TRACKING_MAIN, compile_and_run

from .cli_runner import run

XY = Path(__file__).resolve().parent.parent / "examples" / "xy_stage.toml"
REFS = ["triangle:0.01,0.02", "scurve:0.005,0.01,0.1"]  # X +-10 mm at 20 mm/s; Y 5 mm rest to rest
M_X, FV_X, M_Y, FV_Y = 11.0, 50.0, 3.0, 30.0  # the plant file's stated parameters [kg, N s/m]


@pytest.fixture(scope="module")
def xy():
    plant = load_multi_plant(XY)
    design = synthesize_multi(plant)
    N = place_multi(plant, default_poles_multi(plant.n, 20.0)).N
    return plant, design, N


def _closed_form(t):
    """Triangle and S-curve written from their definitions: (p, v, a) of X and Y at t."""
    q = 0.01 / 0.02
    tau = np.mod(t, 4 * q)
    pX = np.where(
        tau < q, 0.02 * tau, np.where(tau < 3 * q, 0.01 - 0.02 * (tau - q), -0.01 + 0.02 * (tau - 3 * q))
    )
    vX = np.where((tau >= q) & (tau < 3 * q), -0.02, 0.02)
    ta, tc = 0.1, (0.005 - 0.01**2 / 0.1) / 0.01  # 0.1 s at 0.1 m/s^2 to 10 mm/s, cruise 0.4 s
    Tm = 2 * ta + tc
    pY = np.select(
        [t < ta, t < ta + tc, t < Tm],
        [0.05 * t**2, 0.0005 + 0.01 * (t - ta), 0.005 - 0.05 * (Tm - t) ** 2],
        0.005,
    )
    vY = np.select([t < ta, t < ta + tc, t < Tm], [0.1 * t, 0.01, 0.1 * (Tm - t)], 0.0)
    aY = np.select([t < ta, t < ta + tc, t < Tm], [0.1, 0.0, -0.1], 0.0)
    return pX, vX, np.zeros_like(t), pY, vY, aY


def test_issue22_item4_tracking_reference_state_and_feedforward_closed_form(xy):
    plant, _, N = xy
    t = (np.arange(2000) + 0.5) * 1.25e-3  # no sample on a switching time (0.1, 0.5, 0.6 s, ...)
    s = sample_multi_reference(REFS, plant, N, t)
    pX, vX, aX, pY, vY, aY = _closed_form(t)
    assert np.max(np.abs(s.xr - np.column_stack([pX, vX, pY, vY]))) < 1e-12
    assert np.max(np.abs(s.yr - np.column_stack([pX, pY]))) < 1e-12
    uff = np.column_stack([M_X * aX + FV_X * vX, M_Y * aY + FV_Y * vY])
    assert np.max(np.abs(s.uff - uff)) < 1e-9  # N (forces of ~1 N)
    assert s.residual < 1e-12  # the stage can follow both references exactly
    assert np.max(np.abs(s.rho - (uff - s.xr @ N.T))) < 1e-9
    assert s.reversals == (2, 0)  # X reverses at 0.5 and 1.5 s within t < 2.5 s
    assert np.array_equal(s.moving[:, 1], vY != 0.0)


def test_issue22_item4_tracking_observer_error_unchanged_frictionless(xy):
    plant, design, N = xy
    free = dataclasses.replace(plant, frictions=(FrictionModel.coulomb(0.0),) * 2)
    d = dataclasses.replace(design, plant=free)
    x0, xh0 = [0.001, 0.0, -0.002, 0.0], [0.0, 0.0, 0.0, 0.0]
    h = 1e-4
    kw = dict(x0=x0, xh0=xh0, t_end=0.5, dt=h, record_every=50, backend="numba")
    a = simulate_multi(d, N, reference=REFS, **kw)
    b = simulate_multi(d, N, **kw)
    e_a, e_b = a.x - a.xh, b.x - b.xh
    e0 = np.subtract(x0, xh0)
    Go = np.linalg.inv(np.eye(4) - h * (plant.A - design.L @ plant.C))
    disc = np.array([np.linalg.matrix_power(Go, round(t / h)) @ e0 for t in a.t])
    assert np.max(np.abs(e_a - disc)) < 1e-12 * np.abs(e0).max() * 1e3
    assert np.max(np.abs(e_a - e_b)) < 1e-12
    assert np.max(np.abs(a.x - b.x)) > 5e-3  # while the stages moved differently (the triangle)
    closed = np.array([expm((plant.A - design.L @ plant.C) * t) @ e0 for t in a.t])
    assert np.max(np.abs(e_a - closed)) < 0.02 * np.abs(closed).max()  # backward Euler, first order in h


def test_issue22_item4_tracking_observer_error_map_with_stiction(xy):
    plant, design, N = xy
    h = 1e-4
    r = simulate_multi(design, N, x0=[0.0, 0.02, 0.0, 0.0], xh0=[0.0005, 0.0, -0.0005, 0.0], t_end=0.3, dt=h,
                       record_every=1, reference=REFS, backend="numba")  # fmt: skip
    e = r.x - r.xh
    Go = np.linalg.inv(np.eye(4) - h * (plant.A - design.L @ plant.C))
    B = plant.B
    pred = (Go @ (e[:-1] - h * (r.f[1:] - r.fh[1:]) @ B.T).T).T
    assert np.max(np.abs(pred - e[1:])) < 1e-12
    assert np.max(np.abs(r.u)) > 20.0  # the torques were not small
    assert r.envelope_proven and r.envelope_respected


@pytest.mark.parametrize("backend", ["numba", "python"])
def test_issue22_item4_tracking_kernel_equals_controller_bit_for_bit(xy, backend):
    plant, design, N = xy
    T = 1.0 if backend == "numba" else 0.04
    x0 = [0.0, 0.02, 0.0, 0.0]
    r = simulate_multi(design, N, x0=x0, xh0=x0, t_end=T, dt=1e-4, rate=5000, quantize=1e6,
                       max_torque=[200.0, 60.0], reference=REFS, backend=backend)  # fmt: skip
    smp = sample_multi_reference(REFS, plant, N, np.arange(r.sample_y.shape[0]) / 5000.0)
    ctl = multi_discrete_controller(design, N, 5000, xh0=x0, max_torque=[200.0, 60.0])
    us = np.array(
        [ctl.step(y, reference=(xr, uf)) for y, xr, uf in zip(r.sample_y, smp.xr, smp.uff, strict=True)]
    )
    assert np.array_equal(us, r.sample_u)
    assert np.array_equal(ctl.run(r.sample_y, xr=smp.xr, uff=smp.uff), r.sample_u)
    ctl.reset()
    plain = np.array([ctl.step(y) for y in r.sample_y])
    assert np.max(np.abs(plain - us)) > 1.0  # the reference torques did enter


def test_issue22_item4_tracking_metrics_recounted(xy):
    plant, design, N = xy
    x0 = [0.0, 0.02, 0.0, 0.0]
    r = simulate_multi(design, N, x0=x0, xh0=x0, t_end=1.0, dt=1e-4, record_every=1, reference=REFS,
                       compensation=False)  # fmt: skip
    smp = sample_multi_reference(REFS, plant, N, r.t)
    err = (r.x @ plant.C.T - smp.yr)[:-1]  # the samples t_k < T
    tr = r.tracking
    for i in range(2):
        assert tr.outputs[i].max_error == np.max(np.abs(err[:, i]))
        assert tr.outputs[i].rms_error == pytest.approx(math.sqrt(np.mean(err[:, i] ** 2)), rel=1e-12)
    v = r.x @ plant.E.T
    stuck = [1e-4 * np.count_nonzero((v[:-1, i] == 0.0) & smp.moving[:-1, i]) for i in range(2)]
    assert tr.stuck_time == pytest.approx(stuck, rel=1e-9, abs=1e-12)
    assert tr.outputs[1].max_error == pytest.approx(0.005)  # the Y axis never broke away (0.005 m asked)


@pytest.mark.parametrize("sampled", [False, True])
def test_issue22_item4_tracking_xy_stage_compensated_vs_not(xy, sampled):
    """Simulated: the compensation cuts the X triangle's error by more than 4 and Y's by more
    than 50 (uncompensated, Y never breaks away); regression pins of these runs."""
    _, design, N = xy
    x0 = [0.0, 0.02, 0.0, 0.0]
    kw = dict(rate=5000, quantize=1e6) if sampled else {}
    on = simulate_multi(design, N, x0=x0, xh0=x0, t_end=2.0, dt=1e-4, reference=REFS, **kw).tracking
    off = simulate_multi(design, N, x0=x0, xh0=x0, t_end=2.0, dt=1e-4, reference=REFS, compensation=False,
                         **kw).tracking  # fmt: skip
    assert on.residual < 1e-12 and off.outputs[1].max_error == pytest.approx(0.005, rel=1e-9)
    assert off.outputs[0].max_error > 4 * on.outputs[0].max_error
    assert off.outputs[0].rms_error > 4 * on.outputs[0].rms_error
    assert off.outputs[1].max_error > 50 * on.outputs[1].max_error
    assert on.outputs[0].max_error == pytest.approx(6.0e-4, rel=0.02)  # regression pin [m]
    assert on.outputs[0].reversal_error == on.outputs[0].max_error  # the glitch is the worst error
    assert on.stuck_time[0] < 0.02 < 0.3 < off.stuck_time[0]


def test_issue22_item4_tracking_bad_input(xy):
    plant, design, N = xy
    with pytest.raises(InputError, match="determine 2 of the 4 states"):
        reference_map(two_mass_drive(encoders="motor"))
    # one motor, both encoders: x_r is defined, but the load cannot follow its own reference exactly
    one = two_mass_drive(actuated="motor")
    s = sample_multi_reference(["ramp:1", "ramp:2"], one, np.zeros((2, 4)), np.array([0.0, 0.5]))
    # at t = 0.5 s, x_r = [0.5, 1, 1, 2]: the load's row of x_r' - A x_r is
    # 0 - (400 * 0.5 + 0.4 * 1 - 400 * 1 - 0.8 * 2) = 201.2 rad/s^2, with no input to cancel it
    assert s.residual == pytest.approx(201.2, rel=1e-12)
    with pytest.raises(InputError, match="one per output"):
        sample_multi_reference(["ramp:0.01"] * 3, plant, N, np.zeros(1))
    with pytest.raises(InputError, match="triangle:A,V"):
        sample_multi_reference("zigzag:1", plant, N, np.zeros(1))
    coupled = dataclasses.replace(plant, C=np.array([[1.0, 0.0, 1.0, 0.0], [0.0, 0.0, 1.0, 0.0]]))
    with pytest.raises(InputError, match="one position state"):
        reference_map(coupled)
    ctl = multi_discrete_controller(design, N, 5000, xh0=np.zeros(4))
    with pytest.raises(InputError, match="4 finite x_r values and 2 finite u_ff"):
        ctl.step([0.0, 0.0], reference=([0.0] * 3, [0.0, 0.0]))
    with pytest.raises(InputError, match="needs \\(x_r, u_ff\\)"):
        ctl.step([0.0, 0.0], reference=1.0)
    assert np.array_equal(ctl.state.u, np.zeros(2))  # refused: state unchanged
    with pytest.raises(InputError, match="give both xr and uff"):
        ctl.run(np.zeros((3, 2)), xr=np.zeros((3, 4)))
    with pytest.raises(InputError, match=r"xr must be \(3, 4\) and uff \(3, 2\)"):
        ctl.run(np.zeros((3, 2)), xr=np.zeros((3, 4)), uff=np.zeros((2, 2)))


# -- the command line ------------------------------------------------------------------------------
def test_issue22_item4_tracking_cli_equals_the_library(capsys, xy):
    _, design, N = xy
    code, out, err = run(capsys, "simulate", "--plant", str(XY), "--reference", *REFS, "--T", "1", "--rate",
                         "5000", "--quantize", "1e6", "--compare", "--json")  # fmt: skip
    assert code == 0 and err == ""
    data = json.loads(out)
    assert data["x0"] == [0.0, 0.02, 0.0, 0.0] == data["xhat0"]  # x_r(0), the default start
    assert [r["compensation"] for r in data["runs"]] == [True, False]
    assert data["units"]["runs"]["tracking"]["max_error"] == ["m", "m"]
    x0 = [0.0, 0.02, 0.0, 0.0]
    for got, comp in zip(data["runs"], (True, False), strict=True):
        lib = simulate_multi(design, N, x0=x0, xh0=x0, t_end=1.0, dt=1e-4, rate=5000, quantize=1e6,
                             compensation=comp, reference=REFS).tracking.to_dict()  # fmt: skip
        for key in ("max_error", "rms_error"):
            cli = [o[key] for o in got["tracking"]["outputs"]]
            assert cli == pytest.approx([o[key] for o in lib["outputs"]], rel=1e-9)
    code, out, _ = run(capsys, "simulate", "--plant", str(XY), "--reference", "ramp:0.01", "--T", "0.2")
    assert code == 0
    assert "reference    ramp:0.01, ramp:0.01 (one per output)" in out
    assert "residual at rounding level" in out and "no proven bound" in out
    assert "tracking y1      max " in out and " m, RMS " in out and re.search(r"\brad\b", out) is None
    assert "|y(T) - y_r(T)|" in out


def test_issue22_item4_tracking_cli_refusals(capsys, tmp_path):
    code, out, err = run(capsys, "simulate", "--plant", str(XY), "--reference", "ramp:1", "ramp:1", "ramp:1")
    assert code != 0 and out == "" and len(err.strip().splitlines()) == 1
    assert "one SPEC for all 2 outputs or one per output (2), received 3" in err
    code, _, err = run(capsys, "simulate", "--plant", str(XY), "--reference", "zigzag:1")
    assert code != 0 and len(err.strip().splitlines()) == 1 and "triangle:A,V" in err
    code, _, err = run(capsys, "simulate", "--N", "-12.48", "-1.065", "--reference", "ramp:1", "ramp:2")
    assert code != 0 and "one SPEC for a plant with one friction element, received 2" in err
    assert len(err.strip().splitlines()) == 1


# -- the C header ----------------------------------------------------------------------------------
def test_issue22_item4_tracking_c_header_bit_for_bit(xy, tmp_path):
    """The header's frictobs_step(s, y, xr, uff, u) on the XY stage's triangle run at 5 kHz behind
    1 um scales returns the simulation kernel's torques to the last bit."""
    plant, design, N = xy
    x0 = [0.0, 0.02, 0.0, 0.0]
    r = simulate_multi(design, N, x0=x0, xh0=x0, t_end=1.0, dt=1e-4, rate=5000, quantize=1e6,
                       max_torque=[200.0, 60.0], reference=REFS)  # fmt: skip
    smp = sample_multi_reference(REFS, plant, N, np.arange(r.sample_y.shape[0]) / 5000.0)
    ctl = multi_discrete_controller(design, N, 5000, xh0=x0, max_torque=[200.0, 60.0])
    header = multi_c_header(ctl, tracking=True, units=plant.element_units)
    assert "const double xr[FROBS_N], const double uff[FROBS_P], double u[FROBS_P])" in header
    feed = "\n".join(
        " ".join(f"{v:.17g}" for v in (*y, *xr, *uf))
        for y, xr, uf in zip(r.sample_y, smp.xr, smp.uff, strict=True)
    )
    got = compile_and_run(tmp_path, header, MULTI_TRACKING_MAIN, feed + "\n", extra=("-ffp-contract=off",))
    got = got.reshape(-1, 2)
    assert got.shape == r.sample_u.shape == (5001, 2)
    assert np.array_equal(got, r.sample_u)
    assert np.max(np.abs(smp.rho)) > 1.0  # the reference torques were not negligible


def test_issue22_item4_tracking_cli_export_header(capsys, tmp_path):
    out_h = tmp_path / "xy.h"
    code, out, err = run(capsys, "export", "--plant", str(XY), "--rate", "5000", "--quantize", "1e6",
                         "--header", str(out_h), "--tracking")  # fmt: skip
    assert code == 0 and err == "", err
    assert "step takes the reference (xr, uff)" in out
    text = out_h.read_text()
    assert "frictobs_step(frictobs_state *s, const double y[FROBS_M], const double xr[FROBS_N]" in text
    assert "acc += rho[i];" in text
