"""Outliers of a fit of eq. (31) found from its residuals, and what a robust loss changes.

A point is an outlier when its residual lies more than :data:`OUTLIER_Z` scale units from
the median residual of its branch. The scale is the larger of two estimates of the noise SD:
1.4826 times the median absolute deviation (MAD) of the branch's residuals, which the
outliers do not inflate (unlike the residual RMS or studentised residuals of a fit they
pull), and the RMS deviation of the points within 5 MAD units of the median (the candidates
left out), which is more precise than the MAD (whose relative scatter is about
``1 / sqrt(0.74 n)``, a quarter for 20 points; a MAD 25 % low alone would call a 3.8-sigma
point an outlier). With normal noise and 20-40 points per branch a point is flagged with
a probability below 1e-5.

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
        dev = r - med
        s_mad = MAD_TO_SIGMA * float(np.median(np.abs(dev)))
        if not s_mad > 0:
            continue
        rest = dev[np.abs(dev) <= z * s_mad]
        s = max(s_mad, float(np.sqrt(np.mean(rest**2)))) if rest.size else s_mad
        sign = 1.0 if b.side == "positive" else -1.0
        v = fit.velocity[fit.velocity > 0] if b.side == "positive" else fit.velocity[fit.velocity < 0]
        speed = np.sort(np.abs(v))
        zz = dev / s
        for i in np.flatnonzero(np.abs(zz) > z):  # residual and z in torque units and sign
            out.append(Outlier(b.side, sign * float(speed[i]), sign * float(r[i]), sign * float(zz[i])))
    return tuple(sorted(out, key=lambda o: -abs(o.z)))
