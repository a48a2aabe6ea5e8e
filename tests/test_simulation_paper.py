"""The paper's experiment and guarantees in simulation: Fig. 4 (section V.C), the eq. (15)
envelope (Theorem 1), first-order step convergence, sampled data with the lab's encoder."""

from __future__ import annotations

import math

import numpy as np
import pytest

from frictobs import FrictionModel, Plant, StribeckBranch, rotating_arm
from frictobs.errors import CertificateError, InputError
from frictobs.model.paper import (
    ENCODER_COUNTS,
    FIG4_T,
    FIG4_X0,
    FIG4_XHAT0,
    HARDWARE_ERROR_COMPENSATED,
    HARDWARE_ERROR_UNCOMPENSATED,
    NOMINAL_K,
    NOMINAL_L,
    NOMINAL_N,
    SAMPLE_RATE,
)
from frictobs.simulation import (
    Compensation,
    Integrator,
    Recording,
    Sampling,
    Window,
    envelope_caveat,
    fig4,
    simulate_design,
)
from frictobs.synthesis.design import Design

from .sim_designs import arm_design, broken_design

LAB = Sampling(rate=SAMPLE_RATE, quantize=ENCODER_COUNTS, scheme="zoh")  # the ZOH controller


def scaled(model: FrictionModel, factor: float) -> FrictionModel:
    """Fs and Fc of both branches times ``factor`` (over- or under-compensation)."""

    def sb(b: StribeckBranch) -> StribeckBranch:
        return StribeckBranch(
            Fs=b.Fs * factor, Fc=b.Fc * factor, vs=b.vs, delta=b.delta, Fv=b.Fv, form=b.form
        )

    return FrictionModel(sb(model.positive), sb(model.negative))


# -- Fig. 4 -------------------------------------------------------------------------------------
def test_fig4_with_compensation_reaches_the_setpoint():
    r = fig4()
    m = r.metrics
    assert r.setup.T == FIG4_T and r.setup.x0 == list(FIG4_X0) and r.setup.xhat0 == list(FIG4_XHAT0)
    assert m.steady_state_error < HARDWARE_ERROR_COMPENSATED  # the hardware's figure
    assert m.steady_state_error < 1e-12  # the exact model: zero error (section V.C)
    assert not m.limit_cycle and not m.hunting.hunting and not m.diverged
    assert m.newton_failures == 0 and m.newton_max_iterations <= 5
    assert 0.3 < m.settling_time < 0.5  # 2 % band of 1.57 rad
    # initial torque: N xh0 + compensation at v_hat = k (y0 - xh1(0)) = -6.86 rad/s
    g_minus = rotating_arm().friction.negative.magnitude(NOMINAL_K[0] * 0.07)
    assert m.peak_torque == pytest.approx(-NOMINAL_N[0][0] * 1.5 - g_minus, rel=1e-12)


def test_fig4_without_compensation_sticks_with_a_large_error():
    arm = rotating_arm()
    r = fig4(compensation=False)
    m = r.metrics
    assert m.steady_state_error > HARDWARE_ERROR_UNCOMPENSATED
    assert m.at_rest and m.transitions == 2 and not m.limit_cycle and not m.hunting.hunting
    stuck = r.t > 1.0
    assert np.all(r.mode[stuck] == 0) and np.all(r.velocity[stuck] == 0.0)  # exactly at rest
    assert np.ptp(r.x[stuck, 0]) == 0.0
    lo, hi = arm.friction.static_limits  # the stiction force balances the input, inside [-Fs-, Fs+]
    assert np.all((r.friction[stuck] >= -lo) & (r.friction[stuck] <= hi))
    np.testing.assert_allclose(r.friction[stuck][:-1], r.u[stuck][:-1], rtol=0, atol=2e-3)
    # the stuck equilibrium of the observer (12) with y = x1 constant: xh* = -(A + B N - L C)^-1 L y,
    # and sticking needs |N xh*| <= Fs
    L, N = np.asarray(NOMINAL_L), np.asarray(NOMINAL_N)
    xs = -np.linalg.solve(arm.A + arm.B @ N - L @ arm.C, L * r.x[-1, 0]).ravel()
    np.testing.assert_allclose(r.xhat[-1], xs, rtol=1e-6)
    assert abs(float((N @ xs)[0])) <= hi


