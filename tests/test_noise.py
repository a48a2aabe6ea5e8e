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
from frictobs.model.plant import load_plant
from frictobs.model.problem import Gains, Problem
from frictobs.simulation import Sampling, simulate
from frictobs.synthesis.observer import synthesize

from .independent_noise import dense_hinf, sigma_direct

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
    # the prediction is the ZOH controller's sampled loop: its runs
    sim = _simulated_rms(gains, Sampling(rate=SAMPLE_RATE, noise=SIGMA, seed=3, scheme="zoh"))
    assert sim == pytest.approx(pred, rel=0.10)
    pred_d = noise_rms(pr, gains, rate=SAMPLE_RATE, sigma=math.hypot(SIGMA, QUANTUM)).rms
    sim_d = _simulated_rms(
        gains, Sampling(rate=SAMPLE_RATE, quantize=ENCODER_COUNTS, noise=QUANTUM, seed=4, scheme="zoh")
    )
    assert sim_d == pytest.approx(pred_d, rel=0.10)


def test_predicted_rms_is_at_least_the_feedthrough_part_and_grows_with_the_noise(arm):
    d = synthesize(arm, lam=PAPER_LAMBDA, binding=False)
    a = noise_rms(d.problem, d.gains, rate=5000.0, sigma=SIGMA)
    b = noise_rms(d.problem, d.gains, rate=5000.0, sigma=2 * SIGMA)
    assert a.rms >= a.feedthrough == pytest.approx(abs(d.k[0]) * SIGMA, rel=1e-12)
    assert b.rms == pytest.approx(2 * a.rms, rel=1e-9)  # linear in sigma
    assert a.spectral_radius < 1


# -- issue 18, item 1: the noise gain of a mid-frequency peak is not missed -----------------------

P3 = {  # the three-state plant with the arm's friction, and the gains it reported
    "A": [[0.0, 1.0, 0.0], [0.0, -3.0, 1.0], [0.0, -1.0, -5.0]],
    "B": [[0.0], [38.46153846153846], [0.0]],
    "C": [[1.0, 0.0, 0.0]],
    "E": [[0.0, 1.0, 0.0]],
}
P3_FRICTION = '[friction]\nform = "exp"\nFs = 0.57\nFc = 0.39\nvs = 0.07\ndelta = 1.0\nFv = 0.0\n'
P3_K = [101.38659862501954]
P3_L = [[106.01133665798753], [212.88014206609606], [-100.24187322907763]]


def _write_p3(tmp_path):
    path = tmp_path / "p3.toml"
    rows = "".join(f"{key} = {value!r}\n" for key, value in P3.items())
    path.write_text('name = "p3"\n' + rows + P3_FRICTION)
    return path


