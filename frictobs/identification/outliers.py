"""Outliers of a fit of eq. (31) found from its residuals, and what a robust loss changes.

A point is an outlier when its residual lies more than :data:`OUTLIER_Z` robust standard
deviations from the median residual of its branch, the robust SD being 1.4826 times the
median absolute deviation (MAD) of that branch's residuals. The MAD is not inflated by the
outliers themselves (unlike the residual RMS or studentised residuals of a fit they pull),
so one gross point among 20 is found. With normal noise and 20+ points per branch a point
beyond 5 robust SD is rare (the MAD's own scatter included, below 1e-3 per point).

When a linear-loss fit has outliers, :func:`~.fit.fit_friction` refits the same model with
``loss="soft_l1"`` and reports both lambdas, so the advice (``--loss soft_l1``) comes with
what it changes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs.identification.uncertainty import MAD_TO_SIGMA

__all__ = ["OUTLIER_Z", "Outlier", "find_outliers"]

#: Robust z-score of a residual beyond which its point is an outlier.
OUTLIER_Z = 5.0


@dataclass(frozen=True)
class Outlier:
    """One outlying point of a fit.

    Attributes
    ----------
    side : str
        Branch ("positive" or "negative").
    velocity : float
        Its velocity [rad/s].
    residual : float
        Measured minus fitted torque [N m].
    z : float
        Residual in robust SDs of its branch [-].
    """

    side: str
    velocity: float
    residual: float
    z: float

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def find_outliers(fit: Any, *, z: float = OUTLIER_Z) -> tuple[Outlier, ...]:
    """The outliers of a :class:`~.results.FrictionFit` (largest robust z first)."""
    out = []
    for b in fit.branches:
        r = np.asarray(b.residuals, dtype=float)
        if r.size < 5:
            continue
        med = float(np.median(r))
        s = MAD_TO_SIGMA * float(np.median(np.abs(r - med)))
        if not s > 0:
            continue
        sign = 1.0 if b.side == "positive" else -1.0
        v = fit.velocity[fit.velocity > 0] if b.side == "positive" else fit.velocity[fit.velocity < 0]
        speed = np.sort(np.abs(v))
        zz = (r - med) / s
        for i in np.flatnonzero(np.abs(zz) > z):
            out.append(Outlier(b.side, sign * float(speed[i]), sign * float(r[i]), float(zz[i])))
    return tuple(sorted(out, key=lambda o: -abs(o.z)))
