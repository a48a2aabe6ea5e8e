"""Figures: closed-loop responses like the paper's Fig. 4 and friction curves like Fig. 3.

``plot_friction`` (Fig. 3) lives in :mod:`frictobs.identification.plot` and is re-exported here.

matplotlib is imported inside the functions, and figures are built as
:class:`matplotlib.figure.Figure` objects with the Agg canvas: no pyplot, no global backend
switch, no window. Each function returns the figure and writes it when ``path`` is given
(the format follows the file name: .png, .pdf, .svg).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from .errors import InputError
from .identification.plot import plot_friction

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from .simulate import SimulationResult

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


def plot_response(
    result: SimulationResult,
    baseline: SimulationResult | None = None,
    *,
    path: str | Path | None = None,
    title: str | None = None,
    labels: tuple[str, str] | None = None,
) -> Figure:
    """Fig. 4-like responses: position, its estimate, velocity and torque against time.

    Parameters
    ----------
    result : SimulationResult
        Drawn solid (in Fig. 4: with friction compensation).
    baseline : SimulationResult, optional
        Drawn dashed on the same axes (in Fig. 4: without compensation).
    path : str or Path, optional
        Write the figure there.
    title : str, optional
        Figure title; default names the plant and the mode.
    labels : (str, str), optional
        Legend entries of ``result`` and ``baseline``; default from their compensation flags.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .simulate import SimulationResult

    runs = [result] + ([] if baseline is None else [baseline])
    for r in runs:
        if not isinstance(r, SimulationResult):
            raise InputError(f"plot_response needs SimulationResult objects, received {type(r).__name__}")
    if labels is None:
        labels = tuple(
            "with compensation" if r.setup.compensation else "without compensation" for r in runs
        ) + ("",) * (2 - len(runs))
    fig = _figure(7.0, 8.0)
    axes = fig.subplots(4, 1, sharex=True)
    styles = ({"color": "C0", "linestyle": "-"}, {"color": "C3", "linestyle": "--"})
    for r, label, style in zip(runs, labels, styles, strict=False):
        axes[0].plot(r.t, r.y[:, 0], label=label, **style)
        axes[1].plot(r.t, r.y_hat[:, 0], label=label, **style)
        axes[2].plot(r.t, r.velocity, label=label, **style)
        axes[3].step(r.t, r.u, where="post", label=label, linewidth=1.0, **style)
    axes[0].set_ylabel("position y [rad]")
    axes[1].set_ylabel("estimate C x̂ [rad]")
    axes[2].set_ylabel("velocity E x [rad/s]")
    axes[3].set_ylabel("torque u [N m]")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(True, linewidth=0.3)
        ax.axhline(0.0, color="0.5", linewidth=0.5)
    axes[0].legend(loc="best", fontsize="small")
    s = result.setup
    mode = "continuous" if s.rate is None else f"sampled at {s.rate:g} Hz"
    if s.quantum > 0:
        mode += f", quantum {s.quantum:.3g} rad"
    fig.suptitle(title or f"{s.plant}: closed loop ({mode})", fontsize="medium")
    if path is not None:
        save_figure(fig, path)
    return fig
