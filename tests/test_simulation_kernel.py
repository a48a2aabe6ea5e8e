"""The time-stepping kernel against independent references: closed forms, the matrix exponential,
a separately written integrator, the friction model's own formula; chunking and backends."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sla

from frictobs import FrictionModel, Plant, StribeckBranch, rotating_arm
from frictobs.controller import compensation as rows_module
from frictobs.controller.compensation import friction_rows, magnitude, magnitude_slope
from frictobs.errors import InputError
from frictobs.model.paper import (
    ARM_INERTIA,
    ENCODER_COUNTS,
    FIG4_X0,
    FIG4_XHAT0,
    NOMINAL_K,
    NOMINAL_L,
    NOMINAL_N,
    SAMPLE_RATE,
)
from frictobs.model.problem import Gains
from frictobs.simulation import Integrator, Recording, Sampling, Window, _driver, _layout, fig4, simulate

from .independent_sim import sampled_run

J = ARM_INERTIA
NOMINAL = Gains(L=NOMINAL_L, k=NOMINAL_K, N=NOMINAL_N)


def coulomb_block(Fc: float, b: float) -> Plant:
    return Plant(
        A=[[0, 1], [0, -b / J]], B=[[0], [1 / J]], C=[[1, 0]], E=[[0, 1]],
        friction=FrictionModel.coulomb(Fc), name="Coulomb block",
    )  # fmt: skip


# -- the friction formula, written once ----------------------------------------------------------
@pytest.mark.parametrize(
    "branch",
    [
        StribeckBranch(Fs=0.57, Fc=0.39, vs=0.07, delta=1.0, Fv=0.003),
        StribeckBranch(Fs=0.57, Fc=0.39, vs=0.07, delta=2.0, form="exp"),
        StribeckBranch(Fs=0.57, Fc=0.39, vs=0.07, delta=1.0, form="rational"),
        StribeckBranch(Fs=0.57, Fc=0.39, vs=0.07, delta=3.0, Fv=-0.01, form="rational"),
        StribeckBranch(Fs=0.4, Fc=0.4, Fv=0.05),
    ],
)
def test_kernel_friction_formula_matches_the_friction_model(branch):
    rows = friction_rows(FrictionModel(branch))
    speeds = np.concatenate([[0.0, 1e-9, 1e-6], np.geomspace(1e-4, 50, 200)])
    ref = branch.magnitude(speeds)
    got = np.array([magnitude(rows, 0, s) for s in speeds])
    np.testing.assert_allclose(got, ref, rtol=2e-15, atol=1e-17)
    # its slope against a central difference of the model's own magnitude
    for s in speeds[speeds > 1e-3]:
        g, dg = magnitude_slope(rows, 1, s)
        assert g == magnitude(rows, 1, s)
        d = 1e-6 * s
        fd = (branch.magnitude(s + d) - branch.magnitude(s - d)) / (2 * d)
        assert dg == pytest.approx(float(fd), rel=1e-5, abs=1e-8)


def test_the_layout_constants_follow_the_named_fields():
    """Every kernel index ST_<FIELD> is the position of <field> in Stats (the names the metrics
    read), and the carry, range and friction-row indices are distinct and within their arrays."""
    short = {"stick_events": "ST_STICK", "slip_events": "ST_SLIP"}
    for i, field in enumerate(_layout.Stats._fields):
        assert getattr(_layout, short.get(field, "ST_" + field.upper())) == i, field
    consts = {k: v for k, v in vars(_layout).items() if k.startswith("ST_")}
    assert sorted(consts.values()) == list(range(_layout.NSTAT))
    for where, prefix, size in (
        (_layout, "CA_", _layout.NCARRY),
        (_layout, "RG_", _layout.NRANGE),
        (rows_module, "FR_", rows_module.NFR),
    ):
        values = sorted(v for k, v in vars(where).items() if k.startswith(prefix))
        assert values == list(range(size)), prefix


# -- closed forms --------------------------------------------------------------------------------
@pytest.mark.parametrize("b", [0.0, 0.05])
def test_coulomb_slide_to_rest_matches_the_closed_form(b):
    """J v' = -Fc sign(v) - b v from v0 > 0: stop time and stop position in closed form."""
    Fc, v0 = 0.4, 3.0
    plant = coulomb_block(Fc, b)
    if b == 0:
        t_stop, x_stop = J * v0 / Fc, J * v0**2 / (2 * Fc)
    else:
        t_stop = J / b * math.log(1 + b * v0 / Fc)
        x_stop = J / b * (v0 + Fc / b) * (1 - math.exp(-b * t_stop / J)) - Fc / b * t_stop
    for dt in (1e-3, 1e-4):
        r = simulate(
            plant, gains=Gains(L=[[10], [10]], k=[5.0], N=[[0, 0]]), x0=[0, v0], xhat0=[0, 0], T=1.0,
            integrator=Integrator(dt=dt), compensation=False,
        )  # fmt: skip
        m = r.metrics
        assert m.at_rest and m.stick_events == 1 and m.slip_events == 0
        assert m.rest_time == pytest.approx(t_stop, abs=1.01 * dt)  # within one step
        assert abs(r.x[-1, 0] - x_stop) < v0 * dt**2  # sliding is exact but for the last step
        assert np.all(r.x[r.t > t_stop + dt, 1] == 0.0)


