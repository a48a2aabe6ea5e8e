"""Measurement noise through the compensator: the noise gain gamma and the predicted RMS.

With y = C x + w, the compensation of eq. (11) evaluates the friction at
z = E xh + k (y - C xh); the error s = E x - z of that argument obeys, for the loop-transformed
error dynamics of Theorem 1 with the friction increment set to zero (F(v) = lambda v),

    e' = M e - L2 w,   s = H e - k w,   L2 = L - lambda B k,

so the noise reaches s through T_w(s) = -H (sI - M)^-1 L2 - k [rad/s per rad]. Two figures
answer two questions:

* the **noise gain** gamma = ||T_w||_inf = sup_w sigma_max(T_w(jw)), the worst amplification
  at any frequency (>= |k|, the feedthrough), computed exactly for given gains by the
  Hamiltonian test (Boyd-Balakrishnan / Bruinsma-Steinbuch): gamma is attained at the
  returned frequency, and the Hamiltonian at gamma (1 + rtol) has no imaginary eigenvalue;
* the **predicted RMS** of s for encoder quantisation sampled at ``rate``: white noise of one
  count (variance q^2 / 12 per output) through the sampled loop as the simulator implements it
  (plant and observer discretised with zero-order hold, the compensation held over the
  sample, the friction at its sector slope lambda), by a discrete Lyapunov equation.

The paper's gains (k = 98, L = [100, 80]') have gamma = 341 from a mid-frequency peak and a
smaller RMS than a design whose gamma = |k| = 196 is flat up to high frequency.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from frictobs.errors import InputError, NumericalError
from frictobs.model.problem import Gains, Problem

__all__ = ["NoiseGain", "NoiseRMS", "noise_gain", "noise_rms", "noise_transfer"]


def noise_transfer(problem: Problem, gains: Gains) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(M, -L2, H, -k) of T_w(s) = -H (sI - M)^-1 L2 - k: w [rad] (m,) to s [rad/s]."""
    M, H = problem.error_matrices(gains)
    k = gains.k.reshape(1, -1)
    L2 = gains.L - problem.lam * problem.plant.B @ k
    return M, -L2, H, -k


@dataclass(frozen=True)
class NoiseGain:
    """The H-infinity norm of T_w (module docstring).

    Attributes
    ----------
    gamma : float
        ||T_w||_inf [rad/s per rad], attained at ``frequency`` (or approached as w -> inf).
    frequency : float
        Where the peak is [rad/s]; ``math.inf`` when the supremum is the feedthrough |k|.
    feedthrough : float
        |k| (2-norm over the outputs) [rad/s per rad], a lower bound of gamma.
    upper : float
        gamma (1 + rtol): the Hamiltonian test proves ||T_w||_inf < upper.
    """

    gamma: float
    frequency: float
    feedthrough: float
    upper: float

    def to_dict(self) -> dict:
        return {
            "gamma": self.gamma,
            "frequency": None if math.isinf(self.frequency) else self.frequency,
            "feedthrough": self.feedthrough,
            "upper": self.upper,
            "units": {"gamma": "rad/s per rad", "frequency": "rad/s"},
        }


def _sigma(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, w: float) -> float:
    if math.isinf(w):
        return float(np.linalg.norm(D, 2))
    G = C @ np.linalg.solve(1j * w * np.eye(A.shape[0]) - A, B) + D
    return float(np.linalg.norm(G, 2))


def _hamiltonian(A, B, C, D, gamma):
    """The Hamiltonian matrix whose imaginary eigenvalues are the frequencies at which
    sigma_max(G(jw)) = gamma (gamma > sigma_max(D))."""
    m = B.shape[1]
    p = C.shape[0]
    R = D.T @ D - gamma**2 * np.eye(m)
    S = D @ D.T - gamma**2 * np.eye(p)
    Ri = np.linalg.inv(R)
    Si = np.linalg.inv(S)
    top = np.hstack([A - B @ Ri @ D.T @ C, -gamma * B @ Ri @ B.T])
    bottom = np.hstack([gamma * C.T @ Si @ C, -A.T + C.T @ D @ Ri @ B.T])
    return np.vstack([top, bottom])


def _imaginary_frequencies(Hm: np.ndarray, scale: float) -> np.ndarray:
    ev = np.linalg.eigvals(Hm)
    tol = 1e-8 * max(scale, 1.0)
    on_axis = ev[np.abs(ev.real) <= tol * np.maximum(1.0, np.abs(ev))]
    return np.unique(np.round(np.abs(on_axis.imag), 14))


