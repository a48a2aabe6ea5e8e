"""Measured friction data (CSV) and synthetic experiments: the names of
:mod:`frictobs.identification.data`, kept here.
"""

from __future__ import annotations

from .identification.data import FrictionData, read_friction_csv, synthetic_experiment, write_friction_csv

__all__ = ["FrictionData", "read_friction_csv", "synthetic_experiment", "write_friction_csv"]
