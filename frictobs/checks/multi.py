"""The numpy re-check of a certificate for p friction elements, independent of any solver.

With H = E - K C and M = A - L C - B Lambda H (:class:`~frictobs.model.multi.MultiPlant`), the
error e = x - xhat obeys e' = M e - B phi with (H e)_i phi_i >= 0 for every element i (the
monotone parts of the frictions). V = e'Pe then decays at 2 beta,

    V' = e'(PM + M'P) e - 2 e'PB phi <= -2 beta V - 2 sum_i theta_i (H e)_i phi_i <= -2 beta V,

when P = P' > 0, ``B'P = Theta H`` with Theta = diag(theta_i) > 0, and
Q = -(PM + M'P + 2 beta P) >= 0: the p-element form of eq. (18)-(22) (Fan and Arcak 2003).
:func:`check_multi` re-derives each from the plant, L, K, P and theta alone:

* P symmetric, lambda_min(P) above ``safety`` times its rounding bound (4 n eps |P|);
* theta_i > 0 (Theta diagonal by construction: a vector);
* B'P = Theta H, the residual relative to |B'||P| and |Theta|(|E| + |K||C|) at most 1e-10;
* lambda_min(Q) above ``safety`` times its rounding bound, Q formed in extended precision
  (longdouble) in coordinates equilibrated by powers of two (exact);
* the limits, when given: |K_ij| <= K and every eigenvalue of M in |s| < R
  (:func:`frictobs.checks.stability.poles_within`, exact where float64 cannot decide).

No exact-arithmetic fallback is built for p > 1 yet: a margin within ``safety`` times its
rounding bound fails the check.

:func:`theorem2_multi` is Theorem 2 for p elements: the controller ``u = N xh + w`` with the
compensation w_i in F_i(z_i) gives ``x' = (A + B N) x - B N e + B (w - f)``, and the observer error e
decays exponentially (the certificate above) for every compensation, so the loop is globally
exponentially stable when A + B N is Hurwitz (the separation of the paper's Theorem 2, with N
p x n: one row per input). The check is that of p = 1
(:func:`frictobs.checks.recheck.hurwitz_check`: max Re eig beyond its rounding bound, or decided
exactly where float64 cannot). For a plant with unactuated elements it also checks that N's
rows of those elements are exactly zero (u_i = 0 for an element without an input).

**Elements without an actuator** (:attr:`~frictobs.model.multi.MultiPlant.actuated`). With
the state known and the actuated frictions compensated exactly (w_a = f_a), u = N x + w with
N's unactuated rows zero gives ``x' = (A + B N) x - B_u f_u``, f_u in F_u(E_u x) (B_u, E_u,
Lambda_u: the columns, rows and lambdas of the unactuated elements). With F_u = Lambda_u v +
phi(v), v phi(v) >= 0 per element (0 in phi(0): stiction included), ``x' = Acl x - B_u phi``,
``Acl = A + B N - B_u Lambda_u E_u``, and V = x'Px decays at 2a,

    V' = x'(P Acl + Acl'P) x - 2 x'P B_u phi <= -2 a V - 2 sum_i theta_i (E_u x)_i phi_i <= -2 a V,

when P > 0, ``B_u'P = Theta_u E_u`` (Theta_u diagonal > 0) and ``P Acl + Acl'P + 2 a P <= 0``:
the observer's certificate with M -> Acl, H -> E_u (L -> N, K = 0).
:func:`check_closed_loop` re-derives each from the plant, N, P and theta alone, with the tests
and rounding bounds of :func:`check_multi`. It proves |x(t)| <= sqrt(cond P) e^{-a t} |x(0)| for
that state-feedback loop only: the observer's transient (e != 0) and the compensation error
(w_a != f_a while an element sticks) are not covered.
"""

from __future__ import annotations

import math

import numpy as np

from frictobs.checks.certificate import SAFETY, CertificateReport, Check
from frictobs.checks.linsys import balance
from frictobs.checks.stability import poles_within
from frictobs.model.multi import MultiPlant

__all__ = [
    "EQUALITY_TOL",
    "check_closed_loop",
    "check_multi",
    "closed_loop_matrix",
    "error_matrices",
    "fixed_zeros",
    "theorem2_multi",
]

