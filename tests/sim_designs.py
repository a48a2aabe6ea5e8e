"""Arm designs certified by hand for the simulation tests (no SDP solver involved).

For the arm, B'P = H fixes P up to p11 (p12 = -k J, p22 = J); the decay rate a P certifies is
the smallest generalised eigenvalue of (-(PM + M'P), 2P), maximised over p11.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy.optimize import minimize_scalar

from frictobs.checks.certificate import Certificate
from frictobs.model.paper import ARM_INERTIA, NOMINAL_N
from frictobs.model.plant import Plant
from frictobs.model.problem import Gains, Problem
from frictobs.synthesis.design import Design


def arm_design(arm: Plant, k: float, L, N=NOMINAL_N, fraction: float = 0.98) -> Design:
    """A certified design of the arm with weighting k, observer gain L and feedback gain N."""
    J = ARM_INERTIA
    lam = arm.sector_constant
    L = np.asarray(L, float).reshape(2, 1)
    kv = np.array([k], float)
    problem = Problem(arm, lam)
    M, _ = problem.error_matrices(Gains(L=L, k=kv))

    def P_of(p11: float) -> np.ndarray:
        return np.array([[p11, -k * J], [-k * J, J]])

    def beta_of(p11: float) -> float:
        P = P_of(p11)
        if np.linalg.eigvalsh(P)[0] <= 0:
            return -np.inf
        return float(sla.eigh(-(P @ M + M.T @ P), 2 * P, eigvals_only=True)[0])

    lo = k * k * J * (1 + 1e-9)
    res = minimize_scalar(lambda t: -beta_of(lo * np.exp(t)), bounds=(0.0, 20.0), method="bounded")
    p11 = lo * np.exp(res.x)
    best = beta_of(p11)
    cert = Certificate(P=P_of(p11), beta=fraction * best)
    N = None if N is None else np.asarray(N, float).reshape(1, 2)
    design = Design(problem=problem, gains=Gains(L=L, k=kv, N=N), certificate=cert)
    assert design.recheck().passed
    return design


def broken_design(arm: Plant) -> Design:
    """A design whose certificate claims a decay rate its P does not certify (fails the re-check)."""
    good = arm_design(arm, 150.0, (200.0, 5000.0))
    cert = Certificate(P=good.certificate.P, beta=10 * good.beta)
    bad = Design(problem=good.problem, gains=good.gains, certificate=cert)
    assert not bad.recheck().passed
    return bad


def design_json(design: Design) -> str:
    """The file `frictobs synthesize --json` writes (its JSON conversion of numpy values)."""
    return design.to_json()
