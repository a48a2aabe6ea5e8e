"""Figure of a sweep of a plant with p friction elements (:func:`frictobs.sweep.multi.sweep_multi`,
or of a given design, :func:`frictobs.sweep.multi_design.sweep_multi_design`).

Four panels against the first varied (grid) or drawn (Monte Carlo) parameter ``NAME[i]``, in
its element's units: the final |y_j(T)| of every output on a log scale with the tolerance
(simulated; a diverged run is not drawn), the certified decay rate beta of every run (proven;
the runs without a certified design marked at 0; for a given design, the beta of the
certificate that holds for each run: the design's where it covers the run, a re-certified one
otherwise), and the stick and the slip events of every
element (simulated). The quantities are labelled in the plant's units
(:mod:`frictobs.model.multi_units`)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from frictobs.plotting.figures import new_figure, save_figure

__all__ = ["parameter_unit", "plot_sweep_multi"]

_FLOOR = 1e-12  # the smallest |y| drawn on the log axis
#: The statuses of a run with a certificate (re-checked in numpy).
_CERTIFIED = ("designed", "covered", "re-certified")


def parameter_unit(plant: Any, label: str) -> str:
    """The unit of parameter ``NAME[i]`` of ``plant``'s element i ("-" for a ratio)."""
    from frictobs.sweep.multi_params import split_label

    name, i = split_label(plant, label)
    u = plant.element_units[i]
    base = name.rstrip("+-")
    return {"Fs": u.force, "Fc": u.force, "vs": u.velocity, "Fv": u.viscous, "lambda": u.viscous,
            "J": u.inertia}.get(base, "-")  # fmt: skip


def plot_sweep_multi(result: Any, *, path: str | Path, title: str = "") -> Path:
    """Write the figure of ``result`` (a :class:`~frictobs.sweep.multi_results.MultiSweepResult`)
    to ``path`` (module docstring); the file's suffix chooses the format."""
    from matplotlib.ticker import MaxNLocator

    from frictobs.model.multi_units import output_units

    plant, cols, s = result.plant, result.columns, result.summary
    labels = result.labels
    x_label = labels[0]
    x = np.asarray(cols[x_label], dtype=float)
    order = np.argsort(x, kind="stable")
    designed = np.isin(cols["status"].astype(str), _CERTIFIED)
    simulated = int(np.sum(np.isfinite(np.asarray(cols["final_position_error"], dtype=float))))
    line = "-" if result.draws is None and len(labels) == 1 else "none"
    fig = new_figure(7.5, 9.5)
    ax_y = fig.add_subplot(4, 1, 1)
    ax_b, ax_st, ax_sl = (fig.add_subplot(4, 1, k, sharex=ax_y) for k in (2, 3, 4))
    units = output_units(plant)
    common = {u.position if u is not None else None for u in units}
    shared = common.pop() if len(common) == 1 else None
    for j in range(plant.m):
        y = np.abs(np.asarray(cols[f"final_y[{j + 1}]"], dtype=float))
        y[np.asarray(cols["diverged"], dtype=float) == 1.0] = np.nan
        own = units[j].position if units[j] is not None else "units of y"
        unit = "" if shared is not None else f" [{own}]"
        ax_y.semilogy(x[order], np.maximum(y, _FLOOR)[order], marker="o", ls=line, ms=4, lw=1,
                      label=f"|y_{j + 1}(T)|{unit}")  # fmt: skip
    tol_unit = shared or "units of y"
    ax_y.axhline(s.tolerance, color="tab:green", ls="--", label=f"tolerance {s.tolerance:.3g} {tol_unit}")
    ax_y.set_ylabel(f"final |y_j(T)| [{tol_unit}]\n(simulated)")
    beta = np.asarray(cols["beta"], dtype=float)
    certified = f"certified beta (proven), {int(np.sum(designed))} of {len(designed)} runs"
    ax_b.plot(x[order][designed[order]], beta[order][designed[order]], marker="o", ls=line, ms=4, lw=1,
              color="tab:blue", label=certified)  # fmt: skip
    if (~designed).any():
        proven = all(str(r).startswith("proven") for r in np.asarray(cols["reason"])[~designed])
        why = "proven: none exists" if proven else "the solver's answer, not a proof"
        ax_b.plot(x[~designed], np.zeros(int(np.sum(~designed))), "rx", ms=8, clip_on=False,
                  label=f"no certificate ({why})")  # fmt: skip
    top = float(np.nanmax(beta, initial=0.0)) if designed.any() else 1.0
    ax_b.set_ylim(0.0, 1.12 * top if top > 0 else 1.0)
    ax_b.set_ylabel("decay rate beta [1/s]")
    markers = "osD^v<>"
    for ax, kind in ((ax_st, "stick"), (ax_sl, "slip")):
        top = 1.0
        for i in range(plant.p):  # nested hollow markers: coinciding counts stay visible
            ev = np.asarray(cols[f"{kind}_events[{i + 1}]"], dtype=float)
            top = max(top, float(np.nanmax(ev, initial=0.0)))
            ax.plot(x[order], ev[order], marker=markers[i % len(markers)], ls=line, lw=1, color=f"C{i}",
                    ms=max(3.0, 10.0 - 2.5 * i), fillstyle="none", label=f"element {i + 1}")  # fmt: skip
        ax.set_ylabel(f"{kind} events\nper run (simulated)")
        ax.yaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_ylim(-0.3, top + 0.3)
    unit = parameter_unit(plant, x_label)
    what = "drawn" if result.draws is not None else "varied"
    others = labels[1:]
    xlab = f"{x_label} [{unit}] ({what}" + (f"; also {what}: {', '.join(others)}" if others else "") + ")"
    for ax in (ax_y, ax_b, ax_st, ax_sl):
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    ax_sl.set_xlabel(xlab)
    kind = "grid" if result.draws is None else f"Monte Carlo (seed {result.draws.seed})"
    head = title or f"frictobs sweep of {plant.name} (p = {plant.p}), {kind}"
    within = f"{s.within} of {simulated} simulated runs within {s.tolerance:.3g} {tol_unit}"
    fig.suptitle(f"{head}\n{within}", fontsize=10)
    return save_figure(fig, path)
