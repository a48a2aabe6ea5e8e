"""The figure of a trade-off curve: beta against each cost, the Pareto front, the knee."""

from __future__ import annotations

from pathlib import Path

from frictobs.analysis.tradeoff import Tradeoff
from frictobs.model.units import ROTARY, Units, units_of
from frictobs.plotting.figures import new_figure, save_figure

__all__ = ["PANELS", "panels", "plot_tradeoff"]


def panels(units: Units = ROTARY) -> tuple[tuple[str, str, bool], ...]:
    """(attribute, axis label, log scale) of the panels, in order, labelled in ``units``."""
    y, v, f = units.position, units.velocity, units.force
    return (
        ("gamma", f"noise gain gamma [{v} per {y}]", True),
        ("alpha", "overshoot alpha of eq. (15) [-]", True),
        ("t_1pct", "certified 1 % time ln(100 alpha)/beta [s]", True),
        ("max_L", "max |L| [1/s, 1/s^2]", True),
        ("noise_rms", f"predicted noise RMS of s [{v}]", True),
        ("peak_torque", f"peak {units.force_noun}, Fig. 4 run [{f}]", False),
    )


#: The panels of a rotary plant.
PANELS = panels()


def plot_tradeoff(curve: Tradeoff, path: str | Path | None = None, *, title: str = ""):
    """Six panels (those with data): beta [1/s] against each cost, every design as a dot, the
    Pareto front (beta against gamma) as a line, the knee circled, Table II as a star.
    Returns the figure; writes it to ``path`` (atomically) when given."""
    first = next((p.design for p in curve.points if p.design is not None), None)
    table = panels(units_of(None if first is None else first.plant.units))
    shown = [p for p in table if any(getattr(pt, p[0]) is not None for pt in curve.points)]
    cols = 3 if len(shown) > 4 else 2
    rows = -(-len(shown) // cols)
    fig = new_figure(4.2 * cols, 3.4 * rows)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    pts = curve.points
    front = [pts[i] for i in curve.front]
    knee = curve.knee_point
    for ax, (attr, label, log) in zip(axes, shown, strict=False):
        ax.plot([getattr(p, attr) for p in pts], [p.beta for p in pts], "o", color="0.6", ms=4,
                label="designs")  # fmt: skip
        fx = [(getattr(p, attr), p.beta) for p in front if getattr(p, attr) is not None]
        if fx:
            fx.sort(key=lambda xy: xy[1])  # along the curve, by beta
            front_label = "Pareto front (beta vs gamma), by beta"
            ax.plot(*zip(*fx, strict=True), "-", color="tab:blue", lw=1.2, label=front_label)
        if knee is not None and getattr(knee, attr) is not None:
            ax.plot(getattr(knee, attr), knee.beta, "o", mfc="none", mec="tab:red", ms=11, mew=2,
                    label=f"knee ({knee.label})")  # fmt: skip
        nom = curve.nominal
        if nom is not None and getattr(nom, attr) is not None:
            ax.plot(getattr(nom, attr), nom.beta, "*", color="tab:green", ms=12, label="Table II gains")
        if log:
            ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(label)
        ax.set_ylabel("decay rate beta [1/s]")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7, loc="best", framealpha=0.85)
    for ax in axes[len(shown) :]:
        ax.set_visible(False)
    where = "" if curve.rate is None else f", sampled at {curve.rate:g} Hz"
    fig.suptitle(title or f"decay rate against its costs ({len(pts)} certified designs{where})")
    if path is not None:
        save_figure(fig, path)
    return fig
