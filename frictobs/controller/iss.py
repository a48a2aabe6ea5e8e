"""An input-to-state bound of the implicit error map in the encoder quantum.

The implicit observer step of :mod:`frictobs.controller.implicit` is a single-valued map
``xh+ = Phi(xh, u, y)`` (``u`` the torque held over the sample just ended, ``y`` the sample's
measurement): ``r = G xh + h G B u + h G L y``, ``a = H r + k y``, ``v`` the unique solution of
``v + b F(v) ∋ a`` (``b = h H G B > 0``, ``1 + b lambda > 0``), ``f = (a - v) / b`` and
``xh+ = r - h G B f``.

**Scope.** The plant is stepped by the same backward Euler with the same friction model,
``x+ = x + h (A x+ + B (u - f_x))``, ``f_x in F(E x+)``, and the encoder reads
``y = C x+ + n`` with ``|n_i| <= q / 2`` (rounding to the quantum q). This is the discrete
observer's own error map ``e = x - xh``: the bound says nothing about the intersample motion
of the continuous plant, nor about a friction other than the model (for the continuous plant
the intersample friction enters as a further disturbance, not bounded here).

**Theorem.** With ``P`` of the design (``P M + M'P + 2 beta P <= 0``, ``B'P = H``,
``M = A - L C - lambda B H``; eq. 18 with decay rate beta), ``|z|_P = sqrt(z'Pz)`` and
``rho = 1 / sqrt(1 + 2 beta h)``,

    |e+|_P <= rho |e|_P + c q,
    c = max over theta in {0, 1 / (1 + b lambda)} and sigma in {-1, 1}^m of
        |(h G L - (1 - theta) / b  h G B w) sigma|_P / 2,      w = H h G L + k,

hence ``|e_j|_P <= rho^j |e_0|_P + c q (1 - rho^j) / (1 - rho)`` and the ultimate bound
``limsup |e_j|_P <= c q / (1 - rho)``; in the velocity error ``|E e| <= sqrt(E P^-1 E') |e|_P``
and in the position error ``|C_i e| <= sqrt(C_i P^-1 C_i') |e|_P`` (Cauchy-Schwarz).

*Proof.* (i) The plant step is the observer step fed its own exact measurement:
``Phi(x, u, C x+) = x+``, since ``xh+ = x+``, ``f = f_x`` solves the observer's equations
(``L C xh+ = L y`` cancels and the friction argument is ``H x+ + k C x+ = E x+``), and the
solution is unique. (ii) So ``e+ = [Phi(x, u, y0) - Phi(xh, u, y0)] + [Phi(xh, u, y0) -
Phi(xh, u, y0 + n)]`` with ``y0 = C x+``, and by the triangle inequality in ``|.|_P`` the first
bracket is at most ``rho |e|_P``: the noise-free certificate
(:func:`~frictobs.controller.implicit.contraction_factor`;
``V(e) = (1 + 2 beta h) V(e+) + 2 h phi H e+ + h^2 |M e+ - B phi|_P^2 + h e+'Q e+`` with
``phi H e+ >= 0`` by the incremental sector condition and ``Q >= 0``). (iii) The second bracket:
``y`` enters ``r`` through ``h G L`` and ``a`` through ``w``, so ``Δr = h G L n`` and
``Δa = w n``. For ``a_i = v_i + b f_i``, ``f_i in F(v_i)`` (``i = 1, 2``), ``F - lambda`` is monotone
(the set-valued graph included: the stiction jump is upward), so
``(a_1 - a_2)(v_1 - v_2) = (v_1 - v_2)^2 + b (f_1 - f_2)(v_1 - v_2) >= (1 + b lambda)(v_1 - v_2)^2``:
``Δv = theta Δa`` with ``theta in [0, 1 / (1 + b lambda)]``, and ``Δf = (Δa - Δv) / b =
(1 - theta) Δa / b``. This is where the set-valuedness couples ``n`` into ``phi``: while the
observer sticks (``theta = 0``) a change of the measurement moves the stiction estimate by
``w n / b``, of order ``1 / h``, and ``xh+`` by ``h G B w n / b`` of order one. Hence
``Δxh+ = D(theta) n`` with ``D(theta) = h G L - (1 - theta) / b  h G B w``, affine in theta;
``|D(theta) n|_P`` is convex in (theta, n), so its maximum over the interval and the box
``|n_i| <= q / 2`` is at a vertex: ``c q``. Adding (ii) and (iii) gives the theorem; the
recursion ``s_{j+1} <= rho s_j + c q`` sums to the ultimate bound. []

The constant is the exact worst case of (iii) (a stuck observer attains theta = 0, and a sliding
one with the friction at slope lambda the other end); the triangle inequality of (ii) is where
the bound is conservative. As ``h -> 0``, ``c`` tends to ``|B w|_P / (2 b)`` ~ ``|k| / (2 sqrt(H B))``
while ``1 - rho ~ beta h``: this ultimate bound grows like ``1 / (beta h)``.

**A second, quadratic bound** (one output, ``m = 1``) keeps the noise inside the Lyapunov
argument. With ``L2 = L - lambda k B``, ``s = H e+ - k n`` the friction argument error and
``phi = f_x - f - lambda s`` (``phi s >= 0``, incremental sector condition), the error map is
``e = e+ - h (M e+ - B phi - L2 n)``. Expanding ``V(e)`` as for the certificate, with
``phi H e+ = phi s + phi k n >= phi k n``, minimising over phi the terms
``h^2 H B phi^2 + 2 h phi (k n - h H z)`` (``z = M e+ - L2 n``, ``B'P z = H z``, ``B'P B = H B > 0``)
and dropping ``h^2 (|z|_P^2 - (H z)^2 / H B) >= 0`` (Cauchy-Schwarz in P):

    (1 + 2 beta h) V(e+) <= V(e) + alpha n^2 + 2 h |n| gamma sqrt(V(e+)),
    alpha = (k^2 + 2 h k H L2) / (H B),   gamma = |P L2 + k M'H' / (H B)|_{P^-1}.

So ``sqrt(V(e+)) <= phi_q(sqrt(V(e)))`` with ``phi_q`` the positive root of this quadratic in
``sqrt(V(e+))`` at ``|n| = q / 2``; ``phi_q`` is increasing with slope <= rho, so the iterates
approach its fixed point, the ultimate bound

    limsup sqrt(V) <= (q / 2) (gamma / (2 beta) + sqrt(gamma^2 / (4 beta^2) + max(alpha, 0) / (2 beta h))),

which grows like ``1 / sqrt(beta h)``: the per-sample noise adds in V, not in sqrt(V). The
reported ultimate bound is the smaller of the two (both proven). Neither shrinks as the rate
grows; they are proven bounds of this map, not estimates of the error a run shows (a stuck
observer re-pins ``H xh`` to the measurement every sample, which no quadratic V sees).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs._validate import as_positive
from frictobs.controller.implicit import implicit_matrices
from frictobs.errors import InputError, StructureError
from frictobs.model.units import ROTARY, Units

__all__ = ["ImplicitISSBound", "implicit_iss_bound", "iss_constants"]


def _one_minus_rho(x: float) -> float:
    """``1 - 1 / sqrt(1 + x)`` without cancellation: ``x / (sqrt(1 + x) (1 + sqrt(1 + x)))``."""
    s = math.sqrt(1.0 + x)
    return x / (s * (1.0 + s))


def _p_factor(P: Any, n: int) -> np.ndarray:
    """R with P = R'R (Cholesky of the symmetric part), so that |z|_P = |R z|."""
    P = np.asarray(P, dtype=float)
    if P.shape != (n, n) or not np.all(np.isfinite(P)):
        raise InputError(f"P must be a finite ({n}, {n}) matrix, received shape {P.shape}")
    try:
        return np.linalg.cholesky(0.5 * (P + P.T)).T
    except np.linalg.LinAlgError:
        raise StructureError(
            "P is not positive definite: it is not a certificate (re-check the design)"
        ) from None


