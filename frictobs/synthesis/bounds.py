"""Upper bounds on the decay rate, proven by a dual certificate re-checked with numpy.

A failed solve proves nothing. What proves that *no* certificate exists at a decay rate beta
is a dual solution of the margin LMI of :mod:`frictobs.synthesis.lmi` (maximise s): multipliers
Z_decay, Z_disk, Z_psd >= 0, mu >= 0 for the inequalities and nu, omega for the equalities.
For every point that satisfies the LMIs with margin s, summing the constraints weighted by
their multipliers gives (the Lagrangian, written out in :func:`_stationarity`)

    s c_s <= omega - <G_P, P> - <G_Y, Yt> - G_t t - <G_k, kappa>,

where the G's are the gradients of the Lagrangian (zero at an exact dual solution) and
c_s = tr Z_decay + tr Z_disk + tr Z_psd + mu_t > 0. On the points with s >= 0 every variable
is bounded (P >= 0 with tr P + t = 1, |kappa_i| <= k_max t, and ||Yt|| through the disk block),
so each term on the right has an explicit bound, and a negative right-hand side proves that
no point has s >= 0: the strict LMIs are infeasible at beta. The equality multipliers are not
taken from the solver at all: they are chosen by least squares to make the gradients small,
so the proof depends only on the positive multipliers and on the problem as defined here, not
on cvxpy's compilation or on the solver's conventions.

Without a pole disk, Yt is unbounded; the LMI is then equivalent (projection lemma) to the one
with Yt eliminated, N'(P Abar + Abar'P + 2 beta P) N < 0 with N a basis of ker C, and the
decay multiplier is projected onto ker C so that the Yt-gradient vanishes: the proof is for
that equivalent problem.

One certificate proves more than its own beta: lowering beta to beta' subtracts
2 (beta - beta') Z_decay from G_P, so :func:`prove_infeasible` also returns the smallest beta'
that the same multipliers still exclude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from frictobs.model.problem import Problem
from frictobs.synthesis.lmi import LIMIT_MARGIN, Coordinates

__all__ = ["ClosedFormBound", "DualBound", "closed_form_bound", "fixed_zero_bound", "prove_infeasible"]


@dataclass(frozen=True)
class DualBound:
    """A dual certificate of the margin LMI, re-checked.

    Attributes
    ----------
    beta : float
        Decay rate at which the dual was computed [1/s].
    margin_bound : float
        Proven upper bound on the margin s of any point at ``beta`` (internal units); < 0
        proves infeasibility.
    proven : bool
        ``margin_bound < 0``: no certificate exists at ``beta`` (nor above).
    excludes_from : float or None
        Smallest decay rate [1/s] that the same multipliers exclude (<= ``beta``), when proven.
    terms : dict
        The pieces of the bound: omega, the variable bounds' contributions, c_s.
    uses_disk, uses_k : bool
        Whether the proof needs the pole-disk block / the |k| bound (the limit binds).
    """

    beta: float
    margin_bound: float
    proven: bool
    excludes_from: float | None
    terms: dict
    uses_disk: bool = False
    uses_k: bool = False

    def to_dict(self) -> dict:
        return {
            "beta": self.beta,
            "margin_bound": self.margin_bound,
            "proven": self.proven,
            "excludes_from": self.excludes_from,
            "terms": dict(self.terms),
            "uses_disk": self.uses_disk,
            "uses_k": self.uses_k,
        }


def _psd(Z: np.ndarray | None) -> np.ndarray | None:
    """Projection onto the PSD cone (the certificate must use positive semidefinite multipliers)."""
    if Z is None:
        return None
    Z = 0.5 * (np.asarray(Z, dtype=float) + np.asarray(Z, dtype=float).T)
    w, V = np.linalg.eigh(Z)
    return (V * np.maximum(w, 0.0)) @ V.T


def _nonneg(x) -> np.ndarray:
    return np.maximum(np.asarray(x, dtype=float).ravel(), 0.0) if x is not None else np.zeros(0)


@dataclass(frozen=True, eq=False)
class _Parts:
    """The gradients of the Lagrangian without the equality multipliers, and c_s."""

    GP: np.ndarray
    GY: np.ndarray
    Gt: float
    Gk: np.ndarray
    cs: float
    Z1: np.ndarray


def _stationarity(coords: Coordinates, b: float, duals: dict, *, disk: bool, kbound: bool) -> _Parts:
    As, Cs = coords.As, coords.Cs
    n, m = coords.n, coords.m
    Z1 = _psd(duals.get("decay"))
    if Z1 is None:
        Z1 = np.zeros((n, n))
    if not disk:
        from scipy.linalg import null_space

        N = null_space(Cs)
        Z1 = N @ (N.T @ Z1 @ N) @ N.T if N.size else np.zeros((n, n))
    GP = As @ Z1 + Z1 @ As.T + 2.0 * b * Z1
    GY = -2.0 * Z1 @ Cs.T
    cs = float(np.trace(Z1))
    if disk:
        r = coords.radius * (1 - LIMIT_MARGIN)
        Ar, Cr = As / r, Cs / r
        Z2 = _psd(duals.get("disk"))
        Z11, Z22, Z21 = Z2[:n, :n], Z2[n:, n:], Z2[n:, :n]
        GP = GP - Z11 - Z22 + Z21 @ Ar.T + Ar @ Z21.T
        GY = GY - 2.0 * Z21 @ Cr.T
        cs += float(np.trace(Z2))
    Z0 = _psd(duals.get("psd"))
    if Z0 is not None:
        GP = GP - Z0
        cs += float(np.trace(Z0))
    Gt = 0.0
    Gk = np.zeros(m)
    if kbound:
        kb = coords.kbound * (1 - LIMIT_MARGIN)
        mp, mm = _nonneg(duals.get("kplus")), _nonneg(duals.get("kminus"))
        Gt -= float(kb @ (mp + mm))
        Gk = Gk + mp - mm
    mt = _nonneg(duals.get("t"))
    if mt.size:
        Gt -= float(mt.sum())
        cs += float(mt.sum())
    return _Parts(0.5 * (GP + GP.T), GY, Gt, Gk, cs, Z1)


def _equality_multipliers(coords: Coordinates, parts: _Parts) -> tuple[np.ndarray, float]:
    """nu (1 x n) and omega that make (G_P, G_t, G_k) smallest in the least-squares sense."""
    n, m = coords.n, coords.m
    Bs, Es, Cs = coords.Bs, coords.Es, coords.Cs
    iu = np.triu_indices(n)
    weight = np.where(np.eye(n, dtype=bool), 1.0, math.sqrt(2.0))[iu]

    def vec(M: np.ndarray) -> np.ndarray:
        return M[iu] * weight

    cols = []
    for j in range(n):
        e = np.zeros((1, n))
        e[0, j] = 1.0
        sym = 0.5 * (Bs @ e + e.T @ Bs.T)
        cols.append(np.concatenate([vec(sym), [-Es[0, j]], Cs[:, j]]))
    cols.append(np.concatenate([vec(np.eye(n)), [1.0], np.zeros(m)]))
    A = np.array(cols).T
    rhs = -np.concatenate([vec(parts.GP), [parts.Gt], parts.Gk])
    sol, *_ = np.linalg.lstsq(A, rhs, rcond=None)
    return sol[:n], float(sol[n])


def _numerator(
    coords: Coordinates, parts: _Parts, *, disk: bool, kbound: bool
) -> tuple[float, dict, np.ndarray]:
    """omega + the bounds of the variable terms (the bound on s c_s), its pieces, and G_P."""
    nu, omega = _equality_multipliers(coords, parts)
    Bs, Es, Cs = coords.Bs, coords.Es, coords.Cs
    GP = parts.GP + 0.5 * (Bs @ nu[None, :] + nu[:, None] @ Bs.T) + omega * np.eye(coords.n)
    Gt = parts.Gt - float(nu @ Es.ravel()) + omega
    Gk = parts.Gk + nu @ Cs.T
    t_P = max(0.0, -float(np.linalg.eigvalsh(GP)[0]))
    t_t = max(0.0, -Gt)
    if kbound:
        t_k = float(np.abs(Gk) @ (coords.kbound * (1 - LIMIT_MARGIN)))
    else:
        t_k = float(np.linalg.norm(Gk)) * 2.0 * float(np.linalg.norm(np.linalg.pinv(Cs), 2))
    t_Y = 0.0
    if disk:
        r = coords.radius * (1 - LIMIT_MARGIN)
        y_max = (float(np.linalg.norm(coords.As / r, 2)) + 1.0) * float(
            np.linalg.norm(np.linalg.pinv(Cs / r), 2)
        )
        t_Y = float(np.sum(np.linalg.svd(parts.GY, compute_uv=False))) * y_max
    rest = t_t + t_k + t_Y
    terms = {"omega": omega, "P": t_P, "t": t_t, "kappa": t_k, "Yt": t_Y, "c_s": parts.cs}
    # rounding of the sums above: a relative 1e-12 of the magnitudes involved
    slack = 1e-12 * (abs(omega) + t_P + rest + 1.0)
    return omega + t_P + rest + slack, terms, GP


def _proves(
    coords: Coordinates, b: float, duals: dict, *, disk: bool, kbound: bool
) -> tuple[float, dict, _Parts]:
    parts = _stationarity(coords, b, duals, disk=disk, kbound=kbound)
    if not parts.cs > 0:
        return math.inf, {"c_s": parts.cs}, parts
    num, terms, _ = _numerator(coords, parts, disk=disk, kbound=kbound)
    return num / parts.cs, terms, parts


def prove_infeasible(coords: Coordinates, beta: float, duals: dict) -> DualBound:
    """Re-check a dual solution of the margin LMI at ``beta`` [1/s] (module docstring).

    Parameters
    ----------
    coords : Coordinates
        The internal coordinates the LMI was solved in.
    beta : float
        Decay rate of the solve [1/s].
    duals : dict
        Multipliers by constraint name ("decay", "disk", "psd", "kplus", "kminus", "t"), as
        arrays; missing ones are zero.
    """
    disk = coords.radius is not None
    kbound = coords.kbound is not None
    b = beta / coords.w0
    bound, terms, parts = _proves(coords, b, duals, disk=disk, kbound=kbound)
    proven = bool(bound < 0)
    excludes = None
    uses_disk = uses_k = False
    if proven:
        excludes = _extend(coords, b, parts, disk=disk, kbound=kbound) * coords.w0
        if disk:
            uses_disk = not _proves(coords, b, duals, disk=False, kbound=kbound)[0] < 0
        if kbound:
            no_k = {k: v for k, v in duals.items() if k not in ("kplus", "kminus")}
            uses_k = not _proves(coords, b, no_k, disk=disk, kbound=False)[0] < 0
    return DualBound(
        beta=float(beta),
        margin_bound=float(bound),
        proven=proven,
        excludes_from=excludes,
        terms=terms,
        uses_disk=uses_disk,
        uses_k=uses_k,
    )


def _extend(coords: Coordinates, b: float, parts: _Parts, *, disk: bool, kbound: bool) -> float:
    """Smallest b' <= b (internal units) at which the same multipliers still prove infeasibility."""

    def proves_at(bb: float) -> bool:
        shifted = _Parts(
            parts.GP - 2.0 * (b - bb) * parts.Z1, parts.GY, parts.Gt, parts.Gk, parts.cs, parts.Z1
        )
        return _numerator(coords, shifted, disk=disk, kbound=kbound)[0] < 0

    if proves_at(0.0):
        return 0.0
    lo, hi = 0.0, b
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        if proves_at(mid):
            hi = mid
        else:
            lo = mid
        if hi - lo <= 1e-5 * hi:
            break
    return hi


