"""Certified observer synthesis and verification for p friction elements (diagonal multiplier).

For a :class:`~frictobs.model.multi.MultiPlant` (B n x p, E p x n, Lambda = diag lambda_i), the
observer with gains L (n x m) and K (p x m), H = E - K C, has the error dynamics
e' = M e - B phi, M = A - L C - B Lambda H, with (H e)_i phi_i >= 0 per element. V = e'Pe decays
at 2 beta when (Fan and Arcak 2003; the p-element form of eq. 18)

    P = P' > 0,   Theta = diag(theta_i) > 0,   B'P = Theta H,   P M + M'P + 2 beta P <= 0.

With W = Theta K and Y = P L - P B Lambda K (so that P M = P Abar - Y C, Abar = A - B Lambda E;
the issue's He{P A - (E'Theta - C'W') Lambda E - Y C} is the same matrix, since
P B = (E'Theta - C'W') by the equality) the conditions are linear in (P, Theta, W, Y):

    He{P Abar - Y C} + 2 beta P <= 0,   B'P = Theta E - W C,
    [[-P, (P Abar - Y C)'/R], [(P Abar - Y C)/R, -P]] <= 0     (eig M in |s| < R, shared P),
    |W_ij| <= K theta_i                                       (|K_ij| <= K),

the same pole-disk LMI and gain limit as the p = 1 synthesis (:mod:`frictobs.synthesis.lmi`);
for p = 1, theta is the paper's free scale t and the problem is the margin LMI of Theorem 1.
Gains: K = Theta^-1 W, L = P^-1 Y + B Lambda K. ``multiplier="scalar"`` imposes Theta = theta I
(one multiplier for all elements), for comparison: a diagonal Theta is what independent
frictions allow; a full Theta would assume one coupled monotone map.

Each LMI is posed once per plant as a cvxpy problem with beta a parameter (pure builders
:func:`margin_problem`, :func:`verify_problem`), in internal coordinates (:class:`Scaling`), as a
margin problem (maximise s, the strict inequalities with margin s, tr P + sum theta = 1). The
search (:func:`synthesize_multi`) bisects beta; a point counts only when its gains and (P, Theta),
the equality repaired to rounding (:func:`repair_equality`), pass the numpy re-check of
:func:`frictobs.checks.multi.check_multi`. Proven upper ends: R under the pole disk (the
eigenvalues lie left of -beta and inside |s| < R) and -Re z for a fixed zero z of (A, B, [C; E])
(:func:`frictobs.checks.multi.fixed_zeros`; one with Re z >= 0 refuses the plant before any
solve); the search's own upper end is where the solver found no certified point, which proves
nothing. With ``decay_fraction`` < 1 the design is the best-conditioned certificate at that
fraction of the rate (:func:`conditioning_problem`, minimal cond P as for p = 1).

**p = 1.** With one friction element the LMI above is the paper's (theta the free scale of
eq. 18b), and by default (``formulation="auto"``) a p = 1 plant takes the p = 1 design path
itself, :func:`frictobs.synthesis.observer.synthesize` (its search, proven bounds and
conditioning) and :func:`frictobs.checks.verification.verify` (the exact rate of given gains and a
certificate at 0.9 of it): the MultiDesign then holds that design's L, K = k, P and beta bit for
bit, Theta = [1] (the p = 1 certificate is normalised by B'P = H), and is re-checked by
:func:`~frictobs.checks.multi.check_multi` like every MultiDesign (should it not confirm the p = 1
certificate, having no exact-arithmetic fallback, the p-element LMI is searched instead).
``formulation="multi"`` poses the p-element LMI for p = 1 as well (its agreement with the paper's
LMI is tested).
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from frictobs._validate import as_finite, as_matrix, as_positive
from frictobs.checks.certificate import CertificateReport
from frictobs.checks.linsys import balance, spectral_radius
from frictobs.checks.multi import check_multi, error_matrices, fixed_zeros
from frictobs.errors import CertificateError, InfeasibleError, InputError
from frictobs.model.multi import MultiPlant

__all__ = [
    "LIMIT_MARGIN",
    "MultiDesign",
    "Scaling",
    "conditioning_problem",
    "margin_problem",
    "repair_equality",
    "scaling",
    "single_plant",
    "synthesize_multi",
    "verify_multi",
    "verify_problem",
]

Multiplier = Literal["diagonal", "scalar"]
Formulation = Literal["auto", "multi"]
#: The p = 1 certificate's multiplier: the paper's P is normalised by B'P = H (eq. 18b), theta = 1.
SINGLE_THETA = 1.0
#: The limits are imposed this much tighter than asked, so that they hold after recovery.
LIMIT_MARGIN = 1e-5
#: A solver point counts only with a margin s above this (internal units, tr P + sum theta = 1).
MIN_MARGIN = 1e-10
#: The search gives up below this fraction of its starting upper end.
FLOOR = 1e-6


@dataclass(frozen=True, eq=False)
class Scaling:
    """Internal coordinates x = T z, tau = w0 t, unit-norm columns of B and rows of C and E.

    ``Az = T^-1 F T / w0`` (F = Abar for synthesis, M for verification),
    ``Bz = T^-1 B / db``, ``Cz = diag(1/dc) C T``, ``Gz = diag(1/dg) G T`` (G = E for synthesis,
    H for verification). Then Theta = diag(db / dg) Theta_z, W = diag(db) W_z diag(1/dc),
    K = diag(dg) Theta_z^-1 W_z diag(1/dc), P = T^-T P_z T^-1, Y = T^-T Y_z diag(1/dc) w0.
    """

    T: np.ndarray  # (n,) diagonal of T (powers of two)
    w0: float
    db: np.ndarray
    dc: np.ndarray
    dg: np.ndarray
    Az: np.ndarray
    Bz: np.ndarray
    Cz: np.ndarray
    Gz: np.ndarray

    @property
    def ratio(self) -> np.ndarray:
        """theta_z / theta of a scalar multiplier Theta = theta I (largest entry 1)."""
        r = self.dg / self.db
        return r / np.max(r)


def scaling(F: np.ndarray, B: np.ndarray, C: np.ndarray, G: np.ndarray, *, w0: float) -> Scaling:
    """Coordinates from a diagonal balancing of |[[F / w0, B], [[C; G], 0]]| (module docs)."""
    n, p = B.shape
    q = C.shape[0] + G.shape[0]
    Z = np.zeros((n + q, n + q))
    Z[:n, :n] = F / w0
    Z[:n, n : n + p] = B / np.linalg.norm(B, axis=0)
    CG = np.vstack([C, G])
    Z[n:, :n] = CG / np.linalg.norm(CG, axis=1, keepdims=True)
    Z = np.abs(Z)
    Z[Z == 0] = 1e-9 * float(Z.max())
    t = balance(Z)[:n]
    Bz = B / t[:, None]
    db = np.linalg.norm(Bz, axis=0)
    Cz = C * t[None, :]
    dc = np.linalg.norm(Cz, axis=1)
    Gz = G * t[None, :]
    dg = np.linalg.norm(Gz, axis=1)
    Az = F / t[:, None] * t[None, :] / w0
    return Scaling(t, float(w0), db, dc, dg, Az, Bz / db, Cz / dc[:, None], Gz / dg[:, None])


# -- the LMIs ----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class MarginProblem:
    """Handles of a posed margin LMI: the cvxpy problem, its beta parameter and its variables
    (``Y`` and ``W`` None for verification)."""

    problem: Any
    beta: Any
    s: Any
    P: Any
    theta: Any
    W: Any = None
    Y: Any = None


def _theta(cp: Any, sc: Scaling, p: int, multiplier: Multiplier) -> tuple[Any, Any]:
    """(theta_z as an expression, its variable): p entries, or theta times the fixed ratios."""
    if multiplier == "scalar":
        th = cp.Variable(name="theta")
        return th * sc.ratio, th
    th = cp.Variable(p, name="theta")
    return th, th


def margin_problem(
    sc: Scaling,
    *,
    radius: float | None,
    kbound: np.ndarray | None,
    multiplier: Multiplier = "diagonal",
) -> MarginProblem:
    """The synthesis margin LMI (module docs) in internal units, parametric in beta.

    Maximise s subject to P - s I >= 0, theta_i >= s, B'P = Theta E - W C, tr P + sum theta = 1,
    He{P Abar - Y C} + 2 beta P + s I <= 0, the disk block + s I <= 0 (``radius``: R / w0),
    |W_ij| <= kbound_ij theta_i (``kbound``: the bound on |K_ij| in internal units).
    """
    import cvxpy as cp

    n, p = sc.Bz.shape
    m = sc.Cz.shape[0]
    P = cp.Variable((n, n), symmetric=True, name="P")
    W = cp.Variable((p, m), name="W")
    Y = cp.Variable((n, m), name="Y")
    s = cp.Variable(name="s")
    beta = cp.Parameter(nonneg=True, name="beta")
    theta, var = _theta(cp, sc, p, multiplier)
    X = P @ sc.Az - Y @ sc.Cz
    I = np.eye(n)
    cons = [
        P - s * I >> 0,
        theta >= s,
        sc.Bz.T @ P - cp.diag(theta) @ sc.Gz + W @ sc.Cz == 0,
        cp.trace(P) + cp.sum(theta) == 1,
        X + X.T + 2 * beta * P + s * I << 0,
    ]
    if radius is not None:
        cons.append(cp.bmat([[-P, X.T / radius], [X / radius, -P]]) + s * np.eye(2 * n) << 0)
    if kbound is not None:
        bound = cp.multiply(kbound, cp.reshape(theta, (p, 1), order="C") @ np.ones((1, m)))
        cons += [W - bound <= 0, -W - bound <= 0]
    return MarginProblem(cp.Problem(cp.Maximize(s), cons), beta, s, P, var, W, Y)


def verify_problem(sc: Scaling, *, multiplier: Multiplier = "diagonal") -> MarginProblem:
    """The verification margin LMI for fixed gains (``sc`` from (M, B, C, H)), parametric in beta:
    maximise s subject to P - s I >= 0, theta_i >= s, B'P = Theta H, tr P + sum theta = 1,
    P M + M'P + 2 beta P + s I <= 0."""
    import cvxpy as cp

    n, p = sc.Bz.shape
    P = cp.Variable((n, n), symmetric=True, name="P")
    s = cp.Variable(name="s")
    beta = cp.Parameter(nonneg=True, name="beta")
    theta, var = _theta(cp, sc, p, multiplier)
    X = P @ sc.Az
    I = np.eye(n)
    cons = [
        P - s * I >> 0,
        theta >= s,
        sc.Bz.T @ P - cp.diag(theta) @ sc.Gz == 0,
        cp.trace(P) + cp.sum(theta) == 1,
        X + X.T + 2 * beta * P + s * I << 0,
    ]
    return MarginProblem(cp.Problem(cp.Maximize(s), cons), beta, s, P, var)


