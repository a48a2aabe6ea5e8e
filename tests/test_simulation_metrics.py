"""Metrics of a run against the recorded series and against their definitions: rest, torque,
hunting, relative limit-cycle thresholds (unit invariance), divergence, remedies."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from frictobs import Plant, rotating_arm
from frictobs.model.paper import ENCODER_COUNTS, FIG4_X0, FIG4_XHAT0, NOMINAL_K, NOMINAL_L, SAMPLE_RATE
from frictobs.model.problem import Gains
from frictobs.simulation import Compensation, Recording, Sampling, fig4, simulate

LAB = Sampling(rate=SAMPLE_RATE, quantize=ENCODER_COUNTS, scheme="zoh")  # the ZOH controller, which hunts
#: The design `frictobs synthesize --lambda -2.572` prints for the arm (README): it hunts at 5 kHz.
SYNTHESIZED = Gains(L=[[295.7], [18985.0]], k=[195.8], N=[[-12.48, -1.065]])


def sign_reversals(values: np.ndarray) -> int:
    s = np.sign(values)
    s = s[s != 0]
    return int(np.sum(s[1:] != s[:-1]))


def test_metrics_agree_with_the_recorded_series():
    r = fig4(T=3.0)
    m = r.metrics
    u = r.u[:-1]  # the last sample is the control at T, not applied
    assert m.peak_torque == pytest.approx(np.abs(u).max(), rel=1e-15)
    assert m.rms_torque == pytest.approx(np.sqrt(np.mean(u**2)), rel=1e-12)
    stuck = np.concatenate([[True], r.mode[:-1] == 0])  # the arm starts at rest
    assert m.transitions == int(np.sum(stuck[1:] != stuck[:-1]))
    assert m.steady_state_error == abs(r.y[-1, 0]) and m.peak_output == np.abs(r.y[:, 0]).max()
    assert m.final_window_error == pytest.approx(np.abs(r.y[r.t >= 3.0 - m.window, 0]).max())
    json.dumps(r.to_dict(series=True))  # plain JSON


def test_at_rest_is_the_stick_mode_and_a_sliding_plant_reports_its_velocity():
    """Exact compensation with N = 0 and an exact estimate cancels the friction (eq. 11): the arm
    coasts on the viscous term of A alone, v(t) = v0 exp(-a t), a = Fv / J, and never sticks."""
    arm = rotating_arm()
    a, T = -arm.A[1, 1], 2.0
    gains = Gains(L=NOMINAL_L, k=NOMINAL_K, N=[[0.0, 0.0]])
    for v0 in (-0.5, 2.0):
        r = simulate(arm, gains=gains, x0=[0, v0], xhat0=[0, v0], T=T)
        m = r.metrics
        assert not m.at_rest and m.rest_time is None and m.transitions == 0
        assert m.final_velocity == pytest.approx(v0 * math.exp(-a * T), abs=1e-10 * abs(v0))
        assert r.x[-1, 0] == pytest.approx(v0 / a * (1 - math.exp(-a * T)), rel=1e-10)
        assert "no, sliding at T with velocity" in m.summary()
    m = fig4(compensation=False).metrics
    assert m.at_rest and m.final_velocity == 0.0 and "yes, stuck since t = 0.3021 s" in m.summary()


def test_hunting_counts_are_those_of_the_recorded_series():
    """The known case: the synthesised design at 5 kHz with the 2e4-count encoder. The arm stops
    half a count from the set-point and looks at rest at T, but the torque keeps reversing, the
    encoder count flips between two values and v_hat swings by about +-k times the quantum."""
    arm = rotating_arm()
    r = simulate(arm, gains=SYNTHESIZED, sampling=LAB)
    m, h = r.metrics, r.metrics.hunting
    q = r.setup.quantum
    win = r.t >= r.setup.T - m.window
    assert h.hunting and not m.limit_cycle and m.at_rest  # at rest at T, hunting all the same
    assert h.torque_reversals == sign_reversals(r.u[win][:-1])
    assert h.velocity_estimate_crossings == sign_reversals(r.v_hat[win][:-1])
    counts = np.round(r.y_meas[win, 0] / q)
    assert h.encoder_flips == int(np.sum(counts[1:] != counts[:-1])) and h.counts_visited == 2
    assert h.amplitude_counts == 0.5 and h.amplitude_measured == pytest.approx(q / 2)
    assert h.velocity_estimate_amplitude == pytest.approx(np.ptp(r.v_hat[win][:-1]) / 2)
    assert h.velocity_estimate_amplitude == pytest.approx(SYNTHESIZED.k[0] * q, rel=0.02)  # +-k q
    assert h.torque_amplitude == pytest.approx(np.ptp(r.u[win][:-1]) / 2)
    assert h.amplitude == pytest.approx(np.ptp(r.y[win, 0]) / 2) and h.amplitude < q / 2
    uw, tw = r.u[win][:-1], r.t[win][:-1]
    times = tw[np.flatnonzero(np.sign(uw[1:]) != np.sign(uw[:-1])) + 1]  # the samples with a new sign
    assert h.frequency == pytest.approx((times.size - 1) / (2 * (times[-1] - times[0])), rel=1e-9)
    assert m.oscillation_threshold == q / 2  # the position cycle is below the encoder's resolution
    assert "hunting                     YES" in m.summary()


def test_the_paper_gains_also_hunt_with_the_lab_encoder_but_not_in_continuous_time():
    h = fig4(sampling=LAB).metrics.hunting
    assert h.hunting and h.counts_visited == 2
    cont = fig4().metrics  # torque reversals at the rounding level of v_hat, no motion: not hunting
    assert not cont.hunting.hunting and cont.hunting.amplitude < 1e-15
    assert not fig4(compensation=False, sampling=LAB).metrics.hunting.hunting


def test_verdicts_do_not_depend_on_the_unit_of_the_position():
    """The arm in mrad (x' = 1000 x): thresholds are relative to the signal and the quantum, so
    the same run gives the same counts and verdicts, amplitudes times 1000."""
    arm = rotating_arm()
    s = 1000.0
    mrad = Plant(A=arm.A, B=arm.B * s, C=arm.C, E=arm.E / s, friction=arm.friction, name="arm in mrad")
    g = SYNTHESIZED
    g_mrad = Gains(L=g.L, k=g.k / s, N=g.N / s)
    sampling = Sampling(rate=SAMPLE_RATE, quantize=ENCODER_COUNTS, gear_ratio=1 / s, scheme="zoh")
    a = simulate(arm, gains=g, sampling=LAB, T=4.0).metrics
    b = simulate(mrad, gains=g_mrad, x0=np.multiply(FIG4_X0, s), xhat0=np.multiply(FIG4_XHAT0, s),
                 sampling=sampling, T=4.0).metrics  # fmt: skip
    assert (a.hunting.hunting, a.limit_cycle, a.at_rest) == (b.hunting.hunting, b.limit_cycle, b.at_rest)
    assert a.hunting.torque_reversals == b.hunting.torque_reversals
    assert a.hunting.encoder_flips == b.hunting.encoder_flips
    assert b.hunting.amplitude_measured == pytest.approx(s * a.hunting.amplitude_measured, rel=1e-9)
    assert b.oscillation_threshold == pytest.approx(s * a.oscillation_threshold, rel=1e-9)


def test_an_unstable_loop_is_detected_and_stopped_early():
    """N = [8, 0.9]: A + B N is not Hurwitz (Theorem 2 fails); the state runs away."""
    arm = rotating_arm()
    gains = Gains(L=NOMINAL_L, k=NOMINAL_K, N=[[8.0, 0.9]])
    r = simulate(arm, gains=gains, recording=Recording(every=7))
    m = r.metrics
    assert m.diverged and 0 < m.diverged_at < 1.0 and m.steps < 1e4 and not m.at_rest
    bound = r.setup.divergence_bound
    assert bound == pytest.approx(1e6 * -FIG4_X0[0])  # 1e6 times the initial scale
    last = np.concatenate([r.x[-1], r.xhat[-1]])
    assert np.abs(last).max() > bound and np.all(np.abs(np.hstack([r.x[:-1], r.xhat[:-1]])) <= bound)
    assert r.t[-1] == m.diverged_at and math.isnan(r.u[-1])
    text = m.summary()
    assert text.startswith("DIVERGED at t =") and max(len(w) for w in text.split()) < 20


def test_remedies_stop_the_hunting_at_the_price_of_a_stuck_error():
    """Both remedies take the ~2 Fs torque flips away; the arm then sticks short of the set-point
    (the compensation no longer breaks it away), within what the remedy leaves uncompensated."""
    arm = rotating_arm()
    fs = max(arm.friction.static_limits)
    for comp in (Compensation(gain=0.9), Compensation(deadzone=0.02)):
        m = simulate(arm, gains=SYNTHESIZED, sampling=LAB, compensation=comp).metrics
        assert not m.hunting.hunting and m.hunting.torque_reversals == 0 and m.at_rest
        assert m.steady_state_error < fs / abs(SYNTHESIZED.N[0, 0])  # below the uncompensated level
        assert m.envelope_not_checked == ""  # no envelope was asked for