def test_frictionless_loop_equals_the_matrix_exponential():
    """With F = 0 the scheme is exact: z(t) = exp(A_cl t) z0, continuous and sampled."""
    arm = rotating_arm()
    plant = Plant(A=arm.A, B=arm.B, C=arm.C, E=arm.E, friction=FrictionModel.coulomb(0.0))
    L, N = np.asarray(NOMINAL_L), np.asarray(NOMINAL_N)
    A, B, C = plant.A, plant.B, plant.C
    z0 = np.array([*FIG4_X0, *FIG4_XHAT0])
    r = simulate(plant, gains=NOMINAL, T=2.0, integrator=Integrator(dt=3e-4))
    Acl = np.block([[A, B @ N], [L @ C, A + B @ N - L @ C]])
    for i in (1, 500, r.t.size - 1):
        z = sla.expm(Acl * r.t[i]) @ z0
        np.testing.assert_allclose(np.concatenate([r.x[i], r.xhat[i]]), z, rtol=1e-10, atol=1e-12)
    rate = 1000.0
    Ts = 1 / rate
    s = simulate(plant, gains=NOMINAL, T=0.5, sampling=Sampling(rate=rate, scheme="zoh"),
                 integrator=Integrator(dt=Ts / 3))  # fmt: skip
    assert s.setup.substeps == 3
    aug = sla.expm(np.block([[A, B], [np.zeros((1, 3))]]) * Ts)
    Ao = A + B @ N - L @ C
    aug_o = sla.expm(np.block([[Ao, L], [np.zeros((1, 3))]]) * Ts)
    Ad = np.block([[aug[:2, :2], aug[:2, 2:] @ N], [aug_o[:2, 2:] @ C, aug_o[:2, :2]]])
    z = z0.copy()
    for i in range(s.t.size):
        np.testing.assert_allclose(np.concatenate([s.x[i], s.xhat[i]]), z, rtol=1e-9, atol=1e-12)
        z = Ad @ z


@pytest.mark.parametrize("quantum,T", [(0.0, 1.0), (2 * math.pi / ENCODER_COUNTS, 0.5)])
def test_sampled_mode_equals_a_separately_written_integrator(quantum, T):
    """Same algorithm, other code (brentq for the sliding equation). Rounding differences grow
    like exp(|lambda| t / J) while the arm slides slowly on the falling Stribeck branch, and a
    quantised measurement finally turns them into a different count: 0.5 s with the encoder."""
    arm = rotating_arm()
    sampling = Sampling(rate=SAMPLE_RATE, quantize=ENCODER_COUNTS if quantum else None, scheme="zoh")
    r = fig4(T=T, sampling=sampling)
    xs, xhs = sampled_run(
        arm, NOMINAL_L, NOMINAL_K, NOMINAL_N, FIG4_X0, FIG4_XHAT0, rate=SAMPLE_RATE, substeps=2,
        samples=round(T * SAMPLE_RATE), quantum=quantum,
    )  # fmt: skip
    np.testing.assert_allclose(r.x, xs, rtol=0, atol=1e-9)
    np.testing.assert_allclose(r.xhat, xhs, rtol=0, atol=1e-9)
    assert np.all((r.x[:, 1] == 0) == (xs[:, 1] == 0))  # stuck at the same samples


