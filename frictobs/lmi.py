"""The KYP LMIs of Theorem 1 as a cvxpy problem: pure construction, no solving.

With M = A - L C - lambda B H = Abar - L2 C, Abar = A - lambda B E and L2 = L - lambda B k,
the change of variables Yt = P L2 makes the KYP conditions (eq. 18) affine for either sign of
lambda. The scale of P is left free through t > 0 and kappa = t k:

    P >= I,                                        (normalisation; t absorbs the scale)
    P <= gamma I,  minimise gamma                  (best conditioned P: alpha^2 <= gamma)
    B'P = t E - kappa C,                           (eq. 18b, times t)
    P Abar - Yt C + (.)' + 2 beta P <= -eps I,     (eq. 18a with decay rate beta)
    [[-r P, (P Abar - Yt C)'], [P Abar - Yt C, -r P]] <= -eps I,   (poles in |s| < r)
    |kappa_i| <= k_max t.                          (|k_i| <= k_max)

Recovery (:func:`recover`): k = kappa / t, P_true = P / t, L = P^-1 Yt + lambda B k.
The problem is posed in internal units (states scaled by D, time by w0, outputs and E
normalised) so that the numbers the solver sees are of order one; beta is a cvxpy
``Parameter`` so that a bisection compiles the problem once (DPP).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["LMIProblem", "ScaledData", "build_lmi", "recover", "scale_problem"]

#: Margin of the strict LMIs in internal units (P >= I there).
EPS = 1e-9
#: The decay LMI is solved at beta (1 + BETA_MARGIN) + ABS_MARGIN (internal units, where the
#: time scale w0 is 1): the reported beta then holds with the margin
#: 2 (BETA_MARGIN beta + ABS_MARGIN) P, which scales with P however ill-conditioned P is.
BETA_MARGIN = 1e-4
ABS_MARGIN = 1e-5
#: The limits are imposed 1e-5 tighter than asked, so that they hold strictly after recovery.
LIMIT_MARGIN = 1e-5
#: A disk more than 1e4 times wider than the plant's own time scale cannot bind; it is left out
#: of the LMI (where it only hurts the numerics) and checked on the recovered gains instead.
INACTIVE_RADIUS = 1e4


@dataclass(frozen=True, eq=False)
class ScaledData:
    """Problem data in internal units and the factors to go back.

    x = D z, tau = w0 t, y_s = Sy y, E_s = E D / e_scale.
    """

    Abar: np.ndarray
    B: np.ndarray
    C: np.ndarray
    E: np.ndarray
    D: np.ndarray  # diagonal of the state scaling
    w0: float
    out_scale: np.ndarray  # Sy, per output
    e_scale: float
    b_scale: float
    lam: float
    radius: float | None  # internal units
    k_max: float | None  # internal units, bounds |kappa_i| / t per scaled output


def _balance(Abar: np.ndarray, B: np.ndarray, C: np.ndarray, E: np.ndarray) -> np.ndarray:
    """Diagonal state scaling (powers of 2) that balances the augmented system matrix."""
    from scipy.linalg import matrix_balance

    n, m = Abar.shape[0], C.shape[0]
    size = n + 1 + m + 1
    Z = np.zeros((size, size))
    Z[:n, :n] = Abar
    Z[:n, n] = B[:, 0] / max(np.linalg.norm(B), 1e-300)
    ce = np.vstack([C / np.linalg.norm(C, axis=1, keepdims=True), E / np.linalg.norm(E)])
    Z[n + 1 :, :n] = ce
    _, (scale, _) = matrix_balance(np.abs(Z) + 1e-9 * np.abs(Z).max(), permute=False, separate=True)
    return np.asarray(scale[:n], dtype=float)


def scale_problem(
    A: np.ndarray,
    B: np.ndarray,
    C: np.ndarray,
    E: np.ndarray,
    lam: float,
    *,
    radius: float | None,
    k_max: float | None,
    state_scale: np.ndarray | None = None,
) -> ScaledData:
    """Scale the plant for the solver; ``radius`` [rad/s] and ``k_max`` in user units.

    ``state_scale`` (the diagonal of D, x = D z) defaults to a balancing of the augmented
    system matrix; :func:`equilibrating_scale` gives a better one from a first certificate.
    """
    Abar = A - lam * B @ E
    # time scale: the pole radius, or the plant's own speed when that is slower
    w0 = max(float(np.linalg.norm(Abar, 2)), 1e-6)
    if radius:
        w0 = min(float(radius), w0)
    d = _balance(Abar / w0, B, C, E) if state_scale is None else np.asarray(state_scale, dtype=float)
    Dinv = 1.0 / d
    As = (Dinv[:, None] * Abar * d[None, :]) / w0
    Bs = Dinv[:, None] * B
    b_scale = float(np.linalg.norm(Bs))
    Bs = Bs / b_scale
    Cs = C * d[None, :]
    out_scale = 1.0 / np.linalg.norm(Cs, axis=1)
    Cs = out_scale[:, None] * Cs
    Es = E * d[None, :]
    e_scale = float(np.linalg.norm(Es))
    Es = Es / e_scale
    # k C = (k Sy^-1 / e_scale) Cs e_scale: the scaled weighting is k_s = k / (Sy e_scale)
    kmax_s = None if k_max is None else float(k_max)
    return ScaledData(
        Abar=As,
        B=Bs,
        C=Cs,
        E=Es,
        D=d,
        w0=w0,
        out_scale=out_scale,
        e_scale=e_scale,
        b_scale=b_scale,
        lam=lam,
        radius=None if radius is None else float(radius) / w0,
        k_max=kmax_s,
    )


def equilibrating_scale(P: np.ndarray) -> np.ndarray:
    """State scaling D = diag(P)^(-1/2) that makes a certificate P unit-diagonal (Jacobi).

    The certificates of one plant change slowly along the bisection, so the scaling taken
    from the first one keeps the solver's P well conditioned up to the supremum.
    """
    d = 1.0 / np.sqrt(np.diag(P))
    return d / np.exp(np.mean(np.log(d)))


@dataclass(frozen=True, eq=False)
class LMIProblem:
    """The cvxpy problem and handles to its variables and the decay-rate parameter."""

    problem: object
    P: object
    Y: object
    t: object
    kappa: object
    beta: object  # cp.Parameter, internal units (beta / w0)
    data: ScaledData
    params: dict = field(default_factory=dict)  # data Parameters of a parametric problem


def _structure(data: ScaledData) -> tuple[int, int, bool, bool]:
    """(n, m, disk imposed, k bound imposed): what fixes the shape of the cvxpy problem."""
    disk = data.radius is not None and data.radius <= INACTIVE_RADIUS
    return data.Abar.shape[0], data.C.shape[0], disk, data.k_max is not None


def _leaves(data: ScaledData) -> dict[str, np.ndarray]:
    """Numerical values of every data leaf of the problem (internal units)."""
    _, _, disk, kb = _structure(data)
    out = {"Abar": data.Abar, "Bt": data.B.T, "C": data.C, "E": data.E}
    if disk:
        r = data.radius * (1 - LIMIT_MARGIN)
        out["Abar_r"] = data.Abar / r
        out["C_r"] = data.C / r
    if kb:
        # |k_i| <= k_max in user units; k_user = kappa_s * Sy * e_scale / t
        out["kbound"] = (data.k_max * (1 - LIMIT_MARGIN) / (data.out_scale * data.e_scale))[None, :]
    return out


def build_lmi(
    data: ScaledData, *, beta: float | None = None, parametric: bool = False, eps: float = EPS
) -> LMIProblem:
    """Pose the LMIs of the module docstring in cvxpy (pure: builds, does not solve).

    ``beta=None`` makes the decay rate a DPP ``Parameter`` (compile once, solve many);
    a number builds a problem with that constant (the rebuild-every-time baseline).
    ``parametric=True`` makes the plant data Parameters too, so that a new scaling (or a
    new plant of the same size) re-uses the compiled problem: see :func:`set_data`.
    """
    import cvxpy as cp

    values = _leaves(data)
    if parametric:
        leaf = {k: cp.Parameter(v.shape, name=k, value=v) for k, v in values.items()}
    else:
        leaf = dict(values)
    n, m, disk, kb = _structure(data)
    P = cp.Variable((n, n), symmetric=True, name="P")
    Y = cp.Variable((n, m), name="Yt")
    t = cp.Variable(name="t")
    kappa = cp.Variable((1, m), name="kappa")
    b = cp.Parameter(nonneg=True, name="beta") if beta is None else float(beta)
    I = np.eye(n)
    PM = P @ leaf["Abar"] - Y @ leaf["C"]
    cons = [
        P >> I,
        t * leaf["E"] - kappa @ leaf["C"] == leaf["Bt"] @ P,
        PM + PM.T + 2 * ((1 + BETA_MARGIN) * b + ABS_MARGIN) * P << -eps * I,
        t >= 0,
    ]
    if disk:
        # |eig M| < r  <=>  [[-r P, (PM)'], [PM, -r P]] < 0; divided by r to keep entries O(1)
        PMr = P @ leaf["Abar_r"] - Y @ leaf["C_r"]
        cons.append(cp.bmat([[-P, PMr.T], [PMr, -P]]) << -eps * np.eye(2 * n))
    if kb:
        cons.append(cp.abs(kappa) <= cp.multiply(leaf["kbound"], cp.reshape(t, (1, 1), order="C")))
    # among the feasible points, the best conditioned P: cond(P) <= gamma, alpha = sqrt(gamma)
    gamma = cp.Variable(name="gamma")
    cons.append(P << gamma * I)
    prob = cp.Problem(cp.Minimize(gamma), cons)
    params = {k: v for k, v in leaf.items() if parametric}
    return LMIProblem(prob, P, Y, t, kappa, b, data, params)


def set_data(lmi: LMIProblem, data: ScaledData) -> LMIProblem:
    """Put new data (same structure) into a parametric problem; returns the updated handle."""
    if not lmi.params:
        raise ValueError("set_data needs a problem built with parametric=True")
    if _structure(data) != _structure(lmi.data):
        raise ValueError(f"structure {_structure(data)} differs from the compiled {_structure(lmi.data)}")
    for k, v in _leaves(data).items():
        lmi.params[k].value = v
    return LMIProblem(lmi.problem, lmi.P, lmi.Y, lmi.t, lmi.kappa, lmi.beta, data, lmi.params)


def recover(
    data: ScaledData, P_s: np.ndarray, Y_s: np.ndarray, t: float, kappa_s: np.ndarray, B: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Gains (L, k) and the KYP matrix P in user units from a solver point.

    Parameters
    ----------
    data : ScaledData
    P_s, Y_s, t, kappa_s : solver values in internal units
    B : (n, 1) array, the plant's B in user units

    Returns
    -------
    L : (n, m) array, k : (m,) array, P : (n, n) array with B'P = H (to solver accuracy).
    """
    d, w0 = data.D, data.w0
    P_s = 0.5 * (P_s + P_s.T)
    L2_s = np.linalg.solve(P_s, Y_s)  # scaled L2: D^-1 L2 Sy^-1 / w0
    L2 = w0 * (d[:, None] * L2_s) * data.out_scale[None, :]
    k_s = np.asarray(kappa_s, dtype=float).ravel() / t
    k = k_s * data.out_scale * data.e_scale
    L = L2 + data.lam * B @ k[None, :]
    # B_s' P_s = t H_s with B_s = D^-1 B / b_scale and H_s = H D / e_scale
    Dinv = np.diag(1.0 / d)
    P = Dinv @ P_s @ Dinv * (data.e_scale / (t * data.b_scale))
    return L, k, 0.5 * (P + P.T)
