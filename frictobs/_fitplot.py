"""Figure of a friction fit: data and fitted curve like the paper's Fig. 3, and residuals.

matplotlib is imported inside :func:`plot_fit` only, and the figure is drawn on an Agg
canvas without pyplot, so no global backend state is touched.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from .identify import FrictionFit

__all__ = ["plot_fit"]


def plot_fit(fit: FrictionFit, *, path: str | Path | None = None, dpi: int = 150) -> Figure:
    """Draw measured torques and the fitted model of eq. (28)-(30) with viscous terms.

    The upper panel shows torque [N m] over velocity [rad/s] as in Fig. 3 (dots: data,
    line: fit); the lower one the residuals (measured minus fitted) of both branches over
    a logarithmic speed axis, where the Stribeck region near v = 0 is visible.

    Parameters
    ----------
    fit : FrictionFit
        Result of :func:`frictobs.identify.fit_friction`.
    path : str or Path, optional
        If given, the figure is saved there (format from the suffix, e.g. ``.png``).
    dpi : int
        Resolution of the saved figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    v, tau = fit.velocity, fit.torque
    fig = Figure(figsize=(6.4, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax, axr = fig.subplots(2, 1, height_ratios=[3, 1.4])
    model = fit.model
    for side, sign in (("positive", 1.0), ("negative", -1.0)):
        mask = v * sign > 0
        s_max = float(np.abs(v[mask]).max())
        s = np.concatenate(([0.0], np.geomspace(1e-4 * s_max, s_max, 400)))
        curve_v = sign * s
        curve_t = sign * getattr(model, side).magnitude(s)
        ax.plot(
            curve_v, curve_t, "-", color="C0", lw=1.6, label="fitted curve (eq. 28-31)" if sign > 0 else None
        )
    ax.plot(v, tau, ".", color="k", ms=4, label="measurement data")
    ax.axhline(0.0, color="0.8", lw=0.6, zorder=0)
    ax.axvline(0.0, color="0.8", lw=0.6, zorder=0)
    ax.set_xlabel("velocity [rad/s]")
    ax.set_ylabel("torque [N m]")
    p, n = fit.positive.branch, fit.negative.branch
    ax.set_title(
        f"Friction curve, {fit.form} form, {fit.loss} loss\n"
        f"v > 0: Fs {p.Fs:.3g}, Fc {p.Fc:.3g} N m, vs {p.vs:.3g} rad/s;  "
        f"v < 0: Fs {n.Fs:.3g}, Fc {n.Fc:.3g} N m, vs {n.vs:.3g} rad/s\n"
        f"lambda = {fit.sector_constant:.4g} +/- {fit.sector_constant_se:.2g} N m s/rad",
        fontsize=8,
    )
    ax.legend(loc="upper left", fontsize=8)
    residual = tau - fit.predict(v)
    pos = v > 0
    axr.plot(v[pos], residual[pos], "o", color="C1", ms=3, label="v > 0")
    axr.plot(-v[~pos], residual[~pos], "s", color="C2", ms=3, mfc="none", label="v < 0")
    axr.axhline(0.0, color="C0", lw=1.0)
    axr.set_xscale("log")
    axr.set_xlabel("speed |v| [rad/s]")
    axr.set_ylabel("residual [N m]")
    axr.legend(loc="best", fontsize=7)
    if path is not None:
        fig.savefig(path, dpi=dpi)
    return fig
