"""Friction models prepared for the kernel: the constants of the implicit friction step.

The friction rows the kernel evaluates and the branch formula are the controller's
(:mod:`frictobs.controller.compensation`); :func:`uniqueness` checks that the implicit
friction step has a unique solution and gives the Newton acceptance constants per branch.
"""

from __future__ import annotations

import math

import numpy as np

from frictobs.errors import InputError
from frictobs.model.friction import FrictionModel, StribeckBranch

__all__ = ["uniqueness"]


def _curvature(br: StribeckBranch) -> float:
    """max over s >= 0 of |g''(s)| of a branch (inf if unbounded at s = 0)."""
    if br.Fs == br.Fc:
        return 0.0
    d = br.delta
    if d == 1.0:
        peak = 1.0 if br.form == "exp" else 2.0  # e^-u and 2 / (1 + u)^3 at u = 0
    elif d < 2.0:
        return math.inf  # u^(delta - 2) at u = 0
    else:
        u = np.linspace(0.0, 20.0, 40001)
        w, w1, w2 = u**d, d * u ** (d - 1.0), d * (d - 1.0) * u ** (d - 2.0)
        if br.form == "exp":
            s2 = np.exp(-w) * (w1 * w1 - w2)
        else:
            s2 = -w2 / (1.0 + w) ** 2 + 2.0 * w1 * w1 / (1.0 + w) ** 3
        peak = 1.5 * float(np.abs(s2).max())  # grid safety factor
    return (br.Fs - br.Fc) / br.vs / br.vs * peak  # not vs**2: it overflows or underflows to 0


def uniqueness(model: FrictionModel, gam: float, EB: float, what: str) -> np.ndarray:
    """Per branch: ``1 + gam lambda_b`` (an InputError if <= 0) and the Newton acceptance constant
    ``2.2e-16 c / (4 Kb)``, ``Kb = gam max|g''| / (2 c)`` (inf when g is affine): a Newton step d
    with ``d**2 <= constant |v~|`` leaves an error below the rounding level of ``|v~|``."""
    out = np.empty((2, 2))
    for i, (side, br) in enumerate((("positive", model.positive), ("negative", model.negative))):
        lam = br.sector_constant()
        c = 1.0 + gam * lam
        if c <= 0.0:
            hmax = 1.0 / (EB * -lam)
            raise InputError(
                f"the step is too large for the implicit friction step of {what}: "
                f"1 + gam lambda = {c:.4g} <= 0 on the {side} branch (lambda = {lam:.4g}, "
                f"gam = {gam:.4g} ~ h E B), so the new velocity is not unique; use a plant step "
                f"below about {hmax:.3g} s (dt, or more substeps per sample)"
            )
        kb = gam * _curvature(br) / (2.0 * c)
        out[i, 0] = c
        out[i, 1] = math.inf if kb == 0.0 else 2.2e-16 / (4.0 * kb)
    return out