def iss_constants(
    A: Any, B: Any, C: Any, E: Any, L: Any, k: Any, P: Any, *, lam: float, h: float
) -> tuple[float, float, float]:
    """``(c, alpha, gamma)`` of the module docstring for the implicit step at period ``h`` with
    sector constant ``lam``: ``|e+|_P <= rho |e|_P + c q`` for ``|n| <= q / 2`` (step (iii)), and
    ``(1 + 2 beta h) V(e+) <= V(e) + alpha n^2 + 2 h |n| gamma sqrt(V(e+))`` (the quadratic bound).

    Raises
    ------
    InputError
        ``h`` not positive, ``1 + b lam <= 0``, a malformed ``P``, or more than one output.
    StructureError
        ``b <= 0`` (T is not SPR) or ``P`` not positive definite.
    """
    Cm = np.atleast_2d(np.asarray(C, dtype=float))
    if Cm.shape[0] != 1:
        raise InputError(
            f"C has {Cm.shape[0]} outputs; the bound is stated for one measured output (the encoder)"
        )
    mats = implicit_matrices(A, B, Cm, E, L, k, h)
    b = mats.b
    margin = 1.0 + b * float(lam)
    if not margin > 0.0:
        raise InputError(
            f"1 + b lam = {margin:.4g} <= 0 at h = {h:.4g} s (b = {b:.4g}, lam = {lam:.4g}): the implicit "
            "step is not single-valued, so no bound holds"
        )
    n = mats.GB.size
    R = _p_factor(P, n)
    kk = float(np.atleast_1d(np.asarray(k, dtype=float)).ravel()[0])
    GL = mats.GL[:, 0]
    w = float(mats.H @ GL) + kk  # how y moves the friction argument a
    c = max(
        0.5 * float(np.linalg.norm(R @ (GL - ((1.0 - theta) / b) * w * mats.GB)))
        for theta in (0.0, 1.0 / margin)
    )
    Bv, H = np.asarray(B, dtype=float).ravel(), mats.H
    Pm = 0.5 * (np.asarray(P, dtype=float) + np.asarray(P, dtype=float).T)
    HB = float(H @ Bv)
    L2 = np.asarray(L, dtype=float).ravel() - float(lam) * kk * Bv
    M = (
        np.asarray(A, dtype=float)
        - np.outer(np.asarray(L, dtype=float).ravel(), Cm[0])
        - float(lam) * np.outer(Bv, H)
    )
    alpha = (kk * kk + 2.0 * h * kk * float(H @ L2)) / HB
    g = Pm @ L2 + (kk / HB) * (M.T @ H)
    gamma = math.sqrt(max(float(g @ np.linalg.solve(Pm, g)), 0.0))
    return c, alpha, gamma