def _siso_peak_by_polynomials(A, B, C, d):
    """sup_w |G(jw)| of a SISO system with d != 0 from its poles and zeros (numpy polynomials, no
    Hamiltonian, no grid): |G(jw)|^2 = d^2 |Z(jw)|^2 / |P(jw)|^2 with Z, P monic, the zeros the
    eigenvalues of A - B C / d; the stationary points are the real roots of a polynomial."""
    P = np.poly(A)
    Z = np.poly(A - B @ C / d)

    def sq(c):  # |c(jw)|^2 as a polynomial in x = w^2 (numpy.polynomial order: lowest first)
        c = np.polynomial.Polynomial(c[::-1])
        re = np.polynomial.Polynomial(
            [c.coef[i] * (-1) ** (i // 2) if i % 2 == 0 else 0 for i in range(c.coef.size)]
        )
        im = np.polynomial.Polynomial(
            [c.coef[i] * (-1) ** (i // 2) if i % 2 else 0 for i in range(c.coef.size)]
        )
        # re, im are in w; both are even / odd in w, so re^2 + im^2 is a polynomial in w^2
        full = re**2 + im**2
        return np.polynomial.Polynomial(full.coef[::2])

    num, den = sq(Z), sq(P)
    crit = (num.deriv() * den - num * den.deriv()).roots()
    xs = [0.0] + [float(x.real) for x in crit if abs(x.imag) <= 1e-9 * abs(x) and x.real > 0]
    vals = [(abs(d) * math.sqrt(num(x) / den(x)), math.sqrt(x)) for x in xs]
    return max([*vals, (abs(d), math.inf)])


def test_item1_noise_gain_peak_not_at_infinity(tmp_path):
    """The issue's plant p3: the bisection that started at |D| reported gamma = |k| = 101.387 with
    a 'proven' upper end 101.3866; the norm is 113.75 at 12.8 rad/s (the issue's 40-digit check).
    Checked against the poles-and-zeros closed form and against the dense sweep."""
    plant = load_plant(_write_p3(tmp_path))
    lam = plant.sector_constant
    assert lam == pytest.approx(-2.5714285714285703, rel=1e-12)  # what `frictobs verify` printed
    gains = Gains(L=P3_L, k=P3_K)
    ng = noise_gain(Problem(plant, lam), gains)
    k = np.array(P3_K).reshape(1, -1)
    H = plant.E - k @ plant.C
    M = plant.A - np.array(P3_L) @ plant.C - lam * plant.B @ H
    L2 = np.array(P3_L) - lam * plant.B @ k
    exact, w_exact = _siso_peak_by_polynomials(M, -L2, H, -P3_K[0])
    dense, _ = dense_hinf(M, -L2, H, -k)
    assert exact >= 113.75 and 12.0 < w_exact < 13.5
    assert dense == pytest.approx(exact, rel=1e-9)
    assert ng.gamma == pytest.approx(exact, rel=1e-9)
    assert ng.frequency == pytest.approx(w_exact, rel=1e-4)
    assert ng.upper >= exact and ng.upper <= exact * (1 + 1e-6)


def _place(A, c, poles):
    """Observer gain l (n, 1) with eig(A - l c) = poles for one output row c (Ackermann)."""
    n = A.shape[0]
    O = np.vstack([c @ np.linalg.matrix_power(A, i) for i in range(n)])
    phi = np.real(np.poly(poles))
    phiA = sum(coef * np.linalg.matrix_power(A, n - i) for i, coef in enumerate(phi))
    return phiA @ np.linalg.solve(O, np.eye(n)[:, -1:])


def _random_pair(rng):
    """A random plant of the paper's class, lambda, and gains whose error dynamics are stable:
    L - lambda B k places the poles of M = (A - lambda B E) - (L - lambda B k) C (the second
    output, if any, gets a random column first, then the first output places the poles)."""
    n, m = int(rng.integers(2, 7)), int(rng.integers(1, 3))
    A, B = rng.normal(size=(n, n)), rng.normal(size=(n, 1))
    C, E = rng.normal(size=(m, n)), rng.normal(size=(1, n))
    lam = float(rng.uniform(-2.0, 2.0))
    k = rng.normal(size=m) * 10.0 ** rng.uniform(-1.0, 2.0)
    poles = []
    while len(poles) < n:
        wn, zeta = 10.0 ** rng.uniform(-1.0, 1.0), rng.uniform(0.05, 1.0)
        if n - len(poles) >= 2 and zeta < 0.95:
            re, im = -zeta * wn, wn * math.sqrt(1 - zeta**2)
            poles += [complex(re, im), complex(re, -im)]
        else:
            poles.append(-wn * (1.0 + 0.01 * len(poles)))
    A0 = A - lam * B @ E
    L2 = np.zeros((n, m))
    if m == 2:
        L2[:, 1] = rng.normal(size=n)
    L2[:, :1] = _place(A0 - L2[:, 1:] @ C[1:], C[:1], poles)
    L = L2 + lam * B @ k.reshape(1, -1)
    return A, B, C, E, lam, L, k


def test_item1_noise_gain_never_below_a_dense_sweep_on_500_random_pairs():
    """Issue 18's 'Must show': 500 seeded random (plant, gains) pairs whose peak is at a finite
    frequency (the dense sweep's norm above |k| (1 + 1e-6)); the noise gain is compared with the
    independent sweep + golden-section refinement of tests/independent_noise.py: no
    underestimate beyond 1e-9 relative, the proven upper end above the reference, gamma attained
    at the frequency it names, and no overestimate beyond 1e-6 either. (Pairs with cond M > 1e6
    are left out: rounding alone puts any evaluation of T_w(jw) more than 1e-9 off there.)"""
    from frictobs.model.plant import Plant

    rng = np.random.default_rng(20240518)
    under, over, bad_upper, not_attained, checked, tried = [], [], [], [], 0, 0
    while checked < 500:
        tried += 1
        assert tried < 5000, "too few random pairs with a finite-frequency peak"
        A, B, C, E, lam, L, k = _random_pair(rng)
        kk = k.reshape(1, -1)
        H = E - kk @ C
        M = A - L @ C - lam * B @ H
        if np.max(np.linalg.eigvals(M).real) >= -1e-6 or np.abs(L).max() > 1e4 or np.linalg.cond(M) > 1e6:
            continue  # gains beyond 1e4 (a nearly unobservable C), or G(jw) itself not accurate to 1e-9
        ref, w_ref = dense_hinf(M, -(L - lam * B @ kk), H, -kk)
        if not ref > np.linalg.norm(k) * (1 + 1e-6):
            continue
        checked += 1
        ng = noise_gain(Problem(Plant(A=A, B=B, C=C, E=E), lam), Gains(L=L, k=k))
        if ng.gamma < ref * (1 - 1e-9):
            under.append((tried, ng.gamma, ref, w_ref))
        if ng.gamma > ref * (1 + 1e-6):
            over.append((tried, ng.gamma, ref))
        if not ng.gamma <= ng.upper or ng.upper < ref * (1 - 1e-12):
            bad_upper.append((tried, ng.gamma, ng.upper, ref))
        if math.isfinite(ng.frequency):
            at = sigma_direct(M, -(L - lam * B @ kk), H, -kk, ng.frequency)[0]
            if at != pytest.approx(ng.gamma, rel=1e-9):
                not_attained.append((tried, ng.gamma, at))
    assert under == [] and bad_upper == [] and over == [] and not_attained == []
