"""The accuracy cases of noise-aware design: the noise gain against a dense frequency sweep,
the noise limit against the arm's closed form, the predicted noise RMS against the simulator,
and the sampled-data check at a rate where the simulator diverges."""

from __future__ import annotations

import math

import numpy as np

from frictobs.bench._model import AccuracyCase, Context
from frictobs.model.paper import (
    ARM_FV_IN_A,
    ARM_INERTIA,
    ENCODER_COUNTS,
    NOMINAL_K,
    NOMINAL_L,
    NOMINAL_N,
    PAPER_LAMBDA,
)

__all__ = ["noise_cases"]

G = 150.0


def _paper():
    from frictobs.model.plant import rotating_arm
    from frictobs.model.problem import Gains, Problem

    return Problem(rotating_arm(), PAPER_LAMBDA), Gains(L=NOMINAL_L, k=NOMINAL_K, N=NOMINAL_N)


def _dense_gamma(ctx: Context) -> float:
    """max over 1e5 log-spaced frequencies of |T_w(jw)| from its definition (batched numpy)."""
    problem, g = _paper()
    p, lam = problem.plant, problem.lam
    k = g.k.reshape(1, -1)
    H = p.E - k @ p.C
    M = p.A - g.L @ p.C - lam * p.B @ H
    L2 = g.L - lam * p.B @ k
    w = np.geomspace(1e-2, 1e4, 100_000)
    T = -H @ np.linalg.solve(1j * w[:, None, None] * np.eye(p.n) - M, np.broadcast_to(L2, (w.size, p.n, 1)))
    return float(max(np.max(np.abs(T[:, 0, 0] - k[0, 0])), abs(k[0, 0])))


def _gamma(ctx: Context) -> float:
    from frictobs.analysis.noise import noise_gain

    problem, g = _paper()
    return noise_gain(problem, g).gamma


def _limited(ctx: Context):
    from frictobs.analysis.noise_limit import synthesize_noise_limited
    from frictobs.model.plant import rotating_arm

    return ctx.memo(
        ("noise-limited", G),
        lambda: synthesize_noise_limited(rotating_arm(), lam=PAPER_LAMBDA, max_noise_gain=G),
    )


def _rms_ratio(ctx: Context) -> float:
    """Simulated RMS of s = E x - z (seeded white noise of one count, 5 kHz, Table II gains, the
    ZOH controller whose sampled loop the prediction is) over the predicted one."""
    from frictobs.analysis.noise import noise_rms
    from frictobs.simulation import Sampling, simulate

    problem, g = _paper()
    sigma = 2 * math.pi / ENCODER_COUNTS / math.sqrt(12)
    pred = noise_rms(problem, g, rate=5000.0, sigma=sigma).rms
    r = simulate(problem.plant, gains=g, sampling=Sampling(rate=5000.0, noise=sigma, seed=7, scheme="zoh"),
                 T=10.0)  # fmt: skip
    s = (r.E @ r.x.T).ravel() - r.v_hat.ravel()
    return float(np.sqrt(np.mean(s[r.t > 2.0] ** 2))) / pred


def _radius_r1000(rate: float):
    def compute(ctx: Context) -> float:
        from frictobs.analysis.sampled import sampled_check
        from frictobs.model.plant import rotating_arm
        from frictobs.synthesis.observer import synthesize

        d = ctx.memo(
            ("design", "arm r1000"),
            lambda: synthesize(rotating_arm(), lam=PAPER_LAMBDA, max_pole_radius=1000.0, binding=False),
        )
        return sampled_check(d.problem, d.gains, rate=rate).spectral_radius

    return compute


def noise_cases() -> list[AccuracyCase]:
    bound = G + (PAPER_LAMBDA + ARM_FV_IN_A) / ARM_INERTIA
    return [
        AccuracyCase(
            "noise.paper.gamma", _gamma, 341.0, atol=0.5, unit="rad/s per rad",
            source="Table II gains: ||T_w||_inf, a mid-frequency peak of about 341",
        ),
        AccuracyCase(
            "noise.paper.gamma_vs_sweep", lambda ctx: _gamma(ctx) / _dense_gamma(ctx), 1.0, rtol=1e-6,
            unit="ratio", source="the Hamiltonian test against a dense sweep of 1e5 frequencies (numpy)",
        ),
        AccuracyCase(
            "noise.arm.g150.ratio", lambda ctx: _limited(ctx).beta / bound, 0.99, check="at_least",
            unit="beta/bound", source=f"gamma >= |k|: beta < G + (lambda + Fv)/J = {bound:.6g} (closed form)",
        ),
        AccuracyCase(
            "noise.arm.g150.gamma", lambda ctx: _limited(ctx).noise.gamma, G, check="at_most",
            unit="rad/s per rad", source="the noise limit max_noise_gain = 150 holds",
        ),
        AccuracyCase(
            "noise.paper.rms_vs_simulation", _rms_ratio, 1.0, atol=0.1, unit="ratio",
            source="simulated / predicted RMS of s, 5 kHz, seeded white noise of one count (2e4 counts)",
        ),
        AccuracyCase(
            "sampled.arm.r1000.250hz", _radius_r1000(250.0), 1.0, check="at_least", unit="spectral radius",
            source="an R = 1000 design sampled at 250 Hz is unstable (the simulator diverges)",
        ),
        AccuracyCase(
            "sampled.arm.r1000.5khz", _radius_r1000(5000.0), 1.0, check="at_most", unit="spectral radius",
            source="the same design at 5 kHz is stable",
        ),
    ]  # fmt: skip