#: The conditioning LMI is solved at beta (1 + BETA_MARGIN), its strict inequalities <= -EPS I.
BETA_MARGIN = 1e-4
EPS = 1e-9
#: cond(G) of the conditioning LMI's weight is capped so (the plant's units can be badly scaled).
MAX_G_CONDITION = 1e4


def conditioning_problem(
    sc: Scaling,
    *,
    radius: float | None,
    kbound: np.ndarray | None,
    multiplier: Multiplier = "diagonal",
) -> MarginProblem:
    """The best-conditioned certificate at a given beta (internal units, a parameter): minimise
    gamma subject to G <= P <= gamma G (G = (T'T)^q, the identity of the plant's units when
    q = 1, q the largest <= 1 with cond G <= MAX_G_CONDITION), theta >= 0, B'P = Theta E - W C,
    He{P Abar - Y C} + 2 beta P <= -EPS I, the disk block <= -EPS I, |W_ij| <= kbound_ij theta_i.
    ``s`` of the handles is gamma."""
    import cvxpy as cp

    n, p = sc.Bz.shape
    m = sc.Cz.shape[0]
    w = sc.T**2
    spread = float(np.log10(np.max(w) / np.min(w)))
    q = min(1.0, np.log10(MAX_G_CONDITION) / spread) if spread > 0 else 1.0
    G = np.diag((w / np.min(w)) ** q)
    P = cp.Variable((n, n), symmetric=True, name="P")
    W = cp.Variable((p, m), name="W")
    Y = cp.Variable((n, m), name="Y")
    gamma = cp.Variable(name="gamma")
    beta = cp.Parameter(nonneg=True, name="beta")
    theta, var = _theta(cp, sc, p, multiplier)
    X = P @ sc.Az - Y @ sc.Cz
    cons = [
        P >> G,
        P << gamma * G,
        theta >= 0,
        sc.Bz.T @ P - cp.diag(theta) @ sc.Gz + W @ sc.Cz == 0,
        X + X.T + 2 * beta * P << -EPS * np.eye(n),
    ]
    if radius is not None:
        cons.append(cp.bmat([[-P, X.T / radius], [X / radius, -P]]) << -EPS * np.eye(2 * n))
    if kbound is not None:
        bound = cp.multiply(kbound, cp.reshape(theta, (p, 1), order="C") @ np.ones((1, m)))
        cons += [W - bound <= 0, -W - bound <= 0]
    return MarginProblem(cp.Problem(cp.Minimize(gamma), cons), beta, gamma, P, var, W, Y)


