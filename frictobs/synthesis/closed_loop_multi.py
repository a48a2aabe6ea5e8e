"""The closed-loop certificate of a state feedback N for the frictions no actuator compensates.

For a :class:`~frictobs.model.multi.MultiPlant` with unactuated elements (``actuated``), the
controller compensates the actuated frictions only. With the state known and those
compensations exact, the loop is (:mod:`frictobs.checks.multi`, "Elements without an actuator")

    x' = Acl x - B_u phi(E_u x),   Acl = A + B N - B_u Lambda_u E_u,   v phi(v) >= 0 per element,

and V = x'Px decays at 2a when P > 0, ``B_u'P = Theta_u E_u`` (Theta_u diagonal > 0) and
``P Acl + Acl'P + 2 a P <= 0``: the observer's KYP / circle-criterion LMI with M -> Acl,
B -> B_u, H -> E_u (L -> N, K = 0). It is posed by the verification builder of
:mod:`frictobs.synthesis.multi` (:func:`~frictobs.synthesis.multi.verify_problem` on
``scaling(Acl, B_u, C, E_u)``), the largest certified a is found by bisection, and a point counts
only when (P, theta), the equality repaired to rounding, passes the numpy re-check
:func:`frictobs.checks.multi.check_closed_loop`.

**What it proves.** |x(t)| <= sqrt(cond P) e^{-a t} |x(0)| for the state-feedback loop with the
actuated frictions compensated exactly, whatever the unactuated frictions do inside their sectors
(stiction included). It does not cover the observer's transient (xh != x) nor the compensation
error of a stuck element (w_i != f_i): those are simulated (:mod:`frictobs.simulation.multi`).

**Proven upper ends.** The LMI makes Acl + a I Hurwitz, so a < -max Re eig Acl. And for every
zero z of the square system (Acl, B_u, E_u) (a z with (zI - Acl) x = -B_u f, E_u x = 0, x != 0),
x*(P Acl + Acl'P) x = 2 Re(z) x*Px - 2 Re((E_u x)* Theta_u f) = 2 Re(z) x*Px, so the LMI needs
Re z <= -a: a < -max Re z. A zero with Re z >= 0 proves that no (P, Theta_u) certifies any a > 0
for this N. A mechanical element whose v is a velocity has such a zero at s = 0 whenever
Acl is Hurwitz: the equilibria x = (A + B N)^-1 B_u f, |f| within the element's stiction (the
load stuck with a twisted shaft, the motor's feedback holding it there), are not at x = 0, so
no feedback of the state makes the loop converge to 0: the zero is found by
:func:`loop_zeros` (a numerical rank decision, as :func:`frictobs.checks.multi.fixed_zeros`).
Otherwise, "not certified" at the search's floor is the solver's answer, not a proof.

**The rest set** (:func:`rest_outputs`). When ``E_u (A + B N)^-1 B_u = 0`` (to rounding, relative
1e-12: the zero at s = 0 above), every ``x = (A + B N)^-1 B_u f`` with f_i in F_i(0) =
[-Fs-_i, Fs+_i] is an equilibrium of that loop (E_u x = 0, so f_u = f is a friction force at rest).
A start there stays there, so the worst-case final error of |y_k| = |(C x)_k| is at least the
largest |(C x)_k| over that box, ``max(sum_i max(g_ki hi_i, g_ki lo_i), -sum_i min(g_ki hi_i,
g_ki lo_i))`` with ``g = C (A + B N)^-1 B_u``: a proven lower bound (for the loop with the state
known and the actuated frictions compensated exactly), not a bound on the error of any one run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs.checks.certificate import CertificateReport
from frictobs.checks.linsys import balance, spectral_radius
from frictobs.checks.multi import check_closed_loop, closed_loop_matrix
from frictobs.errors import InputError
from frictobs.model.multi import MultiPlant

__all__ = [
    "ClosedLoopCertificate",
    "closed_loop_certificate",
    "loop_zeros",
    "recheck_closed_loop",
    "rest_outputs",
]


@dataclass(frozen=True, eq=False)
class ClosedLoopCertificate:
    """The closed-loop certificate of N for the unactuated frictions (module docstring).

    Attributes
    ----------
    certified : bool
        A (P, theta) passed :func:`frictobs.checks.multi.check_closed_loop` at ``a`` > 0.
    a : float
        The largest certified decay rate of |x| found [1/s] (0 when not certified).
    P : (n, n) array or None
        Lyapunov matrix of V = x'Px.
    theta : (p_u,) array or None
        The diagonal of Theta_u, one per unactuated element.
    upper_bound : float
        Proven: no (P, Theta_u) certifies a >= this [1/s] (module docstring); <= 0: proven not
        certifiable at any a > 0.
    upper_bound_source : str
        Where the upper bound comes from.
    proven_not_certifiable : bool
        The upper bound is <= 0 (no certificate exists for this N, proven).
    reason : str
        One sentence: what was certified, or why not (proven or the solver's answer).
    zeros : (k,) complex array
        The zeros of (Acl, B_u, E_u) found [rad/s].
    solves : int
        SDP solves.
    rest : (m,) array or None
        :func:`rest_outputs`: the largest |y_k| over the loop's rest set [rad] (proven), or None
        when there is no such set or the plant has no friction models.
    """

    certified: bool
    a: float
    P: np.ndarray | None
    theta: np.ndarray | None
    upper_bound: float
    upper_bound_source: str
    proven_not_certifiable: bool
    reason: str
    zeros: np.ndarray
    solves: int = 0
    rest: np.ndarray | None = None

    @property
    def alpha(self) -> float:
        """sqrt(cond P): |x(t)| <= alpha e^{-a t} |x(0)| (nan without P) [-]."""
        if self.P is None:
            return math.nan
        ev = np.linalg.eigvalsh(self.P)
        return float(np.sqrt(ev[-1] / ev[0]))

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description (complex zeros as [re, im] pairs)."""
        return {
            "certified": self.certified,
            "a": self.a,
            "P": None if self.P is None else self.P.tolist(),
            "theta": None if self.theta is None else self.theta.tolist(),
            "upper_bound": self.upper_bound,
            "upper_bound_source": self.upper_bound_source,
            "proven_not_certifiable": self.proven_not_certifiable,
            "reason": self.reason,
            "zeros": [[float(z.real), float(z.imag)] for z in self.zeros],
            "solves": self.solves,
            "rest_outputs": None if self.rest is None else self.rest.tolist(),
            "covers": "the state-feedback loop with the actuated frictions compensated exactly; "
            "the observer transient and the compensation error are not covered (simulated)",
        }


def loop_zeros(plant: MultiPlant, N: np.ndarray) -> np.ndarray:
    """The zeros of the square system (Acl, B_u, E_u) [rad/s]: the z at which
    ``[[Acl - z I, B_u], [E_u, 0]]`` is singular, from the generalized eigenvalues of the pencil
    (balanced and time-normalised), each kept when the smallest singular value of the pencil at
    z is below 1e-8 of its scale (a numerical rank decision)."""
    from scipy.linalg import eigvals

    off = list(plant.unactuated_indices)
    Acl = closed_loop_matrix(plant, N)
    Bu, Eu = plant.B[:, off], plant.E[off]
    n, pu = plant.n, len(off)
    d = balance(np.abs(Acl) + np.abs(Bu) @ np.abs(Bu).T + np.abs(Eu).T @ np.abs(Eu) + 1e-300)
    Ab, Bb, Eb = Acl * d[None, :] / d[:, None], Bu / d[:, None], Eu * d[None, :]
    Bb = Bb / np.linalg.norm(Bb, axis=0)
    Eb = Eb / np.linalg.norm(Eb, axis=1, keepdims=True)
    rho = max(float(np.linalg.norm(Ab, 2)), 1e-300)
    Ab = Ab / rho
    pencil = np.block([[Ab, Bb], [Eb, np.zeros((pu, pu))]])
    mass = np.block([[np.eye(n), np.zeros((n, pu))], [np.zeros((pu, n + pu))]])
    with np.errstate(all="ignore"):
        z = eigvals(pencil, mass)
    keep = []
    for zi in z[np.isfinite(z)]:
        sq = np.block([[Ab - zi * np.eye(n), Bb], [Eb, np.zeros((pu, pu))]])
        if np.linalg.svd(sq, compute_uv=False)[-1] <= 1e-8 * max(1.0, abs(zi)):
            keep.append(zi * rho)
    return np.array(keep, dtype=complex)


def rest_outputs(plant: MultiPlant, N: np.ndarray) -> np.ndarray | None:
    """The largest |y_k| over the rest set of the loop (module docstring) [rad], or None when
    ``E_u (A + B N)^-1 B_u`` is not zero to rounding, A + B N is singular, or the plant has no
    friction models."""
    if plant.frictions is None:
        return None
    off = list(plant.unactuated_indices)
    F = plant.A + plant.B @ N
    Bu, Eu = plant.B[:, off], plant.E[off]
    try:
        X = np.linalg.solve(F, Bu)
    except np.linalg.LinAlgError:
        return None
    scale = float(np.linalg.norm(Eu) * np.linalg.norm(X))
    if not float(np.linalg.norm(Eu @ X)) <= 1e-12 * max(scale, 1e-300):
        return None
    g = plant.C @ X
    hi = np.array([plant.frictions[i].positive.Fs for i in off])
    lo = -np.array([plant.frictions[i].negative.Fs for i in off])
    up = np.maximum(g * hi, g * lo).sum(axis=1)
    down = np.minimum(g * hi, g * lo).sum(axis=1)
    return np.maximum(up, -down)


def closed_loop_certificate(
    plant: MultiPlant, N: Any, *, rtol: float = 1e-3, solver: str = "CLARABEL"
) -> ClosedLoopCertificate:
    """The largest decay rate a of the state-feedback loop that a (P, Theta_u) certifies, or why
    none does (module docstring).

    Parameters
    ----------
    plant : MultiPlant
        A plant with at least one unactuated element.
    N : (p, n) array
        State feedback with the unactuated rows zero
        (:func:`frictobs.synthesis.multi_feedback.place_multi`).
    rtol : float
        Relative tolerance of the bisection on a.
    solver : str
        cvxpy SDP solver.

    Raises
    ------
    InputError
        Not a MultiPlant, no unactuated element, or N of the wrong shape or with a nonzero
        unactuated row.
    """
    from frictobs.synthesis.multi import (
        FLOOR,
        _bisect,
        _solve,
        _to_plant_units,
        repair_equality,
        scaling,
        verify_problem,
    )

    if not isinstance(plant, MultiPlant):
        raise InputError(f"plant must be a frictobs MultiPlant, received {type(plant).__name__}")
    off = list(plant.unactuated_indices)
    if not off:
        raise InputError(
            f"every element of {plant.name!r} is actuated: the loop needs no closed-loop certificate "
            "(Theorem 2: A + B N Hurwitz); give a plant with actuated False for some element"
        )
    N = np.array(N, dtype=float)
    if N.shape != (plant.p, plant.n) or not np.all(np.isfinite(N)):
        raise InputError(f"N must be a finite ({plant.p}, {plant.n}) array, received shape {N.shape}")
    if np.any(N[off] != 0.0):
        raise InputError(
            f"N's rows of the unactuated element(s) {[i + 1 for i in off]} must be zero (no input), "
            f"received {N[off].tolist()}; place N with place_multi"
        )
    if not (isinstance(rtol, float) and 0 < rtol < 1):
        raise InputError(f"rtol must be a float in (0, 1), received {rtol!r}")
    Acl = closed_loop_matrix(plant, N)
    zeros = loop_zeros(plant, N)
    abscissa = float(np.max(np.linalg.eigvals(Acl).real))
    bound, source = -abscissa, "-max Re eig Acl: the LMI makes Acl + a I Hurwitz"
    if zeros.size and -float(np.max(zeros.real)) < bound:
        zr = zeros[np.argmax(zeros.real)]
        bound = -float(zr.real)
        source = (
            f"the zero z = {zr.real:.4g}{zr.imag:+.4g}j of (Acl, B_u, E_u): the LMI needs Re z <= -a "
            "(a numerical rank decision)"
        )

    rest = rest_outputs(plant, N)

    def fail(reason: str, proven: bool, solves: int = 0) -> ClosedLoopCertificate:
        return ClosedLoopCertificate(
            False, 0.0, None, None, bound, source, proven, reason, zeros, solves, rest
        )

    if not bound > 0:
        why = []
        if abscissa >= 0:
            why.append(f"Acl = A + B N - B_u Lambda_u E_u is not Hurwitz (max Re eig = {abscissa:.4g} 1/s)")
        bad = zeros[zeros.real >= 0]
        if bad.size:
            shown = ", ".join(f"{z.real:.3g}{z.imag:+.3g}j" for z in bad)
            why.append(f"(Acl, B_u, E_u) has the zero(s) {shown} with Re z >= 0 (the LMI needs Re z <= -a)")
        return fail("not certifiable at any a > 0 (proven): " + "; and ".join(why), True)
    Bu, Eu = plant.B[:, off], plant.E[off]
    w0 = max(spectral_radius(Acl), 1e-12)
    sc = scaling(Acl, Bu, plant.C, Eu, w0=w0)
    mp = verify_problem(sc, multiplier="diagonal")
    solves = 0

    def certify(a: float) -> tuple | None:
        nonlocal solves
        solves += 1
        if not _solve(mp, a / w0, solver):
            return None
        Pz, thz, _ = repair_equality(
            sc, mp.P.value, np.atleast_1d(mp.theta.value), None, multiplier="diagonal"
        )
        P, theta = _to_plant_units(sc, Pz, np.asarray(thz, dtype=float))
        return (P, theta) if check_closed_loop(plant, N, P, theta, a).passed else None

    lo, best, _ = _bisect(certify, bound, rtol, proven_hi=True)
    if best is None:
        return fail(
            f"not certified: no (P, Theta_u) passed the re-check down to a = {FLOOR * bound:.3g} 1/s "
            "(the solver's answer, not a proof)",
            False,
            solves,
        )
    P, theta = best
    return ClosedLoopCertificate(
        True, float(lo), P, theta, bound, source, False,
        f"certified: a = {lo:.4g} 1/s for the state-feedback loop (the observer transient and the "
        "compensation error are not covered)", zeros, solves, rest,
    )  # fmt: skip


def recheck_closed_loop(plant: MultiPlant, N: np.ndarray, cert: ClosedLoopCertificate) -> CertificateReport:
    """:func:`frictobs.checks.multi.check_closed_loop` of a certified ``cert`` (its P, theta, a)."""
    if not cert.certified or cert.P is None or cert.theta is None:
        raise InputError("the closed-loop certificate is not certified: there is nothing to re-check")
    return check_closed_loop(plant, N, cert.P, cert.theta, cert.a)
