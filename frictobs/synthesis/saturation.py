"""The feedback gain N for a torque limit: invariant-ellipsoid LMIs (Boyd et al. 1994, sec. 7.2).

With the observer of eq. (12) fed the applied torque, ``u = N xh + c F(v_hat)``, and below the
limit the estimate and the error ``e = x - xh`` obey (eq. 13, 14)

    xh' = (A + B N) xh + L C e,    e' = M e - B phi,    v_hat = E xh + k C e,

``M = A - L C - lambda B H``, ``H = E - k C`` and ``phi H e >= 0`` (the incremental sector
condition, eq. 5). For ``V = xh'Q^-1 xh + e'S e`` with ``S B = t H'`` (t >= 0, the KYP equality
of Theorem 1 up to scale, so that ``-2 e'S B phi <= 0``), the LMI, with ``Y = N Q``,

    [[A Q + Q A' + B Y + Y'B' + 2 a Q,  L C               ],
     [C'L',                               S M + M'S + 2 a S ]]  <= 0                      (D)

gives ``V' <= -2 a V``: every level set ``{V <= r}`` is invariant and decays at rate a. S is
a variable (the error's own ellipsoid, chosen with Q; the design's P is one feasible S at
``a <= beta`` but a loose one when its alpha is large). The start (the observer's initial state
``xhat0`` and every corner ``x0_i`` of the plant's start polytope, ``e0_i = x0_i - xhat0``) lies
in ``{V <= 1}`` when, for every i,

    [[1 - e0_i'S e0_i, xhat0'], [xhat0, Q]] >= 0.                                          (S)

The demanded torque is bounded by ``|u| <= |N xh| + c Fs + c |Fv| |E xh + k C e|`` (eq. 11:
``|F(v)| <= max(Fs+, Fs-) + max|Fv| |v|``), whose supremum over ``{V <= 1}`` is at most the
largest over the sign pairs (s1, s2) of ``sqrt(g1 Q g1' + g2 S^-1 g2')`` with
``g1 = N + s1 c Fv E``, ``g2 = s2 c Fv k C``: by a Schur complement

    [[tau, Y + s1 c Fv E Q, g2], [., Q, 0], [., 0, S]] >= 0                                    (T)

bounds its square by tau. Minimising tau subject to (D), (S), (T) (N free, or fixed as in
:func:`region_lmi`), and bisecting on a for the fastest N whose tau keeps ``sqrt(tau) + c Fs``
below the limit (:func:`feedback_for_limit`), chooses N. The builders (:func:`torque_lmi`) are
apart from the solve (:func:`solve_torque_lmi`) and the recovery of ``N = Y Q^-1`` and of S
(repaired so that ``S B = t H'`` holds to rounding); every number reported is re-derived from
(N, Q, S) in numpy by :func:`frictobs.checks.torque.check_region`, independently of the solver.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs.errors import InfeasibleError, InputError, NumericalError

__all__ = ["TorqueData", "TorqueLMI", "TorquePoint", "bisect_decay", "feedback_for_limit", "region_lmi",
           "solve_torque_lmi", "solved_with_clarabel", "torque_lmi"]  # fmt: skip

#: The torque bound is posed this much inside the limit, so that the re-check in numpy (which
#: does not trust the solver's last digits) still finds it inside.
LIMIT_BACKOFF = 1e-4
#: Bisection on the decay rate a stops at this relative width.
DECAY_RTOL = 1e-3


@dataclass(frozen=True, eq=False)
class TorqueData:
    """The numbers of the torque LMIs (module docstring), P scaled to unit largest eigenvalue.

    Attributes
    ----------
    A, B, C, E : arrays
        The controller's model.
    L : (n, m) array
        Observer gain; ``LC = L C``.
    k : (m,) array
        Weighting of eq. (10).
    M, H : arrays
        ``A - L C - lambda B H`` and ``E - k C`` (eq. 14, 16).
    beta : float
        Certified decay rate of the observer error [1/s] (the bisection's upper end).
    xhat0 : (n,) array
        Observer initial state.
    e0 : (q, n) array
        Initial errors ``x0_i - xhat0`` at the corners of the start set.
    Fs, Fv : float
        ``c max(Fs+, Fs-)`` [N m] and ``c max(|Fv+|, |Fv-|)`` [N m s/rad] of the compensator.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    E: np.ndarray
    L: np.ndarray
    k: np.ndarray
    M: np.ndarray
    H: np.ndarray
    beta: float
    xhat0: np.ndarray
    e0: np.ndarray
    Fs: float
    Fv: float

    @property
    def n(self) -> int:
        return self.A.shape[0]


@dataclass(frozen=True, eq=False)
class TorqueLMI:
    """A built problem: the cvxpy problem, its decay parameter ``a`` and its variables."""

    problem: Any
    a: Any
    Q: Any
    Y: Any
    S: Any
    t: Any
    tau: Any
    fixed_N: np.ndarray | None
    data: TorqueData


@dataclass(frozen=True, eq=False)
class TorquePoint:
    """A solve: Q, N (recovered N = Y Q^-1, or the fixed one), S (repaired), tau and the decay a."""

    Q: np.ndarray
    N: np.ndarray
    S: np.ndarray
    tau: float
    a: float


def torque_lmi(data: TorqueData, *, N: np.ndarray | None = None) -> TorqueLMI:
    """(D), (S), (T) and ``S B = t H'`` with the objective min tau; ``a`` a cvxpy parameter;
    ``N`` fixed or free."""
    import cvxpy as cp

    n = data.n
    A, B, M = data.A, data.B, data.M
    LC = data.L @ data.C
    a = cp.Parameter(nonneg=True, name="a")
    Q = cp.Variable((n, n), symmetric=True, name="Q")
    S = cp.Variable((n, n), symmetric=True, name="S")
    t = cp.Variable(nonneg=True, name="t")
    tau = cp.Variable(nonneg=True, name="tau")
    Y = cp.Variable((1, n), name="Y") if N is None else None
    NQ = Y if N is None else np.asarray(N, dtype=float).reshape(1, n) @ Q
    BY = B @ NQ
    top = A @ Q + Q @ A.T + BY + BY.T + 2 * a * Q
    D = cp.bmat([[top, LC], [LC.T, S @ M + M.T @ S + 2 * a * S]])
    cons = [0.5 * (D + D.T) << 0, t * data.H.reshape(n, 1) == S @ B, Q >> 1e-12 * np.eye(n)]
    x0 = data.xhat0.reshape(n, 1)
    for e in data.e0:
        c = cp.reshape(1 - e @ S @ e, (1, 1), order="C")
        St = cp.bmat([[c, x0.T], [x0, Q]])
        cons.append(0.5 * (St + St.T) >> 0)
    kC = (data.k.reshape(1, -1) @ data.C).reshape(1, n)
    signs = [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] if data.Fv > 0 else [(0.0, 0.0)]
    for s1, s2 in signs:
        g1 = NQ + s1 * data.Fv * (data.E.reshape(1, n) @ Q)
        g2 = s2 * data.Fv * kC
        T = cp.bmat([
            [cp.reshape(tau, (1, 1), order="C"), g1, g2],
            [g1.T, Q, np.zeros((n, n))],
            [g2.T, np.zeros((n, n)), S],
        ])  # fmt: skip
        cons.append(0.5 * (T + T.T) >> 0)
    return TorqueLMI(cp.Problem(cp.Minimize(tau), cons), a, Q, Y, S, t, tau,
                     None if N is None else np.asarray(N, dtype=float).reshape(1, n), data)  # fmt: skip


def region_lmi(data: TorqueData, N: np.ndarray) -> TorqueLMI:
    """:func:`torque_lmi` for a given feedback gain (the largest certified region of that N)."""
    return torque_lmi(data, N=N)


def solved_with_clarabel(problem: Any) -> bool:
    """Solve the cvxpy ``problem`` with Clarabel: True when it reports an (inaccurate) optimum;
    False on a solver error or a Rust panic of Clarabel ("inaccurate": the numpy re-check
    decides, not the solver)."""
    import cvxpy as cp

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            problem.solve(solver=cp.CLARABEL)
    except (cp.error.SolverError, ArithmeticError):
        return False
    except BaseException as exc:  # Clarabel's Rust panic derives from BaseException
        if type(exc).__name__ != "PanicException":
            raise
        return False
    return problem.status in ("optimal", "optimal_inaccurate")


def solve_torque_lmi(lmi: TorqueLMI, a: float) -> TorquePoint | None:
    """Solve at decay ``a`` with Clarabel; None when the solver finds no (accurate) optimum."""
    lmi.a.value = float(a)
    if not solved_with_clarabel(lmi.problem) or lmi.Q.value is None:
        return None
    Q = np.array(lmi.Q.value, dtype=float)
    Q = 0.5 * (Q + Q.T)
    if lmi.fixed_N is None:
        try:
            N = np.linalg.solve(Q, np.array(lmi.Y.value, dtype=float).reshape(-1)).reshape(1, -1)
        except np.linalg.LinAlgError:
            return None
    else:
        N = lmi.fixed_N
    S = np.array(lmi.S.value, dtype=float)
    t = float(lmi.t.value)
    if not (math.isfinite(t) and t > 0.0):
        return None
    from frictobs.checks.certificate import repair_equality

    d = lmi.data
    S = t * repair_equality(0.5 * (S + S.T) / t, d.B, d.H.reshape(1, -1))  # S B = t H' to rounding
    return TorquePoint(Q=Q, N=N, S=S, tau=float(lmi.tau.value), a=float(a))


def feedback_for_limit(
    data: TorqueData, margin: float, *, a_max: float, force: str = "N m", accept: Any = None
) -> tuple[TorquePoint, int]:
    """The fastest N (largest a in [0, a_max)) whose torque bound sqrt(tau) stays below ``margin``
    (= limit - c Fs [N m]); returns the point and the number of solves. ``force`` is the unit
    its refusal names (the plant's, :mod:`frictobs.model.units`); ``accept(point)``, when given,
    must also hold for a decay rate to count as reached (the caller's numpy re-check).

    Raises
    ------
    InfeasibleError
        Even at a = 0 no N keeps the bound below the limit from this start.
    NumericalError
        The solver gave no answer at a = 0.
    """
    if not (math.isfinite(margin) and margin > 0.0):
        raise InputError(f"the torque margin must be finite and > 0, received {margin}")
    lmi = torque_lmi(data)
    target = (margin * (1.0 - LIMIT_BACKOFF)) ** 2
    solves = 1
    best = solve_torque_lmi(lmi, 0.0)
    if best is None:
        raise NumericalError("the torque-limit LMI found no answer at a = 0 (Clarabel); check the units")
    if best.tau > target:
        raise InfeasibleError(
            "no feedback gain was found that provably keeps the torque below the limit from this start: "
            f"at decay 0 the smallest bound certified is {math.sqrt(best.tau) + data.Fs:.4g} {force} (the "
            "observer transient and the compensation; the invariant-ellipsoid certificate's answer, not a "
            "proof that no N exists); raise `max_torque`, start closer to rest or design a slower observer"
        )
    return bisect_decay(
        lambda a: solve_torque_lmi(lmi, a),
        a_max=float(a_max),
        counts=lambda pt: pt.tau <= target and (accept is None or accept(pt)),
        best=best,
        solves=solves,
    )


def bisect_decay(
    solve: Any, *, a_max: float, counts: Any, best: Any, solves: int, give_up_below: float = 0.0
) -> tuple[Any, int]:
    """Bisect the decay rate a in [0, a_max) of a torque-limit LMI to relative ``DECAY_RTOL``.

    ``solve(a)`` is the point at rate a or None; a rate is reached when ``counts(point)`` holds
    (its bound inside the limit and the caller's numpy re-check). ``best`` is the point of the
    start (a = 0, or None when it did not count) and ``solves`` the solves so far. With
    ``give_up_below`` > 0 the search stops once nothing has counted and the upper end fell below it.
    Returns the point of the largest rate reached (or ``best``) and the number of solves.
    """
    lo, hi = 0.0, a_max
    while hi - lo > DECAY_RTOL * max(hi, 1e-12):
        mid = 0.5 * (lo + hi)
        pt = solve(mid)
        solves += 1
        if pt is not None and counts(pt):
            lo, best = mid, pt
        else:
            hi = mid
            if best is None and hi < give_up_below:
                break  # nothing counted down to the caller's floor
    return best, solves


def margin_of(lo: float, hi: float, Fs: float) -> float:
    """``min(-lo, hi) - Fs``: what the drive leaves for N xh and the viscous compensation [N m]."""
    return min(-lo, hi) - Fs
