"""The largest certified decay rate of p friction elements among gains whose noise gain stays
below a limit G.

The p = 1 search of :mod:`frictobs.analysis.noise_limit` carries over to the diagonal multiplier
LMIs of :mod:`frictobs.synthesis.multi` unchanged in structure: the convex limits of the synthesis
(the pole disk |s| < R and |K_ij| <= K) are searched, and the *exact* noise gain of each design
(:func:`frictobs.analysis.noise_multi.noise_gain_multi`, its proven upper end) decides. (A
bounded-real LMI sharing P with the KYP LMI is not used: B'P = Theta H pins the scale of P and,
for p = 1, it certifies far less than the search finds.)

* gamma >= sigma_max(K) >= max |K_ij| (the feedthrough of T_w at w -> inf), so every admissible
  design has |K_ij| <= G: the gain limit is K' = min(max_k, G);
* for each gain limit K (K', then 0.8, 0.6, 0.4, 0.25 of it while they help), the pole radius R
  (<= max_pole_radius) is the knob: the largest R whose maximal-rate design has a noise gain
  proven <= G is located among 12 log-spaced radii from R/50 to R (scanned from the top: the
  noise gain need not fall with R) and refined by bisection in log R to 1 %;
* the design returned is the fastest one found whose noise gain is proven <= G (the upper end of
  its bracket), synthesised once more at its (R, K) with a 100 times tighter search; its
  certificate is re-checked (:meth:`frictobs.synthesis.multi.MultiDesign.recheck`) and its noise
  gain bracketed again.

Proven: the returned design's decay rate (its re-checked (P, Theta)) and gamma <= upper <= G.
The upper bound on the rate of *any* gains with gamma <= G within the user's limits is the one of
the unlimited-noise problem (beta < R for a pole radius R, or -Re z of a fixed zero), since the
noise limit only removes gains; how far the design is below the best noise-limited rate is
otherwise not known (no closed form for p > 1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from frictobs._validate import as_positive
from frictobs.analysis.noise_multi import MultiNoiseGain, noise_gain_multi
from frictobs.checks.multi import fixed_zeros
from frictobs.errors import CertificateError, InfeasibleError, InputError, NumericalError
from frictobs.model.multi import MultiPlant
from frictobs.synthesis.multi import MultiDesign, synthesize_multi

__all__ = ["SCAN", "MultiNoiseLimitedDesign", "MultiTrial", "synthesize_noise_limited_multi"]

#: Radii scanned per gain limit (those of the default trade-off curve, log-spaced R/50 to R).
SCAN = 12


@dataclass(frozen=True)
class MultiTrial:
    """One synthesis of the search: its limits [rad/s (1/s on a linear plant), -], decay rate
    [1/s] (None: infeasible) and noise gain with its proven upper end [the noise gain's unit,
    :func:`frictobs.model.multi_units.noise_gain_unit`: rad/s per rad, m/s per m] (None: not
    computable, ``note``)."""

    max_pole_radius: float | None
    max_k: float
    beta: float | None
    gamma: float | None
    upper: float | None = None
    note: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True, eq=False)
class MultiNoiseLimitedDesign:
    """Outcome of :func:`synthesize_noise_limited_multi`.

    Attributes
    ----------
    design : MultiDesign
        The fastest design found whose noise gain is proven <= ``max_noise_gain``; its
        ``max_pole_radius`` and ``max_k`` are the (R, K) it was synthesised under; its
        ``upper_bound`` is :attr:`upper_bound` (that of the noise-limited problem, not of the
        (R, K) sub-problem, which bounds only gains within it).
    noise : MultiNoiseGain
        Its noise gain, bracketed: noise.upper <= max_noise_gain.
    max_noise_gain : float
        G [the noise gain's unit: rad/s per rad, m/s per m on a linear plant].
    upper_bound : float or None
        A proven bound on the decay rate of any gains with gamma <= G within the user's limits
        [1/s] (``upper_bound_source`` says which), or None: not known.
    trials : tuple of MultiTrial
        Every synthesis of the search, in order.
    """

    design: MultiDesign
    noise: MultiNoiseGain
    max_noise_gain: float
    upper_bound: float | None
    upper_bound_source: str
    trials: tuple[MultiTrial, ...]

    @property
    def beta(self) -> float:
        return self.design.beta

    def to_dict(self) -> dict[str, Any]:
        return {
            "max_noise_gain": self.max_noise_gain,
            "noise_gain": self.noise.to_dict(),
            "upper_bound": self.upper_bound,
            "upper_bound_source": self.upper_bound_source,
            "limits_used": {"max_pole_radius": self.design.max_pole_radius, "max_k": self.design.max_k},
            "trials": [t.to_dict() for t in self.trials],
            "units": {"max_noise_gain": self.noise.unit, "gamma": self.noise.unit, "upper": self.noise.unit,
                      "max_pole_radius": self.noise.frequency_unit, "beta": "1/s"},
        }  # fmt: skip


class _Search:
    """Syntheses under (R, K) with their noise gains, memoised; the best admissible one kept."""

    def __init__(self, plant: MultiPlant, G: float, multiplier: str) -> None:
        self.plant, self.G, self.multiplier = plant, G, multiplier
        self.trials: list[MultiTrial] = []
        self.best: tuple[MultiDesign, MultiNoiseGain] | None = None
        self._memo: dict[tuple, MultiTrial] = {}

    def _run(self, R: float | None, K: float, rtol: float) -> MultiTrial:
        try:
            d = synthesize_multi(
                self.plant, max_pole_radius=R, max_k=K, multiplier=self.multiplier, rtol=rtol
            )
        except (InfeasibleError, CertificateError):
            trial = MultiTrial(R, K, None, None)
        else:
            try:
                ng = noise_gain_multi(self.plant, d.L, d.K)
            except NumericalError as exc:  # said, and treated as exceeding G
                trial = MultiTrial(R, K, d.beta, None, None, " ".join(str(exc).split()))
            else:
                trial = MultiTrial(R, K, d.beta, ng.gamma, ng.upper)
                if ng.upper <= self.G and (self.best is None or d.beta > self.best[0].beta):
                    self.best = (d, ng)
        self.trials.append(trial)
        return trial

    def __call__(self, R: float | None, K: float) -> MultiTrial:
        key = (None if R is None else round(math.log(R), 9), round(math.log(K), 9))
        if key not in self._memo:
            self._memo[key] = self._run(R, K, 1e-3)
        return self._memo[key]

    def admissible(self, R: float | None, K: float) -> bool:
        t = self(R, K)
        return t.beta is not None and t.upper is not None and t.upper <= self.G

    def radius(self, K: float, R_max: float | None, start: float) -> None:
        """The largest admissible R <= R_max for this K: the radii of the default trade-off curve
        (12 log-spaced from R_max / 50 to R_max) scanned from the top (gamma need not fall with R:
        on the two-mass drive it falls from R = 2 to 33 rad/s and rises above), then bisected in
        log R to 1 % against the scanned radius above it."""
        top = R_max if R_max is not None else start
        grid = [float(v) for v in np.geomspace(top / 50.0, top, SCAN)][::-1]
        good = bad = None
        for R in grid:
            if self.admissible(R, K):
                good = R
                break
            bad = R
        if good is None or bad is None:
            return
        while bad / good > 1.01:
            mid = math.sqrt(good * bad)
            if self.admissible(mid, K):
                good = mid
            else:
                bad = mid

    def polish(self) -> None:
        """The best (R, K) again with a 100 times tighter search (rtol 1e-5)."""
        if self.best is not None:
            d = self.best[0]
            self._run(d.max_pole_radius, d.max_k, 1e-5)


def synthesize_noise_limited_multi(
    plant: MultiPlant,
    *,
    max_noise_gain: float,
    max_pole_radius: float | None = 100.0,
    max_k: float | None = 1000.0,
    multiplier: str = "diagonal",
) -> MultiNoiseLimitedDesign:
    """The fastest certified p-element design with noise gain gamma <= ``max_noise_gain``
    (module docstring).

    Parameters
    ----------
    plant : MultiPlant
        The plant with its sector constants.
    max_noise_gain : float
        G [the noise gain's unit: rad/s per rad, m/s per m on a linear plant]: the returned gains
        have ||T_w||_inf < upper <= G (proven).
    max_pole_radius : float or None
        The largest pole radius searched [rad/s, 1/s on a linear plant] (default 100).
    max_k : float or None
        |K_ij| <= max_k (default 1000); the search uses min(max_k, G).
    multiplier : {"diagonal", "scalar"}
        The multiplier structure of every synthesis.

    Returns
    -------
    MultiNoiseLimitedDesign

    Raises
    ------
    InfeasibleError
        No design with a noise gain proven <= G was found (not a proof that none exists).
    InputError
        Bad plant or options.
    """
    if not isinstance(plant, MultiPlant):
        raise InputError(f"plant must be a frictobs MultiPlant, received {type(plant).__name__}")
    G = as_positive("max_noise_gain", max_noise_gain)
    R0 = None if max_pole_radius is None else as_positive("max_pole_radius", max_pole_radius)
    K0 = G if max_k is None else min(as_positive("max_k", max_k), G)
    search = _Search(plant, G, multiplier)
    zeros = fixed_zeros(plant)
    bound, source = None, "not known"
    if R0 is not None:
        bound, source = (
            R0,
            (
                f"closed form: observer poles left of -beta inside |s| < R = {R0:g}, the radius searched "
                "within, so beta < R"
            ),
        )
    if zeros.size:
        zb = float(-max(z.real for z in zeros))
        if bound is None or zb < bound:
            bound, source = zb, "a fixed zero z of (A, B, [C; E]): beta < -Re z (numerical rank test)"
    start = R0 if R0 is not None else 10.0 * G
    best_beta, worse = -math.inf, 0
    for f in (1.0, 0.8, 0.6, 0.4, 0.25):
        if bound is not None and best_beta >= (1.0 - 1e-3) * bound:
            break  # within 0.1 % of the proven bound: no gain limit can do better
        search.radius(K0 * f, R0, start)
        beta = search.best[0].beta if search.best is not None else -math.inf
        worse = worse + 1 if beta <= best_beta else 0
        best_beta = max(best_beta, beta)
        if worse >= 2:
            break
    if search.best is None:
        seen = [t.gamma for t in search.trials if t.gamma is not None]
        smallest = f"{min(seen):.6g}" if seen else "none (every synthesis infeasible or not computable)"
        raise InfeasibleError(
            f"no design of {plant.name!r} with noise gain <= {G:g} was found (tried {len(search.trials)} "
            f"limits; the smallest noise gain seen was {smallest}); the search's answer, not a proof: "
            "raise `max_noise_gain`"
        )
    search.polish()
    design, ng = search.best
    # The design was synthesised under narrower limits (R, K) than the user's: the bound of that
    # sub-problem bounds only gains within (R, K). The design carries the noise-limited problem's
    # proven bound (or none), as for p = 1.
    design = replace(design, upper_bound=bound, upper_bound_source=source)
    report = design.recheck()
    if not report.passed or not ng.upper <= G:
        raise CertificateError("the noise-limited design failed its re-check: " + "; ".join(report.failures))
    return MultiNoiseLimitedDesign(design, ng, G, bound, source, tuple(search.trials))