@dataclass(frozen=True)
class ClosedFormBound:
    """An upper bound on the decay rate that holds for *any* gains under the limits.

    Attributes
    ----------
    value : float
        No gains satisfying the limit certify a decay rate >= value [1/s].
    limit : {"max_pole_radius", "max_k", "plant"}
        The limit it follows from ("plant": none, an invariant zero of the plant).
    source : str
        The argument, in words.
    """

    value: float
    limit: str
    source: str


def fixed_zero_bound(problem: Problem) -> ClosedFormBound | None:
    """The bound that the plant's invariant zeros of (A, B, [C; E]) set for every L and k.

    Each such zero z is a zero of T(s) whatever the gains (:func:`frictobs.checks.linsys.fixed_zeros`),
    and T(s - beta) SPR needs its zeros in the open left half-plane, so beta < -Re z. The value
    may be <= 0: then no gains satisfy Theorem 1 at all. None when the plant has no such zero.
    """
    from frictobs.checks.linsys import fixed_zeros

    p = problem.plant
    if not np.any(np.vstack([p.C, p.E]) @ p.B):
        return None
    z = fixed_zeros(p.A, p.B, p.C, p.E)
    if z.size == 0:
        return None
    worst = z[int(np.argmax(z.real))]
    where = f"{worst.real:.6g}" + (f" ± {abs(worst.imag):.6g}j" if worst.imag != 0 else "")
    return ClosedFormBound(
        float(-worst.real),
        "plant",
        f"closed form: the plant's invariant zero of (A, B, [C; E]) at {where} is a zero of T(s) "
        "for every L and k, and T(s - beta) SPR needs it left of -beta",
    )


