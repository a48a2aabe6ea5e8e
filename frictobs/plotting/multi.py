"""Figure of p-element runs: positions, velocities and inputs per element, and the observer error
envelope, labelled in the plant's units (:mod:`frictobs.model.multi_units`: m, m/s, N on a linear
plant; rad, rad/s, N m on a rotary one).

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


def _axis_units(plant: Any) -> tuple[str, str, str, str]:
    """(unit of y, of v, of u, what u is called) of ``plant`` (None: rotary)."""
    if plant is None:
        return "rad", "rad/s", "N m", "torque"
    from frictobs.model.multi_units import force_noun, force_unit, position_unit, velocity_unit

    return position_unit(plant), velocity_unit(plant), force_unit(plant), force_noun(plant)


def plot_multi(
    results: Any,
    *,
    outputs: tuple[str, ...] | None = None,
    elements: tuple[str, ...] | None = None,
    t_max: float | None = None,
    path: str | Path | None = None,
    title: str | None = None,
    units: Any = None,
) -> Figure:
    """Outputs y = C x (linear and |y| on a log axis), element velocities v = E x, the applied
    inputs u (torques or forces; an element without an actuator is named, not drawn), and |e|
    against the proven envelope of
    :mod:`frictobs.simulation.multi`.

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
    units : MultiPlant, optional
        The plant whose units label the axes (default: rotary, rad, rad/s, N m).
    """
    runs = list(results) if not isinstance(results, MultiSimResult) else [results]
    if not runs or not all(isinstance(r, MultiSimResult) for r in runs):
        raise InputError("plot_multi needs one or more MultiSimResult (simulate_multi)")
    y_unit, v_unit, u_unit, u_noun = _axis_units(units)
    fig = new_figure(9.0, 11.5)
    ax_y, ax_a, ax_v, ax_u, ax_e = fig.subplots(5, 1, sharex=True)
    styles = ("-", "--", ":", "-.")
    for k, r in enumerate(runs):
        ls = styles[k % len(styles)]
        ys, vs = r.y, r.v
        ref = r.y_ref
        for i in range(ys.shape[1]):
            name = outputs[i] if outputs else f"y{i + 1}"
            ax_y.plot(r.t, ys[:, i], linestyle=ls, color=f"C{i}", label=f"{name}, {_label(r)}")
            if ref is not None and k == 0:
                ax_y.plot(r.t, ref[:, i], linestyle=":", color="k", linewidth=0.8,
                          label=f"{name} reference" if i == 0 else None)  # fmt: skip
            ay = np.abs(ys[:, i] - (0.0 if ref is None else ref[:, i]))
            what = f"|{name}|" if ref is None else f"|{name} - {name}_r|"
            ax_a.semilogy(r.t, np.where(ay > 0, ay, np.nan), linestyle=ls, color=f"C{i}",
                          label=f"{what}, {_label(r)}")  # fmt: skip
        for i in range(vs.shape[1]):
            name = elements[i] if elements else f"element {i + 1}"
            ax_v.plot(r.t, vs[:, i], linestyle=ls, color=f"C{i}", label=f"{name}, {_label(r)}")
            if r.elements[i].actuated:  # an element without an actuator has no input to draw
                ax_u.plot(r.t, r.u[:, i], linestyle=ls, color=f"C{i}", label=f"{name}, {_label(r)}")
            elif k == 0:
                ax_u.plot([], [], linestyle="none", label=f"{name}: no actuator")
        e = np.linalg.norm(r.x - r.xh, axis=1)
        ax_e.semilogy(r.t, np.where(e > 0, e, np.nan), linestyle=ls, color="C0", label=f"|e|, {_label(r)}")
    r0 = runs[0]
    e0 = float(np.linalg.norm(r0.x[0] - r0.xh[0]))
    h = r0.dt if r0.rate is None else 1.0 / r0.rate  # the controller's step (sampled: Ts)
    steps = np.round(r0.t / h)
    bound = r0.alpha * e0 * (1.0 + 2.0 * r0.beta * h) ** (-steps / 2.0)
    proven = "proven bound" if r0.envelope_proven else "bound (not proven for this run)"
    label = f"{proven} α |e(0)| (1 + 2βh)^(-k/2), α = {num(r0.alpha)}, β = {num(r0.beta)} 1/s"
    ax_e.semilogy(r0.t, bound, color="C3", linestyle="--", label=label)
    e_top = max(float(np.max(np.linalg.norm(r.x - r.xh, axis=1))) for r in runs)
    bottom, top = max(1e-16, r0.envelope_floor), 3.0 * max(bound[0], e0, e_top)
    if top > bottom:  # a run without observer error (xh0 = x0, e = 0 throughout) keeps the default
        ax_e.set_ylim(bottom=bottom, top=top)
    ax_y.set_ylabel(f"position y = C x [{y_unit}]")
    ax_a.set_ylabel(
        f"position error |y| [{y_unit}]" if r0.y_ref is None else f"tracking error |y - y_r| [{y_unit}]"
    )
    ax_v.set_ylabel(f"velocity v = E x [{v_unit}]")
    ax_u.set_ylabel(f"applied {u_noun} u [{u_unit}]")
    ax_e.set_ylabel("observer error |x - x̂|")
    ax_e.set_xlabel("time t [s]")
    if t_max is not None:
        ax_e.set_xlim(left=0.0, right=as_positive("t_max", t_max))
    for ax in (ax_y, ax_a, ax_v, ax_u, ax_e):
        ax.grid(True, which="both", linewidth=0.3)
        ax.legend(loc="best", fontsize="x-small")
    if title is None:
        ratios = ", ".join(f"{_label(r)} {num(r.envelope_ratio)}" for r in runs)
        env = f"envelope max ratio: {ratios}" if r0.envelope_proven else "envelope not proven for this run"
        mode = "" if r0.rate is None else f", sampled at {num(r0.rate)} Hz"
        if r0.quantum > 0:
            mode += f", quantum {num(r0.quantum)} {y_unit}"
        title = f"p = {r0.f.shape[1]} friction elements, dt = {num(r0.dt)} s{mode}; {env}"
    fig.suptitle(title, fontsize="medium")
    if path is not None:
        save_figure(fig, path)
    return fig
