"""Figure of p-element runs: positions, velocities per element, and the observer error envelope.

matplotlib is imported inside the function (Agg canvas, no pyplot); with ``path`` the figure is
written atomically (:func:`frictobs.plotting.figures.save_figure`).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from frictobs._validate import as_positive
from frictobs.errors import InputError
from frictobs.plotting.figures import new_figure, save_figure
from frictobs.simulation.multi import MultiSimResult
from frictobs.simulation.text import num

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["plot_multi"]


def _label(r: MultiSimResult) -> str:
    return "with compensation" if r.compensation else "without compensation"


def plot_multi(
    results: Any,
    *,
    outputs: tuple[str, ...] | None = None,
    elements: tuple[str, ...] | None = None,
    t_max: float | None = None,
    path: str | Path | None = None,
    title: str | None = None,
) -> Figure:
    """Outputs y = C x (linear and |y| on a log axis), element velocities v = E x, and |e| against
    the proven envelope of :mod:`frictobs.simulation.multi`.

    Parameters
    ----------
    results : sequence of MultiSimResult
        Runs of the same plant (e.g. with and without compensation).
    outputs, elements : tuple of str, optional
        Names of the outputs and of the friction elements (legend labels).
    t_max : float, optional
        Show times up to this [s] (default: the whole run).
    path : str or Path, optional
        Write the figure there (.png, .pdf, .svg).
    title : str, optional
        Figure title.
    """
    runs = list(results) if not isinstance(results, MultiSimResult) else [results]
    if not runs or not all(isinstance(r, MultiSimResult) for r in runs):
        raise InputError("plot_multi needs one or more MultiSimResult (simulate_multi)")
    fig = new_figure(9.0, 9.5)
    ax_y, ax_a, ax_v, ax_e = fig.subplots(4, 1, sharex=True)
    styles = ("-", "--", ":", "-.")
    for k, r in enumerate(runs):
        ls = styles[k % len(styles)]
        ys, vs = r.y, r.v
        for i in range(ys.shape[1]):
            name = outputs[i] if outputs else f"y{i + 1}"
            ax_y.plot(r.t, ys[:, i], linestyle=ls, color=f"C{i}", label=f"{name}, {_label(r)}")
            ay = np.abs(ys[:, i])
            ax_a.semilogy(r.t, np.where(ay > 0, ay, np.nan), linestyle=ls, color=f"C{i}",
                          label=f"|{name}|, {_label(r)}")  # fmt: skip
        for i in range(vs.shape[1]):
            name = elements[i] if elements else f"element {i + 1}"
            ax_v.plot(r.t, vs[:, i], linestyle=ls, color=f"C{i}", label=f"{name}, {_label(r)}")
        e = np.linalg.norm(r.x - r.xh, axis=1)
        ax_e.semilogy(r.t, np.where(e > 0, e, np.nan), linestyle=ls, color="C0", label=f"|e|, {_label(r)}")
    r0 = runs[0]
    e0 = float(np.linalg.norm(r0.x[0] - r0.xh[0]))
    steps = np.round(r0.t / r0.dt)
    bound = r0.alpha * e0 * (1.0 + 2.0 * r0.beta * r0.dt) ** (-steps / 2.0)
    label = f"proven bound α |e(0)| (1 + 2βh)^(-k/2), α = {num(r0.alpha)}, β = {num(r0.beta)} 1/s"
    ax_e.semilogy(r0.t, bound, color="C3", linestyle="--", label=label)
    ax_e.set_ylim(bottom=max(1e-16, r0.envelope_floor), top=3.0 * max(bound[0], e0))
    ax_y.set_ylabel("position y = C x [rad]")
    ax_a.set_ylabel("position error |y| [rad]")
    ax_v.set_ylabel("velocity v = E x [rad/s]")
    ax_e.set_ylabel("observer error |x - x̂|")
    ax_e.set_xlabel("time t [s]")
    if t_max is not None:
        ax_e.set_xlim(left=0.0, right=as_positive("t_max", t_max))
    for ax in (ax_y, ax_a, ax_v, ax_e):
        ax.grid(True, which="both", linewidth=0.3)
        ax.legend(loc="upper right", fontsize="x-small")
    if title is None:
        ratios = ", ".join(f"{_label(r)} {num(r.envelope_ratio)}" for r in runs)
        title = f"p = {r0.f.shape[1]} friction elements, dt = {num(r0.dt)} s; envelope max ratio: {ratios}"
    fig.suptitle(title, fontsize="medium")
    if path is not None:
        save_figure(fig, path)
    return fig
