"""Measurement noise through the compensator: the noise gain gamma and the predicted RMS.

With y = C x + w, the compensation of eq. (11) evaluates the friction at
z = E xh + k (y - C xh); the error s = E x - z of that argument obeys, for the loop-transformed
error dynamics of Theorem 1 with the friction increment set to zero (F(v) = lambda v),

    e' = M e - L2 w,   s = H e - k w,   L2 = L - lambda B k,

so the noise reaches s through T_w(s) = -H (sI - M)^-1 L2 - k [rad/s per rad]. Two figures
answer two questions:

* the **noise gain** gamma = ||T_w||_inf = sup_w sigma_max(T_w(jw)), the worst amplification
  at any frequency (>= |k|, the feedthrough), bracketed for given gains: gamma is attained at
  the returned frequency (a dense sweep with local refinement, then the two-step Hamiltonian
  iteration of Boyd-Balakrishnan), and ``upper`` is a level at which the Hamiltonian has no
  eigenvalue within its rounding bound of the imaginary axis, so gamma <= ||T_w||_inf < upper;
* the **predicted RMS** of s for encoder quantisation sampled at ``rate``: white noise of one
  count (variance q^2 / 12 per output) through the sampled loop as the simulator implements it
  (plant and observer discretised with zero-order hold, the compensation held over the
  sample, the friction at its sector slope lambda), by a discrete Lyapunov equation.

The paper's gains (k = 98, L = [100, 80]') have gamma = 341 from a mid-frequency peak and a
smaller RMS than a design whose gamma = |k| = 196 is flat up to high frequency.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from frictobs._validate import as_finite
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
        Proven upper end, normally gamma (1 + 2 rtol): the Hamiltonian at this level has no
        eigenvalue within its rounding bound of the imaginary axis, so ||T_w||_inf < upper.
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
    Z = -A.astype(complex)
    Z.flat[:: A.shape[0] + 1] += 1j * w
    G = C @ np.linalg.solve(Z, B) + D
    if G.shape[0] == 1 or G.shape[1] == 1:  # a row or a column: its 2-norm
        return math.sqrt(float(np.sum(G.real**2 + G.imag**2)))
    return float(np.linalg.svd(G, compute_uv=False)[0])


def _sigmas(A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, w: np.ndarray) -> np.ndarray:
    """sigma_max(G(jw)) for an array of finite frequencies (one batched solve)."""
    n = A.shape[0]
    Z = 1j * w[:, None, None] * np.eye(n)[None] - A[None]
    G = C[None] @ np.linalg.solve(Z, np.broadcast_to(B.astype(complex), (w.size, *B.shape))) + D[None]
    if G.shape[1] == 1 or G.shape[2] == 1:
        return np.sqrt(np.sum(G.real**2 + G.imag**2, axis=(1, 2)))
    return np.linalg.svd(G, compute_uv=False)[:, 0]


def _refine(A, B, C, D, intervals: list[tuple[float, float]]) -> tuple[float, float]:
    """(sigma_max(G(jw)), w) at the best of local maxima searched in each interval [a, b]
    (0 <= a < b < inf): six rounds of 33 evenly spaced points per interval (one batched
    evaluation per round), each round keeping the two grid cells around its best point. Only a
    lower bound of the maximum is claimed (every value returned was evaluated)."""
    lo = np.array([a for a, _ in intervals], dtype=float)
    hi = np.array([b for _, b in intervals], dtype=float)
    t = np.linspace(0.0, 1.0, 33)
    best = (-math.inf, math.nan)
    for _ in range(6):
        pts = lo[:, None] + (hi - lo)[:, None] * t[None, :]  # (K, 33)
        vals = _sigmas(A, B, C, D, pts.ravel()).reshape(pts.shape)
        j = np.argmax(vals, axis=1)
        rows = np.arange(pts.shape[0])
        k = int(np.argmax(vals[rows, j]))
        if vals[k, j[k]] > best[0]:
            best = (float(vals[k, j[k]]), float(pts[k, j[k]]))
        lo, hi = pts[rows, np.maximum(j - 1, 0)], pts[rows, np.minimum(j + 1, t.size - 1)]
    return best


def _sweep_lower_bound(A, B, C, D) -> tuple[float, float]:
    """(sigma_max(G(jw)), w) at the largest of: the feedthrough (w = inf), a dense sweep of 0,
    400 log-spaced frequencies on [1e-3, 1e3], the poles' moduli and imaginary parts (A is
    time-normalised: spectral radius 1), each of the three largest local maxima refined."""
    ev = np.linalg.eigvals(A)
    w = np.unique(np.concatenate(([0.0], np.geomspace(1e-3, 1e3, 400), np.abs(ev.imag), np.abs(ev))))
    s = _sigmas(A, B, C, D, w)
    best = (float(np.linalg.norm(D, 2)), math.inf)
    i0 = int(np.argmax(s))
    if s[i0] > best[0]:
        best = (float(s[i0]), float(w[i0]))
    inner = np.flatnonzero((s[1:-1] >= s[:-2]) & (s[1:-1] >= s[2:])) + 1
    top = inner[np.argsort(-s[inner])][:3]
    if top.size:
        val, wi = _refine(A, B, C, D, [(float(w[i - 1]), float(w[i + 1])) for i in top])
        if val > best[0]:
            best = (val, wi)
    return best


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


#: Safety factor on the first-order rounding bound of a computed eigenvalue
#: (|computed - exact| <~ kappa eps |Hm|, kappa its condition number).
_MARGIN = 100.0


def _near_axis(Hm: np.ndarray) -> np.ndarray | None:
    """|Im| of the eigenvalues of Hm that rounding cannot separate from the imaginary axis:
    |Re lambda_i| <= 100 dim eps |Hm|_F kappa_i (kappa_i = 1 / |y_i' x_i|, unit left and right
    eigenvectors). An empty array proves (to that margin) that no eigenvalue is imaginary;
    None when the eigenvalues are not finite."""
    from scipy.linalg import eig

    if not np.all(np.isfinite(Hm)):
        return None
    ev, yl, xr = eig(Hm, left=True, right=True)
    if not np.all(np.isfinite(ev)):
        return None
    s = np.abs(np.sum(yl.conj() * xr, axis=0)) / (np.linalg.norm(yl, axis=0) * np.linalg.norm(xr, axis=0))
    kappa = 1.0 / np.maximum(s, 1e-300)
    bound = _MARGIN * Hm.shape[0] * np.finfo(float).eps * np.linalg.norm(Hm, "fro") * kappa
    return np.sort(np.abs(ev.imag[np.abs(ev.real) <= bound]))


def hinf_norm(
    A: np.ndarray, B: np.ndarray, C: np.ndarray, D: np.ndarray, *, rtol: float = 1e-9
) -> tuple[float, float, float]:
    """(gamma, the frequency where it is attained, a proven upper end) of a stable (A, B, C, D).

    The bracket gamma <= ||G||_inf < upper is proven: gamma is sigma_max(G(jw)) evaluated at
    the returned frequency (math.inf: the feedthrough), the largest of a dense sweep with local
    refinement (:func:`_sweep_lower_bound`) and of the two-step Hamiltonian iteration
    (Boyd-Balakrishnan) started from there; ``upper`` is a level at which the Hamiltonian has no
    eigenvalue within its rounding bound of the imaginary axis (:func:`_near_axis`), i.e.
    sigma_max(G(jw)) < upper at every frequency. ``upper`` is gamma (1 + 2 rtol) unless rounding
    cannot decide there (a tangency or an ill-conditioned system); then the margin is widened
    (x 4 per step, up to upper = 2 gamma) and the wider bracket is what is proven.

    The system is first balanced and time-normalised (its transfer function is unchanged; the
    frequencies are scaled back). Raises InputError when A is not Hurwitz,
    NumericalError when no bracket is found.
    """
    from frictobs.checks.linsys import balance

    A, B, C, D = (np.asarray(x, dtype=float) for x in (A, B, C, D))

    ev = np.linalg.eigvals(A)
    if np.max(ev.real) >= 0:
        raise InputError("the noise gain needs M Hurwitz (the gains do not satisfy Theorem 1)")
    d = balance(np.abs(A) + 1e-300)
    A, B, C = A * d[None, :] / d[:, None], B / d[:, None], C * d[None, :]
    w0 = max(float(np.max(np.abs(ev))), 1e-300)
    A, B = A / w0, B / w0
    feed = float(np.linalg.norm(D, 2))
    lo, w_lo = _sweep_lower_bound(A, B, C, D)
    if lo == 0.0:  # zero at 400+ frequencies: a rational function of degree <= 2n is zero
        return 0.0, math.inf, 0.0
    excess = 2.0 * rtol
    for _ in range(100):
        gamma = max(lo, feed) * (1.0 + excess)
        freqs = _near_axis(_hamiltonian(A, B, C, D, gamma))
        if freqs is not None and freqs.size == 0:
            return lo, w_lo * w0, gamma
        found = []
        if freqs is not None and freqs.size:
            edges = np.unique(np.concatenate(([0.0], freqs)))
            pts = np.concatenate((edges, 0.5 * (edges[:-1] + edges[1:]), np.sqrt(edges[:-1] * edges[1:])))
            pts = pts[pts > 0] if np.any(pts > 0) else pts
            vals = _sigmas(A, B, C, D, pts)
            j = int(np.argmax(vals))
            found = [(float(vals[j]), float(pts[j]))]
            k = int(np.searchsorted(edges, pts[j]))  # refine inside the interval holding it
            a, b = edges[max(k - 1, 0)], edges[min(k, edges.size - 1)]
            if b > a:
                found.append(_refine(A, B, C, D, [(float(a), float(b))]))
        best = max(found, default=(-math.inf, math.nan))
        if best[0] > lo * (1.0 + rtol):
            lo, w_lo = best
            continue
        if excess >= 1.0:
            break
        excess = min(4.0 * excess, 1.0)  # rounding cannot decide at this level: widen the margin
    raise NumericalError(
        f"the noise gain could not be bracketed (gamma >= {lo:.6g}; the Hamiltonian test is not "
        "decided by double precision for this ill-conditioned system)"
    )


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
    sigma = as_finite("sigma [rad]", sigma)
    if sigma < 0:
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
