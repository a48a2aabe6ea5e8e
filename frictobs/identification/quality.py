"""Is a fit of eq. (31) good enough to design with? Identifiability findings.

:func:`assess` looks at a fit that ran but whose numbers the data may not determine (the
checks before fitting, on counts and signs, are in :mod:`.inputs`). A finding is reported,
and the fit marked not identifiable, when

  - the residual scale sigma of a branch exceeds :data:`NOISE_RATIO` (half) of the RMS
    measured torque of that branch (the model explains little; the noise is comparable to
    the friction itself),
  - the Stribeck drop Fs - Fc of a branch is within its confidence half-width of 0 (then
    vs and the Stribeck slope are not determined),
  - the confidence interval of Fs, Fc, vs (or a free delta) is wider than the value itself,
  - a parameter has an infinite standard error (the fit itself reports it: it loads on a
    null direction of the Jacobian),
  - the confidence interval of lambda (eq. 5) is wider than |lambda|.

On Table I data (40 points per side, noise 0.005 N m) none of these fires: sigma is 1 % of
the signal, the drop is 0.18 +/- 0.004 N m, lambda -2.5 +/- 0.12 N m s/rad.
"""

from __future__ import annotations

import math

import numpy as np

from frictobs.identification.model import INTERNAL
from frictobs.identification.results import BranchFit
from frictobs.model.units import ROTARY, Units

__all__ = ["NOISE_RATIO", "assess", "bound_warnings"]

#: sigma / RMS torque of a branch above which the fit explains little of the data.
NOISE_RATIO = 0.5


def _branch_findings(b: BranchFit, t_quantile: float, free_delta: bool, units: Units = ROTARY) -> list[str]:
    """At most two lines for a branch: noise against signal, and what is not identified.

    Parameters with an infinite standard error were already reported by the fit (they load on
    a null direction of the Jacobian) and are not repeated here.
    """
    label = f"{b.side} velocities"
    F, names_units = units.force, units.friction_parameters()
    found = []
    if b.signal > 0 and b.sigma > NOISE_RATIO * b.signal:
        found.append(
            f"{label}: residual scale {b.sigma:.3g} {F} is {100 * b.sigma / b.signal:.0f} % of the RMS "
            f"{units.force_noun} {b.signal:.3g} {F}: the model explains little of these data (noise "
            "comparable to the friction)"
        )
    vague = []
    drop, drop_se = b.drop
    if drop > 0 and math.isfinite(drop_se) and not drop > t_quantile * drop_se:
        vague.append(f"the Stribeck drop Fs - Fc = {drop:.3g} +/- {drop_se:.2g} {F} (interval includes 0)")
    names = ("Fs", "Fc", "vs", "delta") if free_delta else ("Fs", "Fc", "vs")
    for p in names:
        se, v = b.stderr[p], b.value(p)
        if math.isfinite(se) and t_quantile * se > abs(v):
            vague.append(f"{p} = {v:.3g} +/- {se:.2g} {names_units[p]}")
    if vague:
        found.append(
            f"{label}: not identified (confidence interval wider than the value): {'; '.join(vague)}"
        )
    return found


def assess(
    positive: BranchFit,
    negative: BranchFit,
    *,
    lam: float,
    lam_se: float,
    z_quantile: float,
    t_quantiles: tuple[float, float],
    free_delta: bool,
    undetermined: bool,
    units: Units = ROTARY,
) -> tuple[list[str], bool]:
    """Identifiability findings of a fit, and whether it is identifiable.

    Parameters
    ----------
    positive, negative : BranchFit
        The two branch fits.
    lam, lam_se : float
        lambda of the fit and its standard error [N m s/rad].
    z_quantile : float
        Normal quantile of the confidence level (lambda's interval).
    t_quantiles : (float, float)
        Student-t quantiles of the branches' intervals (their degrees of freedom).
    free_delta : bool
        Whether delta was estimated (then its interval is judged too).
    undetermined : bool
        Whether a branch already has parameters on a null direction of its Jacobian.
    units : Units
        The units the findings name (:mod:`frictobs.model.units`; default rotary).

    Returns
    -------
    (list of str, bool)
        The findings (one line each) and False if any finding makes the fit unusable.
    """
    found = []
    for b, tq in zip((positive, negative), t_quantiles, strict=True):
        found += _branch_findings(b, tq, free_delta, units)
    half = z_quantile * lam_se
    if not math.isfinite(lam_se) or half > abs(lam):
        found.append(
            f"lambda = {lam:.4g} +/- {lam_se:.2g} {units.viscous} is not identified by these data: its "
            f"interval [{lam - half:.3g}, {lam + half:.3g}] is wider than the value; do not design "
            "with it (measure more points, with less noise, at speeds around and below vs)"
        )
    return found, not (found or undetermined)


def bound_warnings(side: str, th: np.ndarray, active: set[str]) -> list[str]:
    """The warnings of one branch fit whose parameters ``th = (Fc, Fs - Fc, vs, Fv, delta)``
    ended on a bound (``active``): what the data do not identify, and what to measure."""
    out = []
    if th[1] == 0.0:  # no Stribeck drop: vs and delta do not enter the model
        out.append(
            f"{side} velocities: no Stribeck drop found (Fs = Fc), so vs and delta are not identifiable; "
            "measure at lower speeds if a drop is expected"
        )
    for p in sorted(active - {"dF"}):
        if th[1] == 0.0 and p in ("vs", "delta"):
            continue  # irrelevant without a Stribeck drop (warned above)
        if p == "delta" and th[4] == 1.0:
            continue  # delta = 1 is the paper's value and the Assumption 1 limit; not a defect
        if p == "delta":
            out.append(
                f"{side} velocities: delta ended on its upper bound ({th[4]:.6g}, max_delta): the data "
                "want a sharper Stribeck drop than the bound allows or do not determine delta; delta has "
                "no standard error and lambda's interval is conditional on delta at the bound (measure "
                "more speeds around vs)"
            )
            continue
        out.append(f"{side} velocities: {p} ended on its bound ({th[INTERNAL.index(p)]:.6g})")
    return out
