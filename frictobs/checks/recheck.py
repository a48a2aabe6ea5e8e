"""The independent re-check of a finished design: every claim it makes, re-derived with numpy
(and exact rational arithmetic where float64 cannot decide), whatever produced it.

A design (:class:`frictobs.synthesis.design.Design`) carries a problem, gains, a certificate, the
limits it claims to respect and, where proven, an upper bound on its decay rate; this module
only reads them, so it sits with the other checks, below the synthesis.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from frictobs.checks.certificate import CertificateReport, Check, check_certificate, exact_error_matrices
from frictobs.checks.stability import hurwitz, poles_within

__all__ = ["hurwitz_check", "recheck_design"]


def recheck_design(design: Any, *, plant_friction: bool = False) -> CertificateReport:
    """Every claim of ``design`` re-derived with numpy alone: the certificate
    (:func:`~frictobs.checks.certificate.check_certificate`), Theorem 2 when N is set, the limits
    on the gains, beta below the proven upper bound (when there is one), and, with
    ``plant_friction`` (:meth:`Design.recheck` sets it for a lambda taken from the friction
    model), that the plant's friction model has a sector constant
    (eq. 5) no lower than the certified lambda. Call :meth:`Design.recheck`, which computes
    this once per design."""
    report = check_certificate(design.problem, design.gains, design.certificate)
    extra = []
    plant = design.plant
    if design.N is not None:
        extra.append(hurwitz_check(plant.A, plant.B, design.N))
    lim = design.limits
    if lim.max_k is not None:
        kmax = float(np.max(np.abs(design.k)))
        extra.append(Check("|k| within max_k", kmax <= lim.max_k, kmax, f"<= {lim.max_k:g}"))
    if lim.max_pole_radius is not None:
        R = lim.max_pole_radius
        inside, rad, exact = poles_within(
            design.problem.error_matrices(design.gains)[0],
            R,
            exact_matrix=lambda: exact_error_matrices(design.problem, design.gains)[0],
        )
        w = plant.unit.frequency
        name = f"observer poles within max_pole_radius [{w}]"
        if exact:
            name = (
                "observer poles within max_pole_radius, exact (Routh array of the Moebius image "
                f"of det(sI - M) in rationals) [{w}]"
            )
        extra.append(Check(name, inside, rad, f"< {R:g}", exact=exact))
    if plant.friction is not None and plant_friction:
        own = plant.friction.sector_constant()
        extra.append(
            Check(
                f"friction model's lambda covered by the certificate [{plant.unit.viscous}]",
                bool(design.covers_friction),
                own,
                f">= {design.lam:.6g}",
            )
        )
    if design.upper_bound is not None:  # no certificate at >= the bound: beta must lie below it
        ub, beta = design.upper_bound.value, design.beta
        extra.append(Check("beta below its proven upper bound [1/s]", beta < ub, beta, f"< {ub:.6g}"))
    return report.extended(*extra)


def hurwitz_check(A: np.ndarray, B: np.ndarray, N: np.ndarray) -> Check:
    """Theorem 2: A + B N Hurwitz (max Re eig beyond its rounding bound, or decided exactly by the
    Routh array in rationals where float64 cannot decide, :mod:`frictobs.checks.linsys`)."""
    st = hurwitz(A + B @ N)
    if st.exact:
        return Check(
            "A + B N Hurwitz, exact (Routh array of det(sI - A - B N) in rationals; max Re eig) [1/s]",
            st.is_hurwitz,
            st.abscissa,
            "< 0",
            exact=True,
        )
    return Check("A + B N Hurwitz (max Re eig) [1/s]", st.is_hurwitz, st.abscissa, "< 0 beyond rounding")
