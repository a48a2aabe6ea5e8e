"""The largest certified decay rate among gains whose noise gain stays below a limit G.

A bounded-real LMI sharing P with the KYP LMI would pose gamma <= G convexly, but B'P = H
pins the scale of P and makes it far too conservative (on the arm it certifies beta = 1.08 at
G = 150 where designs with beta = 54 exist). Instead the convex limits of the synthesis are
searched, with the *exact* noise gain of each design deciding (:func:`frictobs.analysis.noise.noise_gain`):

* gamma >= |k| (the feedthrough of T_w), so every admissible design has |k_i| <= G: the k
  limit is K' = min(max_k, G), and the closed-form bounds of that problem
  (:func:`frictobs.synthesis.bounds.closed_form_bound`: for the arm beta < G + (lambda + Fv)/J) are
  proven upper bounds for the noise-limited problem too; G at or below what SPR needs of |k|
  (closed form, C B = 0) admits no design at all;
* for each k limit K (K', then smaller ones while they help), the pole radius R is the knob:
  a smaller disk bounds L and with it the mid- and high-frequency gain of T_w. The largest R
  (<= max_pole_radius) whose maximal-rate design has gamma <= G is bracketed by halving and
  refined by bisection in log R to 1 %;
* the design returned is the fastest one found with gamma <= G (the proven upper end of its
  noise gain, :attr:`frictobs.analysis.noise.NoiseGain.upper`, <= G), synthesised once more at its
  (R, K) with a tighter search, with its ordinary KYP certificate.

Every synthesis shares one :class:`~frictobs.synthesis.solve.LMICache` (the compiled problem is the same
for every R and K).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from frictobs._validate import as_positive
from frictobs.analysis.noise import NoiseGain, noise_gain
from frictobs.errors import InfeasibleError, NumericalError
from frictobs.model.plant import Plant
from frictobs.model.problem import DEFAULT_MAX_K, DEFAULT_MAX_POLE_RADIUS, Limits, Problem, as_problem
from frictobs.synthesis.bounds import closed_form_bound
from frictobs.synthesis.design import Design, UpperBound
from frictobs.synthesis.diagnosis import closed_form_k
from frictobs.synthesis.solve import LMICache

__all__ = ["NoiseLimitedDesign", "Trial", "synthesize_noise_limited"]


@dataclass(frozen=True)
class Trial:
    """One synthesis of the search: its limits [rad/s, -], decay rate [1/s] and noise gain."""

    max_pole_radius: float | None
    max_k: float
    beta: float | None
    gamma: float | None
    #: why the trial was skipped (its noise gain could not be computed), or None
    note: str | None = None

    def to_dict(self) -> dict:
        return dict(self.__dict__)


@dataclass(frozen=True, eq=False)
class NoiseLimitedDesign:
    """Outcome of :func:`synthesize_noise_limited`.

    Attributes
    ----------
    design : Design
        The fastest design found with gamma <= ``max_noise_gain``; its problem's limits are the
        (R, K) it was synthesised under, its ``upper_bound`` is :attr:`upper_bound` (the
        bound of that (R, K) sub-problem bounds only gains within it) and its
        ``stats.bracket`` is (beta, that bound, inf when none is proven).
    noise : NoiseGain
        Its exact noise gain.
    max_noise_gain : float
        G [rad/s per rad].
    upper_bound : UpperBound or None
        A proven bound on the decay rate of *any* gains with gamma <= G within the user's
        limits (closed form), or None when none is known.
    trials : tuple of Trial
        Every synthesis of the search, in order.
    """

    design: Design
    noise: NoiseGain
    max_noise_gain: float
    upper_bound: UpperBound | None
    trials: tuple[Trial, ...]

    @property
    def beta(self) -> float:
        return self.design.beta

    @property
    def skipped(self) -> tuple[Trial, ...]:
        """The trials whose design was found but whose noise gain could not be computed
        (:class:`~frictobs.errors.NumericalError`): treated as exceeding G."""
        return tuple(t for t in self.trials if t.note is not None)

    @property
    def gap(self) -> float | None:
        """1 - beta / bound (None: no proven bound)."""
        return None if self.upper_bound is None else 1.0 - self.beta / self.upper_bound.value

    def to_dict(self) -> dict:
        return {
            "max_noise_gain": self.max_noise_gain,
            "noise_gain": self.noise.to_dict(),
            "upper_bound": None if self.upper_bound is None else self.upper_bound.to_dict(),
            "limits_used": self.design.limits.to_dict(),
            "trials": [t.to_dict() for t in self.trials],
            "skipped": len(self.skipped),
        }


class _Search:
    """Syntheses under (R, K) with their exact noise gains, memoised."""

    def __init__(self, problem: Problem, G: float, options: dict, cache: LMICache) -> None:
        self.problem, self.G, self.options, self.cache = problem, G, options, cache
        self.trials: list[Trial] = []
        self.best: tuple[Design, NoiseGain] | None = None
        self._memo: dict[tuple, tuple[float | None, float | None]] = {}
        self._upper: dict[tuple, float] = {}  # the proven upper end of each design's noise gain

    def __call__(self, R: float | None, K: float) -> tuple[float | None, float | None]:
        """(beta, gamma) of the maximal-rate design under (R, K); (None, None) if infeasible."""
        key = (None if R is None else round(math.log(R), 9), round(math.log(K), 9))
        if key in self._memo:
            return self._memo[key]
        from frictobs.synthesis.observer import synthesize

        try:
            d = synthesize(
                self.problem.with_limits(Limits(R, K)), binding=False, cache=self.cache, **self.options
            )
        except InfeasibleError:
            out: tuple[float | None, float | None] = (None, None)
        else:
            try:
                ng = noise_gain(d.problem, d.gains)
            except NumericalError as exc:  # skipped and said: not admissible, the search goes on
                self.trials.append(Trial(R, K, d.beta, None, note=str(exc)))
                self._memo[key] = (d.beta, None)
                return d.beta, None
            out = (d.beta, ng.gamma)
            self._upper[key] = ng.upper
            if ng.upper <= self.G and (self.best is None or d.beta > self.best[0].beta):
                self.best = (d, ng)
        self.trials.append(Trial(R, K, *out))
        self._memo[key] = out
        return out

    def polish(self) -> None:
        """The best (R, K) again with a 100 times tighter search (rtol 1e-5): the syntheses of
        the search stop within 0.1 % of their supremum."""
        if self.best is None:
            return
        from frictobs.synthesis.observer import synthesize

        lim = self.best[0].limits
        try:
            d = synthesize(
                self.problem.with_limits(lim), binding=False, cache=self.cache, rtol=1e-5, **self.options
            )
        except InfeasibleError:
            return
        try:
            ng = noise_gain(d.problem, d.gains)
        except NumericalError as exc:  # the search's own design stands
            self.trials.append(Trial(lim.max_pole_radius, lim.max_k, d.beta, None, note=str(exc)))
            return
        self.trials.append(Trial(lim.max_pole_radius, lim.max_k, d.beta, ng.gamma))
        if ng.upper <= self.G and d.beta > self.best[0].beta:
            self.best = (d, ng)

    def admissible(self, R: float | None, K: float) -> bool:
        """The maximal-rate design under (R, K) has a noise gain proven <= G (its upper end)."""
        beta, _ = self(R, K)
        key = (None if R is None else round(math.log(R), 9), round(math.log(K), 9))
        return beta is not None and self._upper.get(key, math.inf) <= self.G

    def radius(self, K: float, R_max: float | None, start: float) -> None:
        """The largest admissible R <= R_max for this K, bracketed then bisected to 1 %."""
        if self.admissible(R_max, K):
            return
        bad = R_max if R_max is not None else start
        good = None
        R = bad
        for _ in range(20):
            R = R / 2.0
            beta, _ = self(R, K)
            if beta is None:
                return  # too small a disk before the noise gain came down: nothing for this K
            if self.admissible(R, K):
                good = R
                break
            bad = R
        if good is None:
            return
        while bad / good > 1.01:
            mid = math.sqrt(good * bad)
            if self.admissible(mid, K):
                good = mid
            else:
                bad = mid


def synthesize_noise_limited(
    problem: Problem | Plant,
    *,
    max_noise_gain: float,
    lam: float | None = None,
    max_pole_radius: float | None = DEFAULT_MAX_POLE_RADIUS,
    max_k: float | None = DEFAULT_MAX_K,
    poles: Any = None,
    N: Any = None,
    controller_bandwidth: float | None = None,
    cache: LMICache | None = None,
) -> NoiseLimitedDesign:
    """The fastest certified design with noise gain gamma <= ``max_noise_gain`` (module
    docstring). Raises InfeasibleError when no design with gamma <= G is found, with the
    closed-form reason when G is below what SPR needs of |k|.

    ``problem`` is a :class:`~frictobs.model.problem.Problem`, whose limits bound the search; or
    a plant with ``lam``, ``max_pole_radius`` (default 100 rad/s) and ``max_k`` (default 1000),
    from which the Problem is built once, as for :func:`frictobs.synthesize`."""
    G = as_positive("max_noise_gain", max_noise_gain)
    user = as_problem(problem, lam=lam, max_pole_radius=max_pole_radius, max_k=max_k)
    R0 = user.limits.max_pole_radius
    K0 = G if user.limits.max_k is None else min(user.limits.max_k, G)
    problem = user.with_limits(Limits(R0, K0))
    kmin = closed_form_k(problem)
    if kmin is not None and kmin >= G:
        raise InfeasibleError(
            f"`max_noise_gain` = {G:g} admits no design: the noise gain is at least |k| (the "
            f"feedthrough of T_w), and SPR needs |k| > {kmin:.6g} (closed form)"
        )
    default_N = controller_bandwidth is None and poles is None and N is None
    if default_N:
        controller_bandwidth = (R0 / 5.0) if R0 is not None else 10.0  # N during the search (not used)
    options = {"poles": poles, "N": N, "controller_bandwidth": controller_bandwidth}
    search = _Search(problem, G, options, cache if cache is not None else LMICache())
    start = R0 if R0 is not None else 10.0 * G
    closed = closed_form_bound(problem)
    fractions = (1.0, 0.8, 0.6, 0.4, 0.25)
    best_beta, worse = -math.inf, 0
    for f in fractions:
        if closed is not None and best_beta >= (1.0 - 1e-3) * closed.value:
            break  # within 0.1 % of the proven bound: no k limit can do better
        K = K0 * f
        if kmin is not None and kmin >= K:
            break
        search.radius(K, R0, start)
        beta = search.best[0].beta if search.best is not None else -math.inf
        worse = worse + 1 if beta <= best_beta else 0
        best_beta = max(best_beta, beta)
        if worse >= 2:
            break
    if search.best is None:
        skipped = sum(t.note is not None for t in search.trials)
        raise InfeasibleError(
            f"no design with noise gain <= {G:g} was found (tried {len(search.trials)} limits; the "
            "smallest noise gain seen was "
            + (
                f"{min(t.gamma for t in search.trials if t.gamma is not None):.6g}"
                if any(t.gamma is not None for t in search.trials)
                else "none"
            )
            + (
                f"; {skipped} designs skipped: their noise gain could not be computed"
                if skipped
                else (
                    ""
                    if any(t.gamma is not None for t in search.trials)
                    else ": every synthesis was infeasible"
                )
            )
            + "); raise `max_noise_gain`"
        )
    search.polish()
    design, ng = search.best
    bound = None if closed is None else UpperBound(closed.value, closed.source + " (|k| <= gamma <= G)")
    # The design was synthesised under narrower limits (R, K) than the user's: the bound and the
    # bracket of that sub-problem (a dual certificate, say) bound only gains within (R, K), not
    # every gain with gamma <= G. The design carries the noise-limited problem's proven bound
    # (or none), and its stats bracket says the same.
    stats = replace(design.stats, bracket=(design.beta, math.inf if bound is None else bound.value))
    R = design.limits.max_pole_radius
    if default_N and R is not None and R != R0:
        # the default poles -R/5 (1, 1.2, ...) follow the radius the design uses, not the one the
        # noise limit replaced (else N would be placed for an observer up to R0 / R times faster)
        from frictobs.synthesis.feedback import default_feedback

        N_R, how = default_feedback(design.plant.A, design.plant.B, R / 5.0)
        design = replace(design, gains=design.gains.with_N(N_R))
        stats = replace(stats, feedback=how)
    design = replace(design, upper_bound=bound, stats=stats)
    return NoiseLimitedDesign(
        design=design, noise=ng, max_noise_gain=G, upper_bound=bound, trials=tuple(search.trials)
    )
