"""A KYP certificate for given gains: P = P' > 0 with P(M + beta I) + (.)'P < 0, B'P = H.

With L and k fixed, eq. (18) is an LMI in P alone. :func:`fixed_gain_certificate` solves it
for the best-conditioned P (weighted towards the plant's units, so that alpha = sqrt(cond P)
is the alpha of eq. 15; see :func:`frictobs.synthesis.lmi.conditioning_values`), a little above beta so
that beta holds with a margin proportional to P, and returns the certificate only after the
numpy re-check of :mod:`frictobs.checks.certificate` passes. Near the gains' supremal rate the LMI is
thin; the coordinates are then recentred at a certificate for a lower rate (as the search
does) and the solve repeated. It serves ``frictobs verify`` (a certificate for the user's
gains) and synthesis (a certificate for the search's best gains).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs.checks.certificate import Certificate, check_certificate, repair_equality
from frictobs.checks.linsys import balance, spectral_radius
from frictobs.model.problem import Gains, Problem

__all__ = ["FixedGainLMI", "Tally", "fixed_gain_certificate", "fixed_gain_lmi"]

#: cond(G) is capped so: the plant's units can be far worse scaled than the LMI tolerates.
_MAX_G_CONDITION = 1e4


class Tally:
    """Counts the SDP solves (and their seconds) of fixed-gain certificates for a caller's stats."""

    def __init__(self) -> None:
        self.solves = 0
        self.seconds = 0.0


def _initial_T(M: np.ndarray, B: np.ndarray, H: np.ndarray) -> np.ndarray:
    n = M.shape[0]
    Z = np.abs(np.block([[M, B], [H, np.zeros((1, 1))]]))
    Z[Z == 0] = 1e-9 * float(Z.max())
    return np.diag(balance(Z)[:n])


def _weight(T: np.ndarray, weighted: bool) -> np.ndarray:
    """G = (T'T)^p with cond(G) <= _MAX_G_CONDITION (p = 1: the plant's own units), or I."""
    if not weighted:
        return np.eye(T.shape[0])
    w, V = np.linalg.eigh(T.T @ T)
    w = np.maximum(w, w[-1] * 1e-300)
    spread = float(np.log10(w[-1] / w[0]))
    p = min(1.0, np.log10(_MAX_G_CONDITION) / spread) if spread > 0 else 1.0
    return (V * (w / w[0]) ** p) @ V.T


@dataclass(frozen=True, eq=False)
class FixedGainLMI:
    """Handles of the fixed-gain KYP LMI of order n, parametric in the scaled data:
    minimise g subject to G <= P <= g G, t Hn = Bn P, P Ms + Ms' P <= -1e-9 I, t >= 0."""

    problem: Any
    P: Any
    t: Any
    g: Any
    params: dict[str, Any]

    @property
    def variables(self) -> list[Any]:
        return [self.P, self.t, self.g]


def fixed_gain_lmi(n: int) -> FixedGainLMI:
    """Pose the fixed-gain LMI of :class:`FixedGainLMI` (cvxpy, DPP in Ms, Bn, Hn, G)."""
    import cvxpy as cp

    par = {
        "Ms": cp.Parameter((n, n), name="Ms"),
        "Bn": cp.Parameter((1, n), name="Bn"),
        "Hn": cp.Parameter((1, n), name="Hn"),
        "G": cp.Parameter((n, n), symmetric=True, name="G"),
    }
    P = cp.Variable((n, n), symmetric=True, name="P")
    t = cp.Variable(name="t")
    g = cp.Variable(name="g")
    cons = [
        P >> par["G"],
        P << g * par["G"],
        t * par["Hn"] == par["Bn"] @ P,
        P @ par["Ms"] + par["Ms"].T @ P << -1e-9 * np.eye(n),
        t >= 0,
    ]
    return FixedGainLMI(cp.Problem(cp.Minimize(g), cons), P, t, g, par)


def _compiled(n: int) -> Any:
    """The stored map of the fixed-gain LMI of order n (None: refused, cvxpy solves)."""
    from frictobs.synthesis import store

    def handles() -> dict:
        lmi = fixed_gain_lmi(n)
        return {
            "problem": lmi.problem,
            "parameters": lmi.params,
            "variables": lmi.variables,
            "constraints": {},
        }

    return store.compiled("fixed_gain", (n,), source_file=__file__, handles=handles, builder=fixed_gain_lmi)


