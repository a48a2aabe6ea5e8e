"""The p-element controller at a loop rate: the observer and compensation step, written once.

The controller of :mod:`frictobs.simulation.multi` (the p-element form of eq. 10-12) run as a
sampled-data controller at ``rate`` [Hz], period ``Ts = 1 / rate``. At each sample k it

1. measures y_k (m values, already quantised by the encoders);
2. advances the observer by one backward-Euler step of length Ts with the torque ``u_{k-1}``
   held over the period just ended and this sample's y_k (:func:`multi_observer`),

       xh_k = Go (xh_{k-1} + Ts B u_{k-1} + Ts L y_k) - Ts Go B fh,   fh_i in F_i(z_i),
       z = H xh_k + K y_k,   Go = (I - Ts (A - L C))^-1,   H = E - K C,

   the p-dimensional inclusion ``z = a - Wo fh`` (``Wo = Ts H Go B``) solved by the nonlinear
   Gauss-Seidel of :func:`solve_coupled` (each element's scalar inclusion exactly,
   :func:`frictobs.controller.implicit.inclusion`, the p = 1 step's own solver);
3. computes the compensation per element (:func:`multi_output`): ``w_i = fh_i`` while the
   observer's element i slides (z_i != 0, eq. 11); while it sticks (z_i = 0)
   ``w_i += theta (fh_i - w_i)``, clipped to ``[-Fs-_i, Fs+_i]``, with
   ``theta = min(1, Ts omega)``, ``omega = STUCK_BANDWIDTH * rho(A - L C)`` (the p = 1 implicit
   scheme's rule, :mod:`frictobs.controller.implicit`);
4. outputs ``u_i = sat_i(N_i xh_k + w_i)`` (sat_i the element's torque limit ``[lo_i, hi_i]``,
   :func:`frictobs.controller.saturation.saturate`; the identity without one), held over the
   next period. An element without an actuator (``actuated`` False,
   :attr:`frictobs.model.multi.MultiPlant.actuated`) gets ``u_i = 0`` exactly (assigned, not
   saturated) and no compensation (w_i = 0); its friction is still estimated by the observer.
   The observer is fed the *applied* torque at the next sample, so its error does not see the
   saturation (as :mod:`frictobs.controller.saturation` shows for p = 1).

The compensation's state w is kept from sample to sample (it lies in ``[-Fs-_i, Fs+_i]``
always, so it cannot wind up at the torque limit); it starts at 0 after :meth:`reset`, with the
friction estimate fh = 0 (the Gauss-Seidel start) and the held torque u = 0, as the p = 1
controller's held torque does.

**Unique solvability at Ts.** The inclusion has exactly one solution, and the sweeps converge
to it, when ``Wo_ii > 0``, ``1 + Wo_ii lambda_i > 0`` and ``kappa = max_i sum_{j != i} l_i
|Wo_ij| wt_i / wt_j < 1`` (``l_i = max(1 / Wo_ii, max(0, -lambda_i) / (1 + Wo_ii lambda_i))``,
the weights of :func:`sweep_weights`): the contraction argument of :mod:`frictobs.simulation.multi`,
at h = Ts. The builder checks it and
refuses a rate at which it fails (:func:`inclusion_constants`).

**One implementation.** :func:`solve_coupled`, :func:`multi_observer`, :func:`multi_output` and
:func:`multi_step` are scalar code (indexing, ``math``, the friction rows of
:mod:`frictobs.controller.compensation`): numba compiles them unchanged into the simulation
kernel of :mod:`frictobs.simulation.multi` (continuous mode: h = dt, y+ = C x+; sampled mode:
h = Ts, one step per sample), and :class:`MultiDiscreteController` calls the plain functions,
so the kernel's torques and the class's agree bit for bit.

Only the implicit scheme exists for p > 1: the zero-order-hold step of p = 1 (``scheme="zoh"``)
hunts under quantisation (``benchmarks/bench_schemes.py``) and is refused.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from frictobs._validate import as_measurements, as_positive, as_vector, check_magnitude
from frictobs.controller.compensation import FR_FS, friction_rows
from frictobs.controller.implicit import STUCK_BANDWIDTH, inclusion
from frictobs.controller.saturation import saturate, torque_limits
from frictobs.errors import InputError, ShapeError, StructureError
from frictobs.model.friction import FrictionModel

__all__ = [
    "NOISE_SWEEPS",
    "SWEEP_CEILING",
    "MultiControllerState",
    "MultiDiscreteController",
    "coupling_factor",
    "element_limits",
    "inclusion_constants",
    "multi_discrete_controller",
    "multi_observer",
    "multi_output",
    "multi_step",
    "observer_matrices",
    "solve_coupled",
    "step_matrices",
    "sweep_cap",
    "sweep_weights",
]

#: The largest sweep cap (:func:`sweep_cap`) a step may need; a step needing more is refused.
#: The two-joint stage's plant at dt = 2e-4 s (kappa = 0.99995) needs 929,226.
SWEEP_CEILING = 10_000_000
#: Sweeps at most per inclusion whose change does not contract, within rounding (:func:`sweep_cap`).
NOISE_SWEEPS = 2
_EPS = 2.220446049250313e-16
_U = 2.0**-53  # the unit roundoff of round-to-nearest double precision


# -- the step's constants -------------------------------------------------------------------------
def step_matrices(F: np.ndarray, B: np.ndarray, G_out: np.ndarray, h: float) -> tuple[np.ndarray, ...]:
    """(G, h G B, W) of one backward-Euler step of ``x' = F x + B (. - f)`` with friction argument
    ``v = G_out x + ...``: ``G = (I - h F)^-1``, ``W = h G_out G B``."""
    n = F.shape[0]
    Mh = np.eye(n) - h * F
    if np.linalg.cond(Mh) > 1e14:
        raise InputError(f"I - h F is singular at dt = {h:.4g} s (a pole at 1/dt); choose another dt")
    G = np.linalg.solve(Mh, np.eye(n))
    GB = h * (G @ B)
    return G, GB, G_out @ GB


def observer_matrices(A: Any, B: Any, C: Any, E: Any, L: Any, K: Any, h: float) -> tuple[np.ndarray, ...]:
    """(Go, h Go B, h Go L, H, Wo) of the observer's backward-Euler step of length ``h``
    (module docstring): ``Go = (I - h (A - L C))^-1``, ``H = E - K C``, ``Wo = h H Go B``."""
    H = E - K @ C
    Go, GBo, Wo = step_matrices(A - L @ C, B, H, h)
    return Go, GBo, h * (Go @ L), H, Wo


def coupling_factor(W: np.ndarray, slopes: np.ndarray) -> float:
    """kappa = max_i l_i sum_{j != i} |W_ij| of the Gauss-Seidel sweep (module docstring), with
    ``slopes`` the smallest branch slope lambda_i of each element; requires W_ii > 0 and
    1 + W_ii lambda_i > 0 (checked by the caller)."""
    d = np.diag(W)
    lip = np.maximum(1.0 / d, np.maximum(0.0, -slopes) / (1.0 + d * slopes))
    off = np.sum(np.abs(W), axis=1) - np.abs(d)
    return float(np.max(lip * off))


def sweep_weights(W: np.ndarray, slopes: np.ndarray) -> tuple[np.ndarray, float]:
    """Weights ``wt`` (powers of two, the largest 1) and the contraction factor kappa of the
    Gauss-Seidel sweep in the weighted max-norm ``|e|_wt = max_i wt_i |e_i|``.

    Each element's solution map is Lipschitz with ``l_i`` (:func:`coupling_factor`), so a sweep
    maps errors as ``wt_i |e_i+| <= sum_{j != i} T_ij (wt_i / wt_j) wt_j |e_j|`` with
    ``T_ij = l_i |W_ij|`` (the elements before i already swept contract too), and
    ``kappa = max_i sum_{j != i} T_ij wt_i / wt_j``; with ``wt = 1`` it is
    :func:`coupling_factor`. The best weights are ``1 / d`` for the Perron vector d of T, where kappa is
    its spectral radius: for p = 2, ``sqrt(T_12 T_21)`` instead of ``max(T_12, T_21)`` (a strongly
    coupled stage: 0.35 against 0.99995). The weights are rounded to powers of two, so that the
    solver's weighted changes are exact scalings (the proof of :func:`sweep_cap` holds unchanged in
    the weighted norm), each up or down as it lowers kappa (for p <= 6; nearest otherwise), and
    kept only where they beat ``wt = 1``. Requires W_ii > 0 and 1 + W_ii lambda_i > 0.
    """
    d = np.diag(W)
    p = d.shape[0]
    lip = np.maximum(1.0 / d, np.maximum(0.0, -slopes) / (1.0 + d * slopes))
    T = lip[:, None] * np.abs(W)
    np.fill_diagonal(T, 0.0)

    def factor(wt: np.ndarray) -> float:
        return float(np.max((T * (wt[:, None] / wt[None, :])).sum(axis=1)))

    best, kappa = np.ones(p), coupling_factor(W, slopes)  # wt = 1: the unweighted factor, as it was
    top = float(np.max(T))
    if p < 2 or not (top > 0.0 and math.isfinite(top)):
        return best, kappa
    off = 1.0 - np.eye(p)
    ev, vec = np.linalg.eig(T / top + 1e-9 * off)  # irreducible: a positive Perron vector
    perron = np.abs(vec[:, int(np.argmax(ev.real))].real)
    if not np.all(perron > 0.0):
        return best, kappa
    e = -np.log2(perron)  # wt = 1 / perron, as exponents of two
    lo = np.floor(e)
    trials = (
        [lo + np.array([(b >> i) & 1 for i in range(p)]) for b in range(2**p)] if p <= 6 else [np.round(e)]
    )
    for t in trials:
        wt = np.exp2(t - np.max(t))
        k = factor(wt)
        if k < kappa:
            best, kappa = wt, k
    return best, kappa


def sweep_cap(kappa: float) -> int:
    """A number of sweeps by which :func:`solve_coupled` has stopped, for a contraction factor
    ``kappa`` in [0, 1): proven for its floating-point arithmetic (round to nearest, no underflow).

    The sweep map is a max-norm contraction with factor kappa, so in exact arithmetic the changes
    ``delta_k = |f^k - f^(k-1)|_inf`` obey ``delta_k <= kappa delta_(k-1)``. The solver stops
    converged when ``kfac delta_k <= 8 eps S_k`` (``kfac = kappa / (1 - kappa)``, ``S_k`` the
    largest |f_i| of the start and of the sweeps so far) and stalled (unconverged) when a change
    fails to contract by more than rounding explains: ``delta_k > fl(kappa delta_(k-1))`` is
    allowed ``NOISE_SWEEPS`` times if ``delta_k <= fl(delta_(k-1) + 16 eps S_k)`` (rounding makes
    a tight contraction look like none, and a change at the rounding level wander), never more.

    Let u = 2^-53 and S the scale at the last sweep (the scale never decreases). The first change
    is a difference of an entry of the start and one of sweep 1, ``delta_1 <= 2 (1 + u) S``; a
    contracting sweep gives ``delta_k <= kappa (1 + u) delta_(k-1) <= delta_(k-1)`` and each of at
    most M = NOISE_SWEEPS others adds at most 16 eps S (times 1 + u), so every change is at most
    ``D = (2 (1 + u) + 16 M eps) (1 + u)^M S``. After n contracting sweeps in a row from a change
    <= D, ``fl(kfac delta) <= kfac (1 + u)^(n+1) kappa^n D``, which is <= 8 eps S (the test holds)
    once

        n >= n1 = ceil((ln(kfac D / (8 eps S)) + ln(1 + u)) / (ln(1 / kappa) - ln(1 + u))).

    Each of the at most M + 1 runs of contracting sweeps between the others is therefore shorter
    than n1, so the solver has stopped by sweep ``(M + 1) n1 + 1``; the cap is that plus one sweep
    for the rounding of the logarithms here (1 when kfac <= 3.99 eps, where sweep 1 passes the
    test). No bound on the first change from the frictions alone exists (with viscous friction
    |f_i| is not bounded by the stiction level), and a test against the current |f| alone can need
    any number of sweeps when the solution is much smaller than the start: hence S_k.

    Raises
    ------
    InputError
        kappa outside [0, 1).
    """
    if not 0.0 <= kappa < 1.0:
        raise InputError(f"the sweep cap needs a contraction factor kappa in [0, 1), received {kappa!r}")
    kfac = kappa / (1.0 - kappa)
    if kfac <= 3.99 * _EPS:
        return 1
    lu = math.log1p(_U)
    d = math.log(2.0 * (1.0 + _U) + 16.0 * NOISE_SWEEPS * _EPS) + NOISE_SWEEPS * lu  # ln(D / S)
    n1 = max(0, math.ceil((math.log(kfac / (8.0 * _EPS)) + d + lu) / (-math.log(kappa) - lu)))
    return (NOISE_SWEEPS + 1) * n1 + 2


def inclusion_constants(
    W: np.ndarray,
    frictions: Sequence[FrictionModel],
    which: str,
    *,
    step: str = "dt",
    limit: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, int]:
    """(1 / W_ii, 1 / (1 + W_ii lambda_b) per element and branch, the sweep's weights, kappa, the
    sweep cap) of the inclusion ``v = a - W f``, checked: W_ii > 0, 1 + W_ii lambda_b > 0, kappa < 1
    in the weighted norm (:func:`sweep_weights`) and a sweep cap (:func:`sweep_cap`) of at most
    :data:`SWEEP_CEILING`.

    ``which`` names the inclusion ("plant", "observer") and ``step`` the step it belongs to
    ("dt", or "the sample period" of a controller) in the refusal; ``limit`` is W / h as h -> 0
    (H B for the observer), whose off-diagonal ratio the refusal states as what a shorter step
    reaches (default: that ratio of W itself, close to it at a small step).

    Raises
    ------
    StructureError
        W_ii <= 0 (the friction force is not unique at any step: certify the design).
    InputError
        1 + W_ii lambda_i <= 0, kappa >= 1, or kappa so close to 1 that the cap exceeds the
        ceiling, at this step.
    """
    d = np.diag(W)
    if not np.all(d > 0):
        raise StructureError(
            f"the {which}'s step matrix W has diagonal {d.tolist()}: W_ii > 0 is needed for a unique "
            "friction force (E_i B_i > 0 for the plant, T(s) SPR for the observer); certify the design"
        )
    lam = np.array([[f.positive.sector_constant(), f.negative.sector_constant()] for f in frictions])
    margin = 1.0 + d[:, None] * lam
    smaller = "choose a smaller dt" if step == "dt" else "choose a higher rate"
    if not np.all(margin > 0):
        raise InputError(
            f"1 + W_ii lambda_i = {margin.min():.4g} <= 0 in the {which}'s step: the friction force is "
            f"not unique at this {step}; {smaller}"
        )
    wt, kappa = sweep_weights(W, lam.min(axis=1))
    cap = sweep_cap(kappa) if kappa < 1.0 else 0
    if kappa < 1.0 and cap <= SWEEP_CEILING:
        return 1.0 / d, 1.0 / margin, wt, kappa, cap
    S = W if limit is None else np.asarray(limit, dtype=float)
    toward = sweep_weights(S, np.zeros(d.shape[0]))[1]  # ~ kappa as h -> 0 (l_i -> 1 / W_ii)
    shorter, what, where = (
        ("a smaller dt", "dt", "") if step == "dt" else ("a higher rate", "rate", f" at this {step}")
    )
    if not kappa < 1.0:
        hope = "and may help" if toward < 1 else f"so no {what} helps"
        raise InputError(
            f"the {which}'s friction elements are coupled too strongly within one step (kappa = "
            f"{kappa:.4g} >= 1{where}, the Gauss-Seidel sweep is not proven to converge); "
            f"{shorter} brings kappa towards about {toward:.4g} (module docs), {hope}"
        )
    longer = "a longer dt" if step == "dt" else "a lower rate"
    hope = "and may help" if toward < kappa else f"so it does not help; {longer} may"
    raise InputError(
        f"the {which}'s Gauss-Seidel sweep may need {cap} sweeps at kappa = {kappa:.9g}{where} (more "
        f"than {SWEEP_CEILING}); {shorter} brings kappa towards about {toward:.4g} (module docs), {hope}"
    )


def element_limits(value: Any, p: int) -> tuple[tuple[float, float], ...] | None:
    """The torque limit of each of ``p`` elements: None (no limit), one number U > 0 (``[-U, U]``
    for every element) or a sequence of p entries, each a number U_i or a pair ``(lo_i, hi_i)``
    with ``lo_i < 0 < hi_i`` [N m].

    Raises
    ------
    InputError
        Anything else (naming ``max_torque`` and the element).
    """
    if value is None:
        return None
    if not isinstance(value, (list, tuple, np.ndarray)):
        one = torque_limits(value, name="max_torque")
        return None if one is None else (one,) * p
    items = list(value) if isinstance(value, (list, tuple, np.ndarray)) else None
    if items is None or len(items) != p:
        raise InputError(
            f"`max_torque` must be None, a number U > 0, or {p} entries (one per friction element, each "
            f"U_i or a pair [lo_i, hi_i]), received {repr(value)[:80]}"
        )
    out = []
    for i, item in enumerate(items):
        try:
            lim = torque_limits(item, name="max_torque")
        except InputError as exc:
            raise InputError(f"element {i + 1}: {exc}") from None
        if lim is None:
            raise InputError(f"element {i + 1}: `max_torque` entries must be numbers or pairs, received None")
        out.append(lim)
    return tuple(out)


# -- the step (scalar code: numba compiles it unchanged) ------------------------------------------
def solve_coupled(fr, a, W, iwd, icr, wt, kfac, kappa, cap, f, v):
    """Nonlinear Gauss-Seidel for ``v = a - W f``, ``f_i in F_i(v_i)`` (module docstring of
    :mod:`frictobs.simulation.multi`), started from ``f``; ``f`` and ``v`` are overwritten.
    ``kappa`` is the contraction factor in the max-norm weighted by ``wt`` (powers of two,
    :func:`sweep_weights`), ``kfac = kappa / (1 - kappa)`` and ``cap`` its :func:`sweep_cap`; every
    change and scale below is weighted (``wt_i |.|``). Converged when ``kfac`` times the last change
    (a bound on the remaining error in exact arithmetic) is at most ``8 eps`` times the largest
    ``wt_i |f_i|`` of the start and the sweeps; stalled (unconverged) when the changes stop
    contracting beyond rounding (the rules of :func:`sweep_cap`, which proves ``cap`` is never
    reached). Returns (sweeps, converged)."""
    p = a.shape[0]
    scale = 1e-300
    for i in range(p):
        if wt[i] * abs(f[i]) > scale:
            scale = wt[i] * abs(f[i])
    prev = 0.0
    noisy = 0
    for it in range(1, cap + 1):
        delta = 0.0
        for i in range(p):
            ai = a[i]
            for j in range(p):
                if j != i:
                    ai -= W[i, j] * f[j]
            vi, fi = inclusion(fr[i], ai, W[i, i], iwd[i], icr[i, 0], icr[i, 1])
            d = wt[i] * abs(fi - f[i])
            if d > delta:
                delta = d
            if wt[i] * abs(fi) > scale:
                scale = wt[i] * abs(fi)
            f[i] = fi
            v[i] = vi
        if kfac * delta <= 8.0 * 2.220446049250313e-16 * scale:
            return it, True
        if it > 1 and delta > kappa * prev:
            if noisy == NOISE_SWEEPS or delta > prev + 16.0 * 2.220446049250313e-16 * scale:
                return it, False
            noisy += 1
        prev = delta
    return cap, False


def multi_observer(Go, GBo, GLo, H, Kz, Wo, iwo, icro, wto, kfo, kao, capo, fr, xh, fh, z, u, y, ro, ao):
    """The observer's backward-Euler step (module docstring, step 2) in place: ``xh`` (n) to
    the new state, ``fh`` (p, also the Gauss-Seidel start) and ``z`` (p) to the friction estimate
    and argument, from the held torque ``u`` (p) and the measurement ``y`` (m); ``ro`` (n) and
    ``ao`` (p) are work arrays; ``wto``, ``kfo``, ``kao``, ``capo`` the inclusion's weights, ``kfac``,
    kappa and sweep cap (:func:`solve_coupled`). Returns (sweeps, converged)."""
    n = xh.shape[0]
    p = fh.shape[0]
    m = y.shape[0]
    for j in range(n):
        acc = 0.0
        for jj in range(n):
            acc += Go[j, jj] * xh[jj]
        for i in range(p):
            acc += GBo[j, i] * u[i]
        for io in range(m):
            acc += GLo[j, io] * y[io]
        ro[j] = acc
    for i in range(p):
        acc = 0.0
        for j in range(n):
            acc += H[i, j] * ro[j]
        for io in range(m):
            acc += Kz[i, io] * y[io]
        ao[i] = acc
    it, ok = solve_coupled(fr, ao, Wo, iwo, icro, wto, kfo, kao, capo, fh, z)
    for j in range(n):
        acc = ro[j]
        for i in range(p):
            acc -= GBo[j, i] * fh[i]
        xh[j] = acc
    return it, ok


def multi_output(N, fr, comp, theta, lo, hi, act, xh, fh, z, w, ud, u, track, rho):
    """The compensation and the torque (module docstring, steps 3-4) in place: ``w`` (p) moved
    per element, ``ud`` (p) the demanded torque ``N xh + w`` (``N xh`` without compensation) and
    ``u`` (p) the applied one, ``sat_i(ud_i)`` with the bounds ``lo``, ``hi`` (p; infinite
    without a limit, which returns ``ud`` itself); ``act`` (p booleans): where False,
    ``w_i = ud_i = u_i = 0`` exactly (no actuator). With ``track`` the reference torque
    ``rho`` (p, :func:`frictobs.controller.multi_tracking.reference_torques_multi`) is added to
    ``N xh`` before the compensation: ``ud = (N xh + rho) + w``; without, ``rho`` is not read."""
    p = fh.shape[0]
    n = xh.shape[0]
    for i in range(p):
        if not act[i]:
            w[i] = 0.0
            ud[i] = 0.0
            u[i] = 0.0
            continue
        if comp:
            if z[i] != 0.0:
                w[i] = fh[i]
            else:
                wi = w[i] + theta * (fh[i] - w[i])
                w[i] = min(max(wi, -fr[i, 1, FR_FS]), fr[i, 0, FR_FS])
        acc = 0.0
        for j in range(n):
            acc += N[i, j] * xh[j]
        if track:
            acc += rho[i]
        ud[i] = acc + (w[i] if comp else 0.0)
        u[i] = saturate(ud[i], lo[i], hi[i])


def multi_step(
    Go, GBo, GLo, H, Kz, Wo, iwo, icro, wto, kfo, kao, capo, fr, N, comp, theta, lo, hi, act, xh, fh, z, w, u,
    y, ud, ro, ao, track, rho,
):  # fmt: skip
    """One sample (module docstring): :func:`multi_observer` with the held torque ``u`` and the
    measurement ``y``, then :func:`multi_output` (with the reference torque ``rho`` when
    ``track``), which overwrites ``u`` with the torque to hold over the next period. Returns
    (sweeps, converged) of the observer's inclusion."""
    it, ok = multi_observer(
        Go, GBo, GLo, H, Kz, Wo, iwo, icro, wto, kfo, kao, capo, fr, xh, fh, z, u, y, ro, ao
    )
    multi_output(N, fr, comp, theta, lo, hi, act, xh, fh, z, w, ud, u, track, rho)
    return it, ok


