"""The search's oracle: the margin LMI of one problem, evaluated at one decay rate.

:class:`MarginOracle` keeps the internal coordinates between evaluations and *recentres* them
at every certified point (the next solve starts where P is the identity, :func:`lmi.recentered`):
thin feasible sets, such as a pole disk a hundred times slower than the plant, are solved
with clear margins after one or two recentrings. An evaluation

* recovers the gains and P of a point with a positive margin and accepts them only if P passes
  the numpy re-check at beta (a certificate that double precision can verify: high-gain
  points whose P is too ill-conditioned for that are not designs) and the gains satisfy the
  limits, make (M, B, H) minimal and T SPR; the certified rate is then the larger of beta
  and the gains' exact decay rate (:func:`frictobs.checks.spr.max_spr_decay_rate`);
* re-checks the dual solution of a point with a negative margin (:mod:`frictobs.synthesis.bounds`);
* retries, recentred at the point it got, when neither holds (at most twice); a failed solve
  starts over from the plain balancing.
"""

from __future__ import annotations

import math

import numpy as np

from frictobs.checks.certificate import Certificate, lyapunov_checks, repair_equality
from frictobs.checks.linsys import siso_minimality
from frictobs.checks.spr import max_spr_decay_rate
from frictobs.errors import InputError
from frictobs.model.problem import Gains, Problem
from frictobs.synthesis.bounds import prove_infeasible
from frictobs.synthesis.lmi import Coordinates, initial_coordinates, recentered, recover
from frictobs.synthesis.search import Evaluation
from frictobs.synthesis.solve import LMICache, LMISolver

__all__ = ["HEALTHY_MARGIN", "MarginOracle", "certified_rate", "minimal_nearby", "within_limits"]


#: Margin (internal units, tr P + t = 1) from which a certified point may become the centre.
HEALTHY_MARGIN = 1e-4


def within_limits(problem: Problem, gains: Gains) -> bool:
    """|k_i| <= max_k and every eigenvalue of M inside the pole disk (M finite)."""
    lim = problem.limits
    if lim.max_k is not None and not float(np.max(np.abs(gains.k))) <= lim.max_k:
        return False
    M, _ = problem.error_matrices(gains)
    if not np.all(np.isfinite(M)):
        return False
    return lim.max_pole_radius is None or float(np.max(np.abs(np.linalg.eigvals(M)))) < lim.max_pole_radius


def certified_rate(
    problem: Problem, gains: Gains, *, lower: float = 0.0, rtol: float = 1e-9, minimal: bool = False
) -> float:
    """The exact decay rate the gains certify under the problem's limits [1/s]; 0 when they
    violate a limit or Theorem 1 (frequency domain and pole-zero test, no solver). ``lower``
    is a rate known to be certified (where the bisection starts), ``rtol`` its accuracy;
    ``minimal``: the caller has just found (M, B, H) minimal (the pole-zero test is skipped)."""
    if not within_limits(problem, gains):
        return 0.0
    M, H = problem.error_matrices(gains)
    B = problem.plant.B
    if not minimal and not siso_minimality(M, B, H).minimal:
        return 0.0
    return max_spr_decay_rate(M, B, H, lower=lower, rtol=rtol)


def minimal_nearby(problem: Problem, gains: Gains, cert: Certificate) -> Gains | None:
    """Gains that the same certificate still proves and that make (M, B, H) minimal.

    A maximal margin often sits at a symmetric point (all observer poles equal, M a multiple of
    the identity when every state is measured) where a zero of T cancels a pole: Theorem 1
    asks for a minimal T. Any small enough change of L keeps P a certificate (strict
    inequalities), so L is perturbed deterministically, from 1e-8 relative up by half a decade a
    step, until the pole-zero test passes with P still re-checking.
    """
    B = problem.plant.B
    rng = np.random.default_rng(0)
    direction = rng.standard_normal(gains.L.shape)
    scale = float(np.max(np.abs(gains.L))) or 1.0
    for eps in 10.0 ** np.arange(-8.0, -1.9, 0.5):
        L = gains.L + eps * scale * direction
        trial = Gains(L=L, k=gains.k, N=gains.N)
        M, H = problem.error_matrices(trial)
        if not siso_minimality(M, B, H).minimal:
            continue
        if all(c.passed for c in lyapunov_checks(problem, trial, cert)):
            return trial
    return None


