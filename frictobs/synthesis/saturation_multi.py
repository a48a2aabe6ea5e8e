"""The feedback gain N (p x n) for per-element torque limits: invariant-ellipsoid LMIs for p inputs.

The p-element form of :mod:`frictobs.synthesis.saturation` (Boyd et al. 1994, sec. 7.2). The
plant ``x' = A x - B F(E x) + B u`` has p friction elements and p inputs (B n x p, E p x n); the
observer (eq. 12 per element) with K p x m, ``H = E - K C`` and ``M = A - L C - B Lambda H``
is fed the applied torque, and the controller is ``u = N xh + w`` with N p x n and the
compensation ``w_i in F_i(z_i)``, ``z = E xh + K (y - C xh) = E xh + K C e`` (eq. 11 per
element). With ``w = fh`` (the observer's own friction estimate, eq. 11) and below every
element's limit the estimate and the error ``e = x - xh`` obey (eq. 13, 14)

    xh' = (A + B N) xh + L C e,    e' = M e - B phi,    (H e)_i phi_i >= 0 for each i,

the monotone increments phi_i of each friction on its own (eq. 5 per element). For

    V = xh'Q^-1 xh + e'S e,    S B = H' T,    T = diag(t_1, ..., t_p) >= 0,

the friction term of ``d/dt e'Se`` is ``-2 e'S B phi = -2 e'H'T phi = -2 sum_i t_i (H e)_i phi_i
<= 0``: a multiplier per element, the diagonal structure of the p-element certificate
(:mod:`frictobs.synthesis.multi`; a full T would need a coupled monotone map). With ``Y = N Q``
(p x n) the decay LMI

    [[A Q + Q A' + B Y + Y'B' + 2 a Q,  L C               ],
     [C'L',                               S M + M'S + 2 a S ]]  <= 0                      (D)

gives ``V' <= -2 a V``: each level set ``{V <= r}`` is invariant and decays at rate a (as for
p = 1; the blocks are those of eq. 13-14 with B and N of p columns and rows). The start (the
observer's ``xhat0`` and each corner ``x0_j`` of the plant's start box, ``e0_j = x0_j - xhat0``)
lies in ``{V <= 1}`` when

    [[1 - e0_j'S e0_j, xhat0'], [xhat0, Q]] >= 0   for every j.                            (S)

**The torque of element i.** By eq. (11) per element, ``|F_i(v)| <= Fs_i + Fv_i |v|`` with
``Fs_i = max(Fs+_i, Fs-_i)`` and ``Fv_i = max(|Fv+_i|, |Fv-_i|)`` of element i's friction model,
so ``|u_i| <= |N_i xh| + Fs_i + Fv_i |(E xh + K C e)_i|``. Since ``|a| + |b| = max_s |a + s b|``,
the linear part is the largest over sign pairs (s1, s2) of ``|g1 xh + g2 e|`` with
``g1 = N_i + s1 Fv_i E_i`` and ``g2 = s2 Fv_i (K C)_i`` (rows), and over ``{V <= 1}`` the supremum
of ``|g1 xh + g2 e|`` is ``sqrt(g1 Q g1' + g2 S^-1 g2')`` (the ellipsoid's support function). So,
with ``m_i = min(-lo_i, hi_i) - Fs_i`` the room that element i's limit ``[lo_i, hi_i]`` leaves
for it, the Schur complement

    [[r, (Y_i + s1 Fv_i E_i Q) / m_i, s2 Fv_i (K C)_i / m_i], [., Q, 0], [., 0, S]] >= 0     (T_i)

for every element i and sign pair bounds the torque of element i over ``{V <= 1}`` by
``Fs_i + m_i sqrt(r)``: every element stays within its limit when ``r <= 1``. One scalar r for
all elements (each scaled by its own room) makes the problem homogeneous as for p = 1: for a
given N the largest certified multiple of the start is ``1 / sqrt(r)`` (Q and S scale together),
and minimising r maximises it.

Minimising r subject to (D), (S), (T_i) and ``S B = H' T`` (N free, ``Y`` a variable, or fixed as in
:func:`region_lmi_multi`), and bisecting on a for the fastest N with ``r`` below 1 (less
:data:`~frictobs.synthesis.saturation.LIMIT_BACKOFF`, so that the numpy re-check finds it inside;
:func:`feedback_for_limit_multi_lmi`), chooses N. For p = 1, ``r m^2`` is the p = 1 module's tau
and the problem is that module's. The builder (:func:`torque_lmi_multi`) is apart from the solve
and the recovery (:func:`solve_torque_lmi_multi`: ``N = Y Q^-1``; (S, t) moved onto
``S B = H' T`` by the minimum-norm correction of :func:`frictobs.synthesis.multi.repair_equality`,
so that it holds to rounding); every number reported is re-derived from (N, Q, S) in numpy by
:func:`frictobs.checks.torque.check_region_multi`, independently of the solver.

**Coordinates.** The conditions are invariant under a change of state coordinates ``x = T z``
(T diagonal: ``Q_z = T^-1 Q T^-1``, ``S_z = T S T``, ``N_z = N T``, t unchanged; (D) by the congruence
diag(T^-1, T)) and homogeneous in the start (the start divided by c: ``Q / c^2``, ``c^2 S``,
``c^2 t``, ``r / c^2``, the same N). The LMI is posed in the balanced coordinates of the p-element
synthesis (:func:`frictobs.synthesis.multi.scaling` of (M, B, C, H)) with the start scaled to
norm :data:`START_NORM` (:func:`balance`), and its point mapped back exactly; the solver's answer
depends on the problem's scaling (measured on the two-mass drive: without it the region of a
given N drifted by 7 % over four decades of start size, with it by 1e-7), the numbers reported
do not: they are re-derived in the plant's coordinates.

The certificate is the continuous-time loop's with ``w = fh``; a sampled controller, and a
compensation that departs from fh (the simulator's ramp while an observer element sticks, see
:mod:`frictobs.simulation.multi`), are simulated, not covered.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs.errors import InfeasibleError, InputError, NumericalError
from frictobs.synthesis.saturation import DECAY_RTOL, LIMIT_BACKOFF, bisect_decay, solved_with_clarabel

__all__ = [
    "START_NORM",
    "MultiTorqueData",
    "MultiTorqueLMI",
    "MultiTorquePoint",
    "balance",
    "feedback_for_limit_multi_lmi",
    "region_lmi_multi",
    "sign_pairs",
    "solve_torque_lmi_multi",
    "torque_lmi_multi",
]


#: The start's largest norm (observer start, or an initial error) in the balanced coordinates the
#: LMI is posed in (module docstring; chosen where the region of a given N does not depend on
#: the start's size, measured on the two-mass drive: 3 to 30).
START_NORM = 10.0


@dataclass(frozen=True, eq=False)
class MultiTorqueData:
    """The numbers of the p-element torque LMIs (module docstring).

    Attributes
    ----------
    A, B, C, E : arrays
        The controller's model (B n x p, E p x n).
    L : (n, m) array
        Observer gain.
    K : (p, m) array
        Output weighting of the friction velocities.
    M, H : arrays
        ``A - L C - B Lambda H`` (n x n) and ``E - K C`` (p x n) (eq. 14, 16 per element).
    beta : float
        Certified decay rate of the observer error [1/s] (the bisection's upper end).
    xhat0 : (n,) array
        Observer initial state.
    e0 : (q, n) array
        Initial errors ``x0_j - xhat0`` at the corners of the start set.
    Fs, Fv : (p,) arrays
        ``max(Fs+_i, Fs-_i)`` [N m] and ``max(|Fv+_i|, |Fv-_i|)`` [N m s/rad] of each element.
    room : (p,) array
        ``m_i = min(-lo_i, hi_i) - Fs_i`` [N m], > 0: what element i's limit leaves for
        ``N_i xh`` and the viscous compensation.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    E: np.ndarray
    L: np.ndarray
    K: np.ndarray
    M: np.ndarray
    H: np.ndarray
    beta: float
    xhat0: np.ndarray
    e0: np.ndarray
    Fs: np.ndarray
    Fv: np.ndarray
    room: np.ndarray

    @property
    def n(self) -> int:
        return self.A.shape[0]

    @property
    def p(self) -> int:
        return self.B.shape[1]


@dataclass(frozen=True, eq=False)
class MultiTorqueLMI:
    """A built problem: the cvxpy problem, its decay parameter ``a`` and its variables (in the
    coordinates it is posed in), ``fixed_N`` (plant coordinates) or None, ``data`` (plant
    coordinates), and the map back: ``T`` (the diagonal of x = T z, None: posed in the plant's
    coordinates) and ``c`` (the start divided by c), :func:`balance`."""

    problem: Any
    a: Any
    Q: Any
    Y: Any
    S: Any
    t: Any
    r: Any
    fixed_N: np.ndarray | None
    data: MultiTorqueData
    T: np.ndarray | None = None
    c: float = 1.0


@dataclass(frozen=True, eq=False)
class MultiTorquePoint:
    """A solve: Q, N (recovered ``N = Y Q^-1``, or the fixed one), S (repaired), t, r and the decay a."""

    Q: np.ndarray
    N: np.ndarray
    S: np.ndarray
    t: np.ndarray
    r: float
    a: float


def sign_pairs(fv: float) -> list[tuple[float, float]]:
    """The sign pairs (s1, s2) of the torque bound (module docstring): four when the element has a
    viscous slope, the one (0, 0) when it has none (the p = 1 module's pairs)."""
    return [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] if fv > 0 else [(0.0, 0.0)]


def balance(data: MultiTorqueData) -> tuple[MultiTorqueData, np.ndarray, float]:
    """(the data in the coordinates ``x = T z`` with the start divided by c, T (the diagonal), c):
    T of :func:`frictobs.synthesis.multi.scaling` of (M, B, C, H), c so that the start's largest
    norm there is :data:`START_NORM` (module docstring)."""
    from dataclasses import replace

    from frictobs.checks.linsys import spectral_radius
    from frictobs.synthesis.multi import scaling

    rho = spectral_radius(data.M)
    T = scaling(data.M, data.B, data.C, data.H, w0=rho if rho > 0 else 1.0).T
    xh, e0 = data.xhat0 / T, data.e0 / T[None, :]
    size = max(float(np.linalg.norm(xh)), float(np.max(np.linalg.norm(e0, axis=1), initial=0.0)))
    c = size / START_NORM if size > 0 else 1.0
    z = replace(data, A=data.A / T[:, None] * T[None, :], B=data.B / T[:, None], C=data.C * T[None, :],
                E=data.E * T[None, :], L=data.L / T[:, None], M=data.M / T[:, None] * T[None, :],
                H=data.H * T[None, :], xhat0=xh / c, e0=e0 / c)  # fmt: skip
    return z, T, c


def torque_lmi_multi(
    data: MultiTorqueData, *, N: np.ndarray | None = None, balanced: bool = True
) -> MultiTorqueLMI:
    """(D), (S), (T_i) and ``S B = H' T`` with the objective min r; ``a`` a cvxpy parameter; ``N``
    (p x n) fixed or free; ``balanced``: posed in the coordinates of :func:`balance` (the solve maps
    its point back), else in the plant's."""
    if not balanced:
        return _posed(data, N)
    from dataclasses import replace

    z, T, c = balance(data)
    fixed = None if N is None else np.asarray(N, dtype=float).reshape(data.p, data.n)
    posed = _posed(z, None if fixed is None else fixed * T[None, :])
    return replace(posed, data=data, T=T, c=c, fixed_N=fixed)


def _posed(data: MultiTorqueData, N: np.ndarray | None) -> MultiTorqueLMI:
    """The LMI of :func:`torque_lmi_multi` in the coordinates of ``data``."""
    import cvxpy as cp

    n, p = data.n, data.p
    A, B, M = data.A, data.B, data.M
    LC = data.L @ data.C
    a = cp.Parameter(nonneg=True, name="a")
    Q = cp.Variable((n, n), symmetric=True, name="Q")
    S = cp.Variable((n, n), symmetric=True, name="S")
    t = cp.Variable(p, nonneg=True, name="t")
    r = cp.Variable(nonneg=True, name="r")
    fixed = None if N is None else np.asarray(N, dtype=float).reshape(p, n)
    Y = cp.Variable((p, n), name="Y") if fixed is None else None
    NQ = Y if fixed is None else fixed @ Q
    BY = B @ NQ
    top = A @ Q + Q @ A.T + BY + BY.T + 2 * a * Q
    D = cp.bmat([[top, LC], [LC.T, S @ M + M.T @ S + 2 * a * S]])
    cons = [0.5 * (D + D.T) << 0, data.H.T @ cp.diag(t) == S @ B, Q >> 1e-12 * np.eye(n)]
    x0 = data.xhat0.reshape(n, 1)
    for e in data.e0:
        c = cp.reshape(1 - e @ S @ e, (1, 1), order="C")
        St = cp.bmat([[c, x0.T], [x0, Q]])
        cons.append(0.5 * (St + St.T) >> 0)
    KC = data.K @ data.C
    zero = np.zeros((n, n))
    for i in range(p):
        mi = float(data.room[i])
        for s1, s2 in sign_pairs(float(data.Fv[i])):
            g1 = (NQ[i : i + 1, :] + s1 * data.Fv[i] * (data.E[i : i + 1, :] @ Q)) / mi
            g2 = s2 * data.Fv[i] * KC[i : i + 1, :] / mi
            T = cp.bmat([
                [cp.reshape(r, (1, 1), order="C"), g1, g2],
                [g1.T, Q, zero],
                [g2.T, zero, S],
            ])  # fmt: skip
            cons.append(0.5 * (T + T.T) >> 0)
    return MultiTorqueLMI(cp.Problem(cp.Minimize(r), cons), a, Q, Y, S, t, r, fixed, data)


def region_lmi_multi(data: MultiTorqueData, N: np.ndarray) -> MultiTorqueLMI:
    """:func:`torque_lmi_multi` for a given feedback gain (the largest certified region of that N)."""
    return torque_lmi_multi(data, N=N)


def _repair(S: np.ndarray, t: np.ndarray, d: MultiTorqueData) -> tuple[np.ndarray, np.ndarray]:
    """(S, t) moved onto ``S B = H' diag(t)`` by the minimum-norm correction of the p-element
    synthesis (its residual ``B'S - Theta H`` with Theta = diag(t), in the plant's coordinates)."""
    from frictobs.synthesis.multi import Scaling, repair_equality

    n, p = d.n, d.p
    one = Scaling(T=np.ones(n), w0=1.0, db=np.ones(p), dc=np.ones(d.C.shape[0]), dg=np.ones(p), Az=d.M,
                  Bz=d.B, Cz=d.C, Gz=d.H)  # fmt: skip
    Sr, tr, _ = repair_equality(one, S, t, None, multiplier="diagonal")
    return 0.5 * (Sr + Sr.T), np.asarray(tr, dtype=float)


def solve_torque_lmi_multi(lmi: MultiTorqueLMI, a: float) -> MultiTorquePoint | None:
    """Solve at decay ``a`` with Clarabel; None when the solver finds no (accurate) optimum."""
    lmi.a.value = float(a)
    if not solved_with_clarabel(lmi.problem) or lmi.Q.value is None:
        return None
    Q = np.array(lmi.Q.value, dtype=float)
    Q = 0.5 * (Q + Q.T)
    S = np.array(lmi.S.value, dtype=float)
    t = np.array(lmi.t.value, dtype=float).ravel()
    r = float(lmi.r.value)
    T, c2 = (np.ones(Q.shape[0]), 1.0) if lmi.T is None else (lmi.T, lmi.c**2)
    if lmi.fixed_N is None:
        try:
            N = np.linalg.solve(Q, np.array(lmi.Y.value, dtype=float).T).T / T[None, :]  # Y Q^-1, x = T z
        except np.linalg.LinAlgError:
            return None
    else:
        N = lmi.fixed_N
    # back to the plant's coordinates and the start's size (module docstring)
    Q = c2 * (T[:, None] * Q * T[None, :])
    S = (S / T[:, None] / T[None, :]) / c2
    t, r = t / c2, r * c2
    if not np.all(np.isfinite(t)):
        return None
    S, t = _repair(S, t, lmi.data)
    if not np.all(t > 0.0):
        return None
    return MultiTorquePoint(Q=Q, N=N, S=S, t=t, r=r, a=float(a))


def feedback_for_limit_multi_lmi(
    data: MultiTorqueData, *, a_max: float, force: str = "N m", accept: Any = None
) -> tuple[MultiTorquePoint, int]:
    """The fastest N (largest a in [0, a_max)) whose r stays below 1 (each element's torque bound
    inside its limit); returns the point and the number of solves. ``force`` is the unit its
    refusal names; ``accept(point)``, when given, must also hold for a decay rate to count as
    reached (the caller's numpy re-check).

    Raises
    ------
    InfeasibleError
        Even at a = 0 no N keeps every element's bound below its limit from this start.
    NumericalError
        The solver gave no answer at a = 0.
    """
    room = np.asarray(data.room, dtype=float)
    if not (np.all(np.isfinite(room)) and np.all(room > 0.0)):
        raise InputError(f"the torque room of each element must be finite and > 0, received {room.tolist()}")
    lmi = torque_lmi_multi(data)
    target = (1.0 - LIMIT_BACKOFF) ** 2
    solves = 1
    best = solve_torque_lmi_multi(lmi, 0.0)
    if best is None:  # a = 0 is the LMI's boundary (A + B N may approach an integrator): a little decay
        best = solve_torque_lmi_multi(lmi, DECAY_RTOL * float(a_max))
        solves += 1
    if best is None:
        raise NumericalError(
            "the torque-limit LMI found no answer at a = 0 (Clarabel): no certificate was found from this "
            "start; start closer to rest, raise `max_torque` or check the units"
        )
    if best.r > target:
        need = ", ".join(f"{v:.4g}" for v in data.Fs + room * math.sqrt(best.r))
        raise InfeasibleError(
            "no feedback gain was found that provably keeps every element's torque below its limit from "
            f"this start: at decay 0 the smallest bounds certified are [{need}] "
            f"{force} per element (the observer transient and the compensation; the invariant-ellipsoid "
            "certificate's answer, not a proof that no N exists); raise `max_torque`, start closer to rest "
            "or design a slower observer"
        )
    if accept is not None and not accept(best):
        best = None  # the decay-0 point fails the numpy re-check: only a rate of the bisection may count
    best, solves = bisect_decay(
        lambda a: solve_torque_lmi_multi(lmi, a),
        a_max=float(a_max),
        counts=lambda pt: pt.r <= target and (accept is None or accept(pt)),
        best=best,
        solves=solves,
        give_up_below=1e-6 * a_max,  # nothing accepted down to a millionth of the rate
    )
    if best is None:
        raise NumericalError(
            "the torque-limit LMI's answers fail their numpy re-check at every decay rate tried (the "
            "solver's certificate is not re-derived in double precision); start closer to rest, raise "
            "`max_torque` or change `max_pole_radius`"
        )
    return best, solves