def test_step_convergence_without_compensation():
    """First-order convergence of the stuck position as the step shrinks."""
    dts = [2e-4, 1e-4, 5e-5, 2.5e-5]
    rec = Recording(every=10_000)
    ess = [
        fig4(compensation=False, integrator=Integrator(dt=dt), recording=rec).metrics.steady_state_error
        for dt in dts
    ]
    diffs = np.diff(ess)
    assert np.all(diffs > 0)  # monotone in the step
    ratios = diffs[:-1] / diffs[1:]
    assert np.all((ratios > 1.5) & (ratios < 2.6)), (ess, ratios)  # order 1
    limit = ess[-1] + diffs[-1] / (ratios[-1] - 1.0)  # the remaining geometric corrections
    assert limit > HARDWARE_ERROR_UNCOMPENSATED
    assert abs(ess[1] - limit) < 2e-5  # the default step is within 2e-5 rad of the limit


def test_sampled_data_at_5khz_with_the_lab_encoder():
    samp = fig4(sampling=Sampling(rate=SAMPLE_RATE, scheme="zoh"))
    quant = fig4(sampling=LAB)
    q = quant.setup.quantum
    assert q == pytest.approx(2 * math.pi / ENCODER_COUNTS)
    assert samp.setup.substeps == 2 and samp.setup.dt == pytest.approx(1e-4)
    assert samp.metrics.steady_state_error < 1e-12
    # with whole counts the arm stops on a count boundary: half a count from the set-point
    assert quant.metrics.steady_state_error == pytest.approx(q / 2, abs=1e-4 * q)
    assert quant.metrics.steady_state_error < HARDWARE_ERROR_COMPENSATED
    np.testing.assert_array_equal(quant.y_meas[:, 0], q * np.round(quant.y_meas[:, 0] / q))  # on the grid
    no = fig4(sampling=LAB, compensation=False).metrics
    assert no.steady_state_error > HARDWARE_ERROR_UNCOMPENSATED


def test_under_compensation_leaves_a_stuck_error_that_grows_with_the_deficit():
    arm = rotating_arm()
    runs = [fig4(compensation=Compensation(model=scaled(arm.friction, f))).metrics for f in (0.8, 0.9, 0.95)]
    ess = [m.steady_state_error for m in runs]
    assert all(m.at_rest and not m.limit_cycle for m in runs)
    assert ess[0] > ess[1] > ess[2] > 1e-2
    assert ess[0] < fig4(compensation=False).metrics.steady_state_error


def test_over_compensation_hunts_with_a_step_independent_cycle():
    arm = rotating_arm()
    over = Compensation(model=scaled(arm.friction, 1.2))
    runs = [
        fig4(compensation=over, T=60.0, integrator=Integrator(dt=dt), recording=Recording(every=100),
             window=Window(length=30.0)).metrics
        for dt in (1e-4, 5e-5)
    ]  # fmt: skip
    for m in runs:
        assert m.limit_cycle and m.hunting.hunting and not m.at_rest
    assert runs[0].oscillation_amplitude == pytest.approx(runs[1].oscillation_amplitude, rel=1e-3)
    assert runs[0].oscillation_period == pytest.approx(runs[1].oscillation_period, rel=1e-3)


# -- the eq. (15) envelope along trajectories (Theorem 1) ---------------------------------------------
def _initial_conditions(seed: int, count: int):
    rng = np.random.default_rng(seed)
    yield FIG4_X0, FIG4_XHAT0
    for _ in range(count):
        yield rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)


