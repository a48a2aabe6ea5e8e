"""Figures of a simulation: Fig. 4-like responses and the observer error against eq. (15).

matplotlib is imported inside the functions; figures are :class:`matplotlib.figure.Figure`
objects on the Agg canvas (no pyplot, no global backend, no window). Each function returns the
figure and, with ``path``, writes it atomically (format from the suffix: .png, .pdf, .svg): a
failed write leaves a previous file as it was.
"""

from __future__ import annotations

import itertools
import textwrap
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from frictobs.errors import InputError
from frictobs.model.units import Units, units_of
from frictobs.plotting.figures import new_figure as _figure
from frictobs.plotting.figures import save_figure as save
from frictobs.simulation.results import SimulationResult
from frictobs.simulation.text import num

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["plot_envelope", "plot_response", "plot_tracking", "save"]


def _units(r: SimulationResult) -> Units:
    return units_of(getattr(r.setup, "units", "rotary"))


def _label(r: SimulationResult) -> str:
    s = r.setup
    if not s.compensation:
        return "without compensation"
    parts = [f"c = {s.compensation_gain:g}"] if s.compensation_gain != 1 else []
    if s.deadzone > 0:
        parts.append(f"dead-zone {s.deadzone:g} {_units(r).velocity}")
    extra = ", ".join(parts)
    return "with compensation" + (f" ({extra})" if extra else "")


def _mode(r: SimulationResult) -> str:
    s = r.setup
    mode = "continuous time" if s.rate is None else f"sampled at {s.rate:g} Hz"
    y = _units(r).position
    if s.quantum > 0:
        mode += f", quantum {num(s.quantum, '.3g')} {y}"
    if s.noise > 0:
        mode += f", noise {s.noise:g} {y}"
    return mode


def _title(r: SimulationResult, lines: list[str]) -> str:
    """The plant (marked when uncertified or diverged) and ``lines``, wrapped to the figure."""
    head = r.setup.plant
    if r.metrics.diverged:
        head = f"DIVERGED at t = {num(r.metrics.diverged_at)} s: {head}"
    if r.setup.uncertified:
        head = f"UNCERTIFIED design: {head}"
    return "\n".join(textwrap.fill(line, 90) for line in [head, *lines])


#: At most this many points per drawn line: longer series are reduced to the minimum and the
#: maximum of equal buckets, which keeps every swing visible at a bounded cost in memory.
MAX_POINTS = 20_000


