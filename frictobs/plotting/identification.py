"""Friction figures like the paper's Fig. 3: a friction curve with its stiction interval, and
the data and fitted curve of eq. (31) with their residuals.

matplotlib is imported inside the functions, and figures are drawn on an Agg canvas without
pyplot, so no global backend state is touched. A figure is written atomically (a temporary
file next to the target, then a rename): a failed write leaves a previous file as it was and
raises :class:`~frictobs.errors.InputError`.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from frictobs.errors import InputError
from frictobs.identification.data import FrictionData
from frictobs.model.friction import FrictionModel
from frictobs.model.units import units_of
from frictobs.plotting.figures import new_figure as _figure
from frictobs.plotting.figures import save_figure

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

    from frictobs.identification.results import FrictionFit

__all__ = ["plot_fit", "plot_friction", "save_figure"]


def _points(data: Any) -> np.ndarray | None:
    if data is None:
        return None
    if isinstance(data, FrictionData):
        return data.points()
    try:
        pts = np.asarray(data, dtype=float)
    except (TypeError, ValueError):
        raise InputError("data must be a FrictionData or (K, 2) velocity/torque pairs") from None
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise InputError(f"data must be (K, 2) velocity/torque pairs, received shape {pts.shape}")
    return pts


def _draw_friction(
    ax: Any, model: FrictionModel, extra_viscous: float, vmax: float, pts: np.ndarray | None, *, legend: bool
) -> None:
    """Branches, Coulomb levels, the stiction interval and the data on ``ax`` over [-vmax, vmax]."""
    v = np.geomspace(vmax * 1e-4, vmax, 800)
    fp = model.force(v) + extra_viscous * v
    fn = model.force(-v) - extra_viscous * v
    lo, hi = model.force_set(0.0)
    if pts is not None:
        inside = np.abs(pts[:, 0]) <= vmax
        ax.plot(pts[inside, 0], pts[inside, 1], ".", color="0.3", ms=4, label="measurement", zorder=3)
    ax.plot(v, fp, color="C0", lw=1.6, label="model F(v)")
    neg = "C0" if model.is_symmetric else "C3"
    ax.plot(-v, fn, color=neg, lw=1.6, label=None if model.is_symmetric else "model F(v), v < 0")
    ax.plot([0.0, 0.0], [lo, hi], color="C2", lw=3.0, solid_capstyle="butt", label="stiction [-Fs-, Fs+]")
    ax.plot([0.0, 0.0], [lo, hi], "_", color="C2", ms=12, mew=2)
    ax.hlines([model.positive.Fc], 0.0, vmax, colors="C0", linestyles=":", lw=0.9, label="Coulomb levels")
    ax.hlines([-model.negative.Fc], -vmax, 0.0, colors=neg, linestyles=":", lw=0.9)
    ax.axhline(0.0, color="0.6", lw=0.5, zorder=0)
    ax.axvline(0.0, color="0.6", lw=0.5, zorder=0)
    span = max(hi - lo, 1e-12)
    ax.set_xlim(-1.05 * vmax, 1.05 * vmax)
    ax.set_ylim(min(lo, float(fn.min())) - 0.12 * span, max(hi, float(fp.max())) + 0.12 * span)
    ax.grid(True, lw=0.3)
    if legend:
        ax.legend(loc="upper left", fontsize="small")


def plot_friction(
    model: FrictionModel,
    *,
    extra_viscous: float = 0.0,
    vmax: float | None = None,
    data: Any = None,
    path: str | Path | None = None,
    title: str | None = None,
    units: str = "rotary",
) -> Figure:
    """Fig. 3-like friction curve F(v) (eq. 28-30), with the stiction interval [-Fs-, Fs+] at v = 0.

    The branches are drawn separately (they may differ, eq. 29 and 30), with their Coulomb
    levels +Fc+ and -Fc- dotted and the static levels marked at v = 0, where F is the whole
    interval [-Fs-, Fs+] (eq. 28; Remark 2). The title gives lambda of each branch (eq. 6/7).

    Parameters
    ----------
    model : FrictionModel
        The friction element (eq. 1, 28-30).
    extra_viscous : float
        Viscous coefficient added to the curve [N m s/rad], e.g. the part the plant's A
        holds, to draw the total friction torque as measured.
    vmax : float, optional
        Velocity range [-vmax, vmax] [rad/s]; default the range of ``data``, else 10 times
        the larger Stribeck velocity.
    data : FrictionData or (K, 2) array_like, optional
        Measured (velocity, torque) points drawn as dots (Fig. 3: measurement data).
    path : str or Path, optional
        Write the figure there (atomically).
    title : str, optional
    units : {"rotary", "linear"}
        The axis labels' system of units (:mod:`frictobs.model.units`).

    Returns
    -------
    matplotlib.figure.Figure
    """
    if not isinstance(model, FrictionModel):
        raise InputError(f"plot_friction needs a FrictionModel, received {type(model).__name__}")
    pts = _points(data)
    u = units_of(units)
    if vmax is None:
        if pts is not None and pts.size and np.abs(pts[:, 0]).max() > 0:
            vmax = float(np.abs(pts[:, 0]).max())
        else:
            vmax = 10.0 * max(model.positive.vs, model.negative.vs)
    vmax = float(vmax)
    if not np.isfinite(vmax) or vmax <= 0:
        raise InputError(f"vmax must be a positive number, received {vmax}")
    fig = _figure(6.4, 4.8)
    ax = fig.subplots()
    _draw_friction(ax, model, extra_viscous, vmax, pts, legend=True)
    lo, hi = model.force_set(0.0)
    ax.annotate(f"Fs+ = {hi:.3g}", (0.0, hi), xytext=(6, 3), textcoords="offset points", fontsize=8)
    ax.annotate(
        f"-Fs- = {lo:.3g}", (0.0, lo), xytext=(-6, -11), textcoords="offset points", fontsize=8, ha="right"
    )
    vs_max = max(model.positive.vs, model.negative.vs)
    if vmax > 20.0 * vs_max:
        # the Stribeck region is a sliver at this scale: show |v| <= 5 vs enlarged
        inset = ax.inset_axes((0.6, 0.07, 0.37, 0.36))
        _draw_friction(inset, model, extra_viscous, 5.0 * vs_max, pts, legend=False)
        inset.set_title(f"|v| <= {5.0 * vs_max:.3g} {u.velocity}", fontsize=7)
        inset.tick_params(labelsize=6)
    ax.set_xlabel(f"velocity v [{u.velocity}]")
    ax.set_ylabel(f"friction {u.force_noun} [{u.force}]")
    lam_p, lam_n = model.positive.sector_constant(), model.negative.sector_constant()
    what = "friction element" if extra_viscous else "model"
    lines = [title or "friction curve (set-valued at v = 0, eq. 28)"]
    if model.is_symmetric:
        lines.append(f"lambda = {lam_p:.4g} {u.viscous} ({what}, eq. 6/7)")
    else:
        lines.append(f"lambda+ = {lam_p:.4g}, lambda- = {lam_n:.4g} {u.viscous} ({what}, eq. 6/7)")
    if extra_viscous:
        lines.append(f"curve includes the viscous term {extra_viscous:.4g} {u.viscous} that A holds")
    ax.set_title("\n".join(lines), fontsize=9)
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_fit(fit: FrictionFit, *, path: str | Path | None = None, dpi: int = 150) -> Figure:
    """Draw measured torques and the fitted model of eq. (28)-(30) with viscous terms.

    The upper panel shows torque [N m] over velocity [rad/s] as in Fig. 3 (dots: data,
    line: fit); the lower one the residuals (measured minus fitted) of both branches over
    a logarithmic speed axis, where the Stribeck region near v = 0 is visible. A fit that
    is not identifiable says so in the title.

    Parameters
    ----------
    fit : FrictionFit
        Result of :func:`frictobs.identification.fit_friction`.
    path : str or Path, optional
        If given, the figure is saved there (format from the suffix, e.g. ``.png``).
    dpi : int
        Resolution of the saved figure.

    Returns
    -------
    matplotlib.figure.Figure
    """
    v, tau = fit.velocity, fit.torque
    u = units_of(getattr(fit, "units", "rotary"))
    fig = _figure(6.4, 6.0)
    ax, axr = fig.subplots(2, 1, height_ratios=[3, 1.4])
    model = fit.model
    for side, sign in (("positive", 1.0), ("negative", -1.0)):
        mask = v * sign > 0
        s_max = float(np.abs(v[mask]).max())
        s = np.concatenate(([0.0], np.geomspace(1e-4 * s_max, s_max, 400)))
        curve_t = sign * getattr(model, side).magnitude(s)
        label = "fitted curve (eq. 28-31)" if sign > 0 else None
        ax.plot(sign * s, curve_t, "-", color="C0", lw=1.6, label=label)
    ax.plot(v, tau, ".", color="k", ms=4, label="measurement data")
    ax.axhline(0.0, color="0.8", lw=0.6, zorder=0)
    ax.axvline(0.0, color="0.8", lw=0.6, zorder=0)
    ax.set_xlabel(f"velocity [{u.velocity}]")
    ax.set_ylabel(f"{u.force_noun} [{u.force}]")
    p, n = fit.positive.branch, fit.negative.branch
    verdict = "" if fit.identifiable else "\nNOT IDENTIFIED by these data (see the warnings)"
    choice = " (F-test)" if getattr(fit, "model_choice", None) is not None else ""
    ax.set_title(
        f"Friction curve, {fit.form} form, {fit.loss} loss, delta {p.delta:.3g} / {n.delta:.3g}"
        f"{' free' if fit.free_delta else ' fixed'}{choice}\n"
        f"v > 0: Fs {p.Fs:.3g}, Fc {p.Fc:.3g} {u.force}, vs {p.vs:.3g} {u.velocity}\n"
        f"v < 0: Fs {n.Fs:.3g}, Fc {n.Fc:.3g} {u.force}, vs {n.vs:.3g} {u.velocity}\n"
        f"lambda = {fit.sector_constant:.4g} +/- {fit.sector_constant_se:.2g} {u.viscous}{verdict}",
        fontsize=8,
        color="k" if fit.identifiable else "C3",
    )
    ax.legend(loc="upper left", fontsize=8)
    residual = tau - fit.predict(v)
    pos = v > 0
    axr.plot(v[pos], residual[pos], "o", color="C1", ms=3, label="v > 0")
    axr.plot(-v[~pos], residual[~pos], "s", color="C2", ms=3, mfc="none", label="v < 0")
    flagged = getattr(fit, "outliers", ())
    if flagged:  # the points the residual check flagged, circled where they are drawn
        at = [int(np.argmin(np.abs(v - o.velocity))) for o in flagged]
        axr.plot(np.abs(v[at]), residual[at], "o", ms=9, mfc="none", color="C3",
                 label=f"outlier ({len(flagged)}; see soft_l1 in the warnings)")  # fmt: skip
    axr.axhline(0.0, color="C0", lw=1.0)
    axr.set_xscale("log")
    axr.set_xlabel(f"speed |v| [{u.velocity}]")
    axr.set_ylabel(f"residual [{u.force}]")
    axr.legend(loc="best", fontsize=7)
    if path is not None:
        save_figure(fig, path, dpi=dpi)
    return fig