# -- the controller -------------------------------------------------------------------------------
class MultiControllerState(NamedTuple):
    """The controller's state between samples (read-only arrays).

    Attributes
    ----------
    xh : (n,) array
        Observer state.
    fh, z : (p,) arrays
        The last friction estimate [N m] (the next inclusion's start) and its argument [rad/s].
    w : (p,) array
        Compensation [N m], in ``[-Fs-_i, Fs+_i]``.
    u : (p,) array
        Torque held over the current period [N m] (applied, after the limit).
    """

    xh: np.ndarray
    fh: np.ndarray
    z: np.ndarray
    w: np.ndarray
    u: np.ndarray


def _frozen(a: Any) -> np.ndarray:
    out = np.array(a, dtype=float)
    out.setflags(write=False)
    return out


_MATRICES = ("Go", "GBo", "GLo", "H", "K", "Wo", "N")


@dataclass(frozen=True, eq=False)
class MultiDiscreteController:
    """The sampled p-element controller (module docstring); build it with
    :func:`multi_discrete_controller`.

    Attributes
    ----------
    rate : float
        Sample rate [Hz]; ``Ts = 1 / rate`` [s].
    Go : (n, n) array
        ``(I - Ts (A - L C))^-1``.
    GBo : (n, p) array
        ``Ts Go B``.
    GLo : (n, m) array
        ``Ts Go L``.
    H : (p, n) array
        ``E - K C``: the friction argument is ``z = H xh + K y``.
    K : (p, m) array
        The observer's output weighting.
    Wo : (p, p) array
        ``Ts H Go B``: how the friction estimate moves z within one step.
    N : (p, n) array
        State feedback, u = N xh + w [N m per unit of state].
    frictions : tuple of p FrictionModel
        The compensator's friction models.
    theta : float
        ``min(1, Ts omega)`` of the stuck compensation (module docstring), in (0, 1].
    xh0 : (n,) array
        Observer state after :meth:`reset`.
    max_torque : tuple of p (lo, hi) or None
        Each element's torque limit [N m]; None: none.
    compensation : bool
        Add the compensation w (else u = sat(N xh)).
    name : str
        The plant's name.
    actuated : tuple of p bool or None
        Which elements have an input (None: all); u_i = 0 and w_i = 0 exactly where False, and
        N's row must then be zero (checked).
    """

    rate: float
    Go: np.ndarray
    GBo: np.ndarray
    GLo: np.ndarray
    H: np.ndarray
    K: np.ndarray
    Wo: np.ndarray
    N: np.ndarray
    frictions: tuple[FrictionModel, ...]
    theta: float
    xh0: np.ndarray
    max_torque: tuple[tuple[float, float], ...] | None = None
    compensation: bool = True
    name: str = ""
    actuated: tuple[bool, ...] | None = None
    _consts: tuple = field(default=(), init=False, repr=False)
    _state: list = field(default_factory=list, init=False, repr=False)

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "rate", as_positive("rate", self.rate))
        if not math.isfinite(1.0 / self.rate):
            raise InputError(f"rate = {self.rate!r} Hz gives no finite sample period")
        try:
            n = int(np.shape(self.H)[1]) if np.ndim(self.H) == 2 else 0
            p = int(np.shape(self.H)[0]) if np.ndim(self.H) == 2 else 0
            m = int(np.shape(self.K)[1]) if np.ndim(self.K) == 2 else 0
        except (TypeError, ValueError):
            n = p = m = 0
        if min(n, p, m) < 1:
            raise ShapeError(
                f"H must be p x n and K p x m, received shapes {np.shape(self.H)}, {np.shape(self.K)}"
            )
        shapes = {"Go": (n, n), "GBo": (n, p), "GLo": (n, m), "H": (p, n), "K": (p, m), "Wo": (p, p),
                  "N": (p, n), "xh0": (n,)}  # fmt: skip
        for key, shape in shapes.items():
            try:
                a = np.array(getattr(self, key), dtype=float)
            except (TypeError, ValueError):
                shown = repr(getattr(self, key))[:80]
                raise InputError(f"{key} must be a {shape} array of numbers, received {shown}") from None
            if a.shape != shape:
                raise ShapeError(
                    f"{key} must have shape {shape} (n = {n}, p = {p}, m = {m}), received {a.shape}"
                )
            if not np.all(np.isfinite(a)):
                raise InputError(f"{key} must be finite, received {a.tolist()}")
            a.setflags(write=False)
            set_(self, key, a)
        check_magnitude("xh0", self.xh0, action="follow in the controller", remedy="change the units")
        frs = tuple(self.frictions) if isinstance(self.frictions, (list, tuple)) else None
        if frs is None or len(frs) != p or not all(isinstance(f, FrictionModel) for f in frs):
            raise InputError(
                f"frictions must be {p} frictobs FrictionModel (one per element), received "
                f"{repr(self.frictions)[:80]}"
            )
        set_(self, "frictions", frs)
        theta = as_positive("theta", self.theta)
        if theta > 1.0:
            raise InputError(f"theta must lie in (0, 1] (min(1, Ts omega)), received {theta!r}")
        set_(self, "theta", theta)
        set_(self, "max_torque", element_limits(self.max_torque, p))
        if not isinstance(self.compensation, (bool, np.bool_)):
            raise InputError(f"compensation must be True or False, received {self.compensation!r}")
        set_(self, "compensation", bool(self.compensation))
        if not isinstance(self.name, str):
            raise InputError(f"name must be a string, received {self.name!r}")
        act = _actuated(self.actuated, p, self.N)
        set_(self, "actuated", act)
        iwo, icro, wto, kappa, cap = inclusion_constants(self.Wo, frs, "observer", step="sample period")
        fr = np.stack([friction_rows(f) for f in frs])
        if self.max_torque is None:
            lo, hi = np.full(p, -math.inf), np.full(p, math.inf)
        else:
            lo = np.array([a for a, _ in self.max_torque])
            hi = np.array([b for _, b in self.max_torque])
        mask = np.array(act, dtype=np.bool_)
        for a in (iwo, icro, wto, fr, lo, hi, mask):
            a.setflags(write=False)
        set_(self, "_consts", (iwo, icro, kappa / (1.0 - kappa), fr, lo, hi, kappa, mask, cap, wto))
        set_(self, "_state", [self.initial_state()])

    # -- views ---------------------------------------------------------------------------
    @property
    def n(self) -> int:
        return self.Go.shape[0]

    @property
    def p(self) -> int:
        return self.H.shape[0]

    @property
    def m(self) -> int:
        return self.K.shape[1]

    @property
    def Ts(self) -> float:
        """Sample period 1 / rate [s]."""
        return 1.0 / self.rate

    @property
    def scheme(self) -> str:
        """``"implicit"``: the only step for p > 1 (module docstring)."""
        return "implicit"

    @property
    def kappa(self) -> float:
        """The Gauss-Seidel contraction factor of the observer's inclusion at Ts (< 1, checked), in
        the max-norm weighted by :attr:`sweep_weights`."""
        return float(self._consts[6])

    @property
    def sweep_cap(self) -> int:
        """The Gauss-Seidel sweeps at most of the observer's inclusion (:func:`sweep_cap` of kappa)."""
        return int(self._consts[8])

    @property
    def sweep_weights(self) -> np.ndarray:
        """The weights of the norm in which the observer's sweep contracts (:func:`sweep_weights`)."""
        return self._consts[9]

    @property
    def state(self) -> MultiControllerState:
        """The current state (the one the next :meth:`step` starts from)."""
        return self._state[0]

    def initial_state(self) -> MultiControllerState:
        """The state after :meth:`reset`: xh0, and fh = z = w = u = 0 (module docstring)."""
        p = self.p
        return MultiControllerState(*(_frozen(a) for a in (self.xh0, np.zeros(p), np.zeros(p),
                                                           np.zeros(p), np.zeros(p))))  # fmt: skip

    def kernel_arguments(self) -> tuple[Any, ...]:
        """The step's constants in the order of :func:`multi_step` (``Go`` to ``act``)."""
        iwo, icro, kfo, fr, lo, hi, kappa, mask, cap, wto = self._consts
        return (self.Go, self.GBo, self.GLo, self.H, self.K, self.Wo, iwo, icro, wto, kfo, kappa, cap, fr,
                self.N, self.compensation, self.theta, lo, hi, mask)  # fmt: skip

    # -- stepping ------------------------------------------------------------------------
    def advance(
        self, state: MultiControllerState, y: Any, rho: Any = None
    ) -> tuple[MultiControllerState, np.ndarray]:
        """One sample as a pure map, with no checks: ``(next state, u)`` from ``state`` and the m
        measurements ``y`` [rad]; ``u`` (p) is the torque to hold over the next period [N m].
        ``rho`` (p), when given, is the sample's reference torque ``u_ff - N x_r``
        (:mod:`frictobs.controller.multi_tracking`). The operations of the simulation kernel's
        sampled mode, bit for bit (module docstring)."""
        xh, fh, z, w, u = (np.array(a, dtype=float) for a in state)
        ys = np.array(y, dtype=float).ravel()
        p = self.p
        ud = np.zeros(p)
        track = rho is not None
        r = np.array(rho, dtype=float).ravel() if track else np.zeros(p)
        with np.errstate(all="ignore"):
            multi_step(
                *self.kernel_arguments(), xh, fh, z, w, u, ys, ud, np.zeros(self.n), np.zeros(p), track, r
            )
        new = MultiControllerState(*(_frozen(a) for a in (xh, fh, z, w, u)))
        return new, new.u

    def reset(self) -> None:
        """Back to :meth:`initial_state`."""
        self._state[0] = self.initial_state()

    def step(self, y: Any, *, reference: Any = None) -> np.ndarray:
        """One sample: measure ``y`` (m values, already quantised), return the p torques to hold
        over the next period [N m] and keep the new state; refused (state unchanged) when a
        measurement is not a finite number or the result is not finite. ``reference`` is the
        sample's ``(x_r, u_ff)`` (n reference states, p feedforward torques;
        :mod:`frictobs.controller.multi_tracking`): the torque is then
        ``sat(N xh + rho + w)``, ``rho = u_ff - N x_r``."""
        from frictobs.controller.multi_tracking import reference_sample, reference_torque_multi

        ys = as_measurements(y, self.m)
        rho = None
        if reference is not None:
            xr, uff = reference_sample(reference, self.n, self.p)
            rho = reference_torque_multi(self.N, xr, uff)
        new, u = self.advance(self._state[0], ys, rho)
        if not all(np.all(np.isfinite(a)) for a in new):
            raise InputError(
                f"step({ys}): the torque or the next observer state is not finite in double precision "
                "(the measurement is out of any range the design can follow); the state is left as it was"
            )
        self._state[0] = new
        return u

    def run(self, ys: Any, *, xr: Any = None, uff: Any = None) -> np.ndarray:
        """:meth:`reset`, then :meth:`step` over a (K, m) array of measurements; returns the
        (K, p) torques [N m]. With ``xr`` (K, n) and ``uff`` (K, p), the reference samples
        (:func:`frictobs.controller.multi_tracking.sample_multi_reference`), each step takes
        ``reference=(xr[k], uff[k])``."""
        if (xr is None) != (uff is None):
            raise InputError("run: give both xr and uff (the reference samples), or neither")
        try:
            seq = np.asarray(ys, dtype=float)
        except (TypeError, ValueError):
            raise InputError(
                f"run needs a (K, {self.m}) array of measurements, received {repr(ys)[:80]}"
            ) from None
        if seq.ndim == 1 and self.m == 1:
            seq = seq[:, None]
        if seq.ndim != 2 or seq.shape[1] != self.m:
            raise InputError(f"run needs a (K, {self.m}) array of measurements, received shape {seq.shape}")
        refs: list[Any] = [None] * seq.shape[0]
        if xr is not None:
            xs, us = np.asarray(xr, dtype=float), np.asarray(uff, dtype=float)
            if xs.shape != (seq.shape[0], self.n) or us.shape != (seq.shape[0], self.p):
                raise InputError(
                    f"run: xr must be ({seq.shape[0]}, {self.n}) and uff ({seq.shape[0]}, {self.p}) "
                    f"(one reference sample per measurement), received {xs.shape} and {us.shape}"
                )
            refs = list(zip(xs, us, strict=True))
        self.reset()
        out = np.zeros((seq.shape[0], self.p))
        for k in range(seq.shape[0]):
            out[k] = self.step(seq[k], reference=refs[k])
        return out

    # -- JSON ----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """All the numbers needed to run the controller (float64 values, exact through JSON;
        ``actuated`` only when an element has no actuator)."""
        return {
            "kind": "multi_discrete_controller",
            "name": self.name,
            "rate": self.rate,
            "Ts": self.Ts,
            "scheme": self.scheme,
            **{key: getattr(self, key).tolist() for key in _MATRICES},
            "frictions": [f.to_dict() for f in self.frictions],
            "theta": self.theta,
            "kappa": self.kappa,
            "xh0": self.xh0.tolist(),
            "max_torque": None if self.max_torque is None else [list(v) for v in self.max_torque],
            "compensation": self.compensation,
            **({} if all(self.actuated) else {"actuated": list(self.actuated)}),
        }

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "controller") -> MultiDiscreteController:
        """The controller of :meth:`to_dict` (every number checked as at construction)."""
        if not isinstance(data, dict):
            raise InputError(f"{source} must be a JSON object, received {type(data).__name__}")
        keys = ("rate", *_MATRICES, "frictions", "theta", "xh0")
        missing = [key for key in keys if key not in data]
        if missing:
            raise InputError(f"{source} lacks {missing}; give the JSON of MultiDiscreteController.to_dict")
        if data.get("scheme", "implicit") != "implicit":
            raise InputError(
                f"{source}: scheme must be 'implicit' for p > 1, received {data.get('scheme')!r}"
            )
        if not isinstance(data["frictions"], list):
            raise InputError(f"{source}: frictions must be a list of friction tables")
        try:
            frictions = tuple(FrictionModel.from_dict(f) for f in data["frictions"])
        except (TypeError, KeyError, AttributeError, ValueError) as exc:
            raise InputError(f"{source}: frictions are malformed ({exc}); re-export the controller") from None
        return cls(
            rate=data["rate"], **{key: data[key] for key in _MATRICES}, frictions=frictions,
            theta=data["theta"], xh0=data["xh0"], max_torque=data.get("max_torque"),
            compensation=data.get("compensation", True), name=str(data.get("name", "")),
            actuated=_actuated_field(data.get("actuated"), source),
        )  # fmt: skip


def _actuated(value: Any, p: int, N: np.ndarray) -> tuple[bool, ...]:
    """The controller's ``actuated`` (None: all True) as p booleans, at least one True, with N's
    rows of the unactuated elements zero; else an InputError."""
    if value is None:
        return (True,) * p
    items = list(value) if isinstance(value, (list, tuple, np.ndarray)) else None
    if items is None or len(items) != p or not all(isinstance(a, (bool, np.bool_)) for a in items):
        raise InputError(
            f"actuated must be None or {p} booleans (one per friction element), received {repr(value)[:80]}"
        )
    flags = tuple(bool(a) for a in items)
    if not any(flags):
        raise InputError(
            f"actuated marks no element as actuated (received {list(flags)}): the controller has no input"
        )
    off = [i for i, a in enumerate(flags) if not a]
    if off and np.any(N[off] != 0.0):
        raise InputError(
            f"N's rows of the unactuated element(s) {[i + 1 for i in off]} must be zero (no input), "
            f"received {N[off].tolist()}; place N with place_multi for the plant's actuated"
        )
    return flags


def _actuated_field(value: Any, source: str) -> Any:
    """A controller file's ``actuated`` (absent: all), booleans only."""
    if value is None:
        return None
    if not isinstance(value, list) or not all(isinstance(a, bool) for a in value):
        raise InputError(f"{source}: actuated must be a list of booleans, received {repr(value)[:80]}")
    return tuple(value)


