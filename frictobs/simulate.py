"""The simulator's public names, for ``from frictobs.simulate import simulate, simulate_design, fig4``.

The implementation is the :mod:`frictobs.simulation` package; this module only re-exports it.
"""

from __future__ import annotations

from . import simulation as _simulation
from .simulation import *  # noqa: F403 (the same names, listed once in frictobs.simulation)

__all__ = list(_simulation.__all__)
