"""The figure of a p-element trade-off curve: beta against gamma (and each element's gain
gamma_i), alpha, the 1 % time and max |L|, the Pareto front and the knee."""

from __future__ import annotations

import math
from pathlib import Path

from frictobs.analysis.tradeoff_multi import MultiTradeoff
from frictobs.plotting.figures import new_figure, save_figure

__all__ = ["plot_tradeoff_multi"]

#: (attribute, axis label) of the panels after the first (beta against gamma and the gamma_i).
_PANELS = (
    ("alpha", "overshoot alpha of eq. (15) [-]"),
    ("t_1pct", "certified 1 % time ln(100 alpha)/beta [s]"),
    ("max_L", "max |L_ij|"),
)


def _minor(value: float, _pos: int) -> str:
    """The label of a minor tick of a log axis: 2 and 5 times a power of ten, the others none."""
    if value <= 0:
        return ""
    mantissa = value / 10 ** math.floor(math.log10(value) + 1e-9)
    return f"{value:g}" if round(mantissa, 6) in (2.0, 5.0) else ""


def plot_tradeoff_multi(curve: MultiTradeoff, path: str | Path | None = None, *, title: str = ""):
    """Four panels, beta [1/s] (log) against: gamma with each element's gamma_i (the noise
    reaching friction i; in the plant's units, :func:`frictobs.model.multi_units.noise_gain_unit`),
    alpha, t_1% and max |L_ij|; every design a dot, the Pareto front (beta against gamma) a line,
    the knee circled. Returns the figure; writes it to ``path`` (atomically) when given."""
    from matplotlib.ticker import FuncFormatter

    fig = new_figure(8.4, 7.2)
    axes = fig.subplots(2, 2, squeeze=False).ravel()
    pts = curve.points
    betas = [p.beta for p in pts]
    front = sorted((pts[i] for i in curve.front), key=lambda p: p.beta)
    knee = curve.knee_point
    unsettled = [] if curve.rate is None else [pt for pt in pts if pt.sampled != "ok"]
    ax = axes[0]
    markers = ("v", "^", "s", "D", "P", "X")
    for i in range(curve.plant.p):
        ax.plot([p.element_gains[i] for p in pts], betas, markers[i % len(markers)], ms=4, mfc="none",
                label=f"gamma_{i + 1} (friction {i + 1})")  # fmt: skip
    from frictobs.model.multi_units import noise_gain_unit

    gamma = ("gamma", f"noise gain gamma [{noise_gain_unit(curve.plant)}]")  # m/s per m on a linear plant
    for k, (attr, label) in enumerate((gamma, *_PANELS)):
        ax = axes[k]
        ax.plot([getattr(p, attr) for p in pts], betas, "o", color="0.45", ms=4, label="designs (gamma)"
                if k == 0 else "designs")  # fmt: skip
        if unsettled:  # at a rate: the designs whose runs do not settle are off the front
            ax.plot([getattr(p, attr) for p in unsettled], [p.beta for p in unsettled], "x", color="tab:red",
                    ms=7, label=f"runs do not settle at {curve.rate:g} Hz (simulated)")  # fmt: skip
        if front:
            ax.plot([getattr(p, attr) for p in front], [p.beta for p in front], "-", color="tab:blue", lw=1.2,
                    label="Pareto front (beta vs gamma), by beta")  # fmt: skip
        if knee is not None:
            ax.plot(getattr(knee, attr), knee.beta, "o", mfc="none", mec="tab:red", ms=11, mew=2,
                    label=f"knee ({knee.label})")  # fmt: skip
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.xaxis.set_minor_formatter(FuncFormatter(_minor))  # 2 and 5 only: the others collide
        ax.set_xlabel(label)
        ax.set_ylabel("decay rate beta [1/s]")
        ax.grid(True, which="both", alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=3, fontsize=8, frameon=False)
    p = curve.plant.p
    at = "" if curve.rate is None else f"\nthe front among the designs whose runs settle at {curve.rate:g} Hz"
    head = f"{curve.plant.name}: decay rate against its costs ({len(pts)} certified designs, p = {p}){at}"
    fig.suptitle(title or head)
    if path is not None:
        save_figure(fig, path)
    return fig
