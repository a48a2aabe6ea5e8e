"""The KYP LMIs of Theorem 1 as cvxpy problems: coordinates, pure construction, gain recovery.

With M = A - L C - lambda B H = Abar - L2 C, Abar = A - lambda B E and L2 = L - lambda B k,
the change of variables Yt = P L2 makes the KYP conditions (eq. 18) affine for either sign of
lambda. The scale of P is left free through t > 0 and kappa = t k (B'P = t H). Two problems
are posed, both in internal coordinates (:class:`Coordinates`) and both parametric in the data,
so that cvxpy compiles each structure once:

* the **margin LMI** (:func:`margin_lmi`), a pure feasibility question at a decay rate beta
  whose answer does not depend on how well conditioned P is::

      maximise s  subject to
        P - s I >= 0,   B'P = t E - kappa C,   tr P + t = 1,
        P Abar - Yt C + (.)' + 2 beta P + s I <= 0,                   (eq. 18a with decay beta)
        [[-P, X'], [X, -P]] + s I <= 0,   X = (P Abar - Yt C) / r,    (eig M in |s| < r)
        |kappa_i| <= k_max t  (else t >= s);                         (|k_i| <= k_max)

  s > 0 if and only if the strict LMIs are feasible; every variable is bounded where s >= 0,
  so a dual solution bounds s from above (:mod:`frictobs.synthesis.bounds`).
* the **conditioning LMI** (:func:`conditioning_lmi`), at a chosen beta: the best-conditioned
  certificate, minimise gamma with G <= P <= gamma G (G the identity of the plant's units, so
  that alpha^2 = cond(P) <= gamma in the units of eq. 15), the decay LMI solved a little above
  beta so that beta holds with a margin proportional to P, and the limits a little tighter
  than asked.

Recovery (:func:`recover`): k = kappa / t, L = P^-1 Yt + lambda B k, P_user = P / t, all
mapped back from internal coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from frictobs.checks.linsys import balance, spectral_radius
from frictobs.model.problem import Gains, Problem

__all__ = [
    "BETA_MARGIN",
    "EPS",
    "LIMIT_MARGIN",
    "ConditioningLMI",
    "Coordinates",
    "MarginLMI",
    "Structure",
    "conditioning_lmi",
    "conditioning_values",
    "coordinates",
    "initial_coordinates",
    "margin_lmi",
    "margin_values",
    "recentered",
    "recover",
]

#: Margin of the strict LMIs of the conditioning problem, in internal units (P >= G).
EPS = 1e-9
#: The conditioning LMI is solved at beta (1 + BETA_MARGIN) + ABS_MARGIN (internal units): the
#: reported beta then holds with the margin 2 (BETA_MARGIN beta + ABS_MARGIN) P.
BETA_MARGIN = 1e-4
ABS_MARGIN = 1e-6
#: The limits are imposed this much tighter than asked, so that they hold strictly after recovery.
LIMIT_MARGIN = 1e-5
#: Recentring regularises P to eigenvalues >= this times its largest (in the base coordinates):
#: thin problems (a disk a hundred times slower than the plant) need near-singular centres.
RECENTRE_FLOOR = 1e-12


@dataclass(frozen=True, eq=False)
class Coordinates:
    """Internal units of one problem: x = T z, tau = w0 t, input and outputs normalised.

    ``As = T^-1 Abar T / w0``, ``Bs = T^-1 B / b_scale``, ``Cs = diag(1/c_scale) C T``,
    ``Es = E T / e_scale`` (unit-norm rows); the disk radius ``radius = R / w0`` and the bound
    ``kbound_i = k_max c_scale_i / e_scale`` on ``|kappa_i| / t`` (k = (kappa/t) e_scale / c_scale).
    """

    T: np.ndarray
    w0: float
    b_scale: float
    c_scale: np.ndarray
    e_scale: float
    As: np.ndarray
    Bs: np.ndarray
    Cs: np.ndarray
    Es: np.ndarray
    lam: float
    radius: float | None
    kbound: np.ndarray | None

    @property
    def n(self) -> int:
        return self.As.shape[0]

    @property
    def m(self) -> int:
        return self.Cs.shape[0]

    @property
    def structure(self) -> Structure:
        return Structure(self.n, self.m, self.radius is not None, self.kbound is not None)


@dataclass(frozen=True)
class Structure:
    """What fixes the shape of a compiled problem: sizes and which limits are imposed."""

    n: int
    m: int
    disk: bool
    kbound: bool


def time_scale(problem: Problem) -> float:
    """w0 [1/s]: the spectral radius of Abar, at most the disk radius (1 without either)."""
    rho = spectral_radius(problem.Abar)
    R = problem.limits.max_pole_radius
    w0 = rho if rho > 0 else (R if R else 1.0)
    return float(min(w0, R) if R else w0)


def coordinates(problem: Problem, T: np.ndarray, *, w0: float | None = None) -> Coordinates:
    """The internal coordinates x = T z of ``problem`` (time scaled by ``w0``)."""
    p = problem.plant
    w0 = time_scale(problem) if w0 is None else float(w0)
    Tinv = np.linalg.inv(T)
    As = Tinv @ problem.Abar @ T / w0
    Bs = Tinv @ p.B
    b_scale = float(np.linalg.norm(Bs))
    Cs = p.C @ T
    c_scale = np.linalg.norm(Cs, axis=1)
    Es = p.E @ T
    e_scale = float(np.linalg.norm(Es))
    lim = problem.limits
    return Coordinates(
        T=T,
        w0=w0,
        b_scale=b_scale,
        c_scale=c_scale,
        e_scale=e_scale,
        As=As,
        Bs=Bs / b_scale,
        Cs=Cs / c_scale[:, None],
        Es=Es / e_scale,
        lam=problem.lam,
        radius=None if lim.max_pole_radius is None else lim.max_pole_radius / w0,
        kbound=None if lim.max_k is None else lim.max_k * c_scale / e_scale,
    )


def initial_coordinates(problem: Problem) -> Coordinates:
    """Coordinates from a diagonal balancing of the augmented plant [[Abar, B], [C; E, 0]]."""
    p = problem.plant
    n, m = p.n, p.m
    w0 = time_scale(problem)
    Z = np.zeros((n + 2 + m, n + 2 + m))
    Z[:n, :n] = problem.Abar / w0
    Z[:n, n] = p.B[:, 0] / np.linalg.norm(p.B)
    Z[n + 1 :, :n] = np.vstack([p.C / np.linalg.norm(p.C, axis=1, keepdims=True), p.E / np.linalg.norm(p.E)])
    Z = np.abs(Z)
    Z[Z == 0] = 1e-9 * float(Z.max())
    d = balance(Z)[:n]
    return coordinates(problem, np.diag(d / np.exp(np.mean(np.log(d)))), w0=w0)


def recentered(coords: Coordinates, P_s: np.ndarray, problem: Problem, *, base: Coordinates) -> Coordinates:
    """New coordinates in which the certificate ``P_s`` (in ``coords``) becomes the identity.

    P_s is carried to the ``base`` coordinates (a balancing of the plant), regularised there to
    eigenvalues >= RECENTRE_FLOOR times the largest, and factored, P_b = R'R: x = T_base R^-1 z'.
    Starting from the base every time keeps cond(T) <= cond(T_base) / sqrt(RECENTRE_FLOOR), so
    that recentring at point after point cannot drift into ever worse scaled coordinates. Any
    invertible T is a valid change of coordinates: this only helps the solver, it proves nothing.
    """
    S = np.linalg.solve(base.T, coords.T)  # z_base = S z
    Si = np.linalg.inv(S)
    P = Si.T @ (0.5 * (P_s + P_s.T)) @ Si
    P = 0.5 * (P + P.T)
    ev = np.linalg.eigvalsh(P)
    if not (np.all(np.isfinite(ev)) and ev[-1] > 0):
        return coords
    floor = RECENTRE_FLOOR * ev[-1]
    if ev[0] < floor:
        P = P + (floor - min(ev[0], 0.0)) * np.eye(P.shape[0])
    try:
        R = np.linalg.cholesky(P).T
    except np.linalg.LinAlgError:
        return coords
    T = base.T @ np.linalg.inv(R)
    T = T / abs(np.linalg.det(T)) ** (1.0 / T.shape[0])
    return coordinates(problem, T, w0=coords.w0)


# -- the margin LMI ----------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class MarginLMI:
    """Handles of the compiled margin LMI: cvxpy problem, variables, parameters, constraints."""

    problem: Any
    P: Any
    Y: Any
    t: Any
    kappa: Any
    s: Any
    beta: Any  # cp.Parameter, internal units
    params: dict[str, Any]
    constraints: dict[str, Any]
    structure: Structure

    @property
    def variables(self) -> list[Any]:
        return [self.P, self.Y, self.t, self.kappa, self.s]


def margin_values(coords: Coordinates) -> dict[str, np.ndarray]:
    """Values of the data parameters of :func:`margin_lmi` and :func:`conditioning_lmi`."""
    out = {"As": coords.As, "Bt": coords.Bs.T, "Cs": coords.Cs, "Es": coords.Es}
    if coords.radius is not None:
        r = coords.radius * (1 - LIMIT_MARGIN)
        out["Ar"] = coords.As / r
        out["Cr"] = coords.Cs / r
    if coords.kbound is not None:
        out["kb"] = (coords.kbound * (1 - LIMIT_MARGIN))[None, :]
    return out


def _data_parameters(structure: Structure) -> dict[str, Any]:
    import cvxpy as cp

    n, m = structure.n, structure.m
    shapes = {"As": (n, n), "Bt": (1, n), "Cs": (m, n), "Es": (1, n)}
    if structure.disk:
        shapes.update(Ar=(n, n), Cr=(m, n))
    if structure.kbound:
        shapes["kb"] = (1, m)
    return {k: cp.Parameter(shape, name=k) for k, shape in shapes.items()}


def _limit_blocks(cp: Any, par: dict, P: Any, Y: Any, t: Any, kappa: Any, structure: Structure) -> dict:
    """The pole-disk block (without margin) and the |kappa_i| <= kb_i t constraints."""
    out: dict[str, Any] = {}
    if structure.disk:
        X = P @ par["Ar"] - Y @ par["Cr"]
        out["disk"] = cp.bmat([[-P, X.T], [X, -P]])
    if structure.kbound:
        tt = cp.reshape(t, (1, 1), order="C")
        out["kplus"] = kappa - cp.multiply(par["kb"], tt) <= 0
        out["kminus"] = -kappa - cp.multiply(par["kb"], tt) <= 0
    return out


def margin_lmi(structure: Structure) -> MarginLMI:
    """Pose the margin LMI of the module docstring (parametric in the data and in beta)."""
    import cvxpy as cp

    n, m = structure.n, structure.m
    par = _data_parameters(structure)
    P = cp.Variable((n, n), symmetric=True, name="P")
    Y = cp.Variable((n, m), name="Yt")
    t = cp.Variable(name="t")
    kappa = cp.Variable((1, m), name="kappa")
    s = cp.Variable(name="s")
    beta = cp.Parameter(nonneg=True, name="beta")
    I = np.eye(n)
    PM = P @ par["As"] - Y @ par["Cs"]
    cons = {
        "psd": P - s * I >> 0,
        "equality": par["Bt"] @ P - t * par["Es"] + kappa @ par["Cs"] == 0,
        "normalisation": cp.trace(P) + t == 1,
        "decay": PM + PM.T + 2 * beta * P + s * I << 0,
    }
    limits = _limit_blocks(cp, par, P, Y, t, kappa, structure)
    if "disk" in limits:
        cons["disk"] = limits.pop("disk") + s * np.eye(2 * n) << 0
    cons.update(limits)
    if not structure.kbound:
        cons["t"] = s - t <= 0
    prob = cp.Problem(cp.Maximize(s), list(cons.values()))
    return MarginLMI(prob, P, Y, t, kappa, s, beta, par, cons, structure)


# -- the conditioning LMI ----------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ConditioningLMI:
    """Handles of the compiled conditioning LMI (minimise gamma, G <= P <= gamma G)."""

    problem: Any
    P: Any
    Y: Any
    t: Any
    kappa: Any
    gamma: Any
    beta: Any
    params: dict[str, Any]
    structure: Structure

    @property
    def variables(self) -> list[Any]:
        return [self.P, self.Y, self.t, self.kappa, self.gamma]


#: The conditioning LMI bounds cond(G) by this: the plant's own identity T'T can be far worse
#: conditioned in the coordinates that suit the LMI, which Clarabel does not solve reliably.
MAX_G_CONDITION = 1e4


def conditioning_values(coords: Coordinates, *, weight: float | None = None) -> dict[str, np.ndarray]:
    """Data values of :func:`conditioning_lmi`: those of the margin LMI and G = (T'T)^p.

    G = T'T (p = 1) makes gamma bound cond(P) in the plant's units, the alpha of eq. (15);
    p = 0, the identity of the internal coordinates. By default p is the largest exponent that
    keeps cond(G) <= MAX_G_CONDITION (a compromise when the plant's units are badly scaled);
    ``weight`` sets p explicitly.
    """
    W = coords.T.T @ coords.T
    w, V = np.linalg.eigh(0.5 * (W + W.T))
    w = np.maximum(w, w[-1] * 1e-300)
    spread = float(np.log10(w[-1] / w[0]))
    p = min(1.0, np.log10(MAX_G_CONDITION) / spread) if spread > 0 else 1.0
    if weight is not None:
        p = float(weight)
    g = (w / w[0]) ** p
    return {**margin_values(coords), "G": (V * g) @ V.T}


def conditioning_lmi(structure: Structure) -> ConditioningLMI:
    """Pose the conditioning LMI of the module docstring (parametric in the data and beta)."""
    import cvxpy as cp

    n, m = structure.n, structure.m
    par = _data_parameters(structure)
    par["G"] = cp.Parameter((n, n), symmetric=True, name="G")
    P = cp.Variable((n, n), symmetric=True, name="P")
    Y = cp.Variable((n, m), name="Yt")
    t = cp.Variable(name="t")
    kappa = cp.Variable((1, m), name="kappa")
    gamma = cp.Variable(name="gamma")
    beta = cp.Parameter(nonneg=True, name="beta")
    I = np.eye(n)
    PM = P @ par["As"] - Y @ par["Cs"]
    solve_beta = (1 + BETA_MARGIN) * beta + ABS_MARGIN
    cons = [
        P >> par["G"],
        P << gamma * par["G"],
        par["Bt"] @ P - t * par["Es"] + kappa @ par["Cs"] == 0,
        PM + PM.T + 2 * solve_beta * P << -EPS * I,
        t >= 0,
    ]
    limits = _limit_blocks(cp, par, P, Y, t, kappa, structure)
    if "disk" in limits:
        cons.append(limits.pop("disk") << -EPS * np.eye(2 * n))
    cons.extend(limits.values())
    prob = cp.Problem(cp.Minimize(gamma), cons)
    return ConditioningLMI(prob, P, Y, t, kappa, gamma, beta, par, structure)


# -- recovery ----------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Recovered:
    """Gains and the KYP matrix in the plant's units, from a solver point."""

    gains: Gains
    P: np.ndarray = field(repr=False)


def recover(
    coords: Coordinates,
    problem: Problem,
    P_s: np.ndarray,
    Y_s: np.ndarray,
    t: float,
    kappa_s: np.ndarray,
) -> Recovered:
    """Gains (L, k) and P (B'P = H to solver accuracy) in the plant's units.

    Raises
    ------
    numpy.linalg.LinAlgError
        P_s singular (the caller treats the point as not certified).
    """
    B = problem.plant.B
    P_s = 0.5 * (P_s + P_s.T)
    L2_s = np.linalg.solve(P_s, Y_s)
    L2 = coords.w0 * (coords.T @ L2_s) / coords.c_scale[None, :]
    k = np.asarray(kappa_s, dtype=float).ravel() / t * coords.e_scale / coords.c_scale
    L = L2 + coords.lam * B @ k[None, :]
    Tinv = np.linalg.inv(coords.T)
    P = Tinv.T @ P_s @ Tinv * (coords.e_scale / (t * coords.b_scale))
    return Recovered(Gains(L=L, k=k), 0.5 * (P + P.T))