class MarginOracle:
    """``oracle(beta) -> Evaluation`` for :func:`frictobs.synthesis.search.search_supremum`.

    Every evaluation starts from the coordinates centred at the best certified point so far
    (``best_coords``; at first a balancing of the plant); retries within an evaluation
    recentre at the point just found, but only a certified point moves ``best_coords``.
    ``rate_every_step=False``: a feasible evaluation reports the beta its re-checked
    certificate proves (P > 0, B'P = H and the decay LMI at beta: T(s - beta) SPR by the KYP
    lemma) instead of the exact rate of its gains (one frequency-domain test fewer per
    evaluation; the caller computes the exact rate of the gains it keeps, :meth:`rate`).
    """

    def __init__(
        self,
        problem: Problem,
        *,
        path: str = "direct",
        solver: str = "CLARABEL",
        cache: LMICache | None = None,
        rate_every_step: bool = True,
    ) -> None:
        self.problem = problem
        #: False: a feasible evaluation's rate is the beta its re-checked certificate proves
        #: (KYP: T(s - beta) is then SPR), the exact rate is left to the caller
        self.rate_every_step = bool(rate_every_step)
        self.initial: Coordinates = initial_coordinates(problem)
        self.solver = LMISolver("margin", self.initial.structure, path=path, solver=solver, cache=cache)  # type: ignore[arg-type]
        #: coordinates recentred at the best certified point (for the next solves and the
        #: conditioning solve)
        self.best_coords: Coordinates = self.initial
        self._best_rate = 0.0
        #: exact rates of the gains evaluated so far: (L, k) bytes -> (rate, rtol)
        self._rates: dict[tuple[bytes, bytes], tuple[float, float]] = {}

    def rate(self, gains: Gains, *, lower: float = 0.0, rtol: float = 1e-9, minimal: bool = False) -> float:
        """:func:`certified_rate` of ``gains`` for this problem, computed once per gains: a rate
        found before to within ``rtol`` or better is returned again (a certified rate within
        ``rtol`` of the supremum, whichever ``lower`` it started from)."""
        key = (
            np.ascontiguousarray(gains.L, dtype=float).tobytes(),
            np.ascontiguousarray(gains.k, dtype=float).tobytes(),
        )
        known = self._rates.get(key)
        if known is not None and known[1] <= rtol:
            return known[0]
        value = certified_rate(self.problem, gains, lower=lower, rtol=rtol, minimal=minimal)
        self._rates[key] = (value, rtol)
        return value

    def __call__(self, beta: float) -> Evaluation:
        coords = self.best_coords
        margin = math.nan
        for attempt in range(3):
            point = self.solver.solve(coords, beta)
            if point is None:
                if coords is self.initial:
                    return Evaluation(beta, "unknown", solves=attempt + 1)
                coords = self.initial  # a failed solve: start over from the plain balancing
                continue
            margin = point.objective
            if margin > 0:
                found = self._feasible(coords, beta, point, attempt)
                if found is not None:
                    return found
                if attempt and margin >= HEALTHY_MARGIN:
                    # a clear margin whose gains still fail the re-check: recentring again
                    # will not make them verifiable in double precision
                    return Evaluation(beta, "unknown", margin=margin, solves=attempt + 1)
            else:
                bound = prove_infeasible(coords, beta, self.solver.last_duals())
                if bound.proven:
                    return Evaluation(
                        beta, "infeasible", margin=margin, excludes_from=bound.excludes_from,
                        payload=bound, solves=attempt + 1,
                    )  # fmt: skip
                if attempt or coords is not self.initial:
                    # recentring helps a feasible point pass the re-check, or a first solve in
                    # the plain balancing; a margin <= 0 elsewhere will not become a proof
                    return Evaluation(beta, "unknown", margin=margin, solves=attempt + 1)
            coords = recentered(coords, point.P, self.problem, base=self.initial)
        return Evaluation(beta, "unknown", margin=margin, solves=3)

    def seed(self, gains: Gains, cert: Certificate) -> Evaluation | None:
        """A feasible evaluation from known gains and their certificate (a design under tighter
        limits), accepted on the oracle's own terms: this problem's limits, the Lyapunov
        re-check at the certificate's rate and a minimal (M, B, H), which together certify that
        rate (KYP); else None. The oracle's coordinates are recentred at the certificate."""
        n = self.problem.plant.n
        try:
            gains = self.problem.check(
                Gains(L=np.asarray(gains.L, dtype=float), k=np.asarray(gains.k, dtype=float))
            )
        except InputError:
            return None
        if np.shape(cert.P) != (n, n):
            return None
        beta = float(cert.beta)
        if not (beta > 0 and within_limits(self.problem, gains)):
            return None
        if not all(c.passed for c in lyapunov_checks(self.problem, gains, cert)):
            return None
        M, H = self.problem.error_matrices(gains)
        if not siso_minimality(M, self.problem.plant.B, H).minimal:
            return None
        T = self.initial.T
        P_base = T.T @ np.asarray(cert.P, dtype=float) @ T  # the certificate in the base coordinates
        self.best_coords = recentered(
            self.initial, P_base / np.max(np.abs(P_base)), self.problem, base=self.initial
        )
        self._best_rate = beta
        return Evaluation(beta, "feasible", rate=beta, payload=(gains, cert), solves=0)

    def _feasible(self, coords: Coordinates, beta: float, point, attempt: int) -> Evaluation | None:
        try:
            rec = recover(coords, self.problem, point.P, point.Y, point.t, point.kappa)
        except np.linalg.LinAlgError:
            return None
        gains = rec.gains
        if not (point.t > 0 and np.all(np.isfinite(gains.L)) and np.all(np.isfinite(gains.k))):
            return None
        M, H = self.problem.error_matrices(gains)
        cert = Certificate(P=repair_equality(rec.P, self.problem.plant.B, H), beta=beta)
        if not all(c.passed for c in lyapunov_checks(self.problem, gains, cert)):
            return None
        if not siso_minimality(M, self.problem.plant.B, H).minimal:
            gains = minimal_nearby(self.problem, gains, cert)  # minimal, when not None
            if gains is None:
                return None
        if self.rate_every_step:
            rate = self.rate(gains, lower=beta, rtol=1e-6, minimal=True)
            if not rate > 0:
                return None
            rate = max(rate, beta)
        else:  # the certificate, re-checked at beta, proves beta
            rate = beta
        if rate > self._best_rate:
            self._best_rate = rate
            self.best_coords = recentered(coords, point.P, self.problem, base=self.initial)
        return Evaluation(
            beta, "feasible", margin=point.objective, rate=rate, payload=(gains, cert), solves=attempt + 1
        )