@dataclass(frozen=True)
class ImplicitISSBound:
    """The input-to-state bound of the implicit error map at one rate and quantum (module docstring).

    Attributes
    ----------
    rate : float
        Sample rate [Hz]; ``h = 1 / rate``.
    beta : float
        The design's certified decay rate [1/s].
    quantum : float
        One encoder count q [rad] (units of y); the noise is ``|n| <= q / 2``.
    rho : float
        ``1 / sqrt(1 + 2 beta h)``: the contraction of ``|e|_P`` per sample.
    gain : float
        c: ``|e+|_P <= rho |e|_P + c q`` [units of |e|_P per rad].
    alpha, gamma : float
        The constants of the quadratic bound
        ``(1 + 2 beta h) V(e+) <= V(e) + alpha n^2 + 2 h |n| gamma sqrt(V(e+))``.
    ultimate_linear : float
        ``c q / (1 - rho)``.
    ultimate_quadratic : float
        The fixed point of the quadratic bound at ``|n| = q / 2``.
    ultimate : float
        The smaller of the two: the ultimate bound of ``|e|_P = sqrt(V(e))``.
    velocity : float
        ``sqrt(E P^-1 E')`` times ``ultimate`` [rad/s]: the ultimate bound of ``|E e|``.
    position_counts : float
        ``sqrt(C P^-1 C')`` times ``ultimate``, over q [counts]: of the position error ``|C e|``.
    """

    rate: float
    beta: float
    quantum: float
    rho: float
    gain: float
    alpha: float
    gamma: float
    ultimate_linear: float
    ultimate_quadratic: float
    ultimate: float
    velocity: float
    position_counts: float

    @property
    def scope(self) -> str:
        return (
            "the implicit scheme's discrete observer error map e = x - xh, the plant stepped by the same "
            "backward Euler with the model's friction, y = C x + n with |n| <= q/2 (encoder rounding); "
            "nothing is proven here about the continuous plant between samples"
        )

    def lines(self, *, units: Units = ROTARY) -> list[str]:
        """Readable lines, labelled as the synthesize and verify summaries (in ``units``)."""
        return [
            f"  ISS bound    implicit at {self.rate:g} Hz, q = {self.quantum:.6g} {units.position}: "
            "sqrt(V(e+)) <= "
            f"{self.rho:.9g} sqrt(V(e)) + {self.gain:.6g} q per sample; "
            f"ultimately sqrt(V) <= {self.ultimate:.4g}, "
            f"|E e| <= {self.velocity:.4g} {units.velocity}, |C e| <= {self.position_counts:.4g} counts "
            "(proven)",
            f"    scope      {self.scope}",
        ]

    def to_dict(self, *, units: Units = ROTARY) -> dict[str, Any]:
        """Plain JSON; the unit table in ``units`` (the plant's)."""
        out: dict[str, Any] = {f: getattr(self, f) for f in self.__dataclass_fields__}
        out["scope"] = self.scope
        out["units"] = {"rate": "Hz", "beta": "1/s", "quantum": units.position, "velocity": units.velocity,
                        "position_counts": "counts"}  # fmt: skip
        return out


