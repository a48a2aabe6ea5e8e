"""Friction identification (eq. 31): the names of :mod:`frictobs.identification`, kept here.

``from frictobs.identify import fit_friction`` keeps working; the implementation lives in
the :mod:`frictobs.identification` subpackage.
"""

from __future__ import annotations

from . import identification as _identification
from .identification import *  # noqa: F403 (the same names, listed once in frictobs.identification)

__all__ = list(_identification.__all__)