@pytest.mark.parametrize("k,L", [(98.0, (100.0, 80.0)), (150.0, (200.0, 5000.0)), (300.0, (400.0, 30000.0))])
def test_observer_error_stays_in_the_envelope_hand_certified(k, L):
    design = arm_design(rotating_arm(), k, L)
    for x0, xh0 in _initial_conditions(7, 3):
        m = simulate_design(design, x0=x0, xhat0=xh0, T=3.0, recording=Recording(every=50)).metrics
        assert m.alpha == design.alpha and m.beta == design.beta
        assert m.envelope_ok and m.envelope_ratio <= 1.0, (x0, xh0, m.envelope_ratio)


def test_observer_error_stays_in_the_envelope_synthesized():
    synthesis = pytest.importorskip("frictobs.synthesis.observer")
    arm = rotating_arm()
    for radius, fraction in ((20.0, 1.0), (100.0, 1.0), (400.0, 1.0), (1000.0, 0.9)):
        design = synthesis.synthesize(arm, max_pole_radius=radius, max_k=1e4, decay_fraction=fraction)
        for x0, xh0 in _initial_conditions(int(radius), 2):
            m = simulate_design(design, x0=x0, xhat0=xh0, T=2.0, recording=Recording(every=50)).metrics
            assert m.envelope_ok, (radius, x0, xh0, m.envelope_ratio)


def test_the_envelope_is_not_claimed_outside_theorem_1():
    arm = rotating_arm()
    design = arm_design(arm, 150.0, (200.0, 5000.0))
    assert envelope_caveat(arm) == ""
    assert "sampled" in envelope_caveat(arm, sampling=Sampling(rate=SAMPLE_RATE))
    assert "gain c = 0.8" in envelope_caveat(arm, compensation=Compensation(gain=0.8))
    sampled = simulate_design(design, T=1.0, sampling=LAB).metrics
    assert sampled.envelope_ratio is None and "quantised position" in sampled.envelope_not_checked
    remedy = simulate_design(design, T=1.0, compensation=Compensation(deadzone=0.01)).metrics
    assert remedy.envelope_ratio is None and "dead-zone" in remedy.envelope_not_checked
    assert simulate_design(design, T=1.0).metrics.envelope_ok


def test_simulate_design_defaults_to_the_fig4_set_up_and_needs_x0_otherwise():
    arm = rotating_arm()
    design = arm_design(arm, 98.0, (100.0, 80.0))
    r = simulate_design(design, T=0.5)
    assert r.setup.x0 == list(FIG4_X0) and r.setup.xhat0 == list(FIG4_XHAT0) and r.setup.certified is True
    assert r.metrics.peak_output == pytest.approx(-FIG4_X0[0])  # not an all-zero run
    bare = Design(problem=design.problem, gains=design.gains.with_N(None), certificate=design.certificate)
    with pytest.raises(InputError, match="no feedback gain N"):
        simulate_design(bare)
    assert simulate_design(bare, N=NOMINAL_N, T=0.2).metrics.envelope_ok
    three = Plant(A=np.eye(3) * -1 + np.eye(3, k=1), B=[[0], [0], [1]], C=[[1, 0, 0]], E=[[0, 0, 1]],
                  friction=arm.friction)  # fmt: skip
    with pytest.raises(InputError, match="n = 3"):
        simulate_design(design, plant=three)


def test_a_design_that_fails_its_recheck_is_refused_unless_uncertified():
    bad = broken_design(rotating_arm())
    with pytest.raises(CertificateError, match="fails its independent re-check"):
        simulate_design(bad, T=0.2)
    r = simulate_design(bad, T=0.2, uncertified=True)
    assert r.setup.certified is False and r.setup.certificate_failures
    assert r.setup.uncertified.startswith("UNCERTIFIED design")
    assert r.metrics.envelope_ratio is None and "failed its re-check" in r.metrics.envelope_not_checked
