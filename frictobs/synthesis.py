"""Certified synthesis: L and k with maximal decay rate (Theorem 1), N by pole placement.

The decay rate beta of ``P M + M'P + 2 beta P < 0``, ``B'P = H`` is maximised by bisection
over beta on the LMIs of :mod:`frictobs.lmi` (a generalised-eigenvalue problem; the feasible
set in beta is an interval). Every bisection step counts as feasible only if the recovered
gains and P pass the solver-independent check of :mod:`frictobs.certificate`; the returned
design passes it too, or :class:`~frictobs.errors.CertificateError` is raised.

The decay rate is unbounded without limits (faster observers need larger gains), so every
synthesis has explicit limits: observer poles in the disk |s| < ``max_pole_radius`` and
|k_i| <= ``max_k``. With the disk the supremum of beta is at most the radius (eig(M) must
lie left of -beta and inside the disk).
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from ._validate import as_matrix, as_positive
from .certificate import Certificate, check_certificate, observer_matrices, repair_equality
from .design import Design, Limits, hurwitz_check
from .errors import CertificateError, InfeasibleError, InputError
from .feedback import default_poles, place
from .lmi import ScaledData, equilibrating_scale, recover, scale_problem
from .plant import Plant
from .solve import LMICache, LMISolver

__all__ = ["DEFAULT_MAX_K", "DEFAULT_MAX_POLE_RADIUS", "max_decay_rate", "scaled_data", "synthesize"]

#: Default observer bandwidth limit: poles of M inside |s| < 100 rad/s.
DEFAULT_MAX_POLE_RADIUS = 100.0
#: Default bound on the weighting: |k_i| <= 1000.
DEFAULT_MAX_K = 1000.0


def scaled_data(plant: Plant, lam: float, limits: Limits, *, state_scale=None) -> ScaledData:
    """The plant's LMI data in internal units under the limits (see :func:`frictobs.lmi.scale_problem`)."""
    return scale_problem(
        plant.A,
        plant.B,
        plant.C,
        plant.E,
        lam,
        radius=limits.max_pole_radius,
        k_max=limits.max_k,
        state_scale=state_scale,
    )


class _Search:
    """One bisection problem: solve, recover, re-check, at decay rates in user units."""

    def __init__(
        self,
        plant: Plant,
        lam: float,
        limits: Limits,
        *,
        path: str,
        solver: str,
        state_scale=None,
        cache: LMICache | None = None,
    ) -> None:
        self.plant = plant
        self.lam = lam
        self.limits = limits
        self.data: ScaledData = scaled_data(plant, lam, limits, state_scale=state_scale)
        self.solver = LMISolver(self.data, path=path, solver=solver, cache=cache)  # type: ignore[arg-type]
        self._fallback: LMISolver | None = None
        self.retries = 0
        self.max_retries = 3

    def rescale(self, state_scale: np.ndarray) -> None:
        """Switch to another state scaling (same compiled problem on compile-once paths)."""
        self.data = scaled_data(self.plant, self.lam, self.limits, state_scale=state_scale)
        self.solver.set_data(self.data)
        if self._fallback is not None:
            self._fallback.set_data(self.data)

    def attempt(self, beta: float) -> tuple[np.ndarray, np.ndarray, Certificate] | None:
        """Gains and certificate at decay rate ``beta`` [1/s], or None if not certified.

        A point that fails for another reason than an infeasibility certificate of the solver
        (an error, an inaccurate status, or a point that fails the re-check) is tried once
        more on a freshly compiled problem, at most ``max_retries`` times per search:
        interior-point solvers fail now and then near the feasibility boundary, and a spurious
        failure would end the bisection early. Any remaining failure counts as "not certified
        at this beta", which can only make the reported decay rate smaller.
        """
        found = self._certify(self.solver, beta)
        retry = self.solver.last_status not in ("infeasible", "infeasible_inaccurate")
        if found is None and retry and self.solver.path != "rebuild" and self.retries < self.max_retries:
            if self._fallback is None:
                self._fallback = LMISolver(self.data, path="rebuild", solver=self.solver.solver)
            self.retries += 1
            found = self._certify(self._fallback, beta)
        return found

    def _certify(self, solver: LMISolver, beta: float) -> tuple[np.ndarray, np.ndarray, Certificate] | None:
        point = solver.solve(beta / self.data.w0)
        if point is None or not (point.t > 0 and math.isfinite(point.t)):
            return None
        p = self.plant
        try:
            L, k, P = recover(self.data, point.P, point.Y, point.t, point.kappa, p.B)
        except np.linalg.LinAlgError:
            return None
        _, H = observer_matrices(p.A, p.B, p.C, p.E, self.lam, L, k)
        P = repair_equality(P, p.B, H)
        cert = Certificate(P=P, beta=beta)
        if not check_certificate(p.A, p.B, p.C, p.E, self.lam, L, k, cert, quick=True).passed:
            return None
        if not _within_limits(self.limits, L, k, p, self.lam):
            return None
        return L, k, cert