def implicit_iss_bound(
    A: Any,
    B: Any,
    C: Any,
    E: Any,
    L: Any,
    k: Any,
    P: Any,
    *,
    beta: float,
    lam: float,
    rate: float,
    quantum: float,
) -> ImplicitISSBound:
    """The bounds of the module docstring for a design certified at ``beta`` with sector constant
    ``lam`` and Lyapunov matrix ``P`` (the design's re-checked certificate: ``P`` must satisfy
    the decay LMI and ``B'P = H``, which is not re-checked here), at ``rate`` [Hz] behind an
    encoder of quantum ``quantum`` [rad].

    Raises
    ------
    InputError
        ``rate``, ``quantum`` or ``beta`` not finite and positive, or as :func:`iss_constants`.
    StructureError
        As :func:`iss_constants`.
    """
    rate = as_positive("rate", rate)
    quantum = as_positive("quantum", quantum)
    beta = as_positive("beta", beta)
    h = 1.0 / rate
    c, alpha, gamma = iss_constants(A, B, C, E, L, k, P, lam=lam, h=h)
    x = 2.0 * beta * h
    nu = 0.5 * quantum
    linear = c * quantum / _one_minus_rho(x)
    r = gamma / (2.0 * beta)
    quadratic = nu * (r + math.sqrt(r * r + max(alpha, 0.0) / x))
    ultimate = min(linear, quadratic)
    Pm = 0.5 * (np.asarray(P, dtype=float) + np.asarray(P, dtype=float).T)
    Ev, C1 = np.asarray(E, dtype=float).reshape(-1), np.atleast_2d(np.asarray(C, dtype=float))[0]
    vel = math.sqrt(float(Ev @ np.linalg.solve(Pm, Ev))) * ultimate
    pos = math.sqrt(float(C1 @ np.linalg.solve(Pm, C1))) * ultimate / quantum
    return ImplicitISSBound(rate=rate, beta=beta, quantum=quantum, rho=1.0 / math.sqrt(1.0 + x), gain=c,
                            alpha=alpha, gamma=gamma, ultimate_linear=linear, ultimate_quadratic=quadratic,
                            ultimate=ultimate, velocity=vel, position_counts=pos)  # fmt: skip
