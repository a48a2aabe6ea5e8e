"""The option objects of the simulation: validated once, one-line errors naming what was received."""

from __future__ import annotations

import math

import pytest

from frictobs.errors import InputError
from frictobs.model.friction import FrictionModel
from frictobs.model.paper import ENCODER_COUNTS, SAMPLE_RATE
from frictobs.simulation import (
    DEFAULT_DT,
    DEFAULT_MAX_SAMPLES,
    DEFAULT_MAX_STEPS,
    Compensation,
    Envelope,
    Integrator,
    Recording,
    Sampling,
    Window,
)
from frictobs.simulation.options import recorded_count


def test_defaults_are_the_documented_ones():
    s, i, r, w, c = Sampling(), Integrator(), Recording(), Window(), Compensation()
    assert (s.rate, s.quantize, s.gear_ratio, s.noise, s.seed, s.quantum) == (None, None, 1.0, 0.0, 0, 0.0)
    assert (i.dt, i.friction_step, i.backend, i.max_steps) == (
        DEFAULT_DT,
        "implicit",
        "auto",
        DEFAULT_MAX_STEPS,
    )
    assert DEFAULT_MAX_STEPS == 10**8 and DEFAULT_MAX_SAMPLES == 10**6 and i.divergence == 1e6
    assert (r.every, r.max_samples) == (1, DEFAULT_MAX_SAMPLES)
    assert (w.length, w.settle_fraction, w.oscillation_rtol, w.min_reversals) == (None, 0.02, 1e-6, 4)
    assert (c.enabled, c.model, c.gain, c.deadzone, c.remedies) == (True, None, 1.0, 0.0, "")


def test_the_quantum_is_one_count_of_the_encoder():
    s = Sampling(rate=SAMPLE_RATE, quantize=ENCODER_COUNTS, gear_ratio=10)
    assert s.quantum == pytest.approx(2 * math.pi / (ENCODER_COUNTS * 10))
    assert s.period == pytest.approx(1 / SAMPLE_RATE) and s.sampled


@pytest.mark.parametrize(
    "build,needle",
    [
        (lambda: Sampling(rate=-1), "rate must be positive, received -1"),
        (lambda: Sampling(rate=math.nan), "rate must be finite"),
        (lambda: Sampling(quantize=2e4), "give a sample rate"),
        (lambda: Sampling(noise=1e-4), "give a sample rate"),
        (lambda: Sampling(rate=1e3, seed=-3), "seed must be an integer >= 0"),
        (lambda: Sampling(rate=1e3, seed=1.5), "received 1.5"),
        (lambda: Sampling(rate=1e3, seed=()), "empty sequence"),
        (lambda: Integrator(dt=0), "dt must be positive, received 0"),
        (lambda: Integrator(friction_step="euler"), "received 'euler'"),
        (lambda: Integrator(backend="gpu"), "received 'gpu'"),
        (lambda: Integrator(max_steps=0), "max_steps must be an integer >= 1, received 0"),
        (lambda: Integrator(max_steps=1e9), "received 1000000000.0"),
        (lambda: Integrator(divergence=0.5), "divergence must be a factor above 1"),
        (lambda: Recording(every=0), "every must be an integer >= 1, received 0"),
        (lambda: Recording(max_samples=1), "max_samples must be an integer >= 2"),
        (lambda: Window(length=-1), "window must be positive"),
        (lambda: Window(min_reversals=0), "min_reversals"),
        (lambda: Window(oscillation_rtol=0), "oscillation_rtol must be positive"),
        (lambda: Compensation(gain=0), "0 < c <= 1, received 0.0"),
        (lambda: Compensation(gain=1.5), "received 1.5"),
        (lambda: Compensation(deadzone=-0.1), "deadzone must be non-negative"),
        (lambda: Compensation(enabled="yes"), "enabled must be True or False"),
        (lambda: Compensation(model="coulomb"), "FrictionModel or None"),
        (lambda: Compensation.of("on"), "a Compensation or a bool"),
        (lambda: Envelope(alpha=0, beta=1), "alpha must be positive"),
        (lambda: Envelope(alpha=1, beta=math.inf), "beta must be finite"),
    ],
)
def test_bad_options_are_one_line_input_errors(build, needle):
    with pytest.raises(InputError) as info:
        build()
    assert needle in str(info.value) and "\n" not in str(info.value)


def test_seeds_may_be_sequences_for_sweeps():
    assert Sampling(rate=1e3, seed=(7, 12)).seed == (7, 12)
    assert Sampling(rate=1e3, seed=[7, 12]).seed == (7, 12)
    assert Sampling(seed=None).seed is None


def test_recording_stride_keeps_the_budget():
    r = Recording(max_samples=1000)
    for K in (1, 10, 999, 1000, 1001, 12345, 10**8):
        stride = r.stride(K)
        assert recorded_count(K, stride) <= 1000
        assert stride == 1 or recorded_count(K, stride - 1) > 1000  # the smallest that fits
    assert Recording(every=7).stride(100) == 7
    assert recorded_count(10, 3) == 5  # k = 0, 3, 6, 9 and the last, 10


def test_compensation_names_its_remedies():
    assert Compensation.of(False) == Compensation(enabled=False)
    assert (
        Compensation(gain=0.8, deadzone=0.02).remedies
        == "compensation gain c = 0.8, velocity dead-zone V = 0.02"
    )
    assert Compensation(enabled=False, gain=0.8).remedies == ""
    assert Compensation(model=FrictionModel.coulomb(0.4)).model.positive.Fc == 0.4


@pytest.mark.parametrize("T,needle", [(math.nan, "T must be finite"), (0.0, "T = 0 s is shorter than one"),
                                      ("ten", "T must be a real number")])  # fmt: skip
def test_a_bad_duration_is_an_input_error(T, needle):
    from frictobs.simulation import fig4

    with pytest.raises(InputError, match=needle):
        fig4(T=T)


def test_progress_must_be_callable():
    from frictobs.simulation import fig4

    with pytest.raises(InputError, match="progress must be a callable"):
        fig4(T=0.01, progress=True)
