"""The design at a sample rate (frictobs.analysis.sampled), against closed forms and the simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from frictobs.analysis.sampled import sampled_check, sampled_loop
from frictobs.controller.zoh import zoh
from frictobs.model.paper import NOMINAL_K, NOMINAL_L, NOMINAL_N, PAPER_LAMBDA
from frictobs.model.problem import Gains, Problem
from frictobs.simulation import Sampling, simulate
from frictobs.synthesis.observer import synthesize

PAPER = Gains(L=NOMINAL_L, k=NOMINAL_K, N=NOMINAL_N)


def test_zoh_of_a_damped_integrator_is_its_closed_form():
    """x1' = x2, x2' = -a x2 + u: Phi and Gam by hand."""
    a, T = 3.0, 0.01
    Phi, Gam = zoh(np.array([[0.0, 1.0], [0.0, -a]]), np.array([[0.0], [1.0]]), T)
    e = math.exp(-a * T)
    assert np.allclose(Phi, [[1.0, (1 - e) / a], [0.0, e]], rtol=1e-13)
    assert np.allclose(Gam.ravel(), [(T - (1 - e) / a) / a, (1 - e) / a], rtol=1e-12)


def test_the_sampled_loop_tends_to_the_continuous_one(arm):
    """As the rate grows the sampled decay rate tends to min(-Re eig M, -Re eig(A + B N))."""
    d = synthesize(arm, lam=PAPER_LAMBDA, binding=False)
    errs = []
    for rate in (5e3, 5e4, 5e5, 5e6):
        c = sampled_check(d.problem, d.gains, rate=rate)
        errs.append(abs(c.sampled_rate - c.continuous_rate) / c.continuous_rate)
    assert errs == sorted(errs, reverse=True) and errs[-1] < 0.01
    assert c.continuous_rate == pytest.approx(20.0, rel=1e-9)  # the poles of A + B N: -20, -24


def _loop_by_hand(problem, gains, rate):
    """The same loop written out sample by sample (friction at slope lambda), for 2000 samples
    from a unit state: the growth factor of the state norm."""
    p, lam, Ts = problem.plant, problem.lam, 1.0 / rate
    Phl, Gml = zoh(p.A - lam * p.B @ p.E, p.B, Ts)
    Pho, Gmo = zoh(p.A + p.B @ gains.N - gains.L @ p.C, gains.L, Ts)
    x, xh = np.ones(p.n), np.zeros(p.n)
    norms = []
    for _ in range(2000):
        y = p.C @ x
        z = p.E @ xh + gains.k @ (y - p.C @ xh)
        u = gains.N @ xh + lam * z
        x, xh = Phl @ x + Gml @ u, Pho @ xh + Gmo @ y
        norms.append(np.linalg.norm(np.concatenate([x, xh])))
    return (norms[-1] / norms[-1001]) ** (1 / 1000)


@pytest.mark.parametrize(("R", "rate"), [(1000.0, 250.0), (1000.0, 5000.0), (100.0, 5000.0)])
def test_spectral_radius_is_the_growth_of_the_loop_written_by_hand(arm, R, rate):
    d = synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=R, binding=False)
    loop = sampled_loop(d.problem, d.gains, rate=rate, friction_slope=PAPER_LAMBDA)
    assert _loop_by_hand(d.problem, d.gains, rate) == pytest.approx(loop.spectral_radius, rel=1e-3)


def test_an_r1000_design_is_unstable_at_250_hz_like_the_simulator_says(arm):
    d = synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=1000.0, binding=False)
    bad = sampled_check(d.problem, d.gains, rate=250.0)
    assert bad.verdict == "unstable" and bad.spectral_radius > 1
    assert "grows at" in bad.describe() and "passes at" in bad.describe()
    run = simulate(arm, gains=d.gains, sampling=Sampling(rate=250.0), T=2.0)
    assert run.metrics.diverged
    good = sampled_check(d.problem, d.gains, rate=5000.0)
    assert good.passed
    run = simulate(arm, gains=d.gains, sampling=Sampling(rate=5000.0), T=2.0)
    assert not run.metrics.diverged and run.metrics.steady_state_error < 1e-6
    # the rate it names passes, and 2 % below it does not (bisection to 1 %)
    assert sampled_check(d.problem, d.gains, rate=bad.passes_at).passed
    assert not sampled_check(d.problem, d.gains, rate=bad.passes_at / 1.02).passed


def test_the_papers_gains_at_5_khz(arm):
    c = sampled_check(Problem(arm, PAPER_LAMBDA), PAPER, rate=5000.0)
    assert c.passed and c.spectral_radius < 1 and c.observer_poles_ts < 0.01


def test_bad_rate_and_missing_feedback(arm):
    from frictobs.errors import InputError

    with pytest.raises(InputError, match="rate must be positive"):
        sampled_check(Problem(arm, PAPER_LAMBDA), PAPER, rate=0.0)
    with pytest.raises(InputError, match="needs N"):
        sampled_check(Problem(arm, PAPER_LAMBDA), Gains(L=NOMINAL_L, k=NOMINAL_K), rate=5000.0)


def _mp_sampled_decay(plant, lam, L, k, N, rate, dps=60):
    """Independent reference: the sampled loop of the module docstring in mpmath at ``dps``
    digits (ZOH by the matrix exponential of the augmented matrix, eigenvalues by mpmath);
    returns (spectral radius, -ln(rho) / Ts)."""
    import mpmath as mp

    with mp.workdps(dps):
        Ts = 1 / mp.mpf(rate)
        A, B, C, E = (mp.matrix(x.tolist()) for x in (plant.A, plant.B, plant.C, plant.E))
        L, N = mp.matrix(np.asarray(L).tolist()), mp.matrix(np.asarray(N).tolist())
        k = mp.matrix(np.asarray(k).reshape(1, -1).tolist())
        lam = mp.mpf(lam)
        n = A.rows

        def zoh_mp(F, G):
            m = G.cols
            aug = mp.zeros(n + m, n + m)
            for i in range(n):
                for j in range(n):
                    aug[i, j] = F[i, j] * Ts
                for j in range(m):
                    aug[i, n + j] = G[i, j] * Ts
            ex = mp.expm(aug)
            return ex[0:n, 0:n], ex[0:n, n : n + m]

        H = E - k * C
        Phi_l, Gam_l = zoh_mp(A - lam * B * E, B)
        Phi_o, Gam_o = zoh_mp(A + B * N - L * C, L)
        top_l, top_r = Phi_l + lam * Gam_l * k * C, Gam_l * (N + lam * H)
        bot_l, bot_r = Gam_o * C, Phi_o
        loop = mp.zeros(2 * n, 2 * n)
        for i in range(n):
            for j in range(n):
                loop[i, j], loop[i, n + j] = top_l[i, j], top_r[i, j]
                loop[n + i, j], loop[n + i, n + j] = bot_l[i, j], bot_r[i, j]
        rho = max(abs(v) for v in mp.eig(loop, left=False, right=False))
        return rho, -mp.log(rho) / Ts


@pytest.mark.parametrize("rate", [1e14, 1e13, 1e10, 5e3, 100.0])
def test_item6_sampled_verdict_at_extreme_rates_matches_mpmath(arm, rate):
    """verify --k 98 --L 100 80 --N -8 -0.9 --rate 1e14 said UNSTABLE (rho rounded above 1) and
    1e13 Hz reported 2.897 1/s: the decay rate against the 60-digit loop, at every rate."""
    import mpmath as mp

    problem = Problem(arm, PAPER_LAMBDA)
    gains = Gains(L=[[100.0], [80.0]], k=[98.0], N=[[-8.0, -0.9]])
    c = sampled_check(problem, gains, rate=rate)
    rho, decay = _mp_sampled_decay(arm, PAPER_LAMBDA, gains.L, gains.k, gains.N, rate)
    assert c.sampled_rate == pytest.approx(float(decay), rel=1e-7)
    assert c.spectral_radius == pytest.approx(float(rho), rel=1e-12)
    assert (c.verdict == "unstable") == (rho >= 1)
    if rate >= 1e10:  # the truth decays (rho = 1 - 2.1e-14 at 1e14 Hz) at the continuous rate
        assert rho < 1 and float(mp.mpf(1) - rho) < 1e-8
        assert c.verdict == "ok"
        assert c.sampled_rate == pytest.approx(c.continuous_rate, rel=1e-6)
    if rate == 100.0:
        assert rho > 1 and c.verdict == "unstable"
