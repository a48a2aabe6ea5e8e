"""The proven mismatch bounds against simulated runs over a friction band.

Two panels against time: the position error |y(t)| and the observer's position error
|C e(t)| of simulated runs (the band's 3 extreme corners and uniform members, continuous time),
with the proven bound from the runs' start (the comparison argument of
:mod:`frictobs.analysis.mismatch`) and the proven ultimate bound. matplotlib is imported inside
the function; the figure is written atomically (format from the suffix).
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from frictobs.model.units import units_of
from frictobs.plotting.figures import new_figure, save_figure

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["plot_band_bounds"]


def plot_band_bounds(
    design: Any,
    band: Any,
    bound: Any,
    *,
    count: int = 5,
    seed: int = 0,
    T: float = 6.0,
    path: str | Path | None = None,
    x0: Any = None,
    xhat0: Any = None,
) -> Figure:
    """Simulated |y(t)| and |C e(t)| over the band against the proven bounds (module docstring),
    from ``x0``, ``xhat0`` (default the Fig. 4 start), positions in the band's units."""
    from frictobs.analysis.band_sweep import extreme_members
    from frictobs.simulation import Compensation, simulate
    from frictobs.simulation.api import initial_state

    plant = band.plant()
    z0 = initial_state(plant, x0, xhat0)
    u = units_of(plant.units)
    n = plant.n
    models = extreme_members(band) + band.sample(count, seed=seed)
    labels = ["all parameters high", "all parameters low", "worst-slope corner"] + [None] * count
    comp = band.element(bound.level.compensator)
    fig = new_figure(9.0, 7.0)
    ax_y, ax_e = fig.subplots(2, 1, sharex=True)
    C = np.asarray(plant.C, dtype=float)
    t_end = None
    for m, label in zip(models, labels, strict=True):
        run_plant = _with_friction(plant, band.element(m))
        r = simulate(run_plant, gains=design.gains, model=plant, x0=z0[:n], xhat0=z0[n:], T=T,
                     compensation=Compensation(model=comp, gain=bound.level.gain))  # fmt: skip
        t_end = r.t
        y = np.abs(r.x @ C[0])
        e = np.abs((r.x - r.xhat) @ C[0])
        kw = {"lw": 1.0, "alpha": 0.9 if label else 0.5}
        ax_y.semilogy(r.t, np.maximum(y, 1e-12), label=label or None, **kw)
        ax_e.semilogy(r.t, np.maximum(e, 1e-12), **kw)
    t = np.linspace(0.0, float(t_end[-1]), 400)
    obs, pos = bound.transient(t, z0[:n] - z0[n:], z0[n:])
    ax_y.semilogy(t, pos, "k--", lw=1.5, label="proven bound from the start")
    ultimate = f"proven ultimate bound {bound.position_error:.3g} {u.position}"
    ax_y.axhline(bound.position_error, color="r", lw=1.5, label=ultimate)
    ax_e.semilogy(t, obs, "k--", lw=1.5)
    ax_e.axhline(bound.observer_error, color="r", lw=1.5)
    ax_y.set_ylabel(f"|y(t)| [{u.position}] (simulated)")
    ax_e.set_ylabel(f"|C e(t)| [{u.position}] (simulated)")
    ax_e.set_xlabel("t [s]")
    ax_y.set_ylim(1e-7, 10.0)
    ax_e.set_ylim(1e-9, 1.0)
    ax_y.legend(fontsize=7, loc="upper right")
    for ax in (ax_y, ax_e):
        ax.grid(True, which="both", alpha=0.3)
    ax_y.set_title(
        textwrap.fill(f"band: {band.rule}", 110)
        + f"\ncompensation c = {bound.level.gain:g} x fit's nominal; "
        f"d = {bound.level.d:.3g} {u.force}, eps = {bound.level.eps:.2g} {u.viscous}; "
        f"continuous time, {len(models)} runs",
        fontsize=8,
    )
    if path is not None:
        save_figure(fig, path)
    return fig


def _with_friction(plant: Any, friction: Any) -> Any:
    from frictobs.model.plant import Plant

    return Plant(A=plant.A, B=plant.B, C=plant.C, E=plant.E, friction=friction, name=plant.name,
                 units=getattr(plant, "units", "rotary"))  # fmt: skip
