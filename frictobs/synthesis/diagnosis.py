"""Why no design exists: which limit prevents it, and what is proven about it.

Called when the search found no certified gains. Every sentence it returns is either proven
(a closed form, a re-checked dual certificate, or a certified design under other limits) or
says plainly that it is not known.
"""

from __future__ import annotations

import math

import numpy as np

from frictobs.model.problem import Limits, Problem
from frictobs.synthesis.bounds import fixed_zero_bound
from frictobs.synthesis.lmi import time_scale
from frictobs.synthesis.search import Bracket

__all__ = ["closed_form_k", "explain_infeasible", "structural_reason"]


def _probe(problem: Problem, beta: float, *, path: str, solver: str):
    from frictobs.synthesis.oracle import MarginOracle

    return MarginOracle(problem, path=path, solver=solver)(beta)


def closed_form_k(problem: Problem) -> float | None:
    """With C B = 0 and E B > 0, SPR needs sum_i |k_i| |C_i Abar B| > E Abar B (the tail of
    Re T, eq. 33 for the arm), so |k| above E Abar B / sum_i |C_i Abar B| (closed form)."""
    p = problem.plant
    if not np.all(p.C @ p.B == 0) or not float((p.E @ p.B).item()) > 0:
        return None
    AbB = problem.Abar @ p.B
    denom = float(np.sum(np.abs(p.C @ AbB)))
    if denom == 0:
        return None
    return float((p.E @ AbB).item()) / denom


def structural_reason(problem: Problem) -> str | None:
    """Why the plant's structure excludes every design (no solver needed), or None."""
    p = problem.plant
    EB = float((p.E @ p.B).item())
    if np.all(p.C @ p.B == 0) and EB <= 0:
        return (
            f"H B = E B - k C B = E B = {EB:.4g} <= 0 for every k (C B = 0), so T(s) cannot be SPR: "
            "the friction velocity E x must respond positively to the input"
        )
    zero = fixed_zero_bound(problem)
    if zero is not None and zero.value <= 0:
        return (
            zero.source.replace("closed form: the", "the").replace(
                "needs it left of -beta", "needs it in the open left half-plane"
            )
            + ": no gains satisfy Theorem 1 for this plant (move the sensor or the friction "
            "measurement E so that the zero leaves the closed right half-plane)"
        )
    return None


def explain_infeasible(problem: Problem, bracket: Bracket, *, path: str, solver: str) -> str:
    """A one-paragraph reason (see the module docstring)."""
    lim = problem.limits
    structural = structural_reason(problem)
    if structural is not None:
        return structural
    beta = 1e-3 * time_scale(problem)
    proven = [e for e in bracket.evaluations if e.kind == "infeasible"]
    wide = _probe(problem.with_limits(Limits()), beta, path=path, solver=solver)
    if wide.kind == "infeasible" and wide.excludes_from == 0:
        return (
            f"no observer gain L and weighting k make T(s) = H (sI - M)^-1 B SPR for this plant with "
            f"lambda = {problem.lam:.6g}, under any limits (proven by a re-checked dual certificate of "
            "the KYP LMI of eq. 18)"
        )
    if wide.kind != "feasible":
        return (
            f"no design was found under the limits, and it is not known whether any gains make T(s) SPR "
            f"for this plant with lambda = {problem.lam:.6g} (the solver could not decide the KYP LMI)"
        )
    msgs = []
    if lim.max_k is not None:
        alone = _probe(problem.with_limits(Limits(lim.max_pole_radius, None)), beta, path=path, solver=solver)
        if alone.kind == "feasible":
            kmin = closed_form_k(problem)
            k_used = float(np.max(np.abs(alone.payload[0].k)))
            if kmin is not None and lim.max_k <= kmin:
                msgs.append(
                    f"`max_k` = {lim.max_k:g} is below what SPR needs (|k| > {kmin:.5g}, closed form)"
                )
            else:
                msgs.append(
                    f"`max_k` = {lim.max_k:g} is too tight: without it a design exists with "
                    f"|k| = {k_used:.5g}"
                )
    if lim.max_pole_radius is not None:
        alone = _probe(problem.with_limits(Limits(None, lim.max_k)), beta, path=path, solver=solver)
        if alone.kind == "feasible":
            R = lim.max_pole_radius
            found = None
            for factor in (2.0, 4.0, 8.0, 16.0, 64.0, 256.0):
                ev = _probe(
                    problem.with_limits(Limits(R * factor, lim.max_k)), beta, path=path, solver=solver
                )
                if ev.kind == "feasible":
                    found = R * factor
                    break
            proof = (
                " (proven: a re-checked dual certificate excludes every design)"
                if any(e.excludes_from == 0 for e in proven)
                else ""
            )
            msgs.append(
                f"`max_pole_radius` = {R:g} admits no design{proof}"
                + ("" if found is None else f"; a radius of {found:g} rad/s does")
            )
    if not msgs:
        msgs.append(
            "the limits together leave no gains that make T(s) SPR (each alone admits a design); "
            "relax `max_k` and `max_pole_radius` together"
        )
    closed = any("closed form" in m for m in msgs)
    if not closed and not any(math.isfinite(e.excludes_from) for e in proven):
        msgs.append("no dual certificate proves this: the solver found no design, which is not a proof")
    return "; ".join(msgs)
