"""The design at a sample rate: the loop as a sampled controller implements it, and its check.

The certificate of Theorem 1 is for a continuous-time observer. A controller running at
``rate`` [Hz] measures y_k, holds u_k = N xh_k + F(z_k), z_k = E xh_k + k (y_k - C xh_k), over
the period Ts = 1 / rate, and updates the observer of eq. (12) discretised with zero-order hold
(y held): xh_{k+1} = Phi_o xh_k + Gam_o y_k with (Phi_o, Gam_o) the ZOH of
(A + B N - L C, L), exactly as the simulator's ``--rate`` mode does. With the friction replaced
by its sector slope, F(v) = lambda v (the loop transformation of Theorem 1 with the friction
increment set to zero), the loop is linear in xi = [x; xh]:

    x_{k+1}  = Phi_l x_k + Gam_l (N xh_k + lambda z_k),   (Phi_l, Gam_l) = ZOH(A - lambda B E, B)
    xh_{k+1} = Phi_o xh_k + Gam_o (C x_k + w_k)

(w_k: measurement noise), with the zero-order hold and the observer of :mod:`frictobs.controller`
(the simulator's and the exported controller's own). As Ts -> 0 its eigenvalues tend to exp(Ts eig M) and
exp(Ts eig(A + B N)): the matrices of Theorems 1 and 2. :func:`sampled_check` reports the
spectral radius of this loop (and of the friction-free loop, lambda = 0), the poles of M and of
A + B N times Ts, and a verdict: **unstable** when the spectral radius is >= 1, **marginal**
when the sampled loop keeps less than a tenth of the decay rate of its continuous-time
counterpart (-ln rho / Ts < min(-max Re eig M, -max Re eig(A + B N)) / 10), **ok** otherwise.

The decay rate of the sampled loop can lie well below the continuous one even at small
|poles| Ts: when the poles of M and of A + B N are close, the loop's eigenvalues are sensitive
to the perturbation that sampling is (the arm's default design keeps 60 % of its rate at 5 kHz,
a design with R = 24 about a third). :meth:`SampledCheck.describe` says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from frictobs._validate import as_positive
from frictobs.controller.observer import observer_matrix, sampled_observer
from frictobs.controller.zoh import zoh
from frictobs.errors import InputError
from frictobs.model.problem import Gains, Problem

__all__ = ["SampledCheck", "SampledLoop", "loop_decay_rate", "sampled_check", "sampled_loop"]


@dataclass(frozen=True, eq=False)
class SampledLoop:
    """The linear sampled loop of the module docstring, state xi = [x; xh] (2n).

    Attributes
    ----------
    A : (2n, 2n) array
        xi_{k+1} = A xi_k + Bw w_k.
    Bw : (2n, m) array
        How the measurement noise w_k [rad] enters.
    Cs : (1, 2n) array
        s_k = E x_k - z_k = Cs xi_k - k w_k [rad/s].
    Ts : float
        Sample period [s].
    spectral_radius : float
        max |eig A| [-], from ``decay_rate`` (``exp(-decay_rate Ts)``).
    decay_rate : float
        -ln(max |eig A|) / Ts [1/s] (< 0: the loop grows), computed without forming 1 + O(Ts)
        (:func:`loop_decay_rate`), so that it stays accurate where rho rounds to 1.
    """

    A: np.ndarray
    Bw: np.ndarray
    Cs: np.ndarray
    Ts: float
    spectral_radius: float
    decay_rate: float


def _zoh_mean(A: np.ndarray, Ts: float) -> np.ndarray:
    """W / Ts with W = int_0^Ts exp(A t) dt, the mean of exp(A t) over the period (-> I as
    Ts -> 0): the upper right block of expm([[A Ts, I], [0, 0]]). Then exp(A Ts) - I = Ts A (W / Ts)
    and the ZOH input matrix is Ts (W / Ts) B, both without cancellation. W is the input matrix
    of the one ZOH (:func:`frictobs.controller.zoh.zoh`) for B = I."""
    return zoh(A, np.eye(A.shape[0]), Ts)[1] / Ts


def loop_decay_rate(G: np.ndarray, Ts: float) -> float:
    """-max_i ln|1 + Ts mu_i| / Ts [1/s] for the eigenvalues mu_i of G = (A_loop - I) / Ts:
    the decay rate of the sampled loop, with ln|1 + Ts mu|^2 = log1p(2 Ts Re mu + Ts^2 |mu|^2)
    evaluated without rounding 1 + Ts mu (accurate where the spectral radius rounds to 1)."""
    mu = np.linalg.eigvals(G)
    x = Ts * mu.real
    arg = 2.0 * x + (Ts * mu.real) ** 2 + (Ts * mu.imag) ** 2
    with np.errstate(divide="ignore"):
        logs = 0.5 * np.log1p(np.maximum(arg, -1.0))
    return float(-np.max(logs) / Ts)


def sampled_loop(problem: Problem, gains: Gains, *, rate: float, friction_slope: float) -> SampledLoop:
    """The loop at ``rate`` [Hz] with the friction at slope ``friction_slope`` [N m s/rad]
    (the problem's lambda for the loop of Theorem 1, 0 for the friction-free loop)."""
    if gains.N is None:
        raise InputError("the sampled loop needs N (give `N` or `poles`, or a design)")
    rate = as_positive("rate", rate)
    Ts = 1.0 / rate
    p = problem.plant
    N, k = gains.N, gains.k.reshape(1, -1)
    lam = float(friction_slope)
    Phi_l, Gam_l = zoh(p.A - lam * p.B @ p.E, p.B, Ts)
    Phi_o, Gam_o = sampled_observer(p, gains, Ts)
    H = p.E - k @ p.C
    A = np.block([[Phi_l + lam * Gam_l @ k @ p.C, Gam_l @ (N + lam * H)], [Gam_o @ p.C, Phi_o]])
    Bw = np.vstack([lam * Gam_l @ k, Gam_o])
    Cs = np.hstack([H, -H])
    if not np.all(np.isfinite(A)):
        raise InputError(f"the sampled loop at {rate:g} Hz overflows (gains or rate too large)")
    # (A - I) / Ts, each block without the cancellation of exp(. Ts) - I (for the decay rate)
    L = gains.L
    A_l, A_o = p.A - lam * p.B @ p.E, observer_matrix(p, gains)
    W_l, W_o = _zoh_mean(A_l, Ts), _zoh_mean(A_o, Ts)
    WB = W_l @ p.B
    G = np.block([[A_l @ W_l + lam * WB @ k @ p.C, WB @ (N + lam * H)], [W_o @ L @ p.C, A_o @ W_o]])
    if not np.all(np.isfinite(G)):
        raise InputError(f"the sampled loop at {rate:g} Hz overflows (gains or rate too large)")
    decay = loop_decay_rate(G, Ts)
    rho = math.exp(-decay * Ts) if decay * Ts < 700 else 0.0
    return SampledLoop(A=A, Bw=Bw, Cs=Cs, Ts=Ts, spectral_radius=rho, decay_rate=decay)


Verdict = Literal["ok", "marginal", "unstable"]


@dataclass(frozen=True)
class SampledCheck:
    """The design at a sample rate (module docstring).

    Attributes
    ----------
    rate : float
        [Hz].
    spectral_radius : float
        Of the sampled loop with the friction at its sector slope lambda [-].
    spectral_radius_free : float
        Of the friction-free sampled loop (lambda = 0) [-].
    sampled_rate, continuous_rate : float
        -ln(spectral_radius) / Ts and min(-max Re eig M, -max Re eig(A + B N)) [1/s].
    observer_poles_ts, controller_poles_ts : float
        max |eig M| Ts and max |eig(A + B N)| Ts [-] (above ~0.2 the sampled loop is far
        from the continuous one).
    verdict : {"ok", "marginal", "unstable"}
    passes_at : float or None
        When the verdict is not ok: the lowest rate found (geometric bisection up to 1000
        times ``rate``) at which it is ok [Hz]; None if none was found. A tested rate, not a
        proven threshold.
    """

    rate: float
    spectral_radius: float
    spectral_radius_free: float
    sampled_rate: float
    continuous_rate: float
    observer_poles_ts: float
    controller_poles_ts: float
    verdict: Verdict
    passes_at: float | None

    @property
    def passed(self) -> bool:
        return self.verdict == "ok"

    def describe(self) -> str:
        """One line: the figures and, if it fails, what to change."""
        rate = (
            f"decay {self.sampled_rate:.4g} 1/s sampled vs {self.continuous_rate:.4g} 1/s continuous"
            if self.sampled_rate >= 0
            else f"grows at {-self.sampled_rate:.4g} 1/s sampled (decays at {self.continuous_rate:.4g} 1/s "
            "continuous)"
        )
        head = (
            f"at {self.rate:g} Hz: spectral radius {self.spectral_radius:.6g} (friction-free "
            f"{self.spectral_radius_free:.6g}), {rate}; |poles| Ts: observer "
            f"{self.observer_poles_ts:.3g}, feedback {self.controller_poles_ts:.3g}"
        )
        if self.passed:
            if self.sampled_rate < 0.5 * self.continuous_rate:
                kept = 100 * self.sampled_rate / self.continuous_rate
                head += f" (sampling keeps {kept:.0f} % of the rate)"
            return head
        fix = (
            f"the check passes at {self.passes_at:.4g} Hz"
            if self.passes_at is not None
            else "no rate up to 1000 times this one passes"
        )
        slower = "design slower observer and feedback poles (a smaller `max_pole_radius`, slower `poles`)"
        return f"{head}; {fix}, or {slower}"

    def to_dict(self) -> dict:
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        out["passed"] = self.passed
        out["units"] = {"rate": "Hz", "sampled_rate": "1/s", "continuous_rate": "1/s", "passes_at": "Hz"}
        return out


def _figures(problem: Problem, gains: Gains, rate: float) -> tuple[float, float, float, Verdict]:
    loop = sampled_loop(problem, gains, rate=rate, friction_slope=problem.lam)
    rho = loop.spectral_radius
    M, _ = problem.error_matrices(gains)
    cont = min(
        -float(np.max(np.linalg.eigvals(M).real)),
        -float(np.max(np.linalg.eigvals(problem.plant.A + problem.plant.B @ gains.N).real)),
    )
    sampled = loop.decay_rate  # -ln(rho) / Ts, accurate where rho rounds to 1; < 0: the loop grows
    verdict: Verdict = "unstable" if not sampled > 0 else ("marginal" if sampled < 0.1 * cont else "ok")
    return rho, sampled, cont, verdict


def sampled_check(problem: Problem, gains: Gains, *, rate: float) -> SampledCheck:
    """Check the gains at ``rate`` [Hz] (module docstring)."""
    rate = as_positive("rate", rate)
    if gains.N is None:
        raise InputError("the sampled-data check needs N (give `N` or `poles`, or a design)")
    rho, sampled, cont, verdict = _figures(problem, gains, rate)
    free = sampled_loop(problem, gains, rate=rate, friction_slope=0.0).spectral_radius
    Ts = 1.0 / rate
    M, _ = problem.error_matrices(gains)
    obs = float(np.max(np.abs(np.linalg.eigvals(M)))) * Ts
    ctl = float(np.max(np.abs(np.linalg.eigvals(problem.plant.A + problem.plant.B @ gains.N)))) * Ts
    passes_at = None
    if verdict != "ok":
        lo, hi = rate, rate * 1000.0
        if _figures(problem, gains, hi)[3] == "ok":
            for _ in range(40):
                mid = math.sqrt(lo * hi)
                if _figures(problem, gains, mid)[3] == "ok":
                    hi = mid
                else:
                    lo = mid
                if hi / lo < 1.01:
                    break
            passes_at = hi
    return SampledCheck(
        rate=float(rate),
        spectral_radius=rho,
        spectral_radius_free=free,
        sampled_rate=sampled,
        continuous_rate=cont,
        observer_poles_ts=obs,
        controller_poles_ts=ctl,
        verdict=verdict,
        passes_at=passes_at,
    )
