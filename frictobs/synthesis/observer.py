"""Certified synthesis: L and k with maximal decay rate (Theorem 1), N by pole placement.

The decay rate is unbounded without limits (faster observers need larger gains), so every
synthesis has explicit limits: observer poles in the disk |s| < ``max_pole_radius`` and
|k_i| <= ``max_k``. The synthesis

1. places N (Theorem 2) first, so that bad poles are input errors found before any solve;
2. searches the supremal decay rate (:func:`frictobs.synthesis.search.search_supremum`) on the margin LMI
   (:class:`frictobs.synthesis.oracle.MarginOracle`): feasibility, not conditioning, decides; the lower
   end is the exact decay rate of certified gains, the upper end a closed form
   (:func:`frictobs.synthesis.bounds.closed_form_bound`) or a re-checked dual certificate;
3. at the chosen beta (``decay_fraction`` times the supremum found) solves once more for the
   best-conditioned certificate (the conditioning LMI; alpha of eq. 15), falling back to the
   best gains of the search with a fixed-gain certificate (:mod:`frictobs.synthesis.kyp`);
4. re-checks the design with numpy (:meth:`frictobs.synthesis.design.Design.recheck`), or raises.

A supremum ("beta_sup") is reported only when it is proven.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from frictobs._validate import as_finite, as_matrix, as_positive
from frictobs.checks.certificate import Certificate
from frictobs.checks.recheck import hurwitz_check
from frictobs.errors import CertificateError, InfeasibleError, InputError
from frictobs.model.plant import Plant
from frictobs.model.problem import DEFAULT_MAX_K, DEFAULT_MAX_POLE_RADIUS, Binding, Gains, Problem, as_problem
from frictobs.synthesis.bounds import DualBound, closed_form_bound
from frictobs.synthesis.design import Design, SynthesisStats, UpperBound
from frictobs.synthesis.diagnosis import explain_infeasible, structural_reason
from frictobs.synthesis.feedback import default_feedback, place
from frictobs.synthesis.kyp import Tally
from frictobs.synthesis.lmi import time_scale
from frictobs.synthesis.oracle import MarginOracle
from frictobs.synthesis.recovery import at_own_rate, certify
from frictobs.synthesis.search import Bracket, UnboundedError, search_supremum
from frictobs.synthesis.solve import PATHS, LMICache, LMISolver

__all__ = [
    "DEFAULT_MAX_K",
    "DEFAULT_MAX_POLE_RADIUS",
    "SearchedDesign",
    "max_decay_rate",
    "search_design",
    "synthesize",
]


def _problem(problem: Any, lam: Any, max_pole_radius: Any, max_k: Any, E: Any, friction: Any) -> Problem:
    """The boundary of :func:`synthesize` and :func:`max_decay_rate`: the Problem, built once
    (a ``control.StateSpace`` converted with E and friction first), with limits a synthesis can
    use."""
    from frictobs.interop.control import is_statespace

    if is_statespace(problem):
        if E is None:
            raise InputError("a control.StateSpace plant needs E=... (1 x n, the friction velocity v = E x)")
        from frictobs.interop.control import plant_from_statespace

        problem = plant_from_statespace(problem, E=E, friction=friction)
    elif E is not None or friction is not None:
        raise InputError(
            "E and friction are for a control.StateSpace plant; a frictobs Plant already has them "
            "(build another with dataclasses.replace)"
        )
    problem = as_problem(problem, lam=lam, max_pole_radius=max_pole_radius, max_k=max_k)
    if problem.plant.load_state:  # proven outside Theorem 1 for every gain: refused before any solve
        from frictobs.model.load import load_obstruction

        raise InfeasibleError(load_obstruction(problem.plant))
    problem.limits.require_designable()
    if not problem.limits.bounded:
        raise InputError("the decay rate is unbounded without limits: give `max_pole_radius` and/or `max_k`")
    return problem


def _feedback(problem: Problem, poles: Any, N: Any, bandwidth: Any) -> tuple[np.ndarray, str, Any]:
    """(N, how it was obtained, the poles requested) with A + B N checked Hurwitz."""
    p = problem.plant
    if N is not None:
        if poles is not None:
            raise InputError("give either poles or N, not both")
        N = as_matrix("N", N, (1, p.n))
        how = "given"
    elif poles is not None:
        N = place(p.A, p.B, poles)
        how = "place"
    else:
        R = problem.limits.max_pole_radius
        wc = bandwidth if bandwidth is not None else (R / 5 if R else 10.0)
        N, how = default_feedback(p.A, p.B, as_positive("controller_bandwidth", wc))
    thm2 = hurwitz_check(p.A, p.B, N)
    if not thm2.passed:
        raise InfeasibleError(
            f"A + B N is not Hurwitz (max Re eig = {thm2.value:.4g}), so Theorem 2 fails; choose N "
            "or poles with negative real parts"
        )
    requested = None
    if poles is not None:
        requested = tuple(
            (float(np.real(z)), float(np.imag(z))) for z in np.atleast_1d(np.asarray(poles, complex))
        )
    return N, how, requested


def _search(problem: Problem, oracle: MarginOracle, rtol: float, warm_start: Any = None) -> Bracket:
    closed = closed_form_bound(problem)
    w0 = time_scale(problem)
    hi = None if closed is None else closed.value
    start = 0.5 * hi if hi is not None else w0
    seed = None if warm_start is None else oracle.seed(warm_start.gains, warm_start.certificate)
    try:
        return search_supremum(
            oracle, start=start, hi=hi, hi_source="" if closed is None else closed.source, rtol=rtol,
            cap=1e6 * max(w0, start), seed=seed,
        )  # fmt: skip
    except UnboundedError:
        raise InfeasibleError(
            "the decay rate is unbounded under these limits (designs kept certifying faster rates); "
            "set a pole radius (`max_pole_radius`)"
        ) from None


def _upper_bound(problem: Problem, bracket: Bracket, lo: float) -> UpperBound | None:
    """The proven bound to report: the search's, unless the design beat it (a dual bound of the
    shared-P disk LMI can lie below gains found by their exact rate, ``lo`` the best such
    rate), then the closed form."""
    closed = closed_form_bound(problem)
    candidates = []
    if bracket.hi_proven is not None and bracket.hi_proven >= lo:
        cert = bracket.hi_certificate
        candidates.append(
            UpperBound(
                bracket.hi_proven, bracket.hi_source, cert.to_dict() if isinstance(cert, DualBound) else None
            )
        )
    if closed is not None and closed.value >= lo:
        candidates.append(UpperBound(closed.value, closed.source))
    return min(candidates, key=lambda b: b.value) if candidates else None


def _binding(problem: Problem, bracket: Bracket, bound: UpperBound | None, rtol: float) -> Binding:
    closed = closed_form_bound(problem)
    if closed is not None and bracket.lo >= (1 - 10 * rtol) * closed.value:
        return {"max_pole_radius": Binding.POLE_RADIUS, "max_k": Binding.K}.get(closed.limit, Binding.PLANT)
    cert = bracket.hi_certificate
    if bound is None or not isinstance(cert, DualBound) or bound.source != "dual certificate":
        return Binding.UNKNOWN
    if cert.uses_disk and cert.uses_k:
        return Binding.BOTH
    if cert.uses_disk:
        return Binding.POLE_RADIUS
    if cert.uses_k:
        return Binding.K
    return Binding.NONE


def _check_options(*, decay_fraction: Any, rtol: Any, path: Any, cache: Any, warm_start: Any = None) -> None:
    fraction = as_finite("decay_fraction", decay_fraction)
    if not 0 < fraction <= 1:
        raise InputError(f"decay_fraction must be a number in (0, 1], received {decay_fraction!r}")
    tol = as_finite("rtol", rtol)
    if not 1e-9 <= tol < 0.5:
        raise InputError(f"rtol must be a number in [1e-9, 0.5), received {rtol!r}")
    if path not in PATHS:
        raise InputError(f"path must be one of {PATHS}, received {path!r}")
    if cache is not None and not isinstance(cache, LMICache):
        raise InputError(f"cache must be a frictobs LMICache, received {type(cache).__name__}")
    if warm_start is not None and not isinstance(warm_start, (Design, SearchedDesign)):
        raise InputError(
            f"warm_start must be a frictobs Design or SearchedDesign, received {type(warm_start).__name__}"
        )


def synthesize(
    problem: Problem | Plant | Any,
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
    E: Any = None,
    friction: Any = None,
    warm_start: Design | None = None,
) -> Design:
    """Design L, k with maximal certified decay rate and N with A + B N Hurwitz.

    The value is a :class:`~frictobs.model.problem.Problem` (plant, lambda, limits); the
    convenience is a plant with ``lam``, ``max_pole_radius`` and ``max_k``, from which the Problem
    is built once (:func:`~frictobs.model.problem.as_problem`): ``synthesize(problem)`` and
    ``synthesize(plant, lam=..., max_k=...)`` are the same synthesis.

    Parameters
    ----------
    problem : Problem, Plant or control.StateSpace
        The problem, or a plant of eq. (9); a continuous-time single-input ``StateSpace``
        (D = 0) is converted with ``E`` and ``friction``
        (:func:`frictobs.interop.control.plant_from_statespace`).
    lam : float, optional
        With a plant only: sector constant lambda of eq. (5); default the plant's friction
        model's.
    max_pole_radius : float or None
        With a plant only: observer poles (eig M) inside |s| < r [rad/s]; default 100.
    max_k : float or None
        With a plant only: |k_i| <= max_k; default 1000. At least one of the two limits is
        needed (a Problem's limits likewise).
    poles : sequence of complex, optional
        Closed-loop poles of A + B N [rad/s]; default ``-w_c (1, 1.2, 1.4, ...)`` with
        ``w_c = controller_bandwidth or max_pole_radius / 5`` (separation from the observer).
    N : (1, n) array, optional
        Give N directly instead of placing poles (checked for Theorem 2).
    decay_fraction : float
        Design at this fraction of the supremal decay rate (1: the maximum, within ``rtol``);
        a smaller fraction gives a better conditioned P (smaller alpha).
    rtol : float
        The search stops when the certified lower end is within ``rtol`` of the upper end.
    path : {"direct", "dpp", "rebuild"}
        Solve path (:mod:`frictobs.synthesis.solve`); they pose the same problems.
    solver : str
        "CLARABEL" (default) or another cvxpy SDP solver such as "SCS".
    binding : bool
        Determine which limit is active (no extra solve: from the bounds).
    cache : LMICache, optional
        Re-use compiled problems across calls (many plants of one size, gain searches).
    E : (1, n) array_like, optional
        With a ``StateSpace`` plant only: the friction velocity row, v = E x (required then).
    friction : FrictionModel, optional
        With a ``StateSpace`` plant only: its friction element (eq. 1).
    warm_start : Design or SearchedDesign, optional
        A design (or a searched design, :func:`search_design`) whose gains and certificate also
        hold under this problem's limits (the same plant and lambda under tighter limits: the
        previous point of a trade-off curve). When
        they pass the search's re-check here (:meth:`MarginOracle.seed`), their certified rate
        starts the search as the lower end of the bracket; otherwise it is not used. It changes
        where the search starts, never what is certified.

    Returns
    -------
    Design
        Whose :meth:`~frictobs.synthesis.design.Design.recheck` passes.

    Raises
    ------
    InfeasibleError
        No gains satisfy Theorem 1 under the limits; the message says which limit prevents it
        and what is proven about it.
    CertificateError
        The solver's point failed the independent re-check even after backing off.
    InputError
        Bad limits, poles, N or options.
    """
    return search_design(
        problem, lam=lam, max_pole_radius=max_pole_radius, max_k=max_k, poles=poles, N=N,
        controller_bandwidth=controller_bandwidth, decay_fraction=decay_fraction, rtol=rtol, path=path,
        solver=solver, binding=binding, cache=cache, E=E, friction=friction, warm_start=warm_start,
    ).design()  # fmt: skip


@dataclass(eq=False)
class _Stage:
    """What the certification of a searched design needs (private; ``design`` once computed)."""

    oracle: MarginOracle
    bracket: Bracket
    N: np.ndarray
    feedback: str
    requested: Any
    options: dict
    start_time: float
    design: Design | None = None


@dataclass(frozen=True, eq=False)
class SearchedDesign:
    """Steps 1 and 2 of :func:`synthesize` (module docstring) done, steps 3 and 4 not yet.

    ``gains`` (with N) are the best the search certified: their certificate, the repaired P
    of the margin LMI at the decay rate it was solved at, passed the Lyapunov re-check there,
    (M, B, H) is minimal and the limits hold; ``rate`` is their exact decay rate (the largest
    beta with T(s - beta) SPR, frequency domain; Theorem 1), the lower end of the search's
    bracket. This is what locates a point of a trade-off curve; :meth:`design` certifies it.
    """

    problem: Problem
    gains: Gains
    certificate: Certificate
    rate: float
    _stage: _Stage = field(repr=False, compare=False)

    def design(self) -> Design:
        """The certified design (steps 3 and 4): the one :func:`synthesize` returns for the same
        arguments. Computed once; raises CertificateError when it fails its re-check."""
        st = self._stage
        if st.design is None:
            st.design = _certified(self.problem, st)
        return st.design


def search_design(
    problem: Problem | Plant | Any,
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
    E: Any = None,
    friction: Any = None,
    warm_start: Design | SearchedDesign | None = None,
    rate_every_step: bool = True,
) -> SearchedDesign:
    """The search of :func:`synthesize` alone (its arguments, the same checks of them): N
    placed and checked (Theorem 2), the supremal decay rate searched. ``warm_start`` may be a
    design or a searched design (its gains and the certificate of the search).

    ``rate_every_step=False`` locates instead of designing: each feasible point of the search
    counts at the rate its re-checked certificate proves (:class:`MarginOracle`), and the exact
    rate is computed for the best gains only (``SearchedDesign.rate``); the search then takes
    its steps from those rates, so its points can differ from ``synthesize``'s.

    Returns
    -------
    SearchedDesign
        With ``rate_every_step`` (the default) ``.design()`` is ``synthesize(...)`` of the same
        arguments; ``decay_fraction`` and ``binding`` are used there.

    Raises
    ------
    InfeasibleError, InputError
        As :func:`synthesize` (before any certification).
    """
    start_time = time.perf_counter()
    problem = _problem(problem, lam, max_pole_radius, max_k, E, friction)
    _check_options(decay_fraction=decay_fraction, rtol=rtol, path=path, cache=cache, warm_start=warm_start)
    Nmat, feedback, requested = _feedback(problem, poles, N, controller_bandwidth)
    structural = structural_reason(problem)
    if structural is not None:
        raise InfeasibleError(structural)
    oracle = MarginOracle(problem, path=path, solver=solver, cache=cache, rate_every_step=rate_every_step)
    bracket = _search(problem, oracle, rtol, warm_start)
    if bracket.best is None:
        raise InfeasibleError(explain_infeasible(problem, bracket, path=path, solver=solver))
    gains, cert = bracket.best.payload
    if not rate_every_step:
        bracket = _with_exact_rate(problem, oracle, bracket)
    options = {"decay_fraction": float(decay_fraction), "rtol": float(rtol), "path": path, "solver": solver,
               "binding": binding, "cache": cache}  # fmt: skip
    stage = _Stage(oracle, bracket, Nmat, feedback, requested, options, start_time)
    return SearchedDesign(problem, gains.with_N(Nmat), cert, float(bracket.lo), stage)


def _with_exact_rate(problem: Problem, oracle: MarginOracle, bracket: Bracket) -> Bracket:
    """The bracket with its lower end at the exact rate of its best gains (frequency domain,
    from the certificate's rate up); CertificateError when they fail that test."""
    best = bracket.best
    # minimal: the oracle checked (M, B, H) of every gains it accepted (its evaluations, its seed)
    rate = oracle.rate(best.payload[0], lower=best.beta, rtol=1e-6, minimal=True)  # type: ignore[union-attr]
    if not rate > 0:
        raise CertificateError(
            f"the search's best gains fail the frequency-domain SPR test at beta = {best.beta:.6g}"  # type: ignore[union-attr]
        )
    return dataclasses.replace(bracket, lo=max(rate, bracket.lo))


def _certified(problem: Problem, st: _Stage) -> Design:
    """Steps 3 and 4 of :func:`synthesize` on a finished search."""
    oracle, bracket, opt = st.oracle, st.bracket, st.options
    decay_fraction, rtol, path, solver = opt["decay_fraction"], opt["rtol"], opt["path"], opt["solver"]
    target = decay_fraction * bracket.lo * (1.0 - 0.25 * rtol)
    structure = oracle.best_coords.structure
    cond = LMISolver("conditioning", structure, path=path, solver=solver, cache=opt["cache"])  # type: ignore[arg-type]
    tally = Tally()
    gains, cert, route = certify(problem, oracle, bracket, target, cond, rtol, tally)
    if decay_fraction == 1.0:  # the maximal rate: beta is what the best gains found certify
        gains, cert, route = at_own_rate(problem, oracle, bracket, (gains, cert, route), rtol, tally)
    exact = oracle.rate(gains, lower=cert.beta, rtol=1e-6)
    lo = max(bracket.lo, exact)
    bound = _upper_bound(problem, bracket, lo)
    # the search's upper end can lie below what gains certify (a dual bound of the shared-P disk
    # LMI, a rate the solver gave no answer at): then it is no upper end; the proven bound is
    hi = bracket.hi if bracket.hi >= lo else (math.inf if bound is None else max(bound.value, lo))
    solvers = (oracle.solver, cond)
    stats = SynthesisStats(
        path=path, solver=solver, solves=sum(s.solves for s in solvers) + tally.solves,
        search_solves=bracket.solves, evaluations=len(bracket.evaluations),
        solver_failures=sum(s.failures for s in solvers),
        compile_seconds=sum(s.compile_seconds for s in solvers),
        solve_seconds=sum(s.solve_seconds for s in solvers) + tally.seconds,
        total_seconds=time.perf_counter() - st.start_time, bracket=(lo, hi),
        rtol=rtol, decay_fraction=decay_fraction,
        exact_rate=exact, certificate_route=route,
        feedback=st.feedback, poles_requested=st.requested,
    )  # fmt: skip
    design = Design(
        problem=problem,
        lambda_source=problem.lambda_source,
        gains=gains.with_N(st.N),
        certificate=cert,
        binding=_binding(problem, bracket, bound, rtol) if opt["binding"] else Binding.NOT_COMPUTED,
        upper_bound=bound,
        stats=stats,
    )
    report = design.recheck()  # carried with the design: its later recheck() calls return it
    if not report.passed:  # every piece was checked; refuse to return a design that is not
        raise CertificateError("the design failed its re-check: " + "; ".join(report.failures))
    return design


def max_decay_rate(
    problem: Problem | Plant,
    *,
    lam: float | None = None,
    max_pole_radius: float | None = DEFAULT_MAX_POLE_RADIUS,
    max_k: float | None = DEFAULT_MAX_K,
    rtol: float = 1e-3,
    path: str = "direct",
    solver: str = "CLARABEL",
) -> tuple[float, float]:
    """(beta_lo, beta_hi) [1/s]: the best certified decay rate under the limits and the upper
    end the search stopped at (a proven bound, or the smallest rate the solver could not
    decide; ``inf`` if neither). Raises InfeasibleError when no design exists. ``problem`` is a
    Problem or a plant with ``lam`` and the limits, as for :func:`synthesize`."""
    problem = _problem(problem, lam, max_pole_radius, max_k, None, None)
    oracle = MarginOracle(problem, path=path, solver=solver)
    bracket = _search(problem, oracle, rtol)
    if bracket.best is None:
        raise InfeasibleError(explain_infeasible(problem, bracket, path=path, solver=solver))
    return bracket.lo, bracket.hi if math.isfinite(bracket.hi) else math.inf
