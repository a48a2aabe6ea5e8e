"""The figure of a trade-off curve: beta against each cost, the Pareto front, the knee."""

from __future__ import annotations

from pathlib import Path

from frictobs.analysis.tradeoff import Tradeoff
from frictobs.plotting.figures import new_figure, save_figure

__all__ = ["plot_tradeoff"]

#: (attribute, axis label, log scale) of the panels, in order.
PANELS = (
    ("gamma", "noise gain gamma [rad/s per rad]", True),
    ("alpha", "overshoot alpha of eq. (15) [-]", True),
    ("t_1pct", "certified 1 % time ln(100 alpha)/beta [s]", True),
    ("max_L", "max |L| [1/s, 1/s^2]", True),
    ("noise_rms", "predicted noise RMS of s [rad/s]", True),
    ("peak_torque", "peak torque, Fig. 4 run [N m]", False),
)


def plot_tradeoff(curve: Tradeoff, path: str | Path | None = None, *, title: str = ""):
    """Six panels (those with data): beta [1/s] against each cost, every design as a dot, the
    Pareto front (beta against gamma) as a line, the knee circled, Table II as a star.
    Returns the figure; writes it to ``path`` (atomically) when given."""
    panels = [p for p in PANELS if any(getattr(pt, p[0]) is not None for pt in curve.points)]
    cols = 3 if len(panels) > 4 else 2
    rows = -(-len(panels) // cols)
    fig = new_figure(4.2 * cols, 3.4 * rows)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    pts = curve.points
    front = [pts[i] for i in curve.front]
    knee = curve.knee_point
    for ax, (attr, label, log) in zip(axes, panels, strict=False):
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
    for ax in axes[len(panels) :]:
        ax.set_visible(False)
    where = "" if curve.rate is None else f", sampled at {curve.rate:g} Hz"
    fig.suptitle(title or f"decay rate against its costs ({len(pts)} certified designs{where})")
    if path is not None:
        save_figure(fig, path)
    return fig