def _within_limits(limits: Limits, L: np.ndarray, k: np.ndarray, plant: Plant, lam: float) -> bool:
    """Re-check the limits on the recovered gains: |k_i| <= k_max and |eig M| < r, strictly."""
    if limits.max_k is not None and np.max(np.abs(k)) > limits.max_k:
        return False
    if limits.max_pole_radius is not None:
        M, _ = observer_matrices(plant.A, plant.B, plant.C, plant.E, lam, L, k)
        if np.max(np.abs(np.linalg.eigvals(M))) >= limits.max_pole_radius:
            return False
    return True


def _bisect(search: _Search, *, rtol: float, upper: float | None) -> tuple[float, float, Any]:
    """(beta_lo, beta_hi, best) with beta_lo certified and beta_hi not (or the cap)."""
    lo, best = _start(search)
    if best is None:
        return 0.0, 0.0, None
    if upper is not None:
        hi = upper
    else:
        hi = search.data.w0
        cap = 1e6 * search.data.w0
        while hi < cap:
            trial = search.attempt(hi)
            if trial is None:
                break
            lo, best = hi, trial
            hi *= 4.0
        else:
            raise InfeasibleError(
                "the decay rate is unbounded under these limits; set a pole radius (--max-pole-radius)"
            )
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        trial = search.attempt(mid)
        if trial is None:
            hi = mid
        else:
            lo, best = mid, trial
    return lo, hi, best


def _start(search: _Search) -> tuple[float, Any]:
    """A first certified point at a small positive decay rate (1e-2 w0, else 1e-4 w0).

    beta = 0 is not tried: there the LMI has no margin that scales with P, and the best
    conditioned point sits on the SPR boundary itself.
    """
    for fraction in (1e-2, 1e-4):
        beta = fraction * search.data.w0
        best = search.attempt(beta)
        if best is not None:
            return beta, best
    return 0.0, None


def _one_shot(
    plant: Plant, lam: float, limits: Limits, beta: float | None, solver: str, state_scale=None
) -> bool:
    """Feasibility of a single problem at ``beta`` (None: at a small start value)."""
    search = _Search(plant, lam, limits, path="rebuild", solver=solver, state_scale=state_scale)
    if beta is None:
        return _start(search)[1] is not None
    return search.attempt(beta) is not None


def _smallest(feasible, start: float, *, grow: float = 2.0, rtol: float = 1e-3) -> float | None:
    """Smallest value of a monotone limit at which ``feasible(value)`` holds (bisection)."""
    lo, hi = 0.0, start
    for _ in range(40):
        if feasible(hi):
            break
        lo, hi = hi, hi * grow
    else:
        return None
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if feasible(mid) else (mid, hi)
    return hi


def _diagnose(plant: Plant, lam: float, limits: Limits, solver: str) -> str:
    """Why no gains make T SPR under the limits: which limit is too tight, by how much."""
    p = plant
    EB = (p.E @ p.B).item()
    CB = p.C @ p.B
    if np.allclose(CB, 0.0, atol=1e-14 * np.linalg.norm(p.C) * np.linalg.norm(p.B)) and EB <= 0:
        return (
            f"H B = E B - k C B = E B = {EB:.4g} <= 0 for every k (C B = 0), so T(s) cannot be SPR: "
            "the friction velocity E x must respond positively to the input"
        )
    wide = Limits(max_pole_radius=None, max_k=None)
    if not _one_shot(p, lam, wide, None, solver):
        return (
            f"no observer gain L and weighting k make T(s) = H (sI - M)^-1 B SPR for this plant "
            f"with lambda = {lam:.6g} (the KYP LMI of eq. 18 is infeasible even with wide limits)"
        )
    msgs = []
    if limits.max_k is not None:
        kmin = _smallest(
            lambda K: _one_shot(p, lam, Limits(limits.max_pole_radius, K), None, solver), limits.max_k
        )
        if kmin is not None and kmin > limits.max_k:
            msgs.append(f"--max-k {limits.max_k:g} is below what SPR needs (|k| >= {kmin:.5g})")
    if limits.max_pole_radius is not None:
        rmin = _smallest(
            lambda r: _one_shot(p, lam, Limits(r, limits.max_k), None, solver), limits.max_pole_radius
        )
        if rmin is not None and rmin > limits.max_pole_radius:
            msgs.append(
                f"--max-pole-radius {limits.max_pole_radius:g} is below what SPR needs "
                f"(radius >= {rmin:.5g} rad/s)"
            )
    if not msgs:
        msgs.append(
            "the limits together leave no gains that make T(s) SPR; relax --max-k or --max-pole-radius"
        )
    return "; ".join(msgs)