#: B'P = Theta H must hold to this relative residual (rounding of a solver point after repair).
EQUALITY_TOL = 1e-10
_EPS = float(np.finfo(float).eps)
_EPS_LD = float(np.finfo(np.longdouble).eps)


def error_matrices(plant: MultiPlant, L: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(M, H): H = E - K C, M = A - L C - B Lambda H (float64)."""
    H = plant.E - K @ plant.C
    return plant.A - L @ plant.C - plant.B @ plant.Lambda @ H, H


def fixed_zeros(plant: MultiPlant) -> np.ndarray:
    """The z at which ``[[A - z I, B], [C, 0], [E, 0]]`` loses column rank [rad/s].

    For every L and K such a z is an invariant zero of H (sI - M)^-1 B ((zI - A) x = B u,
    C x = 0, E x = 0 give (zI - M) x = B u and H x = 0), and with B'P = Theta H and
    PM + M'P < -2 beta P, x*(PM + M'P) x = 2 Re(z) x*Px gives Re z < -beta: no certificate has
    beta >= -Re z. Candidates are the zeros of the square system (A, B, S [C; E]) for a seeded
    random S (p x (m + p)), kept when the smallest singular value of the tall pencil (on a
    balanced, time-normalised copy) is below 1e-8 of its scale: a numerical rank decision.
    """
    from scipy.linalg import eigvals

    A, B = plant.A, plant.B
    CE = np.vstack([plant.C, plant.E])
    n, p = B.shape
    d = balance(np.abs(A) + np.abs(B) @ np.abs(B).T + np.abs(CE).T @ np.abs(CE) + 1e-300)
    Ab, Bb, Cb = A * d[None, :] / d[:, None], B / d[:, None], CE * d[None, :]
    Bb = Bb / np.linalg.norm(Bb, axis=0)
    Cb = Cb / np.linalg.norm(Cb, axis=1, keepdims=True)
    rho = max(float(np.linalg.norm(Ab, 2)), 1.0)
    Ab = Ab / rho
    S = np.random.default_rng(20260522).standard_normal((p, CE.shape[0]))
    pencil = np.block([[Ab, Bb], [S @ Cb, np.zeros((p, p))]])
    mass = np.block([[np.eye(n), np.zeros((n, p))], [np.zeros((p, n + p))]])
    with np.errstate(all="ignore"):
        z = eigvals(pencil, mass)
    keep = []
    for zi in z[np.isfinite(z)]:
        tall = np.block([[Ab - zi * np.eye(n), Bb], [Cb, np.zeros((Cb.shape[0], p))]])
        if np.linalg.svd(tall, compute_uv=False)[-1] <= 1e-8 * max(1.0, abs(zi)):
            keep.append(zi * rho)
    return np.array(keep, dtype=complex)


def _equilibrator(P: np.ndarray) -> np.ndarray:
    """Powers of two d with d_i^2 P_ii ~ 1 (a diagonal congruence, exact in floating point)."""
    diag = np.abs(np.diag(P))
    diag = np.where(diag > 0, diag, 1.0)
    return np.exp2(np.round(-0.5 * np.log2(diag)))


def _decay_matrix(
    plant: MultiPlant, L: np.ndarray, K: np.ndarray, P: np.ndarray, beta: float, d: np.ndarray
) -> tuple[np.ndarray, float]:
    """Q = -(PM + M'P + 2 beta P) in the coordinates D P D, D^-1 M D, formed in longdouble, and a
    bound on its error (the terms' magnitudes times (n + m + p + 4) eps_ld, plus rounding Q to
    double and its eigenvalues, (2 n + 1) eps |Q|)."""
    ld = np.longdouble
    A, B, C, E = (x.astype(ld) for x in (plant.A, plant.B, plant.C, plant.E))
    Lam = plant.Lambda.astype(ld)
    Ll, Kl, Dl = L.astype(ld), K.astype(ld), d.astype(ld)
    H = E - Kl @ C
    M = (A - Ll @ C - B @ Lam @ H) / Dl[:, None] * Dl[None, :]
    Pl = P.astype(ld) * Dl[:, None] * Dl[None, :]
    PM = Pl @ M
    Q = -(PM + PM.T + 2 * ld(beta) * Pl)
    absH = np.abs(plant.E) + np.abs(K) @ np.abs(plant.C)
    absM = np.abs(plant.A) + np.abs(L) @ np.abs(plant.C) + np.abs(plant.B) @ np.abs(plant.Lambda) @ absH
    absM = absM / d[:, None] * d[None, :]
    absP = np.abs(P) * d[:, None] * d[None, :]
    n, m, p = plant.n, plant.m, plant.p
    entry = (n + m + p + 4) * _EPS_LD * (2.0 * absP @ absM + 2.0 * abs(beta) * absP)
    Qd = np.asarray(Q, dtype=float)
    Qd = 0.5 * (Qd + Qd.T)
    return Qd, float(np.linalg.norm(entry, 2)) + (2 * n + 1) * _EPS * float(np.linalg.norm(Qd, 2))


def check_multi(
    plant: MultiPlant,
    L: np.ndarray,
    K: np.ndarray,
    P: np.ndarray,
    theta: np.ndarray,
    beta: float,
    *,
    max_pole_radius: float | None = None,
    max_k: float | None = None,
    safety: float = SAFETY,
) -> CertificateReport:
    """Re-check the certificate (P, theta) of gains (L, K) at decay rate ``beta`` [1/s].

    Parameters
    ----------
    plant : MultiPlant
        The plant and its sector constants.
    L : (n, m) array
        Observer gain.
    K : (p, m) array
        Output weighting of the friction velocities, v_hat = E xhat - K (C xhat - y).
    P : (n, n) array
        Lyapunov matrix of V = e'Pe.
    theta : (p,) array
        The diagonal of the multiplier Theta.
    beta : float
        Decay rate to check [1/s].
    max_pole_radius, max_k : float, optional
        Limits to check as well (observer poles in |s| < R, |K_ij| <= K).
    safety : float
        How many times over the strict inequalities must clear their rounding bounds.

    Returns
    -------
    CertificateReport
        ``passed`` only if every check passed.
    """
    L, K, P0 = (np.asarray(x, dtype=float) for x in (L, K, P))
    theta = np.asarray(theta, dtype=float).ravel()
    n, m, p = plant.n, plant.m, plant.p
    shapes = {
        "L": (L.shape, (n, m)),
        "K": (K.shape, (p, m)),
        "P": (P0.shape, (n, n)),
        "theta": (theta.shape, (p,)),
    }
    wrong = [f"{k} has shape {got}, needs {want}" for k, (got, want) in shapes.items() if got != want]
    if wrong:
        return CertificateReport((Check("shapes: " + "; ".join(wrong), False, math.nan, "true"),))
    values = (L, K, P0, theta, np.array([beta], dtype=float))
    if not all(np.all(np.isfinite(v)) for v in values):
        return CertificateReport(
            (Check("L, K, P, theta and beta finite", False, math.nan, "finite entries"),)
        )
    beta = float(beta)
    asym = float(np.linalg.norm(P0 - P0.T) / max(np.linalg.norm(P0), 1e-300))
    P = 0.5 * (P0 + P0.T)
    _, H = error_matrices(plant, L, K)
    Theta = np.diag(theta)
    terms = max(
        float(np.linalg.norm(np.abs(plant.B).T @ np.abs(P))),
        float(np.linalg.norm(np.abs(Theta) @ (np.abs(plant.E) + np.abs(K) @ np.abs(plant.C)))),
    )
    residual = float(np.linalg.norm(plant.B.T @ P - Theta @ H) / max(terms, 1e-300))
    d = _equilibrator(P)
    Pe = P * d[:, None] * d[None, :]
    evP = np.linalg.eigvalsh(Pe)
    p_bound = max(4 * n * _EPS * float(np.linalg.norm(Pe, 2)), 1e-300)
    Q, q_bound = _decay_matrix(plant, L, K, P, beta, d)
    evQ = np.linalg.eigvalsh(Q)
    q_bound = max(q_bound, 1e-300)
    checks = _lmi_checks(
        asym, theta, residual, evP[0] / p_bound, evQ[0] / q_bound, beta, safety=safety,
        names=("min theta_i (Theta diagonal)",
               "B'P = Theta H (residual relative to |B||P| and |Theta|(|E| + |K||C|))",
               "lambda_min(-(PM + M'P + 2 beta P)) / its rounding bound", "beta [1/s]"),
    )  # fmt: skip
    if max_k is not None:
        kmax = float(np.max(np.abs(K)))
        checks.append(Check("max |K_ij|", kmax <= max_k, kmax, f"<= {max_k:g}"))
    if max_pole_radius is not None:
        M, _ = error_matrices(plant, L, K)
        inside, radius, exact = poles_within(M, max_pole_radius)
        how = ", exact" if exact else ""
        checks.append(
            Check(f"max |eig M| [rad/s]{how}", inside, radius, f"< {max_pole_radius:g}", exact=exact)
        )
    return CertificateReport(tuple(checks))


def theorem2_multi(plant: MultiPlant, N: np.ndarray) -> CertificateReport:
    """Theorem 2 for p elements (module docstring): N of shape (p, n), finite, A + B N Hurwitz.

    Parameters
    ----------
    plant : MultiPlant
        The plant.
    N : (p, n) array
        State feedback, u = N xh + w.

    Returns
    -------
    CertificateReport
        ``passed`` only if N has the right shape, is finite and A + B N is Hurwitz.
    """
    from frictobs.checks.recheck import hurwitz_check

    N = np.asarray(N, dtype=float)
    want = (plant.p, plant.n)
    if N.shape != want:
        return CertificateReport((Check(f"N has shape {N.shape}, needs {want}", False, math.nan, "true"),))
    if not np.all(np.isfinite(N)):
        return CertificateReport((Check("N finite", False, math.nan, "finite entries"),))
    checks = [hurwitz_check(plant.A, plant.B, N)]
    off = plant.unactuated_indices
    if off:
        worst = float(np.max(np.abs(N[list(off)])))
        rows = ", ".join(str(i + 1) for i in off)
        checks.append(Check(f"N's rows of the unactuated element(s) {rows} zero (max |N_ij|)",
                            worst == 0.0, worst, "== 0"))  # fmt: skip
    return CertificateReport(tuple(checks))


def closed_loop_matrix(plant: MultiPlant, N: np.ndarray) -> np.ndarray:
    """Acl = A + B N - B_u Lambda_u E_u (module docstring, float64)."""
    off = list(plant.unactuated_indices)
    Bu, Eu = plant.B[:, off], plant.E[off]
    return plant.A + plant.B @ N - Bu @ np.diag(plant.lambdas[off]) @ Eu


def check_closed_loop(
    plant: MultiPlant, N: np.ndarray, P: np.ndarray, theta: np.ndarray, a: float, *, safety: float = SAFETY
) -> CertificateReport:
    """Re-check the closed-loop certificate (P, theta) of N at decay rate ``a`` [1/s] (module
    docstring, "Elements without an actuator"): P symmetric with lambda_min(P) above its rounding
    bound, theta_i > 0, B_u'P = Theta_u E_u to 1e-10 (relative), lambda_min(-(P Acl + Acl'P +
    2 a P)) above its rounding bound (Acl and the product formed in longdouble, in coordinates
    equilibrated by powers of two), and N's unactuated rows exactly zero.

    Parameters
    ----------
    plant : MultiPlant
        A plant with at least one unactuated element.
    N : (p, n) array
        State feedback.
    P : (n, n) array
        Lyapunov matrix of V = x'Px.
    theta : (p_u,) array
        The diagonal of Theta_u, one entry per unactuated element (in their order).
    a : float
        Decay rate to check [1/s].
    """
    N, P0 = (np.asarray(x, dtype=float) for x in (N, P))
    theta = np.asarray(theta, dtype=float).ravel()
    off = list(plant.unactuated_indices)
    n, pu = plant.n, len(off)
    shapes = {"N": (N.shape, (plant.p, n)), "P": (P0.shape, (n, n)), "theta": (theta.shape, (pu,))}
    wrong = [f"{k} has shape {got}, needs {want}" for k, (got, want) in shapes.items() if got != want]
    if not off:
        wrong.append("the plant has no unactuated element")
    if wrong:
        return CertificateReport((Check("shapes: " + "; ".join(wrong), False, math.nan, "true"),))
    if not all(np.all(np.isfinite(v)) for v in (N, P0, theta, np.array([a], dtype=float))):
        return CertificateReport((Check("N, P, theta and a finite", False, math.nan, "finite entries"),))
    a = float(a)
    asym = float(np.linalg.norm(P0 - P0.T) / max(np.linalg.norm(P0), 1e-300))
    P = 0.5 * (P0 + P0.T)
    Bu, Eu, lam = plant.B[:, off], plant.E[off], plant.lambdas[off]
    Theta = np.diag(theta)
    terms = max(
        float(np.linalg.norm(np.abs(Bu).T @ np.abs(P))), float(np.linalg.norm(np.abs(Theta) @ np.abs(Eu)))
    )
    residual = float(np.linalg.norm(Bu.T @ P - Theta @ Eu) / max(terms, 1e-300))
    d = _equilibrator(P)
    Pe = P * d[:, None] * d[None, :]
    evP = np.linalg.eigvalsh(Pe)
    p_bound = max(4 * n * _EPS * float(np.linalg.norm(Pe, 2)), 1e-300)
    ld = np.longdouble
    Dl = d.astype(ld)
    Acl = plant.A.astype(ld) + plant.B.astype(ld) @ N.astype(ld)
    Acl = Acl - Bu.astype(ld) @ np.diag(lam).astype(ld) @ Eu.astype(ld)
    Acl = Acl / Dl[:, None] * Dl[None, :]
    Pl = P.astype(ld) * Dl[:, None] * Dl[None, :]
    PM = Pl @ Acl
    Q = -(PM + PM.T + 2 * ld(a) * Pl)
    absM = np.abs(plant.A) + np.abs(plant.B) @ np.abs(N) + np.abs(Bu) @ np.abs(np.diag(lam)) @ np.abs(Eu)
    absM = absM / d[:, None] * d[None, :]
    absP = np.abs(P) * d[:, None] * d[None, :]
    entry = (n + plant.p + 4) * _EPS_LD * (2.0 * absP @ absM + 2.0 * abs(a) * absP)
    Qd = np.asarray(Q, dtype=float)
    Qd = 0.5 * (Qd + Qd.T)
    q_bound = float(np.linalg.norm(entry, 2)) + (2 * n + 1) * _EPS * float(np.linalg.norm(Qd, 2))
    q_bound = max(q_bound, 1e-300)
    evQ = np.linalg.eigvalsh(Qd)
    worst = float(np.max(np.abs(N[off])))
    checks = _lmi_checks(
        asym, theta, residual, evP[0] / p_bound, evQ[0] / q_bound, a, safety=safety,
        names=("min theta_i (Theta_u diagonal)",
               "B_u'P = Theta_u E_u (residual relative to |B_u||P| and |Theta_u||E_u|)",
               "lambda_min(-(P Acl + Acl'P + 2 a P)) / its rounding bound", "a [1/s]"),
    )  # fmt: skip
    checks.append(Check("N's unactuated rows zero (max |N_ij|)", worst == 0.0, worst, "== 0"))
    return CertificateReport(tuple(checks))


def _lmi_checks(
    asym: float,
    theta: np.ndarray,
    residual: float,
    p_ratio: float,
    q_ratio: float,
    rate: float,
    *,
    safety: float,
    names: tuple[str, str, str, str],
) -> list[Check]:
    """The checks every (P, Theta) certificate of this module makes: P symmetric, Theta diagonal
    positive, the equality's residual, P and the decay matrix beyond their rounding bounds (the
    ratios given), the rate positive; ``names`` = (Theta's, the equality's, the decay matrix's,
    the rate's)."""
    need = f"> {safety:g} (times the rounding bound)"
    theta_name, equality, decay, rate_name = names
    return [
        Check("P symmetric (relative asymmetry)", asym <= 1e-8, asym, "<= 1e-8"),
        Check(theta_name, bool(np.min(theta) > 0), float(np.min(theta)), "> 0"),
        Check(equality, residual <= EQUALITY_TOL, residual, f"<= {EQUALITY_TOL:g}"),
        Check("lambda_min(P) / its rounding bound", p_ratio > safety, float(p_ratio), need),
        Check(decay, q_ratio > safety, float(q_ratio), need),
        Check(rate_name, rate > 0, rate, "> 0"),
    ]
