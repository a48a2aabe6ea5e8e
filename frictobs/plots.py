"""Figures, re-exported from where they live: friction curves like the paper's Fig. 3
(:mod:`frictobs.identification.plot`) and closed-loop responses like Fig. 4 with the eq. (15)
envelope (:mod:`frictobs.simulation.plots`).

matplotlib is imported inside the functions; figures are Agg canvases (no pyplot, no global
backend switch, no window) and every file is written atomically.
"""

from __future__ import annotations

from .identification.plot import plot_fit, plot_friction, save_figure
from .simulation.plots import plot_envelope, plot_response

__all__ = ["plot_envelope", "plot_fit", "plot_friction", "plot_response", "save_figure"]