def _solve(mp: MarginProblem, beta: float, solver: str, *, margin: bool = True) -> bool:
    """Solve at ``beta`` (internal units); True when the solver returned a point (with a margin
    s > MIN_MARGIN for a margin problem)."""
    import cvxpy as cp

    mp.beta.value = float(beta)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            mp.problem.solve(solver=solver)
    except cp.error.SolverError:
        return False
    ok = mp.problem.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) and mp.P.value is not None
    if not margin:
        return bool(ok)
    return bool(ok and mp.s.value is not None and float(mp.s.value) > MIN_MARGIN)


# -- repair and recovery -----------------------------------------------------------------------
def repair_equality(
    sc: Scaling, P: np.ndarray, theta: np.ndarray, W: np.ndarray | None, *, multiplier: Multiplier
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """The minimum-norm correction of (P_z, theta_z, W_z) onto B'P = Theta G - W C (W None: fixed
    gains, B'P = Theta H), so that it holds to rounding; theta is the scalar for "scalar"."""
    n, p = sc.Bz.shape
    m = sc.Cz.shape[0]
    iu = np.triu_indices(n)
    nth = 1 if multiplier == "scalar" else p
    nw = 0 if W is None else p * m

    def unpack(x: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        U = np.zeros((n, n))
        U[iu] = x[: len(iu[0])]
        Ps = U + np.triu(U, 1).T
        th = x[len(iu[0]) : len(iu[0]) + nth]
        Ws = None if W is None else x[len(iu[0]) + nth :].reshape(p, m)
        return Ps, th, Ws

    def residual(x: np.ndarray) -> np.ndarray:
        Ps, th, Ws = unpack(x)
        thz = th[0] * sc.ratio if multiplier == "scalar" else th
        R = sc.Bz.T @ Ps - thz[:, None] * sc.Gz
        if Ws is not None:
            R = R + Ws @ sc.Cz
        return R.ravel()

    Ps = 0.5 * (P + P.T)
    x0 = np.concatenate([Ps[iu], np.atleast_1d(theta).ravel(), [] if W is None else W.ravel()])
    size = len(x0)
    assert size == len(iu[0]) + nth + nw
    J = np.column_stack([residual(np.eye(size)[j]) for j in range(size)])
    dx = np.linalg.lstsq(J, residual(x0), rcond=None)[0]
    x = x0 - dx
    for _ in range(2):  # one more step clears the rounding of the first
        x = x - np.linalg.lstsq(J, residual(x), rcond=None)[0]
    return unpack(x)


def _scalar_theta(th: np.ndarray, sc: Scaling, multiplier: Multiplier) -> np.ndarray:
    return th[0] * sc.ratio if multiplier == "scalar" else np.asarray(th, dtype=float)


def _recover(
    sc: Scaling, plant: MultiPlant, handles: MarginProblem, multiplier: Multiplier
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
    """(L, K, P, theta) in the plant's units from a solved synthesis problem (the equality
    repaired first), or None when P_z is singular."""
    theta_z = np.atleast_1d(handles.theta.value)
    Pz, thz, Wz = repair_equality(sc, handles.P.value, theta_z, handles.W.value, multiplier=multiplier)
    thz = _scalar_theta(thz, sc, multiplier)
    try:
        L2z = np.linalg.solve(0.5 * (Pz + Pz.T), handles.Y.value)
    except np.linalg.LinAlgError:
        return None
    K = sc.dg[:, None] * (Wz / thz[:, None]) / sc.dc[None, :]
    L = sc.w0 * (sc.T[:, None] * L2z) / sc.dc[None, :] + plant.B @ plant.Lambda @ K
    P, theta = _to_plant_units(sc, Pz, thz)
    return L, K, P, theta


def _alpha(P: np.ndarray) -> float:
    ev = np.linalg.eigvalsh(0.5 * (P + P.T))
    return float(np.sqrt(ev[-1] / ev[0])) if ev[0] > 0 else math.inf


def _to_plant_units(sc: Scaling, Pz: np.ndarray, thz: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    t = sc.T
    P = Pz / t[:, None] / t[None, :]
    return 0.5 * (P + P.T), thz * sc.db / sc.dg


# -- results -----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class MultiDesign:
    """A certified observer for p friction elements (or a verified one, :func:`verify_multi`).

    Attributes
    ----------
    plant : MultiPlant
        The plant and its sector constants lambda_i [N m s/rad].
    L : (n, m) array
        Observer gain [1/s, ... in the units of x per unit of y].
    K : (p, m) array
        Output weighting of the friction velocities [units of v per unit of y].
    P : (n, n) array
        Lyapunov matrix of V = e'Pe, normalised by B'P = Theta H.
    theta : (p,) array
        Diagonal of the multiplier Theta (> 0) [units of P B / H].
    beta : float
        Certified decay rate [1/s]: |e(t)| <= alpha |e(0)| exp(-beta t).
    multiplier : {"diagonal", "scalar"}
        The multiplier structure it was found with.
    max_pole_radius, max_k : float or None
        The limits it was designed (and is re-checked) under: observer poles in |s| < R
        [rad/s], |K_ij| <= K. None: not imposed (verification).
    upper_bound : float or None
        A proven upper bound on the decay rate under the same limits and multiplier [1/s]
        (``upper_bound_source`` says which), or None: not known.
    search_hi : float
        The search's upper end [1/s]: the smallest rate at which it found no certified point
        (the solver's answer, not a proof; inf if none).
    solves : int
        SDP solves of the search (0 for the p = 1 verification, :func:`verify_multi`: it decides
        in the frequency domain, and the solves of its certificate are not counted).
    seconds : float
        Wall-clock seconds of the search.
    """

    plant: MultiPlant
    L: np.ndarray
    K: np.ndarray
    P: np.ndarray
    theta: np.ndarray
    beta: float
    multiplier: Multiplier
    max_pole_radius: float | None
    max_k: float | None
    upper_bound: float | None
    upper_bound_source: str
    search_hi: float
    solves: int
    seconds: float = field(default=0.0, compare=False)

    def __post_init__(self) -> None:
        for key in ("L", "K", "P", "theta"):
            value = np.array(getattr(self, key), dtype=float)
            value.setflags(write=False)
            object.__setattr__(self, key, value)

    @property
    def Theta(self) -> np.ndarray:
        """diag(theta)."""
        return np.diag(self.theta)

    @property
    def alpha(self) -> float:
        """Overshoot bound sqrt(lambda_max(P) / lambda_min(P)) of eq. (15) [-]."""
        ev = np.linalg.eigvalsh(0.5 * (self.P + self.P.T))
        return float(np.sqrt(ev[-1] / ev[0])) if ev[0] > 0 else math.inf

    @property
    def observer_poles(self) -> np.ndarray:
        """eig M [rad/s]."""
        M, _ = error_matrices(self.plant, self.L, self.K)
        return np.linalg.eigvals(M)

    def recheck(self) -> CertificateReport:
        """The numpy re-check of (P, Theta) at beta and of the limits (:func:`check_multi`)."""
        return check_multi(self.plant, self.L, self.K, self.P, self.theta, self.beta,
                           max_pole_radius=self.max_pole_radius, max_k=self.max_k)  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description (plant, gains, certificate, limits, bounds)."""
        return {
            "plant": self.plant.to_dict(),
            "L": self.L.tolist(),
            "K": self.K.tolist(),
            "P": self.P.tolist(),
            "theta": self.theta.tolist(),
            "beta": self.beta,
            "alpha": self.alpha,
            "multiplier": self.multiplier,
            "max_pole_radius": self.max_pole_radius,
            "max_k": self.max_k,
            "upper_bound": self.upper_bound,
            "upper_bound_source": self.upper_bound_source,
            "search_hi": self.search_hi if math.isfinite(self.search_hi) else None,
            "solves": self.solves,
        }


# -- the search --------------------------------------------------------------------------------
def _check_common(plant: Any, multiplier: Any, rtol: Any, formulation: Any = "auto") -> float:
    """The checks every entry point makes; returns rtol as a float."""
    if not isinstance(plant, MultiPlant):
        raise InputError(
            f"plant must be a frictobs MultiPlant, received {type(plant).__name__}; "
            "a p = 1 Plant converts with MultiPlant.from_plant(plant, lam)"
        )
    if multiplier not in ("diagonal", "scalar"):
        raise InputError(f"multiplier must be 'diagonal' or 'scalar', received {multiplier!r}")
    if formulation not in ("auto", "multi"):
        raise InputError(
            f"formulation must be 'auto' (p = 1 plants take the p = 1 design path) or 'multi' (the "
            f"p-element LMI for every p), received {formulation!r}"
        )
    tol = as_finite("rtol", rtol)
    if not 1e-9 <= tol < 0.5:
        raise InputError(f"rtol must be a number in [1e-9, 0.5), received {rtol!r}")
    return tol


def _limit(name: str, value: Any) -> float | None:
    return None if value is None else as_positive(name, value)


def _bisect(certify: Any, hi: float, rtol: float, proven_hi: bool) -> tuple[float, Any, float]:
    """(lo, point at lo, hi): bisection of ``certify(beta) -> point or None`` on (0, hi).

    Without a proven ``hi`` the upper end is first found by doubling from ``hi``.
    """
    lo, best = 0.0, None
    if not proven_hi:
        beta = hi
        for _ in range(60):
            got = certify(beta)
            if got is None:
                hi = beta
                break
            lo, best, beta = beta, got, 2 * beta
        else:
            return lo, best, math.inf
    floor = FLOOR * hi
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi) if best is not None else 0.5 * hi
        if best is None and mid < floor:
            break
        got = certify(mid)
        if got is None:
            hi = mid
        else:
            lo, best = mid, got
    return lo, best, hi


def synthesize_multi(
    plant: MultiPlant,
    *,
    max_pole_radius: float | None = 100.0,
    max_k: float | None = 1000.0,
    multiplier: Multiplier = "diagonal",
    rtol: float = 1e-3,
    decay_fraction: float = 1.0,
    solver: str = "CLARABEL",
    formulation: Formulation = "auto",
) -> MultiDesign:
    """Gains L, K with maximal certified decay rate for p friction elements (module docs).

    Parameters
    ----------
    plant : MultiPlant
        The plant with its sector constants.
    max_pole_radius : float or None
        Observer poles (eig M) inside |s| < R [rad/s]; default 100 (as for p = 1).
    max_k : float or None
        |K_ij| <= max_k; default 1000. At least one of the two limits is needed: without
        both the decay rate is unbounded.
    multiplier : {"diagonal", "scalar"}
        Theta = diag(theta_i) (one multiplier per element, the default) or theta I.
    rtol : float
        The bisection stops when its certified lower end is within ``rtol`` of its upper end.
    decay_fraction : float
        In (0, 1]. Below 1: the design is the best-conditioned certificate
        (:func:`conditioning_problem`: smallest cond P in the plant's units, the alpha of
        eq. 15) at this fraction of the best certified rate; 1 (default): the search's own point
        at that rate, whose alpha is not minimised (near the supremum the conditioning LMI is
        too thin for the solver).
    solver : str
        cvxpy SDP solver ("CLARABEL").
    formulation : {"auto", "multi"}
        "auto" (default): a p = 1 plant takes the p = 1 design path
        (:func:`frictobs.synthesis.observer.synthesize` with the same limits, ``decay_fraction``,
        ``rtol`` and ``solver``; module docs), p > 1 the p-element LMI; "multi": the p-element
        LMI for every p. ``multiplier`` is immaterial for p = 1 (one theta). When the p-element
        re-check cannot confirm the p = 1 certificate (it has no exact-arithmetic fallback; the
        p = 1 re-check has), the p-element LMI is searched instead.

    Returns
    -------
    MultiDesign
        At the best certified rate, whose :meth:`MultiDesign.recheck` passed.

    Raises
    ------
    InfeasibleError
        A fixed zero in the closed right half-plane (no certificate exists; numerical rank
        test), or no point of the LMI was certified under the limits (not a proof that none
        exists).
    CertificateError
        No certificate at ``decay_fraction`` of the rate passed the re-check.
    InputError
        Bad plant, limits or options.
    """
    start = time.perf_counter()
    rtol = _check_common(plant, multiplier, rtol, formulation)
    fraction = as_finite("decay_fraction", decay_fraction)
    if not 0 < fraction <= 1:
        raise InputError(f"decay_fraction must be a number in (0, 1], received {decay_fraction!r}")
    R, Kmax = _limit("max_pole_radius", max_pole_radius), _limit("max_k", max_k)
    if R is None and Kmax is None:
        raise InputError(
            "give max_pole_radius or max_k (or both): without limits the decay rate is unbounded"
        )
    if plant.p == 1 and formulation == "auto":
        single = _single_synthesis(plant, R, Kmax, multiplier, rtol, fraction, solver)
        if single is not None:
            return single
    zeros = fixed_zeros(plant)
    zero_bound = math.inf if zeros.size == 0 else float(-np.max(zeros.real))
    if not zero_bound > 0:
        z = complex(zeros[int(np.argmax(zeros.real))])
        raise InfeasibleError(
            f"{plant.name!r} has a fixed zero at s = {z.real:.4g}{z.imag:+.4g}j of (A, B, [C; E]) that no "
            "gains move (numerical rank test): no certificate of any decay rate exists; measure more "
            "states (for a two-mass drive: the load's position as well)"
        )
    rho = spectral_radius(plant.Abar)
    w0 = rho if rho > 0 else (R or 1.0)
    w0 = min(w0, R) if R else w0
    sc = scaling(plant.Abar, plant.B, plant.C, plant.E, w0=w0)
    kbound = None
    if Kmax is not None:
        kbound = Kmax * (1 - LIMIT_MARGIN) * sc.dc[None, :] / sc.dg[:, None]
    radius = None if R is None else R * (1 - LIMIT_MARGIN) / w0
    mp = margin_problem(sc, radius=radius, kbound=kbound, multiplier=multiplier)
    solves = 0

    def checked(handles: MarginProblem, beta: float) -> tuple | None:
        got = _recover(sc, plant, handles, multiplier)
        if got is None:
            return None
        report = check_multi(plant, *got, beta, max_pole_radius=R, max_k=Kmax)
        return got if report.passed else None

    def certify(beta: float) -> tuple | None:
        nonlocal solves
        solves += 1
        return checked(mp, beta) if _solve(mp, beta / w0, solver) else None

    bound, source = math.inf, "not known"
    if R is not None:
        bound, source = R, "closed form: observer poles left of -beta inside |s| < R, so beta < R"
    if zero_bound < bound:
        bound, source = zero_bound, "a fixed zero z of (A, B, [C; E]): beta < -Re z (numerical rank test)"
    proven = math.isfinite(bound)
    hi0 = bound if proven else 10.0 * w0
    lo, best, hi = _bisect(certify, hi0, rtol, proven_hi=proven)
    if best is None:
        raise InfeasibleError(
            f"no decay rate of {plant.name!r} could be certified with the {multiplier} multiplier under "
            f"{_limits_text(R, Kmax)} (the search went down to beta = {FLOOR * hi0:.3g} 1/s); this is "
            "the solver's answer, not a proof that none exists: relax the limits"
        )
    if fraction < 1:  # the best-conditioned certificate (alpha of eq. 15) at a lower rate
        target = fraction * lo
        cp_ = conditioning_problem(sc, radius=radius, kbound=kbound, multiplier=multiplier)
        solves += 1
        polished = None
        if _solve(cp_, target * (1 + BETA_MARGIN) / w0, solver, margin=False):
            polished = checked(cp_, target)
        if polished is None:  # the margin LMI's point at the target instead
            polished = certify(target)
        if polished is None:
            raise CertificateError(
                f"no certificate at decay_fraction = {decay_fraction:g} of beta = {lo:.6g} 1/s passed the "
                "re-check; use another decay_fraction"
            )
        best, lo = polished, target
    L, K, P, theta = best
    design = MultiDesign(
        plant=plant, L=L, K=K, P=P, theta=theta, beta=float(lo), multiplier=multiplier,
        max_pole_radius=R, max_k=Kmax, upper_bound=bound if proven else None, upper_bound_source=source,
        search_hi=float(hi), solves=solves, seconds=time.perf_counter() - start,
    )  # fmt: skip
    report = design.recheck()
    if not report.passed:
        raise CertificateError("the design failed its re-check: " + "; ".join(report.failures))
    return design


def _limits_text(R: float | None, Kmax: float | None) -> str:
    parts = ([] if R is None else [f"|s| < {R:g}"]) + ([] if Kmax is None else [f"|K_ij| <= {Kmax:g}"])
    return " and ".join(parts)


def verify_multi(
    plant: MultiPlant,
    L: Any,
    K: Any,
    *,
    multiplier: Multiplier = "diagonal",
    rtol: float = 1e-3,
    solver: str = "CLARABEL",
    formulation: Formulation = "auto",
) -> MultiDesign:
    """The best decay rate of given gains that a (P, Theta) certifies, and that certificate.

    Bisects beta on the feasibility of P = P' > 0, Theta > 0 (diagonal, or theta I),
    B'P = Theta H, P M + M'P + 2 beta P < 0 (an LMI in P and Theta alone); a point counts when it
    passes :func:`frictobs.checks.multi.check_multi`. The proven upper bound is -max Re eig M
    (the LMI implies M + beta I Hurwitz).

    Parameters
    ----------
    plant : MultiPlant
        The plant.
    L : (n, m) array_like
        Observer gain.
    K : (p, m) array_like
        Output weighting of the friction velocities.
    multiplier : {"diagonal", "scalar"}
        Structure of Theta.
    rtol : float
        Relative tolerance of the bisection.
    solver : str
        cvxpy SDP solver.
    formulation : {"auto", "multi"}
        "auto" (default): for p = 1 the p = 1 verification
        (:func:`frictobs.checks.verification.verify`: Theorem 1 decided exactly, the supremal rate
        beta_sup of T(s - beta) SPR, the proven upper bound, and its certificate P at 0.9 beta_sup,
        the design's beta); when its SDP finds no certificate that passes the re-check, the
        p-element LMI is searched instead. "multi": the p-element LMI for every p.

    Returns
    -------
    MultiDesign
        With no limits imposed (``max_pole_radius`` and ``max_k`` None), re-checked.

    Raises
    ------
    InfeasibleError
        M is not Hurwitz (proven: no decay), or no certificate was found (not a proof).
    InputError
        Bad plant, gains or options.
    """
    start = time.perf_counter()
    rtol = _check_common(plant, multiplier, rtol, formulation)
    L = as_matrix("L", L, (plant.n, plant.m))
    K = as_matrix("K", K, (plant.p, plant.m))
    if plant.p == 1 and formulation == "auto":
        single = _single_verification(plant, L, K, multiplier)
        if single is not None:
            return single
    M, H = error_matrices(plant, L, K)
    abscissa = float(np.max(np.linalg.eigvals(M).real))
    if not abscissa < 0:
        raise InfeasibleError(
            f"the observer matrix M = A - L C - B Lambda H of these gains is not Hurwitz "
            f"(max Re eig M = {abscissa:.4g} 1/s): the error does not decay; choose other gains"
        )
    if np.any(np.linalg.norm(H, axis=1) == 0):
        raise InfeasibleError(
            "a row of H = E - K C is zero: B'P = Theta H would need P B_i = 0; choose other K"
        )
    w0 = max(spectral_radius(M), 1e-12)
    sc = scaling(M, plant.B, plant.C, H, w0=w0)
    mp = verify_problem(sc, multiplier=multiplier)
    solves = 0

    def certify(beta: float) -> tuple | None:
        nonlocal solves
        solves += 1
        if not _solve(mp, beta / w0, solver):
            return None
        Pz, thz, _ = repair_equality(
            sc, mp.P.value, np.atleast_1d(mp.theta.value), None, multiplier=multiplier
        )
        P, theta = _to_plant_units(sc, Pz, _scalar_theta(thz, sc, multiplier))
        return (P, theta) if check_multi(plant, L, K, P, theta, beta).passed else None

    hi0 = -abscissa
    lo, best, hi = _bisect(certify, hi0, rtol, proven_hi=True)
    if best is None:
        raise InfeasibleError(
            f"no (P, Theta) with the {multiplier} multiplier certifies a decay rate of these gains "
            f"(the search went down to beta = {FLOOR * hi0:.3g} 1/s); the solver's answer, not a proof"
        )
    P, theta = best
    design = MultiDesign(
        plant=plant, L=L, K=K, P=P, theta=theta, beta=float(lo), multiplier=multiplier,
        max_pole_radius=None, max_k=None, upper_bound=hi0,
        upper_bound_source="-max Re eig M: the LMI makes M + beta I Hurwitz",
        search_hi=float(hi), solves=solves, seconds=time.perf_counter() - start,
    )  # fmt: skip
    report = design.recheck()
    if not report.passed:
        raise CertificateError("the verified certificate failed its re-check: " + "; ".join(report.failures))
    return design


# -- p = 1: the p = 1 design path ------------------------------------------------------------------
def single_plant(plant: MultiPlant) -> tuple[Any, float | None]:
    """(the p = 1 :class:`~frictobs.model.plant.Plant` of a one-element MultiPlant, the lambda to
    give the p = 1 path): its friction model kept, lambda None when it is the model's closed form
    (eq. 5, so that the p = 1 design says where lambda came from as the p = 1 command does)."""
    from frictobs.model.plant import Plant

    if plant.p != 1:
        raise InputError(
            f"single_plant takes a plant with one friction element, {plant.name!r} has {plant.p}"
        )
    friction = None if plant.frictions is None else plant.frictions[0]
    lam = float(plant.lambdas[0])
    own = friction is not None and float(friction.sector_constant()) == lam
    one = Plant(A=plant.A, B=plant.B, C=plant.C, E=plant.E, friction=friction, name=plant.name,
                units=plant.units[0])  # fmt: skip
    return one, None if own else lam


def _single_synthesis(
    plant: MultiPlant, R: float | None, Kmax: float | None, multiplier: Multiplier, rtol: float,
    fraction: float, solver: str,
) -> MultiDesign | None:  # fmt: skip
    """The p = 1 design of :func:`frictobs.synthesis.observer.synthesize` as a MultiDesign: its
    L, K = k, P and beta bit for bit, Theta = [1] (module docs), re-checked by check_multi; None
    when check_multi cannot confirm it (it has no exact-arithmetic fallback, the p = 1 re-check
    has: the caller searches the p-element LMI then)."""
    from frictobs.synthesis.observer import synthesize

    one, lam = single_plant(plant)
    d = synthesize(one, lam=lam, max_pole_radius=R, max_k=Kmax, decay_fraction=fraction, rtol=rtol,
                   solver=solver)  # fmt: skip
    bound = d.upper_bound
    design = MultiDesign(
        plant=plant, L=d.gains.L, K=d.gains.k[None, :], P=d.certificate.P, theta=[SINGLE_THETA],
        beta=d.beta, multiplier=multiplier, max_pole_radius=R, max_k=Kmax,
        upper_bound=None if bound is None else bound.value,
        upper_bound_source="not known" if bound is None else f"{bound.source} (the p = 1 design path)",
        search_hi=float(d.stats.bracket[1]), solves=d.stats.solves, seconds=d.stats.total_seconds,
    )  # fmt: skip
    return design if design.recheck().passed else None


def _single_verification(
    plant: MultiPlant, L: np.ndarray, K: np.ndarray, multiplier: Multiplier
) -> MultiDesign | None:
    """The p = 1 verification (:func:`frictobs.checks.verification.verify`) as a MultiDesign:
    beta and P of its certificate bit for bit, Theta = [1], the exact beta_sup as the proven
    bound; None when it has no certificate that passes both re-checks (the caller searches the
    p-element LMI then). InfeasibleError when Theorem 1 fails for the gains (decided exactly)."""
    from frictobs.checks.verification import verify

    start = time.perf_counter()
    one, lam = single_plant(plant)
    v = verify(one, k=K[0], L=L, lam=lam)
    if not v.theorem1:
        raise InfeasibleError(
            "these gains do not satisfy Theorem 1 (decided exactly, p = 1): "
            + "; ".join(v.reasons)
            + "; choose other gains"
        )
    if v.certificate is None or v.certificate_report is None or not v.certificate_report.passed:
        return None
    design = MultiDesign(
        plant=plant, L=L, K=K, P=v.certificate.P, theta=[SINGLE_THETA], beta=v.certificate.beta,
        multiplier=multiplier, max_pole_radius=None, max_k=None, upper_bound=v.beta_sup,
        upper_bound_source="p = 1 verification: the supremal beta with T(s - beta) SPR (frequency "
        "domain, exact decision)",
        search_hi=v.beta_sup, solves=0, seconds=time.perf_counter() - start,
    )  # fmt: skip
    return design if design.recheck().passed else None
