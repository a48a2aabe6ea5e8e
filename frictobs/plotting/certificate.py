"""The figure of a certificate: Re T(jw) and Re T(jw - beta) (eq. 14), and the pole map.

Left: Re T(jw) and the shifted Re T(jw - beta) against w on log axes (Theorem 1 asks that both
stay positive: T SPR, and T(s - beta) SPR for the decay rate beta of eq. 15), with their
asymptotes Re T(0) and -H M B / w^2 and the normalised margins of the frequency-domain test
(:func:`frictobs.checks.spr.spr_report`). A curve that touches zero is drawn on a symmetric log axis
and the crossing marked. Right: the poles of M = A - L C - lambda B H (observer error, x) and
of A + B N (feedback, o), the disk |s| < R of the pole limit and the line Re s = -beta.

matplotlib is imported inside the functions (:mod:`frictobs.plotting.figures`).
"""

from __future__ import annotations

import textwrap
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from frictobs.checks.spr import re_transfer, spr_report
from frictobs.errors import InputError
from frictobs.model.problem import Gains, Problem
from frictobs.model.units import units_of
from frictobs.plotting.figures import new_figure, save_figure

if TYPE_CHECKING:  # pragma: no cover
    from matplotlib.figure import Figure

__all__ = ["plot_certificate", "plot_design", "plot_verification"]


def _fmt(x: Any) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in np.ravel(x)) + "]"


def _frequencies(M: np.ndarray, beta: float) -> np.ndarray:
    ev = np.abs(np.linalg.eigvals(M))
    top = max(float(ev.max()) if ev.size else 1.0, beta, 1e-300)
    ev = ev[ev > 1e-9 * top]
    lo = (float(ev.min()) if ev.size else top) / 1e3
    hi = top * 1e3
    return np.logspace(np.log10(lo), np.log10(hi), 1200)


def plot_certificate(
    problem: Problem,
    gains: Gains,
    *,
    beta: float,
    claim: str | None = None,
    path: str | Path | None = None,
    title: str | None = None,
) -> Figure:
    """Re T(jw), Re T(jw - beta) and the pole map of M and A + B N (module docstring).

    Parameters
    ----------
    problem, gains : Problem, Gains
        The plant, lambda and limits; L, k and (optional) N.
    beta : float
        The decay rate the certificate claims [1/s] (the shift of T and the line Re s = -beta).
    claim : str, optional
        The second title line: what is proven (default: the verdicts of the frequency-domain
        tests drawn, nothing more).
    path : str or Path, optional
        Write the figure there (atomically, format from the suffix).
    """
    if not isinstance(problem, Problem) or not isinstance(gains, Gains):
        raise InputError("plot_certificate needs a frictobs Problem and Gains")
    beta = float(beta)
    if not np.isfinite(beta) or beta < 0:
        raise InputError(f"beta must be a finite decay rate >= 0 [1/s], received {beta}")
    M, H = problem.error_matrices(gains)
    B = problem.plant.B
    u = units_of(problem.plant.units)
    n = M.shape[0]
    w = _frequencies(M, beta)
    fig = new_figure(11.0, 4.8)
    ax, axp = fig.subplots(1, 2, width_ratios=(1.35, 1.0))
    curves = [(M, "Re T(jω)", "C0", "-")]
    if beta > 0:
        curves.append((M + beta * np.eye(n), f"Re T(jω - β), β = {beta:.4g} 1/s", "C3", "--"))
    logy = True
    verdicts = []
    for Mi, label, color, style in curves:
        rep = spr_report(Mi, B, H)
        verdicts.append(rep.is_spr)
        re = re_transfer(Mi, B, H, w)
        verdict = "SPR" if rep.is_spr else "NOT SPR"
        full = f"{label}: {verdict}, margin {rep.min_weighted_re:.3g}"
        if np.any(re <= 0):
            logy = False
        ax.plot(w, re, color=color, linestyle=style, label=full)
        if rep.is_spr:
            ax.plot(w, np.full_like(w, rep.re_at_zero), color=color, linewidth=0.6, linestyle=":")
            ax.plot(w, rep.tail / w**2, color=color, linewidth=0.6, linestyle=":")
        for i, wc in enumerate(rep.crossings):
            lab = f"Re T = 0 at ω = {wc:.4g} {u.frequency}" if i == 0 else None
            ax.axvline(wc, color=color, linewidth=0.8, linestyle="-.", label=lab)
    ax.set_xscale("log")
    if logy:
        ax.set_yscale("log")
        vals = np.concatenate([re_transfer(Mi, B, H, w) for Mi, *_ in curves])
        ax.set_ylim(bottom=float(vals.min()) / 5.0, top=float(vals.max()) * 5.0)
    else:
        vals = np.concatenate([np.abs(re_transfer(Mi, B, H, w)) for Mi, *_ in curves])
        ax.set_yscale("symlog", linthresh=max(1e-4 * float(np.nanmax(vals)), 1e-300))
        ax.axhline(0.0, color="0.3", linewidth=0.6)
    ax.plot([], [], color="0.4", linewidth=0.6, linestyle=":", label="asymptotes Re T(0), -H M B / ω²")
    ax.set_xlabel(f"frequency ω [{u.frequency}]")
    per = f"{u.velocity} per {u.force}"
    ax.set_ylabel(f"Re T [{per}] (log)" if logy else f"Re T [{per}] (symlog)")
    ax.set_title("Theorem 1: T(s) = H (sI - M)⁻¹ B strictly positive real", fontsize="medium")
    ax.grid(True, which="both", linewidth=0.3)
    ax.legend(loc="lower left", fontsize="x-small")
    _pole_map(axp, problem, gains, M, beta)
    if title is None:
        head = f"{problem.plant.name}: lambda = {problem.lam:.6g} {u.viscous}, k = {_fmt(gains.k)}"
        tail = claim
        if tail is None:
            spr = "T(s) SPR" if verdicts[0] else "T(s) NOT SPR"
            shifted = "" if beta == 0 else (", T(s - β) SPR" if verdicts[-1] else ", T(s - β) NOT SPR")
            tail = f"frequency-domain test: {spr}{shifted} at β = {beta:.6g} 1/s"
        title = "\n".join(textwrap.fill(t, 110) for t in (head, tail))
    fig.suptitle(title, fontsize="medium")
    if path is not None:
        save_figure(fig, path)
    return fig


