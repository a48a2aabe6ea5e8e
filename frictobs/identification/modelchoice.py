"""Model choice for the shape parameter delta: a lack-of-fit test of delta fixed against free.

With ``delta="auto"`` (the default of ``frictobs fit``), :func:`~.fit.fit_friction` fits each
branch twice: with delta fixed (1, Table I) and with delta free in ``[1, max_delta]``. The
models are nested (the free one has one parameter more), so each branch gets the extra-sum-
of-squares F-test

    F = (RSS_fixed - RSS_free) / (RSS_free / dof_free),    p = P[F(1, dof_free) > F],

with ``dof_free`` the residual degrees of freedom of the free fit, or, when a bound changes
how many parameters each fit estimates (a branch without Stribeck drop has neither vs nor
delta; a delta on its bound is not estimated), ``q = dof_fixed - dof_free`` numerator degrees
of freedom, ``F = ((RSS_fixed - RSS_free) / q) / (RSS_free / dof_free)``, p from F(q,
dof_free) (the test is then approximate: parameters on bounds). The fixed delta is
*rejected* when either branch has ``p < alpha / 2`` (Bonferroni over the two branches,
``alpha`` = :data:`ALPHA`); then the free model is used, else the fixed one. The F-test is
exact for the linear loss with normal noise; with a robust loss it is applied to the same
residual sums of squares and is approximate. Because delta = 1 is the lower bound of a
free delta, the null value sits on the boundary and the F-test's p is conservative (the
boundary law puts half its mass at F = 0).

Lambda's uncertainty with the model choice (the rule): when the fixed delta is kept (not
rejected), both models are compatible with the data and lambda's interval is the **hull**
of the two models' intervals; when it is rejected, the free model's interval alone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

__all__ = ["ALPHA", "ModelChoice", "branch_f_test", "choose"]

#: Level of the lack-of-fit test of a fixed delta (both branches together, Bonferroni).
ALPHA = 0.05


def branch_f_test(rss_fixed: float, rss_free: float, dof_free: int, q: int = 1) -> tuple[float, float]:
    """(F, p) of the nested test of one branch: delta fixed (null) against delta free.

    ``q`` is the number of parameters the free fit estimates beyond the fixed one (at least
    1). A free fit no better than the fixed one (delta on its bound 1, or rounding) gives
    F = 0, p = 1.
    """
    from scipy.stats import f as f_dist

    q = max(int(q), 1)
    if dof_free < 1:
        return math.nan, math.nan
    gain = max(rss_fixed - rss_free, 0.0)
    if rss_free <= 0:
        return (math.inf, 0.0) if gain > 0 else (0.0, 1.0)
    F = (gain / q) / (rss_free / dof_free)
    return float(F), float(f_dist.sf(F, q, dof_free))


@dataclass(frozen=True)
class ModelChoice:
    """Outcome of the lack-of-fit test of a fixed delta (module docstring).

    Attributes
    ----------
    fixed_delta : float
        The delta of the null model [-].
    F, p : dict
        Per side (``positive``, ``negative``): the F statistic and its p-value.
    alpha : float
        Level of the test over both branches (each branch at ``alpha / 2``).
    rejected : bool
        True when the fixed delta is rejected (then the free model is chosen).
    chosen : str
        ``"free"`` or ``"fixed"``.
    rms : dict
        Residual RMS per model (``fixed``, ``free``) and side [N m].
    lambda_fixed, lambda_free : tuple of float
        (lambda, standard error, low, high) of each model [N m s/rad].
    lambda_ci : tuple of float
        lambda's interval with the model choice: the hull of both intervals when the fixed
        delta is kept, the free model's when it is rejected [N m s/rad].
    free_error : str
        Why the free model could not be fitted ("" when it was).
    """

    fixed_delta: float
    F: dict
    p: dict
    alpha: float
    rejected: bool
    chosen: str
    rms: dict
    lambda_fixed: tuple
    lambda_free: tuple | None
    lambda_ci: tuple
    free_error: str = ""

    def describe(self) -> str:
        """One line: the test, its outcome and the rule for lambda's interval."""
        if self.lambda_free is None:
            return (
                f"delta fixed at {self.fixed_delta:g}: the free-delta model could not be fitted "
                f"({self.free_error}); no lack-of-fit test"
            )
        tests = ", ".join(
            f"{s[:3]} F = {self.F[s]:.3g}, p = {self.p[s]:.3g}" for s in ("positive", "negative")
        )
        if self.rejected:
            verdict = (
                f"delta = {self.fixed_delta:g} REJECTED (lack of fit: p < {self.alpha / 2:g} on a branch); "
                "delta free; lambda's interval is the free model's"
            )
        else:
            verdict = (
                f"delta = {self.fixed_delta:g} not rejected (p >= {self.alpha / 2:g} on both branches); "
                "delta fixed; lambda's interval is the hull of both models' intervals"
            )
        return f"model choice: F-test of delta fixed vs free ({tests}): {verdict}"

    def to_dict(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        out["lambda_ci"] = list(self.lambda_ci)
        out["lambda_fixed"] = list(self.lambda_fixed)
        out["lambda_free"] = None if self.lambda_free is None else list(self.lambda_free)
        out["rule"] = (
            "F-test per branch at alpha/2; lambda interval: hull of both models' intervals if the "
            "fixed delta is kept, the free model's if it is rejected"
        )
        return out


def _lam(fit: Any) -> tuple[float, float, float, float]:
    lo, hi = fit.sector_constant_ci()
    return (fit.sector_constant, fit.sector_constant_se, lo, hi)


def choose(
    fixed: Any, free: Any | None, *, fixed_delta: float, alpha: float = ALPHA, error: str = ""
) -> ModelChoice:
    """The :class:`ModelChoice` between two :class:`~.results.FrictionFit` of the same data."""
    lf = _lam(fixed)
    if free is None:
        rms = {"fixed": {s: getattr(fixed, s).rms for s in ("positive", "negative")}}
        return ModelChoice(fixed_delta, {}, {}, alpha, False, "fixed", rms, lf, None, lf[2:], error)
    F, p = {}, {}
    for s in ("positive", "negative"):
        a, b = getattr(fixed, s), getattr(free, s)
        F[s], p[s] = branch_f_test(a.rms**2 * a.n, b.rms**2 * b.n, b.dof, a.dof - b.dof)
    rejected = any(x < alpha / 2 for x in p.values() if math.isfinite(x))
    lg = _lam(free)
    ci = lg[2:] if rejected else (min(lf[2], lg[2]), max(lf[3], lg[3]))
    rms = {
        m: {s: getattr(f, s).rms for s in ("positive", "negative")}
        for m, f in (("fixed", fixed), ("free", free))
    }
    return ModelChoice(
        fixed_delta, F, p, alpha, rejected, "free" if rejected else "fixed", rms, lf, lg, tuple(ci)
    )