# -- numerics of the friction step -----------------------------------------------------------------
def test_explicit_friction_step_produces_a_spurious_limit_cycle():
    """Forward Euler with sign(0) = 0 at 5 kHz oscillates around the set-point in bursts about
    9 s apart; the implicit step at the same step does not (the exact solution converges)."""
    window = Window(length=20.0)
    ex = fig4(integrator=Integrator(friction_step="explicit", dt=2e-4), T=30.0, window=window).metrics
    im = fig4(integrator=Integrator(dt=2e-4), T=30.0, window=window).metrics
    assert ex.limit_cycle and ex.oscillation_amplitude > 1e-3 and ex.reversals_in_window > 10
    assert not im.limit_cycle and im.steady_state_error < 1e-12 and im.oscillation_amplitude < 1e-12


def test_step_too_large_for_a_unique_implicit_step_is_refused():
    with pytest.raises(InputError, match="not unique"):  # 1 + gam lambda+ <= 0 once h > J / 2.57
        fig4(integrator=Integrator(dt=0.02), T=1.0)


@pytest.mark.parametrize("form,delta", [("rational", 1.0), ("exp", 2.0), ("rational", 3.0)])
def test_other_stribeck_forms_converge_without_newton_failures(form, delta):
    branch = StribeckBranch(Fs=0.57, Fc=0.39, vs=0.07, delta=delta, form=form)
    arm = rotating_arm()
    plant = Plant(A=arm.A, B=arm.B, C=arm.C, E=arm.E, friction=FrictionModel(branch))
    r = simulate(plant, gains=NOMINAL, T=5.0)
    assert r.metrics.newton_failures == 0 and r.metrics.steady_state_error < 1e-6


# -- backends and chunks ---------------------------------------------------------------------------
def test_numba_and_python_backends_agree():
    pytest.importorskip("numba")
    for kw in ({}, {"sampling": Sampling(rate=SAMPLE_RATE, quantize=ENCODER_COUNTS, noise=2e-4, seed=1)}):
        a = fig4(T=0.3, integrator=Integrator(backend="numba"), **kw)
        b = fig4(T=0.3, integrator=Integrator(backend="python"), **kw)
        assert a.setup.backend == "numba" and b.setup.backend == "python"
        for name in ("x", "xhat", "u", "friction", "v_hat", "y_meas"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(a.mode, b.mode)
        assert a.metrics.transitions == b.metrics.transitions


@pytest.mark.parametrize("backend", ["numba", "python"])
def test_a_run_cut_into_chunks_is_the_run_in_one_piece_bit_for_bit(monkeypatch, backend):
    if backend == "numba":
        pytest.importorskip("numba")
    options = {
        "T": 0.6, "integrator": Integrator(backend=backend), "recording": Recording(every=3),
        "sampling": Sampling(rate=SAMPLE_RATE, quantize=ENCODER_COUNTS, noise=1e-4, seed=5),
    }  # fmt: skip
    whole = fig4(**options)
    monkeypatch.setattr(_driver, "CHUNK_WORK", 37)  # chunks of 18 samples, the noise drawn per chunk
    calls = []
    cut = fig4(progress=lambda done, total: calls.append((done, total)), **options)
    assert len(calls) > 100 and calls[-1][0] == calls[-1][1] == whole.metrics.steps
    for name in ("t", "x", "xhat", "u", "friction", "v_hat", "y_meas", "mode"):
        np.testing.assert_array_equal(getattr(cut, name), getattr(whole, name))
    assert cut.metrics == whole.metrics


def test_pure_python_fallback_without_numba():
    """With numba unimportable the same API runs the plain kernel (and says so)."""
    import subprocess
    import sys

    code = (
        "import sys; sys.modules['numba'] = None\n"
        "from frictobs.simulation import fig4\n"
        "r = fig4(T=0.2)\n"
        "print(r.setup.backend, repr(float(r.x[-1, 0])))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out[0] == "python"
    assert float(out[1]) == pytest.approx(fig4(T=0.2).x[-1, 0], rel=1e-12)


def test_noise_is_seeded():
    def run(seed):
        return fig4(T=0.5, sampling=Sampling(rate=SAMPLE_RATE, noise=1e-4, seed=seed))

    a, b, c = run(3), run(3), run(4)
    np.testing.assert_array_equal(a.x, b.x)
    assert not np.array_equal(a.x, c.x)
    np.testing.assert_array_equal(a.y_meas - a.y, b.y_meas - b.y)
    assert 0.5e-4 < float(np.std(a.y_meas - a.y)) < 2e-4  # the noise's standard deviation
