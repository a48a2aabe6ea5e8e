"""Regression pins: figures the simulator itself produced, kept to notice when they change.

Nothing here is checked against an independent reference (those tests are in
test_simulation_paper, _kernel and _metrics); a pin that moves needs a reason, not a new value.
"""

from __future__ import annotations

import pytest

from frictobs import rotating_arm
from frictobs.model.paper import ENCODER_COUNTS, SAMPLE_RATE
from frictobs.model.problem import Gains
from frictobs.simulation import Compensation, Integrator, Recording, Sampling, Window, fig4, simulate

from .test_simulation_paper import scaled

LAB = Sampling(rate=SAMPLE_RATE, quantize=ENCODER_COUNTS, scheme="zoh")  # the ZOH controller's pins
#: `frictobs synthesize --lambda -2.572` (README) and `frictobs synthesize --max-pole-radius 50
#: --decay-fraction 0.9` as printed, used as plain gains so that the pins do not move with the solver.
SYNTHESIZED = Gains(L=[[295.7], [18985.0]], k=[195.8], N=[[-12.48, -1.065]])
SLOWER = Gains(L=[[185.67], [6377.35]], k=[140.709], N=[[-3.12, -0.493]])


def test_fig4_without_compensation_pins():
    m = fig4(compensation=False).metrics
    assert m.steady_state_error == pytest.approx(0.362478, abs=2e-6)  # regression pin
    assert m.rest_time == pytest.approx(0.3021, abs=1e-4)  # regression pin
    lab = fig4(compensation=False, sampling=LAB).metrics
    assert lab.steady_state_error == pytest.approx(0.359323, abs=2e-6)  # regression pin


def test_over_compensation_cycle_pin():
    over = Compensation(model=scaled(rotating_arm().friction, 1.2))
    m = fig4(compensation=over, T=60.0, recording=Recording(every=100), window=Window(length=30.0)).metrics
    assert m.oscillation_amplitude == pytest.approx(0.214, abs=2e-3)  # regression pin


@pytest.mark.parametrize(
    "gains,reversals,frequency,vh_amp",
    [
        (SYNTHESIZED, 104, 26.20, 0.06162),  # regression pins
        (SLOWER, 66, 16.63, 0.04424),  # regression pins
        (Gains(L=[[100.0], [80.0]], k=[98.0], N=[[-8.0, -0.9]]), 42, 10.61, 0.0308),  # regression pins
    ],
)
def test_hunting_pins_at_5khz_with_the_lab_encoder(gains, reversals, frequency, vh_amp):
    h = simulate(rotating_arm(), gains=gains, sampling=LAB).metrics.hunting
    assert h.hunting and h.torque_reversals == reversals and h.encoder_flips == reversals
    assert h.frequency == pytest.approx(frequency, abs=0.01)
    assert h.velocity_estimate_amplitude == pytest.approx(vh_amp, rel=2e-3)


@pytest.mark.parametrize(
    "gains,remedy,ess",
    [
        (SYNTHESIZED, Compensation(gain=0.9), 7.933e-3),  # regression pins
        (SYNTHESIZED, Compensation(deadzone=0.02), 1.925e-3),
        (Gains(L=[[100.0], [80.0]], k=[98.0], N=[[-8.0, -0.9]]), Compensation(gain=0.9), 5.350e-2),
        (Gains(L=[[100.0], [80.0]], k=[98.0], N=[[-8.0, -0.9]]), Compensation(deadzone=0.02), 4.303e-3),
    ],
)
def test_remedy_pins(gains, remedy, ess):
    m = simulate(rotating_arm(), gains=gains, sampling=LAB, compensation=remedy).metrics
    assert not m.hunting.hunting and m.steady_state_error == pytest.approx(ess, rel=2e-3)


def test_explicit_step_burst_pin():
    m = fig4(
        integrator=Integrator(friction_step="explicit", dt=2e-4), T=30.0, window=Window(length=20.0)
    ).metrics
    assert m.oscillation_amplitude == pytest.approx(0.01141, rel=1e-3)  # regression pin
