"""Figures: friction curves like the paper's Fig. 3 (the Fig. 4-like responses are
:func:`frictobs.simulation.plots.plot_response`, re-exported here).

matplotlib is imported inside the functions, and figures are built as
:class:`matplotlib.figure.Figure` objects with the Agg canvas: no pyplot, no global backend
switch, no window. Each function returns the figure and writes it when ``path`` is given
(the format follows the file name: .png, .pdf, .svg).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import InputError
from .friction import FrictionModel
from .simulation.plots import plot_response

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["plot_friction", "plot_response", "save_figure"]


def _figure(width: float, height: float) -> Figure:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | Path, *, dpi: int = 150) -> Path:
    """Write ``fig`` to ``path`` (format from the suffix); an InputError if that fails."""
    path = Path(path)
    try:
        fig.savefig(path, dpi=dpi)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot write figure {str(path)!r}: {exc}") from None
    return path


def plot_friction(
    model: FrictionModel,
    *,
    extra_viscous: float = 0.0,
    vmax: float | None = None,
    data: Any = None,
    path: str | Path | None = None,
    title: str | None = None,
) -> Figure:
    """Fig. 3-like friction curve F(v), with the stiction interval [-Fs-, Fs+] at v = 0.

    Parameters
    ----------
    model : FrictionModel
        The friction element (eq. 1, 28-30).
    extra_viscous : float
        Viscous coefficient added to the curve [N m s/rad], e.g. the part the plant's A
        holds, to draw the total friction torque as measured.
    vmax : float, optional
        Velocity range [-vmax, vmax] [rad/s]; default 10 times the larger Stribeck velocity.
    data : (K, 2) array_like, optional
        Measured (velocity, torque) points drawn as dots (Fig. 3: measurement data).
    path : str or Path, optional
        Write the figure there.
    title : str, optional

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not isinstance(model, FrictionModel):
        raise InputError(f"plot_friction needs a FrictionModel, received {type(model).__name__}")
    if vmax is None:
        vmax = 10.0 * max(model.positive.vs, model.negative.vs)
    vmax = float(vmax)
    if not np.isfinite(vmax) or vmax <= 0:
        raise InputError(f"vmax must be a positive number, received {vmax}")
    v = np.linspace(vmax / 2000.0, vmax, 1000)
    fp = model.force(v) + extra_viscous * v
    fn = model.force(-v) - extra_viscous * v
    lo, hi = model.force_set(0.0)
    fig = _figure(6.0, 4.0)
    ax = fig.subplots()
    if data is not None:
        pts = np.asarray(data, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2:
            raise InputError(f"data must be (K, 2) velocity/torque pairs, received shape {pts.shape}")
        ax.plot(pts[:, 0], pts[:, 1], ".", color="0.3", markersize=4, label="measurement")
    ax.plot(v, fp, color="C0", label="model F(v)")
    ax.plot(-v, fn, color="C0")
    ax.plot([0.0, 0.0], [lo, hi], color="C0", linewidth=2.5, label="stiction [-Fs-, Fs+]")
    ax.axhline(0.0, color="0.5", linewidth=0.5)
    ax.axvline(0.0, color="0.5", linewidth=0.5)
    ax.set_xlabel("velocity v [rad/s]")
    ax.set_ylabel("friction torque [N m]")
    ax.grid(True, linewidth=0.3)
    ax.legend(loc="upper left", fontsize="small")
    ax.set_title(title or "friction curve (set-valued at v = 0)", fontsize="medium")
    if path is not None:
        save_figure(fig, path)
    return fig
