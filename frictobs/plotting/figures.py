"""Figures without pyplot: a new Agg figure, and writing it atomically.

matplotlib is imported when a figure is made, never at import time, so the CLI's start-up and
``import frictobs`` do not pay for it.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from frictobs.errors import InputError
from frictobs.io.atomic import atomic_path

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["new_figure", "save_figure"]


def new_figure(width: float, height: float) -> Figure:
    """A figure of ``width`` x ``height`` inches on an Agg canvas, constrained layout."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | Path, *, dpi: int = 150) -> Path:
    """Write ``fig`` to ``path`` atomically, in the format of its suffix (.png, .pdf, .svg).

    Raises InputError for a format matplotlib cannot write, and (through
    :func:`frictobs.io.atomic.atomic_path`) when the file cannot be written; the previous file is
    then left as it was.
    """
    target = Path(path)
    fmt = target.suffix[1:].lower() or "png"
    supported = fig.canvas.get_supported_filetypes()
    if fmt not in supported:
        raise InputError(
            f"cannot write figure {str(target)!r}: unknown format {fmt!r}; use one of "
            f"{sorted(supported)} (the file suffix chooses)"
        )
    with atomic_path(target, what="figure") as tmp:
        fig.savefig(tmp, dpi=dpi, format=fmt)
    return target
