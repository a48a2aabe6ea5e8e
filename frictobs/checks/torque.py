"""The no-saturation certificate re-derived in numpy, independently of the solver.

Given the feedback gain N and the ellipsoid ``V = xh'Q^-1 xh + e'S e`` (Q, S from any source),
:func:`check_region` computes, with numpy alone (the conditions of
:mod:`frictobs.synthesis.saturation`):

* ``S B = t H'`` with ``t > 0`` (residual relative to ``|S||B|``, at most 1e-10), so that the
  friction term of ``d/dt e'Se`` is ``-2 t phi H e <= 0`` (eq. 5);
* the decay ``a`` that the Lyapunov inequality (D) certifies: the matrix ``D(a0)`` at the
  solver's a0 has its largest eigenvalue ``d``; by Weyl's inequality ``D(a) = D(a0) - 2 (a0 - a)
  diag(Q, S)`` is negative semidefinite for ``a = a0 - max(d, 0) / (2 lambda_min(diag(Q, S)))``
  (needs ``Q > 0``, ``S > 0``);
* the start level ``r0 = xhat0'Q^-1 xhat0 + max_i e0_i'S e0_i`` (the start lies in ``{V <= r0}``);
* the torque bound: ``sup |u| <= sqrt(r0) G + c Fs`` with ``G`` the largest over the sign pairs
  of ``sqrt(g1 Q g1' + g2 S^-1 g2')``;
* the region: the start scaled by ``s = (min(-lo, hi) - c Fs) / (sqrt(r0) G)`` is the largest
  multiple of it that the ellipsoid certifies (the conditions are homogeneous in (Q, S)); the
  requested start is certified when ``s >= 1``.

:func:`check_region_multi` is the same for p friction elements and p inputs
(:mod:`frictobs.synthesis.saturation_multi`): ``S B = H' T`` with each ``t_i > 0`` (column i:
``S B_i = t_i H_i'``), the decay of (D) with N p x n, the start level, and per element i the bound
``sqrt(r0) G_i + Fs_i`` (``G_i`` over the sign pairs of row i) against its own limit, the region
``min_i (min(-lo_i, hi_i) - Fs_i) / (sqrt(r0) G_i)``. For p = 1 its numbers are
:func:`check_region`'s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

__all__ = ["MultiRegionCheck", "RegionCheck", "check_region", "check_region_multi"]


class _RegionVerdict:
    """``passed`` and ``valid`` of a region check (the fields ``decay``, ``q_min_eig``,
    ``s_min_eig``, ``hurwitz``, ``equality_residual`` and ``scale`` of the dataclasses below)."""

    @property
    def passed(self) -> bool:
        """The certificate holds for the requested start."""
        return self.valid and self.scale >= 1.0

    @property
    def valid(self) -> bool:
        """The ellipsoid is a certificate (for the start scaled by ``scale``)."""
        return (self.decay >= 0.0 and self.q_min_eig > 0.0 and self.s_min_eig > 0.0 and self.hurwitz
                and self.equality_residual <= 1e-10)  # fmt: skip


@dataclass(frozen=True)
class RegionCheck(_RegionVerdict):
    """What numpy re-derives of a no-saturation certificate (module docstring)."""

    decay: float  # the a the Lyapunov inequality certifies [1/s] (> 0: invariant and decaying)
    q_min_eig: float  # lambda_min(Q) (> 0 needed)
    s_min_eig: float  # lambda_min(S) (> 0 needed)
    equality_residual: float  # |S B - t H'| / (|S| |B|) (<= 1e-10 needed)
    start_level: float  # r0
    unit_sup: float  # G: sup of the torque's linear part over {V <= 1} [N m]
    peak_bound: float  # sqrt(r0) S + c Fs [N m]
    scale: float  # the largest certified multiple of the start (>= 1: the start is inside)
    hurwitz: bool  # A + B N Hurwitz


def check_region(
    *, A: Any, B: Any, C: Any, E: Any, L: Any, k: Any, lam: float, N: Any, Q: Any, S: Any, a: float,
    xhat0: Any, x0_vertices: Any, Fs: float, Fv: float, lo: float, hi: float,
) -> RegionCheck:  # fmt: skip
    """Re-derive the certificate (module docstring) from the numbers alone.

    ``lam`` is the certified sector constant (M = A - L C - lam B H), ``x0_vertices`` (q, n) the
    plant's start polytope, ``Fs`` and ``Fv`` the compensator's ``c max(Fs+, Fs-)`` and
    ``c max |Fv|``, ``(lo, hi)`` the limit [N m].
    """
    A, B, C, E, L, N, Q, S = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (A, B, C, E, L, N, Q, S))
    kv = np.atleast_1d(np.asarray(k, dtype=float)).ravel()
    Q = 0.5 * (Q + Q.T)
    S = 0.5 * (S + S.T)
    H = E.ravel() - kv @ C
    M = A - L @ C - float(lam) * B @ H.reshape(1, -1)
    qmin = float(np.linalg.eigvalsh(Q)[0])
    smin = float(np.linalg.eigvalsh(S)[0])
    SB = (S @ B).ravel()
    t = float(SB @ H) / float(H @ H)
    resid = float(np.linalg.norm(SB - t * H)) / max(float(np.linalg.norm(S) * np.linalg.norm(B)), 1e-300)
    if not t > 0.0:
        resid = math.inf
    hurwitz = bool(np.max(np.linalg.eigvals(A + B @ N).real) < 0.0)
    if not (qmin > 0.0 and smin > 0.0):
        return RegionCheck(-math.inf, qmin, smin, resid, math.inf, math.inf, math.inf, 0.0, hurwitz)
    Acl = A + B @ N
    LC = L @ C
    D = np.block([[Acl @ Q + Q @ Acl.T + 2 * a * Q, LC], [LC.T, S @ M + M.T @ S + 2 * a * S]])
    dmax = float(np.linalg.eigvalsh(0.5 * (D + D.T))[-1])
    decay = a - max(dmax, 0.0) / (2.0 * min(qmin, smin))
    xh0 = np.asarray(xhat0, dtype=float).ravel()
    V = np.atleast_2d(np.asarray(x0_vertices, dtype=float))
    r0 = float(xh0 @ np.linalg.solve(Q, xh0)) + max(float((v - xh0) @ S @ (v - xh0)) for v in V)
    kC = kv @ C
    signs = [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] if Fv > 0 else [(0.0, 0.0)]
    G = 0.0
    for s1, s2 in signs:
        g1 = N.ravel() + s1 * Fv * E.ravel()
        g2 = s2 * Fv * kC
        G = max(G, math.sqrt(float(g1 @ Q @ g1) + float(g2 @ np.linalg.solve(S, g2))))
    peak = math.sqrt(r0) * G + Fs
    room = min(-lo, hi) - Fs
    scale = room / (math.sqrt(r0) * G) if r0 > 0 and G > 0 else math.inf
    return RegionCheck(decay=decay, q_min_eig=qmin, s_min_eig=smin, equality_residual=resid, start_level=r0,
                       unit_sup=G, peak_bound=peak, scale=scale, hurwitz=hurwitz)  # fmt: skip


@dataclass(frozen=True)
class MultiRegionCheck(_RegionVerdict):
    """What numpy re-derives of a p-element no-saturation certificate (module docstring).

    Attributes
    ----------
    decay : float
        The a the Lyapunov inequality (D) certifies [1/s] (> 0: invariant and decaying).
    q_min_eig, s_min_eig : float
        lambda_min(Q), lambda_min(S) (> 0 needed).
    equality_residual : float
        ``|S B - H' T| / (|S| |B|)`` with ``t_i`` the least-squares fit of column i (<= 1e-10
        needed; inf when a ``t_i`` is not > 0).
    t : tuple of float
        The multipliers t_i fitted to ``S B_i = t_i H_i'``.
    start_level : float
        r0: the start lies in ``{V <= r0}``.
    unit_sup : tuple of float
        G_i: sup of element i's linear part over ``{V <= 1}`` [N m].
    peak_bound : tuple of float
        ``sqrt(r0) G_i + Fs_i`` [N m]: the proven peak of each element's demanded torque.
    element_scale : tuple of float
        ``(min(-lo_i, hi_i) - Fs_i) / (sqrt(r0) G_i)``: the largest multiple of the start that
        keeps element i within its limit.
    scale : float
        ``min_i element_scale`` (>= 1: the start is inside).
    hurwitz : bool
        A + B N Hurwitz.
    """

    decay: float
    q_min_eig: float
    s_min_eig: float
    equality_residual: float
    t: tuple[float, ...]
    start_level: float
    unit_sup: tuple[float, ...]
    peak_bound: tuple[float, ...]
    element_scale: tuple[float, ...]
    scale: float
    hurwitz: bool

    def to_dict(self) -> dict[str, Any]:
        return {"decay": self.decay, "q_min_eig": self.q_min_eig, "s_min_eig": self.s_min_eig,
                "equality_residual": self.equality_residual, "t": list(self.t),
                "start_level": self.start_level, "unit_sup": list(self.unit_sup),
                "peak_bound": list(self.peak_bound), "element_scale": list(self.element_scale),
                "scale": self.scale, "hurwitz": self.hurwitz, "valid": self.valid,
                "passed": self.passed}  # fmt: skip


def check_region_multi(
    *, A: Any, B: Any, C: Any, E: Any, L: Any, K: Any, lambdas: Any, N: Any, Q: Any, S: Any, a: float,
    xhat0: Any, x0_vertices: Any, Fs: Any, Fv: Any, lo: Any, hi: Any,
) -> MultiRegionCheck:  # fmt: skip
    """Re-derive the p-element certificate (module docstring) from the numbers alone.

    ``B`` n x p, ``E`` p x n, ``K`` p x m, ``N`` p x n; ``lambdas`` the p certified sector
    constants (``M = A - L C - B diag(lambdas) H``, ``H = E - K C``), ``x0_vertices`` (q, n) the
    plant's start polytope, ``Fs``, ``Fv``, ``lo``, ``hi`` one number per element: the
    compensator's ``max(Fs+_i, Fs-_i)`` and ``max |Fv_i|``, element i's limit [N m].
    """
    A, B, C, E, L, K, N, Q, S = (
        np.atleast_2d(np.asarray(x, dtype=float)) for x in (A, B, C, E, L, K, N, Q, S)
    )
    p = B.shape[1]
    lam, fs, fv, lo_, hi_ = (
        np.atleast_1d(np.asarray(v, dtype=float)).ravel() for v in (lambdas, Fs, Fv, lo, hi)
    )
    Q = 0.5 * (Q + Q.T)
    S = 0.5 * (S + S.T)
    H = E - K @ C
    M = A - L @ C - B @ np.diag(lam) @ H
    qmin = float(np.linalg.eigvalsh(Q)[0])
    smin = float(np.linalg.eigvalsh(S)[0])
    SB = S @ B
    t = np.array([float(SB[:, i] @ H[i]) / float(H[i] @ H[i]) for i in range(p)])
    resid = float(np.linalg.norm(SB - H.T * t[None, :])) / max(float(np.linalg.norm(S) * np.linalg.norm(B)),
                                                                1e-300)  # fmt: skip
    if not np.all(t > 0.0):
        resid = math.inf
    Acl = A + B @ N
    hurwitz = bool(np.max(np.linalg.eigvals(Acl).real) < 0.0)
    if not (qmin > 0.0 and smin > 0.0):
        inf = (math.inf,) * p
        return MultiRegionCheck(-math.inf, qmin, smin, resid, tuple(t.tolist()), math.inf, inf, inf,
                                (0.0,) * p, 0.0, hurwitz)  # fmt: skip
    LC = L @ C
    D = np.block([[Acl @ Q + Q @ Acl.T + 2 * a * Q, LC], [LC.T, S @ M + M.T @ S + 2 * a * S]])
    dmax = float(np.linalg.eigvalsh(0.5 * (D + D.T))[-1])
    decay = a - max(dmax, 0.0) / (2.0 * min(qmin, smin))
    xh0 = np.asarray(xhat0, dtype=float).ravel()
    V = np.atleast_2d(np.asarray(x0_vertices, dtype=float))
    r0 = float(xh0 @ np.linalg.solve(Q, xh0)) + max(float((v - xh0) @ S @ (v - xh0)) for v in V)
    KC = K @ C
    G, peak, esc = [], [], []
    for i in range(p):
        signs = [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] if fv[i] > 0 else [(0.0, 0.0)]
        g = 0.0
        for s1, s2 in signs:
            g1 = N[i] + s1 * fv[i] * E[i]
            g2 = s2 * fv[i] * KC[i]
            g = max(g, math.sqrt(float(g1 @ Q @ g1) + float(g2 @ np.linalg.solve(S, g2))))
        G.append(g)
        peak.append(math.sqrt(r0) * g + float(fs[i]))
        room = min(-float(lo_[i]), float(hi_[i])) - float(fs[i])
        esc.append(room / (math.sqrt(r0) * g) if r0 > 0 and g > 0 else math.inf)
    return MultiRegionCheck(decay=decay, q_min_eig=qmin, s_min_eig=smin, equality_residual=resid,
                            t=tuple(t.tolist()), start_level=r0, unit_sup=tuple(G), peak_bound=tuple(peak),
                            element_scale=tuple(esc), scale=min(esc), hurwitz=hurwitz)  # fmt: skip
