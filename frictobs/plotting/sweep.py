"""Figures of a sweep: a heat map for a 2-D grid, a curve for a 1-D grid, histograms otherwise.

Every figure shows the final-window error ``max |y|`` over the final window [rad] on a log
scale, the tolerance, and (grids) the nominal point; histograms stack the runs by verdict, and
the second histogram gives the frequency [Hz] of the runs that oscillate (limit cycle, else
hunting).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from frictobs.model.units import units_of
from frictobs.plotting.figures import new_figure, save_figure
from frictobs.sweep.task import VERDICTS

__all__ = ["plot_sweep"]

_COLOURS = {
    "diverged": "black", "limit cycle": "tab:red", "hunting": "tab:orange", "at rest": "tab:blue",
    "sliding": "tab:purple",
}  # fmt: skip
_FLOOR = 1e-12  # rad, the smallest error drawn on the log axes


def _errors(result: Any) -> np.ndarray:
    err = np.asarray(result.columns["final_window_error"], dtype=float).copy()
    err[np.asarray(result.columns["diverged"], dtype=bool) | ~np.isfinite(err)] = np.nan
    return np.maximum(err, _FLOOR)


def plot_sweep(result: Any, *, path: str | Path, title: str = "", units: str = "rotary") -> Path:
    """Write the figure of ``result`` (a :class:`~frictobs.sweep.SweepResult`) to ``path``; the
    errors are labelled in the plant's ``units`` (:mod:`frictobs.model.units`)."""
    spec, summary = result.spec, result.summary
    y = units_of(units).position
    tol = summary.tolerance
    nominal = {} if summary.margin is None else summary.margin.nominal
    head = title or "frictobs sweep"
    head += f": {summary.within} of {summary.runs} runs within {tol:.3g} {y}"
    if len(spec.axes) == 2:
        fig = new_figure(7.0, 5.2)
        _heat_map(fig.add_subplot(1, 1, 1), result, nominal, tol, y)
    elif len(spec.axes) == 1:
        fig = new_figure(7.5, 4.6)
        _curve(fig.add_subplot(1, 1, 1), result, nominal, tol, y)
    else:
        fig = new_figure(10.0, 4.2)
        _histograms(fig, result, tol, y)
    fig.suptitle(head, fontsize=10)
    return save_figure(fig, path)


def _heat_map(ax: Any, result: Any, nominal: dict, tol: float, y: str) -> None:
    from matplotlib.colors import LogNorm

    a, b = result.spec.axes
    err = _errors(result).reshape(a.count, b.count)
    va, vb = a.values, b.values
    finite = err[np.isfinite(err)]
    lo = float(finite.min()) if finite.size else tol / 10
    hi = float(finite.max()) if finite.size else tol * 10
    norm = LogNorm(vmin=min(lo, tol / 10), vmax=max(hi, tol * 10))
    mesh = ax.pcolormesh(vb, va, np.ma.masked_invalid(err), shading="nearest", cmap="viridis", norm=norm)
    cbar = ax.figure.colorbar(mesh, ax=ax)
    cbar.set_label(f"final-window error max |y| [{y}]")
    cbar.ax.axhline(tol, color="white", lw=2)
    ok = np.asarray(result.columns["within"], dtype=bool).reshape(a.count, b.count)
    da = (va[1] - va[0]) if a.count > 1 else 1.0
    db = (vb[1] - vb[0]) if b.count > 1 else 1.0
    from matplotlib.patches import Rectangle

    for i, k in zip(*np.nonzero(ok), strict=True):  # outline the cells within the tolerance
        ax.add_patch(Rectangle((vb[k] - db / 2, va[i] - da / 2), db, da, fill=False, ec="white", lw=1.2))
    bad = np.isnan(err)
    if bad.any():
        I, K = np.nonzero(bad)
        ax.plot(vb[K], va[I], "kx", ms=8, label="diverged")
    ii, kk = np.nonzero(ok)
    ax.plot(vb[kk], va[ii], "w.", ms=4, label=f"within {tol:.3g} {y}")
    if nominal.get(a.name) is not None and nominal.get(b.name) is not None:
        ax.plot([nominal[b.name]], [nominal[a.name]], "r*", ms=14, label="nominal")
    ax.set_xlabel(b.name)
    ax.set_ylabel(a.name)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=3, fontsize=8, frameon=False)


def _curve(ax: Any, result: Any, nominal: dict, tol: float, y: str) -> None:
    (a,) = result.spec.axes
    err = _errors(result)
    v = a.values
    ax.semilogy(v, err, "-", color="0.6", lw=1)
    verdicts = result.columns["verdict"]
    for name in VERDICTS:
        sel = verdicts == name
        if sel.any():
            ax.semilogy(v[sel], err[sel], "o", color=_COLOURS[name], label=name)
    ax.axhline(tol, color="tab:green", ls="--", label=f"tolerance {tol:.3g} {y}")
    m = result.summary.margin
    if m is not None and m.defined and m.low.get(a.name) is not None:
        ax.axvspan(m.low[a.name], m.high[a.name], color="tab:green", alpha=0.12, label="margin")
    if nominal.get(a.name) is not None:
        ax.axvline(nominal[a.name], color="red", ls=":", label="nominal")
    ax.set_xlabel(a.name)
    ax.set_ylabel(f"final-window error max |y| [{y}]")
    ax.legend(fontsize=8)
    ax.grid(True, which="both", alpha=0.3)


def _histograms(fig: Any, result: Any, tol: float, y: str) -> None:
    err = _errors(result)
    verdicts = result.columns["verdict"]
    finite = err[np.isfinite(err)]
    ax = fig.add_subplot(1, 2, 1)
    if finite.size:
        lo, hi = np.log10(min(finite.min(), tol)) - 0.1, np.log10(max(finite.max(), tol)) + 0.1
        bins = np.logspace(lo, hi, 31)
        data = [err[(verdicts == v) & np.isfinite(err)] for v in VERDICTS]
        used = [(d, v) for d, v in zip(data, VERDICTS, strict=True) if d.size]
        ax.hist([d for d, _ in used], bins=bins, stacked=True, color=[_COLOURS[v] for _, v in used],
                label=[v for _, v in used])  # fmt: skip
        ax.set_xscale("log")
    ax.axvline(tol, color="tab:green", ls="--", label=f"tolerance {tol:.3g} {y}")
    ax.set_xlabel(f"final-window error max |y| [{y}]")
    ax.set_ylabel("runs")
    ax.legend(fontsize=8)
    ax2 = fig.add_subplot(1, 2, 2)
    lc = np.asarray(result.columns["limit_cycle_frequency"], dtype=float)
    hunt = np.asarray(result.columns["hunting_frequency"], dtype=float)
    freq = np.where(np.isfinite(lc), lc, hunt)  # a run's oscillation: its limit cycle, else its hunting
    used = [(freq[(verdicts == v) & np.isfinite(freq)], v) for v in ("limit cycle", "hunting")]
    used = [(d, v) for d, v in used if d.size]
    if used:
        ax2.hist([d for d, _ in used], bins=30, stacked=True, color=[_COLOURS[v] for _, v in used],
                 label=[v for _, v in used])  # fmt: skip
        ax2.legend(fontsize=8)
    else:
        ax2.text(0.5, 0.5, "no run oscillates", ha="center", va="center", transform=ax2.transAxes)
    ax2.set_xlabel("oscillation frequency [Hz] (limit cycle or hunting)")
    ax2.set_ylabel("runs")