def _pole_map(ax: Any, problem: Problem, gains: Gains, M: np.ndarray, beta: float) -> None:
    p = problem.plant
    em = np.linalg.eigvals(M)
    ax.plot(em.real, em.imag, "x", color="C0", markersize=9, mew=2, label="eig M (observer error)")
    pts = [em]
    if gains.N is not None:
        ec = np.linalg.eigvals(p.A + p.B @ gains.N)
        ax.plot(
            ec.real,
            ec.imag,
            "o",
            color="C2",
            markersize=7,
            mfc="none",
            mew=1.5,
            label="eig(A + B N) (feedback)",
        )
        pts.append(ec)
    R = problem.limits.max_pole_radius
    if R is not None:
        t = np.linspace(0, 2 * np.pi, 400)
        ax.plot(
            R * np.cos(t),
            R * np.sin(t),
            color="0.5",
            linestyle="--",
            linewidth=0.8,
            label=f"|s| = R = {R:g} {units_of(p.units).frequency}",
        )
    if beta > 0:
        ax.axvline(-beta, color="C3", linestyle=":", linewidth=1.2, label=f"Re s = -β = {-beta:.4g} 1/s")
    ax.axvline(0.0, color="0.3", linewidth=0.6)
    ax.axhline(0.0, color="0.3", linewidth=0.6)
    allp = np.concatenate(pts)
    left = max(float(np.max(-allp.real)), beta, R or 0.0, 1e-12) * 1.15
    up = max(float(np.max(np.abs(allp.imag))), R or 0.0, 0.3 * left) * 1.15
    ax.set_xlim(-left, 0.2 * left)
    ax.set_ylim(-up, up)
    if R is not None:
        ax.set_aspect("equal", adjustable="box")  # the disk drawn round
    ax.set_xlabel("Re s [1/s]")
    ax.set_ylabel(f"Im s [{units_of(p.units).frequency}]")
    ax.set_title("poles", fontsize="medium")
    ax.grid(True, linewidth=0.3)
    ax.legend(loc="upper left", fontsize="x-small")


def plot_design(design: Any, *, path: str | Path | None = None) -> Figure:
    """:func:`plot_certificate` of a :class:`~frictobs.synthesis.design.Design`: the shift is its beta, the
    title says whether its re-check passes."""
    from frictobs.synthesis.design import Design

    if not isinstance(design, Design):
        raise InputError(f"plot_design needs a frictobs Design, received {type(design).__name__}")
    report = design.recheck()
    if report.passed:
        claim = (
            f"certified decay rate beta = {design.beta:.6g} 1/s, alpha = {design.alpha:.4g} "
            "(eq. 15; numpy re-check passed)"
        )
    else:
        claim = "the design FAILS its re-check: " + "; ".join(report.failures)
    return plot_certificate(design.problem, design.gains, beta=design.beta, claim=claim, path=path)


def plot_verification(verification: Any, *, path: str | Path | None = None) -> Figure:
    """:func:`plot_certificate` of a :class:`~frictobs.checks.verification.Verification`: the shift is
    the re-checked certificate's beta (none when Theorem 1 fails or no certificate was found)."""
    v = verification
    cert = v.certificate
    rep = v.certificate_report
    ok = bool(v.theorem1 and cert is not None and rep is not None and rep.passed)
    if ok:
        claim = (
            f"Theorem 1 holds; certificate at beta = {cert.beta:.6g} 1/s, alpha = {cert.alpha:.4g} "
            f"(numpy re-check passed); the gains certify any beta < {v.beta_sup:.6g} 1/s"
        )
    elif v.theorem1:
        claim = "Theorem 1 holds (frequency domain); no re-checked certificate P was found"
    else:
        claim = "Theorem 1 does NOT hold: " + "; ".join(v.reasons)
    beta = cert.beta if ok else 0.0  # 0: T alone
    return plot_certificate(v.problem, v.gains, beta=beta, claim=claim, path=path)
