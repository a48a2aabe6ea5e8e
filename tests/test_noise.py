"""The noise gain and the predicted noise RMS (frictobs.analysis.noise).

References that share no code with the package: T_w evaluated from its definition on a dense
frequency grid, refined by golden-section search; the feedthrough bound gamma >= |k|; the
paper's gains (a mid-frequency peak); and the simulator (its own discretisation and kernel)
driven by seeded white noise, for the predicted RMS.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from frictobs import rotating_arm
from frictobs.analysis.noise import noise_gain, noise_rms
from frictobs.bench import flexible_arm, random_plant
from frictobs.model.paper import ENCODER_COUNTS, NOMINAL_K, NOMINAL_L, NOMINAL_N, PAPER_LAMBDA, SAMPLE_RATE
from frictobs.model.problem import Gains, Problem
from frictobs.simulation import Sampling, simulate
from frictobs.synthesis.observer import synthesize

QUANTUM = 2 * math.pi / ENCODER_COUNTS
SIGMA = QUANTUM / math.sqrt(12)
PAPER = Gains(L=NOMINAL_L, k=NOMINAL_K, N=NOMINAL_N)


def _tw(plant, lam, L, k, w):
    """sigma_max of T_w(jw) = -H (jw - M)^-1 (L - lam B k) - k, straight from the definitions."""
    L, k = np.asarray(L, float), np.asarray(k, float).reshape(1, -1)
    H = plant.E - k @ plant.C
    M = plant.A - L @ plant.C - lam * plant.B @ H
    L2 = L - lam * plant.B @ k
    G = -H @ np.linalg.solve(1j * w * np.eye(plant.n) - M, L2) - k
    return float(np.linalg.svd(G, compute_uv=False)[0])


def _dense_gamma(plant, lam, L, k):
    """Max over 20,000 log-spaced frequencies and the feedthrough, refined by golden section."""
    L, k = np.asarray(L, float), np.asarray(k, float)
    M = plant.A - L @ plant.C - lam * plant.B @ (plant.E - k.reshape(1, -1) @ plant.C)
    w0 = float(np.max(np.abs(np.linalg.eigvals(M))))
    w = np.geomspace(1e-6 * w0, 1e6 * w0, 20_000)
    vals = np.array([_tw(plant, lam, L, k, x) for x in w])
    i = int(np.argmax(vals))
    best = max(vals[i], float(np.linalg.norm(k)))
    if 0 < i < w.size - 1:  # golden section in log w around the grid's peak
        a, b = math.log(w[i - 1]), math.log(w[i + 1])
        g = (math.sqrt(5) - 1) / 2
        for _ in range(80):
            c, d = b - g * (b - a), a + g * (b - a)
            if _tw(plant, lam, L, k, math.exp(c)) > _tw(plant, lam, L, k, math.exp(d)):
                b = d
            else:
                a = c
        best = max(best, _tw(plant, lam, L, k, math.exp(0.5 * (a + b))))
    return best


def _designs():
    arm = rotating_arm()
    out = [("paper", arm, PAPER_LAMBDA, PAPER)]
    for R, frac in ((100.0, 1.0), (50.0, 0.9), (20.0, 1.0)):
        d = synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=R, decay_fraction=frac, binding=False)
        out.append((f"arm R={R:g} f={frac:g}", arm, PAPER_LAMBDA, d.gains))
    for n, seed in ((3, 9), (4, 4)):
        pr = random_plant(n, seed)
        d = synthesize(pr.plant, lam=pr.lam, max_pole_radius=10.0, max_k=100.0, binding=False)
        out.append((f"random n{n}s{seed}", pr.plant, pr.lam, d.gains))
    pr = flexible_arm(1, 0)
    d = synthesize(pr.plant, lam=pr.lam, binding=False)
    out.append(("flexible arm", pr.plant, pr.lam, d.gains))
    return out


DESIGNS = _designs()


@pytest.mark.parametrize(("name", "plant", "lam", "gains"), DESIGNS, ids=[d[0] for d in DESIGNS])
def test_noise_gain_agrees_with_a_dense_sweep(name, plant, lam, gains):
    ng = noise_gain(Problem(plant, lam), gains)
    ref = _dense_gamma(plant, lam, gains.L, gains.k)
    assert ng.gamma == pytest.approx(ref, rel=1e-6)
    assert ng.gamma >= ng.feedthrough == pytest.approx(float(np.linalg.norm(gains.k)), rel=1e-15)
    assert ng.upper >= ng.gamma
    if math.isfinite(ng.frequency):  # attained where it says
        assert _tw(plant, lam, gains.L, gains.k, ng.frequency) == pytest.approx(ng.gamma, rel=1e-12)


def test_the_papers_gains_peak_at_mid_frequency_and_the_default_is_flat(arm):
    """The paper's gains: gamma = 341 at about 14 rad/s, far above |k| = 98; the default design
    (R = 100): gamma = |k| = 195.8, the supremum approached as w -> inf."""
    ng = noise_gain(Problem(arm, PAPER_LAMBDA), PAPER)
    assert ng.gamma == pytest.approx(340.84, abs=0.01)
    assert 10 < ng.frequency < 20
    d = synthesize(arm, lam=PAPER_LAMBDA)
    flat = noise_gain(d.problem, d.gains)
    assert math.isinf(flat.frequency) and flat.gamma == pytest.approx(abs(d.k[0]), rel=1e-12)


def _simulated_rms(gains, sampling):
    """RMS of s = E x - z (z: the friction argument the compensator used) after 2 s of a 10 s
    Fig. 4 run: the simulator's own discretisation and noise."""
    r = simulate(rotating_arm(), gains=gains, sampling=sampling, T=10.0)
    s = (r.E @ r.x.T).ravel() - r.v_hat.ravel()
    return float(np.sqrt(np.mean(s[r.t > 2.0] ** 2)))


@pytest.mark.parametrize("which", [0, 1, 2])
def test_predicted_rms_matches_the_simulator_with_white_noise(which):
    """One count of white noise (seeded Gaussian, std q / sqrt(12)) at 5 kHz, and quantisation
    to 2e4 counts with a seeded dither of one count (the quantisation error is then white):
    the simulated RMS of s is within 10 % of the prediction (it is within 1 % in practice)."""
    _name, arm, lam, gains = DESIGNS[which]
    pr = Problem(arm, lam)
    pred = noise_rms(pr, gains, rate=SAMPLE_RATE, sigma=SIGMA).rms
    sim = _simulated_rms(gains, Sampling(rate=SAMPLE_RATE, noise=SIGMA, seed=3))
    assert sim == pytest.approx(pred, rel=0.10)
    pred_d = noise_rms(pr, gains, rate=SAMPLE_RATE, sigma=math.hypot(SIGMA, QUANTUM)).rms
    sim_d = _simulated_rms(gains, Sampling(rate=SAMPLE_RATE, quantize=ENCODER_COUNTS, noise=QUANTUM, seed=4))
    assert sim_d == pytest.approx(pred_d, rel=0.10)


def test_predicted_rms_is_at_least_the_feedthrough_part_and_grows_with_the_noise(arm):
    d = synthesize(arm, lam=PAPER_LAMBDA, binding=False)
    a = noise_rms(d.problem, d.gains, rate=5000.0, sigma=SIGMA)
    b = noise_rms(d.problem, d.gains, rate=5000.0, sigma=2 * SIGMA)
    assert a.rms >= a.feedthrough == pytest.approx(abs(d.k[0]) * SIGMA, rel=1e-12)
    assert b.rms == pytest.approx(2 * a.rms, rel=1e-9)  # linear in sigma
    assert a.spectral_radius < 1