def _run_lmi(
    values: dict[str, np.ndarray], n: int, solver: str, path: str
) -> tuple[np.ndarray, float] | None:
    """(P, t) of one solve, or None: through the store ("direct", Clarabel), else cvxpy
    ("rebuild": the problem posed again, the reference)."""
    compiled = _compiled(n) if path == "direct" and solver == "CLARABEL" else None
    if compiled is not None:
        status, x, _ = compiled.solve(values)
        if status not in ("optimal", "optimal_inaccurate") or x is None:
            return None
        P, t, _ = compiled.values(x)
        return P, float(np.asarray(t).item())
    import cvxpy as cp

    lmi = fixed_gain_lmi(n)
    for name, value in values.items():
        lmi.params[name].value = value
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lmi.problem.solve(solver=solver)
    if lmi.problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or lmi.t.value is None:
        return None
    return np.asarray(lmi.P.value, dtype=float), float(lmi.t.value)


def _solve(
    M: np.ndarray,
    B: np.ndarray,
    H: np.ndarray,
    beta: float,
    T: np.ndarray,
    solver: str,
    weighted: bool,
    tally: Tally | None = None,
    path: str = "direct",
) -> tuple[np.ndarray, np.ndarray] | None:
    """(P in the coordinates x = T z, P in the plant's units with B'P = H), or None."""
    import time

    start = time.perf_counter()
    if tally is not None:
        tally.solves += 1

    n = M.shape[0]
    w0 = max(spectral_radius(M), 1e-12)
    Ti = np.linalg.inv(T)
    Ms = (Ti @ M @ T + beta * np.eye(n)) / w0
    Bs, Hs = Ti @ B, H @ T
    nb, nh = float(np.linalg.norm(Bs)), float(np.linalg.norm(Hs))
    G = _weight(T, weighted)
    values = {"Ms": Ms, "Bn": (Bs / nb).T, "Hn": Hs / nh, "G": 0.5 * (G + G.T)}
    try:
        got = _run_lmi(values, n, solver, path)
    except BaseException as exc:
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        return None
    finally:
        if tally is not None:
            tally.seconds += time.perf_counter() - start
    if got is None or not got[1] > 0:
        return None
    Pz, t = got
    Pu = Ti.T @ Pz @ Ti * (nh / (nb * t))
    return Pz, 0.5 * (Pu + Pu.T)


def _recentred(T: np.ndarray, Pz: np.ndarray) -> np.ndarray:
    P = 0.5 * (Pz + Pz.T)
    ev = np.linalg.eigvalsh(P)
    P = P + max(1e-8 * ev[-1] - ev[0], 0.0) * np.eye(P.shape[0])
    Tn = T @ np.linalg.inv(np.linalg.cholesky(P).T)
    return Tn / abs(np.linalg.det(Tn)) ** (1.0 / Tn.shape[0])


def fixed_gain_certificate(
    problem: Problem,
    gains: Gains,
    beta: float,
    *,
    solver: str = "CLARABEL",
    rel_margin: float = 1e-4,
    T: np.ndarray | None = None,
    tally: Tally | None = None,
    path: str = "direct",
) -> Certificate | None:
    """The best-conditioned KYP certificate of ``gains`` at decay rate ``beta`` [1/s], or None.

    Solved at ``beta (1 + rel_margin)`` in the coordinates x = T z (default: a balancing of
    (M, B, H)), first with cond(P) weighted towards the plant's units, then in those
    coordinates, recentred up to twice at a certificate of a lower rate when both fail;
    None when no point passes the numpy re-check (Lyapunov conditions) at ``beta``.
    ``path``: "direct" (the stored compiled LMI, :mod:`frictobs.synthesis.store`, when it has
    it) or "rebuild" (cvxpy poses and compiles the LMI at every solve: the reference).
    """
    if path not in ("direct", "rebuild"):
        from frictobs.errors import InputError

        raise InputError(f"path must be 'direct' or 'rebuild', received {path!r}")
    M, H = problem.error_matrices(gains)
    B = problem.plant.B
    T = _initial_T(M, B, H) if T is None else np.asarray(T, dtype=float)
    for lower in (None, 0.5, 0.9):
        if lower is not None:
            low = _solve(M, B, H, lower * beta, T, solver, False, tally, path)
            if low is None:
                continue
            try:
                T = _recentred(T, low[0])
            except np.linalg.LinAlgError:
                continue
        for weighted in (True, False):  # the plant's units first, the solver's if that fails
            got = _solve(M, B, H, beta * (1 + rel_margin), T, solver, weighted, tally, path)
            if got is None:
                continue
            cert = Certificate(P=repair_equality(got[1], B, H), beta=beta)
            if check_certificate(problem, gains, cert, quick=True).passed:
                return cert
    return None