def closed_form_bound(problem: Problem) -> ClosedFormBound | None:
    """The smallest closed-form upper bound of the problem's limits, or None.

    * Pole disk |s| < R: the eigenvalues of M lie left of -beta and inside the disk, so beta < R.
    * |k_i| <= K with C B = 0 (exactly) and E B > 0: B'(P(M + beta I) + (.)'P)B < 0 with B'P = H
      reads H M B + beta H B < 0, and with C B = 0 both H B = E B and H M B = (E - k C) Abar B are
      free of L, so beta < (sum_i |k_i| |C_i Abar B| - E Abar B) / E B
      <= (K sum_i |C_i Abar B| - E Abar B) / E B (for the arm: K + (lambda + Fv)/J).
    * Whatever the limits, an invariant zero z of (A, B, [C; E]) gives beta < -Re z
      (:func:`fixed_zero_bound`; counted here when positive).
    """
    p = problem.plant
    lim = problem.limits
    out: list[ClosedFormBound] = []
    zero = fixed_zero_bound(problem)
    if zero is not None and zero.value > 0:
        out.append(zero)
    if lim.max_pole_radius is not None:
        out.append(
            ClosedFormBound(
                lim.max_pole_radius,
                "max_pole_radius",
                "closed form: the observer poles lie left of -beta and inside |s| < R, so beta < R",
            )
        )
    EB = float((p.E @ p.B).item())
    if lim.max_k is not None and np.all(p.C @ p.B == 0) and EB > 0:
        AbB = problem.Abar @ p.B
        value = (lim.max_k * float(np.sum(np.abs(p.C @ AbB))) - float((p.E @ AbB).item())) / EB
        if value > 0:
            out.append(
                ClosedFormBound(
                    value,
                    "max_k",
                    "closed form: with C B = 0, B'(PM + M'P + 2 beta P)B < 0 gives "
                    "beta < (K sum|C Abar B| - E Abar B) / E B",
                )
            )
    return min(out, key=lambda b: b.value) if out else None