def _binding(plant: Plant, lam: float, limits: Limits, beta_hi: float, solver: str, scale) -> str:
    """Which limit is active: relaxing it by 10 % admits a decay rate 1 % above the bracket."""
    trial = beta_hi * 1.01
    active = []
    if limits.max_pole_radius is not None:
        relaxed = Limits(limits.max_pole_radius * 1.1, limits.max_k)
        if _one_shot(plant, lam, relaxed, trial, solver, scale):
            active.append("max_pole_radius")
    if limits.max_k is not None:
        relaxed = Limits(limits.max_pole_radius, limits.max_k * 1.1)
        if _one_shot(plant, lam, relaxed, trial, solver, scale):
            active.append("max_k")
    if len(active) == 2:
        return "both"
    return active[0] if active else "none"


def max_decay_rate(
    plant: Plant,
    *,
    lam: float | None = None,
    max_pole_radius: float | None = DEFAULT_MAX_POLE_RADIUS,
    max_k: float | None = DEFAULT_MAX_K,
    rtol: float = 1e-3,
    path: str = "direct",
    solver: str = "CLARABEL",
) -> tuple[float, float]:
    """Bracket (beta_lo, beta_hi) of the supremal certified decay rate [1/s] under the limits."""
    lam = plant.resolve_lambda(lam)
    limits = Limits(max_pole_radius, max_k)
    search = _Search(plant, lam, limits, path=path, solver=solver)
    _, first = _start(search)
    if first is None:
        raise InfeasibleError(_diagnose(plant, lam, limits, solver))
    search.rescale(equilibrating_scale(first[2].P))
    lo, hi, best = _bisect(search, rtol=rtol, upper=max_pole_radius)
    if best is None:
        raise InfeasibleError(_diagnose(plant, lam, Limits(max_pole_radius, max_k), solver))
    return lo, hi