def _reduce(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t, y) with at most about MAX_POINTS points: per bucket its first time, the minimum and
    the maximum of y in time order (NaN where the bucket has none)."""
    if t.size <= MAX_POINTS:
        return t, y
    buckets = MAX_POINTS // 2
    edges = np.linspace(0, t.size, buckets + 1).astype(int)
    tt, yy = [], []
    for a, b in itertools.pairwise(edges):
        seg = y[a:b]
        if not np.any(np.isfinite(seg)):
            tt += [t[a]]
            yy += [np.nan]
            continue
        i, j = int(np.nanargmin(seg)), int(np.nanargmax(seg))
        for k in sorted({i, j}):
            tt.append(t[a + k])
            yy.append(seg[k])
    return np.asarray(tt), np.asarray(yy)


def _check(runs: list) -> None:
    for r in runs:
        if not isinstance(r, SimulationResult):
            raise InputError(f"the plot needs SimulationResult objects, received {type(r).__name__}")


def plot_response(
    result: SimulationResult,
    baseline: SimulationResult | None = None,
    *,
    path: str | Path | None = None,
    title: str | None = None,
    labels: tuple[str, str] | None = None,
) -> Figure:
    """Fig. 4-like responses: position, estimated velocity, log |y| and torque against time.

    ``result`` is drawn solid, ``baseline`` (optional) dashed, each labelled by what it is
    (default from its compensation settings). The log panel shows how close y comes to the
    set-point, with the encoder's half count when quantised (hunting and limit cycles show
    there). The title says which run is which, the mode, and marks an uncertified design.
    """
    runs = [result] + ([] if baseline is None else [baseline])
    _check(runs)
    names = list(labels) if labels is not None else [_label(r) for r in runs]
    fig = _figure(7.5, 9.0)
    axes = fig.subplots(4, 1, sharex=True)
    styles = ({"color": "C0", "linestyle": "-"}, {"color": "C3", "linestyle": "--"})
    for r, label, style in zip(runs, names, styles, strict=False):
        ay = np.abs(r.y[:, 0])
        axes[0].plot(*_reduce(r.t, r.y[:, 0]), label=label, **style)
        axes[1].plot(*_reduce(r.t, r.velocity_hat), label=label, **style)
        axes[2].semilogy(*_reduce(r.t, np.where(ay > 0, ay, np.nan)), label=label, **style)
        axes[3].step(*_reduce(r.t, r.u), where="post", label=label, linewidth=0.8, **style)
    q, u = result.setup.quantum, _units(result)
    if q > 0:
        axes[2].axhline(
            q / 2, color="0.4", linewidth=0.8, linestyle=":",
            label=f"half a count ({num(q / 2, '.3g')} {u.position})",
        )  # fmt: skip
    # linear around the late torque level, logarithmic beyond: the start (peak torque) and the
    # small late torques (stiction, hunting) both stay readable
    late = np.concatenate([np.abs(r.u[r.t >= 0.5 * r.t[-1]]) for r in runs])
    late = late[np.isfinite(late)]
    diverged = any(r.metrics.diverged for r in runs)
    if not diverged:
        axes[3].set_yscale("symlog", linthresh=max(2.0 * float(late.max()), 1e-12) if late.size else 1.0)
    axes[0].set_ylabel(f"position y [{u.position}]")
    axes[1].set_ylabel(f"estimated velocity\nE x̂ [{u.velocity}]")
    axes[2].set_ylabel(f"|y| [{u.position}] (log)")
    axes[3].set_ylabel(f"{u.force_noun} u [{u.force}]" + ("" if diverged else "\n(symlog)"))
    axes[3].set_xlabel("time t [s]")
    for ax in axes:
        ax.grid(True, linewidth=0.3)
        if ax is not axes[2]:
            ax.axhline(0.0, color="0.5", linewidth=0.5)
        ax.legend(loc="best", fontsize="x-small")
    if title is None:
        which = f"{names[0]} (solid)" + (f", {names[1]} (dashed)" if baseline is not None else "")
        title = _title(result, [which, _mode(result)])
    fig.suptitle(title, fontsize="medium")
    if path is not None:
        save(fig, path)
    return fig


def _tracking_label(r: SimulationResult) -> str:
    if r.setup.feedback == "difference":
        return "velocity-feedback-only"
    return _label(r)


def plot_tracking(runs: list, *, path: str | Path | None = None, title: str | None = None) -> Figure:
    """Runs that followed one reference: position and reference, tracking error, velocity and
    reference velocity, torque against time (the first run solid, the others dashed/dotted),
    each labelled with its simulated max and RMS tracking error."""
    _check(runs)
    if not runs or any(r.x_ref is None for r in runs):
        raise InputError("plot_tracking needs runs that followed a reference (SimulationResult.x_ref)")
    fig = _figure(7.5, 9.5)
    axes = fig.subplots(4, 1, sharex=True)
    styles = ({"color": "C0", "linestyle": "-"}, {"color": "C3", "linestyle": "--"},
              {"color": "C2", "linestyle": ":"})  # fmt: skip
    first = runs[0]
    axes[0].plot(
        *_reduce(first.t, first.x_ref[:, 0]), color="0.3", linewidth=2.5, alpha=0.4, label="reference"
    )
    axes[2].plot(
        *_reduce(first.t, first.x_ref[:, 1]), color="0.3", linewidth=2.5, alpha=0.4, label="reference"
    )
    u = _units(first)
    for r, style in zip(runs, styles, strict=False):
        t = r.metrics.tracking
        label = (
            f"{_tracking_label(r)}: max {num(t.max_error, '.2e')}, RMS {num(t.rms_error, '.2e')} {u.position}"
        )
        axes[0].plot(*_reduce(r.t, r.x[:, 0]), label=_tracking_label(r), linewidth=0.9, **style)
        axes[1].plot(*_reduce(r.t, r.tracking_error), label=label, linewidth=0.9, **style)
        axes[2].plot(*_reduce(r.t, r.velocity), label=_tracking_label(r), linewidth=0.9, **style)
        axes[3].step(*_reduce(r.t, r.u), where="post", label=_tracking_label(r), linewidth=0.8, **style)
    axes[0].set_ylabel(f"position x1 [{u.position}]")
    axes[1].set_ylabel(f"tracking error\nx1 - p_r [{u.position}]")
    axes[2].set_ylabel(f"velocity x2 [{u.velocity}]")
    axes[3].set_ylabel(f"{u.force_noun} u [{u.force}]")
    axes[3].set_xlabel("time t [s]")
    for ax in axes:
        ax.grid(True, linewidth=0.3)
        ax.axhline(0.0, color="0.5", linewidth=0.5)
        ax.legend(loc="best", fontsize="x-small")
    if title is None:
        ref = first.setup.reference or {}
        title = _title(first, [f"following {ref.get('source') or ref.get('kind')} (simulated)", _mode(first)])
    fig.suptitle(title, fontsize="medium")
    if path is not None:
        save(fig, path)
    return fig


def plot_envelope(
    result: SimulationResult, *, path: str | Path | None = None, title: str | None = None
) -> Figure:
    """The observer error ``|e(t)|`` against the eq. (15) bound ``alpha |e(0)| exp(-beta t)``, log axis.

    ``result`` must carry the envelope constants (a run of
    :func:`frictobs.simulation.simulate_design`, or ``envelope=`` given). When Theorem 1's
    assumptions do not hold for the run, the bound is drawn for reference and the title says
    why it is not guaranteed.
    """
    _check([result])
    m = result.metrics
    if m.alpha is None or m.beta is None:
        raise InputError(
            "the run has no envelope constants: simulate a design (simulate_design, `design` = FILE) "
            "or give envelope=Envelope(alpha, beta)"
        )
    e = np.linalg.norm(result.e, axis=1)
    bound = m.alpha * e[0] * np.exp(-m.beta * result.t)
    fig = _figure(7.0, 4.2)
    ax = fig.subplots()
    ax.semilogy(
        *_reduce(result.t, np.where(e > 0, e, np.nan)), color="C0", label="observer error |e(t)| = |x - x̂|"
    )
    ax.semilogy(*_reduce(result.t, bound), color="C3", linestyle="--",
                label=f"eq. (15) bound α |e(0)| exp(-β t), α = {num(m.alpha)}, "
                f"β = {num(m.beta)} 1/s")  # fmt: skip
    scale = max(float(np.abs(result.x[0]).max()), float(np.abs(result.xhat[0]).max()), e[0], 1e-300)
    positive = e[e > 0]
    bottom = max(1e-17 * scale, (positive.min() if positive.size else scale) / 10.0)
    ax.set_ylim(bottom=bottom, top=max(bound[0], e.max()) * 3.0)
    ax.set_xlabel("time t [s]")
    u = _units(result)
    ax.set_ylabel(f"|e| [state units: {u.position}, {u.velocity}]")
    ax.grid(True, which="both", linewidth=0.3)
    ax.legend(loc="upper right", fontsize="small")
    if title is None:
        if m.envelope_ok is not None:
            verdict = f"inside the bound (max ratio {num(m.envelope_ratio)})" if m.envelope_ok else (
                f"VIOLATED (max ratio {num(m.envelope_ratio)} at t = {num(m.envelope_time)} s)"
            )  # fmt: skip
        else:
            verdict = f"bound not guaranteed: {m.envelope_not_checked or 'not checked'}"
        title = _title(result, ["observer error and the eq. (15) bound", verdict])
    ax.set_title(title, fontsize="medium")
    if path is not None:
        save(fig, path)
    return fig