def multi_discrete_controller(
    design: Any,
    N: Any,
    rate: float,
    *,
    xh0: Any = None,
    max_torque: Any = None,
    compensation: bool = True,
    scheme: str | None = None,
) -> MultiDiscreteController:
    """The sampled controller of a p-element design at ``rate`` [Hz] (module docstring).

    Parameters
    ----------
    design : MultiDesign
        Observer gains (:func:`frictobs.synthesis.multi.synthesize_multi`); its plant must
        carry ``frictions``.
    N : (p, n) array or MultiFeedback
        State feedback (:func:`frictobs.synthesis.multi_feedback.place_multi`).
    rate : float
        Sample rate [Hz].
    xh0 : (n,) array_like, optional
        Observer state after ``reset()`` (default zeros).
    max_torque : None, float, or p entries
        Torque limit per element (:func:`element_limits`).
    compensation : bool
        Add the compensation w.
    scheme : {"implicit"}, optional
        The only step for p > 1; ``"zoh"`` is refused (module docstring).

    Raises
    ------
    InputError
        A bad argument, or a rate at which the observer's inclusion is not proven uniquely
        solvable (kappa >= 1 or 1 + Wo_ii lambda_i <= 0: the reason is given).
    StructureError
        Wo_ii <= 0 (the design is not SPR).
    """
    from frictobs.model.multi import MultiPlant

    if scheme not in (None, "implicit"):
        if scheme == "zoh":
            raise InputError(
                "scheme 'zoh' is for plants with one friction element only: for p > 1 the controller "
                "steps by the implicit scheme (the ZOH step hunts under quantisation); omit `scheme`"
            )
        raise InputError(f"scheme must be 'implicit' for p > 1, received {scheme!r}")
    plant = getattr(design, "plant", None)
    if not (isinstance(plant, MultiPlant) and hasattr(design, "L") and hasattr(design, "K")):
        # a MultiDesign (frictobs.synthesis.multi), read by its plant and gains: the controller
        # package imports the model layer only
        raise InputError(f"design must be a MultiDesign (synthesize_multi), received {type(design).__name__}")
    if plant.frictions is None:
        raise InputError(
            f"the plant {plant.name!r} has no friction models: the compensation needs them; build it "
            "with frictions=(F_1, ..., F_p)"
        )
    N = _feedback(N, plant.p, plant.n)
    rate = as_positive("rate", rate)
    Ts = 1.0 / rate
    if not (math.isfinite(Ts) and Ts > 0.0):
        raise InputError(f"rate = {rate:g} Hz gives no finite sample period")
    A, B, C, E = plant.A, plant.B, plant.C, plant.E
    try:
        Go, GBo, GLo, H, Wo = observer_matrices(A, B, C, E, design.L, design.K, Ts)
    except InputError:
        raise InputError(
            f"I - Ts (A - L C) is singular at rate = {rate:g} Hz (a pole of A - L C at the rate); "
            "choose another rate"
        ) from None
    # unique solvability at Ts, refused with the limit of kappa as Ts -> 0 (W / Ts -> H B)
    inclusion_constants(Wo, plant.frictions, "observer", step="sample period", limit=H @ B)
    rho = float(np.max(np.abs(np.linalg.eigvals(A - design.L @ C))))
    theta = min(1.0, Ts * STUCK_BANDWIDTH * rho)
    if not theta > 0.0:
        raise InputError(f"rate = {rate:g} Hz makes the stuck compensation's rate Ts omega 0; choose another")
    x0 = np.zeros(plant.n) if xh0 is None else xh0
    return MultiDiscreteController(
        rate=rate, Go=Go, GBo=GBo, GLo=GLo, H=H, K=design.K, Wo=Wo, N=N, frictions=plant.frictions,
        theta=theta, xh0=as_vector("xh0", x0, plant.n), max_torque=max_torque, compensation=compensation,
        name=plant.name, actuated=plant.actuated,
    )  # fmt: skip


def _feedback(N: Any, p: int, n: int) -> np.ndarray:
    """N (a MultiFeedback, read by its ``N``, or a (p, n) array) checked."""
    if not isinstance(N, (np.ndarray, list, tuple)) and hasattr(N, "N"):
        N = N.N
    try:
        N = np.array(N, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"N must be a ({p}, {n}) array of numbers, received {repr(N)[:80]}") from None
    if N.shape != (p, n) or not np.all(np.isfinite(N)):
        raise ShapeError(f"N must be a finite ({p}, {n}) array, received shape {N.shape}")
    return N