def hinf_norm(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, *, rtol: float = 1e-9
) -> tuple[float, float, float]:
    """(gamma, the frequency where it is attained, the proven upper end gamma (1 + 2 rtol))
    of a stable (A, B, C, D), by the two-step Hamiltonian algorithm (quadratically convergent).

    The system is first balanced and time-normalised (its transfer function is unchanged; the
    frequencies are scaled back)."""
    from frictobs.checks.linsys import balance

    A, B, C, D = (np.asarray(x, dtype=float) for x in (A, B, C, D))

    ev = np.linalg.eigvals(A)
    if np.max(ev.real) >= 0:
        raise InputError("the noise gain needs M Hurwitz (the gains do not satisfy Theorem 1)")
    d = balance(np.abs(A) + 1e-300)
    A, B, C = A * d[None, :] / d[:, None], B / d[:, None], C * d[None, :]
    w0 = max(float(np.max(np.abs(ev))), 1e-300)
    A, B = A / w0, B / w0
    ev = ev / w0
    # lower bound: the feedthrough, the gain at 0 and at the poles' frequencies
    candidates = [math.inf, 0.0, *np.abs(ev.imag[ev.imag > 0]), *np.abs(ev)]
    gains = [(_sigma(A, B, C, D, w), w) for w in candidates]
    lo, w_lo = max(gains, key=lambda g: g[0])
    scale = float(np.linalg.norm(A, 2)) + 1.0
    for _ in range(60):
        gamma = lo * (1.0 + 2.0 * rtol)
        if gamma <= float(np.linalg.norm(D, 2)) * (1.0 + 1e-15):
            gamma = float(np.linalg.norm(D, 2)) * (1.0 + 2.0 * rtol) + 1e-300
        freqs = _imaginary_frequencies(_hamiltonian(A, B, C, D, gamma), scale)
        if freqs.size == 0:
            return lo, w_lo * w0, gamma
        pts = [0.5 * (a + b) for a, b in itertools.pairwise(freqs)] + list(freqs)
        best = max(((_sigma(A, B, C, D, w), w) for w in pts), key=lambda g: g[0])
        if best[0] <= lo * (1.0 + rtol):
            return lo, w_lo * w0, gamma
        lo, w_lo = best
    raise NumericalError("the noise-gain iteration did not converge (ill-conditioned system)")


def noise_gain(problem: Problem, gains: Gains, *, rtol: float = 1e-9) -> NoiseGain:
    """gamma = ||T_w||_inf for the gains (module docstring); needs M Hurwitz."""
    M, Bw, H, Dw = noise_transfer(problem, gains)
    gamma, w, upper = hinf_norm(M, Bw, H, Dw, rtol=rtol)
    return NoiseGain(gamma=gamma, frequency=w, feedthrough=float(np.linalg.norm(Dw, 2)), upper=upper)


@dataclass(frozen=True)
class NoiseRMS:
    """Predicted RMS of the friction argument's error s = E x - z under sampled noise.

    Attributes
    ----------
    rms : float
        Predicted RMS of s [rad/s]; ``math.inf`` when the sampled loop is unstable.
    feedthrough : float
        The part |k| sigma of the direct term alone [rad/s].
    sigma : float
        Standard deviation of the noise per output [rad] (q / sqrt(12) for a quantum q).
    rate : float
        Sample rate [Hz].
    spectral_radius : float
        Of the sampled loop that carries the noise (< 1: the prediction is finite).
    """

    rms: float
    feedthrough: float
    sigma: float
    rate: float
    spectral_radius: float

    def to_dict(self) -> dict:
        return {
            "rms": None if math.isinf(self.rms) else self.rms,
            "feedthrough": self.feedthrough,
            "sigma": self.sigma,
            "rate": self.rate,
            "spectral_radius": self.spectral_radius,
            "units": {"rms": "rad/s", "feedthrough": "rad/s", "sigma": "rad", "rate": "Hz"},
        }


def noise_rms(problem: Problem, gains: Gains, *, rate: float, sigma: float) -> NoiseRMS:
    """Predicted RMS of s for white measurement noise of standard deviation ``sigma`` [rad]
    per output, sampled at ``rate`` [Hz] (module docstring; the loop of
    :func:`frictobs.analysis.sampled.sampled_loop` with the noise as an input)."""
    from scipy.linalg import solve_discrete_lyapunov

    from frictobs.analysis.sampled import sampled_loop

    if gains.N is None:
        raise InputError("the predicted noise RMS needs N (the sampled loop includes the feedback)")
    if isinstance(sigma, bool) or not isinstance(sigma, (int, float, np.integer, np.floating)):
        raise InputError(f"sigma must be a number [rad], received {sigma!r}")
    sigma = float(sigma)
    if not (math.isfinite(sigma) and sigma >= 0):
        raise InputError(f"sigma must be finite and >= 0 [rad], received {sigma!r}")
    loop = sampled_loop(problem, gains, rate=rate, friction_slope=problem.lam)
    # the RMS is linear in sigma: computed for sigma = 1 and scaled, so that no sigma**2 overflows
    k = gains.k.reshape(1, -1)
    rho = loop.spectral_radius
    feed = sigma * float(np.sqrt((k @ k.T).item()))
    if not rho < 1.0:
        return NoiseRMS(math.inf, feed, sigma, float(rate), rho)
    X = solve_discrete_lyapunov(loop.A, loop.Bw @ loop.Bw.T)
    Cs = loop.Cs
    var = float((Cs @ X @ Cs.T).item()) + float((k @ k.T).item())
    return NoiseRMS(sigma * math.sqrt(max(var, 0.0)), feed, sigma, float(rate), rho)
