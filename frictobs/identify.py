"""Friction identification (eq. 31): the names of :mod:`frictobs.identification`, kept here.

``from frictobs.identify import fit_friction`` keeps working; the implementation lives in
the :mod:`frictobs.identification` subpackage.
"""

from __future__ import annotations

from .identification import (
    PARAMETERS,
    UNITS,
    BranchFit,
    FrictionData,
    FrictionFit,
    draw_frictions,
    fit_friction,
    read_friction_csv,
    shape_factor,
    shape_factor_derivative,
    synthetic_experiment,
    write_friction_csv,
)

__all__ = [
    "PARAMETERS",
    "UNITS",
    "BranchFit",
    "FrictionData",
    "FrictionFit",
    "draw_frictions",
    "fit_friction",
    "read_friction_csv",
    "shape_factor",
    "shape_factor_derivative",
    "synthetic_experiment",
    "write_friction_csv",
]
