"""Friction identification from constant-velocity experiments (section V.A, eq. 28-31).

The arm is held at a series of constant velocities, the average input torque at each is taken
as the friction torque, and the asymmetric Stribeck model with viscous friction of eq. (28)-(30)
is fitted by least squares (eq. 31), one branch per sign of velocity, with standard errors,
the sector constant lambda (eq. 5) and its uncertainty, findings on what the data do not
identify, and Monte Carlo draws from the estimation error.

Modules: :mod:`.data` (CSV and synthetic experiments), :mod:`.rawlog` (per-sample logs: runs,
their means and batch-means standard errors), :mod:`.model` (the fitted function and its
derivatives), :mod:`.fit` (least squares), :mod:`.modelchoice` (the lack-of-fit F-test of a
fixed delta), :mod:`.outliers` (outliers from the residuals), :mod:`.uncertainty` (covariance,
Huber's M-estimator, delta method), :mod:`.quality` (sign and identifiability checks),
:mod:`.results` (:class:`BranchFit`, :class:`FrictionFit`), :mod:`.draw` (Monte Carlo
models), :mod:`.band` (the band of models a fit supports and its worst slope); the figures
like Fig. 3 are in :mod:`frictobs.plotting.identification`.
"""

from __future__ import annotations

from frictobs.identification.band import FrictionBand, band_from_fit
from frictobs.identification.data import (
    FrictionData,
    read_friction_csv,
    synthetic_experiment,
    write_friction_csv,
)
from frictobs.identification.draw import draw_frictions
from frictobs.identification.fit import fit_friction
from frictobs.identification.model import PARAMETERS, UNITS, shape_factor, shape_factor_derivative
from frictobs.identification.modelchoice import ModelChoice
from frictobs.identification.outliers import Outlier, find_outliers
from frictobs.identification.rawlog import RawLog, RunTable, read_log, run_means, segment_runs
from frictobs.identification.results import BranchFit, FrictionFit

__all__ = [
    "PARAMETERS",
    "UNITS",
    "BranchFit",
    "FrictionBand",
    "FrictionData",
    "FrictionFit",
    "ModelChoice",
    "Outlier",
    "RawLog",
    "RunTable",
    "band_from_fit",
    "draw_frictions",
    "find_outliers",
    "fit_friction",
    "read_friction_csv",
    "read_log",
    "run_means",
    "segment_runs",
    "shape_factor",
    "shape_factor_derivative",
    "synthetic_experiment",
    "write_friction_csv",
]