def synthesize(
    plant: Plant,
    *,
    lam: float | None = None,
    max_pole_radius: float | None = DEFAULT_MAX_POLE_RADIUS,
    max_k: float | None = DEFAULT_MAX_K,
    poles: Any = None,
    N: Any = None,
    controller_bandwidth: float | None = None,
    decay_fraction: float = 1.0,
    rtol: float = 1e-3,
    path: str = "direct",
    solver: str = "CLARABEL",
    binding: bool = True,
    cache: LMICache | None = None,
) -> Design:
    """Design L, k with maximal certified decay rate and N with A + B N Hurwitz.

    Parameters
    ----------
    plant : Plant
        A plant of eq. (9).
    lam : float, optional
        Sector constant lambda of eq. (5); default the plant's friction model's.
    max_pole_radius : float or None
        Observer poles (eig M) inside |s| < r [rad/s]; default 100.
    max_k : float or None
        |k_i| <= max_k; default 1000. At least one of the two limits is needed.
    poles : sequence of complex, optional
        Closed-loop poles of A + B N [rad/s]; default ``default_poles(n, w_c)`` with
        ``w_c = controller_bandwidth or max_pole_radius / 5`` (separation from the observer).
    N : (1, n) array, optional
        Give N directly instead of placing poles (checked for Theorem 2).
    decay_fraction : float
        Design at this fraction of the supremal decay rate (1.0: the maximum, within ``rtol``);
        a smaller fraction gives a better conditioned P (smaller alpha).
    rtol : float
        Relative width of the final bisection bracket.
    path : {"direct", "dpp", "rebuild"}
        Solve path (see :mod:`frictobs.solve`). They pose the same problem; where the solver
        fails near the feasibility boundary the paths can stop the bisection at different
        points, so beta may differ between them by more than ``rtol`` (every one certified).
    solver : str
        "CLARABEL" (default) or another cvxpy SDP solver such as "SCS".
    binding : bool
        Determine which limit is active (two extra solves).
    cache : LMICache, optional
        Re-use compiled problems across calls (many plants of one size, gain searches).

    Returns
    -------
    Design
        With a certificate that passed :func:`frictobs.certificate.check_certificate`.

    Raises
    ------
    InfeasibleError
        No gains satisfy Theorem 1 under the limits; the message names the limit and the
        value SPR needs.
    CertificateError
        The solver's point failed the independent re-check even after backing off.
    InputError
        Bad limits, poles or N.
    """
    if not isinstance(plant, Plant):
        raise InputError(f"plant must be a frictobs.Plant, received {type(plant).__name__}")
    lam = plant.resolve_lambda(lam)
    if max_pole_radius is not None:
        max_pole_radius = as_positive("max_pole_radius", max_pole_radius)
    if max_k is not None:
        max_k = as_positive("max_k", max_k)
    if max_pole_radius is None and max_k is None:
        raise InputError(
            "the decay rate is unbounded without limits: give max_pole_radius (--max-pole-radius) "
            "and/or max_k (--max-k)"
        )
    if not 0 < decay_fraction <= 1:
        raise InputError(f"decay_fraction must be in (0, 1], received {decay_fraction}")
    if not 0 < rtol < 0.5:
        raise InputError(f"rtol must be in (0, 0.5), received {rtol}")
    limits = Limits(max_pole_radius=max_pole_radius, max_k=max_k)
    n = plant.n
    # state feedback first: bad poles or N are input errors, found before any solve
    if N is not None:
        if poles is not None:
            raise InputError("give either poles or N, not both")
        N = as_matrix("N", N, (1, n))
    else:
        if poles is None:
            wc = controller_bandwidth or (max_pole_radius / 5 if max_pole_radius else 10.0)
            poles = default_poles(n, as_positive("controller_bandwidth", wc))
        N = place(plant.A, plant.B, poles)
    thm2 = hurwitz_check(plant.A, plant.B, N)
    if not thm2.passed:
        raise InfeasibleError(
            f"A + B N is not Hurwitz (max Re eig = {thm2.value:.4g}), so Theorem 2 fails; choose N "
            "or poles with negative real parts"
        )

    start = time.perf_counter()
    # a first certificate from a balanced scaling fixes the state scaling of the bisection
    search = _Search(plant, lam, limits, path=path, solver=solver, cache=cache)
    compile_s = time.perf_counter() - start
    _, first = _start(search)
    if first is None:
        raise InfeasibleError(_diagnose(plant, lam, limits, solver))
    scale = equilibrating_scale(first[2].P)
    search.rescale(scale)
    lo, hi, best = _bisect(search, rtol=rtol, upper=max_pole_radius)
    if best is None:
        raise InfeasibleError(_diagnose(plant, lam, limits, solver))
    if decay_fraction < 1.0:
        target = decay_fraction * lo
        for _ in range(8):
            trial = search.attempt(target)
            if trial is not None:
                best = trial
                break
            target *= 0.99
    # the full re-check (adds minimality and the frequency-domain SPR test of T(s - beta));
    # should a cross-check fail, back off the decay rate a few times before giving up
    L, k, cert = best
    report = check_certificate(plant.A, plant.B, plant.C, plant.E, lam, L, k, cert)
    target = cert.beta
    for _ in range(5):
        if report.passed:
            break
        target *= 0.98
        trial = search.attempt(target)
        if trial is not None:
            L, k, cert = trial
            report = check_certificate(plant.A, plant.B, plant.C, plant.E, lam, L, k, cert)
    if not report.passed:
        raise CertificateError(
            "the solver's design failed the independent re-check: "
            + "; ".join(report.failures)
            + ". Try a smaller decay_fraction, wider limits, or another lambda."
        )
    which = _binding(plant, lam, limits, hi, solver, scale) if binding else "not computed"
    info = {
        "path": path,
        "solver": solver,
        "solves": search.solver.solves,
        "solver_failures": search.solver.failures,
        "retries_on_fresh_problem": search.retries,
        "solve_seconds": search.solver.solve_seconds,
        "compile_seconds": compile_s,
        "total_seconds": time.perf_counter() - start,
        "bracket": [lo, hi],
        "rtol": rtol,
        "decay_fraction": decay_fraction,
        "controller_poles_requested": None
        if poles is None
        else [
            [float(np.real(z)), float(np.imag(z))] for z in np.atleast_1d(np.asarray(poles, dtype=complex))
        ],
    }
    return Design(
        plant=plant,
        lam=lam,
        L=L,
        k=k,
        N=N,
        certificate=cert,
        limits=limits,
        binding=which,
        beta_sup=hi,
        info=info,
    )
