"""The implicit (backward-Euler, set-valued) controller step, written once.

The observer of eq. (12) with the friction estimate taken at the *new* friction argument,
``xh' = A xh + B (u - f) + L (y - C xh)``, ``f in F(v)``, ``v = H xh + k y`` (``H = E - k C``,
eq. 10), discretised by backward Euler over one sample ``h`` with the sample's own measurement
y and the torque ``u_prev`` held over the period just ended:

    xh+ = xh + h ((A - L C) xh+ + B (u_prev - f) + L y),   f in F(H xh+ + k y).

With ``G = (I - h (A - L C))^-1``, ``GB = h G B`` and ``GL = h G L`` (:func:`implicit_matrices`,
computed once per design and rate) each sample is

1. ``r = G xh + GB u_prev + GL y`` (the step without friction);
2. ``a = H r + k y`` and ``b = H GB`` (> 0 when T is SPR, checked);
3. the scalar inclusion ``v = a - b f, f in F(v)`` (:func:`inclusion`): the observer sticks,
   ``v = 0`` and ``f = a / b``, when ``-b Fs- <= a <= b Fs+``; otherwise ``v`` is the unique root
   on the branch of the sign of ``a`` of ``s + b g(s) = |a|`` (``s = |v|``), unique because
   ``1 + b lambda_b > 0`` (:func:`branch_margins`, checked), found by Newton's method safeguarded
   by bisection on the bracket ``[0, (|a| - b Fs) / (1 + b lambda_b)]``;
4. ``xh+ = r - GB f`` and ``u = N xh+ + w`` (:func:`implicit_step`) with the compensation
   ``w = c f`` while the observer slides (``v != 0``) and, while it sticks (``v = 0``),
   ``w = clip(w_prev + theta (c f - w_prev), -c Fs-, c Fs+)``, ``w_prev = u_prev - N xh`` the
   compensation held over the period just ended and ``theta = min(1, h omega)`` with
   ``omega = STUCK_BANDWIDTH * rho(A - L C)`` (:data:`STUCK_BANDWIDTH`).

At a stuck observer the compensation moves towards the observer's own stiction estimate
``f = a / b`` (inside ``[-Fs-, Fs+]``), not to the Remark 1 value ``clip(N xh)`` of the ZOH scheme:
with an observer that can stick, that value holds false equilibria (an offset of several counts).
It moves at the rate ``omega``, not in one sample: the stuck observer's estimate is the reaction to
the torque just applied (``f = u_prev`` on the stuck branch), so ``w = f`` would be the integrator
``u_k = u_{k-1} + N xh`` of gain ``1 / h``, whose one-sample loop hunts at high rates (20 kHz);
with ``theta`` its gain is ``omega``, the same at every rate above ``omega``. Every ``w`` lies in
``c F(v)`` (the band ``c [-Fs-, Fs+]`` at ``v = 0``): the set-valued compensation of eq. (11).

:func:`inclusion` and :func:`implicit_step` are plain scalar functions (``math``, indexing, the
branch formula of :mod:`~frictobs.controller.compensation`): numba compiles them unchanged into
the simulator's kernel, :class:`~frictobs.controller.discrete.DiscreteController` calls them as
they are, and the C header (:mod:`frictobs.io.c_header`) writes the same operations in the same
order, so the three agree bit for bit. The matrices are passed flat (row-major), so that the
same code indexes numpy arrays and Python lists.

Certificate (issue 19, DESIGN.md section 7): with ``M = A - L C - lambda B H`` and ``P`` of the
design (``P M + M'P + 2 beta P <= 0``, ``B'P = H``), the error ``e = x - xh`` of this observer
against a plant stepped by the same backward Euler (``x+ = x + h (A x+ + B (u_prev - f_x))``,
``f_x in F(E x+)``) obeys ``V(e+) <= V(e) / (1 + 2 beta h)`` for ``V = e'Pe``
(:func:`contraction_factor`): ``V(e) = (1 + 2 beta h) V(e+) + 2 h phi H e+ + h^2 |M e+ - B phi|_P^2
+ h e+'(-(PM + M'P) - 2 beta P) e+`` with ``phi H e+ >= 0`` by the incremental sector condition.
The torque enters the plant and the observer alike (both step with the held ``u_prev``), so the
bound holds whatever the compensation ``w`` is, the stuck-phase rate ``theta`` and the torque
limit included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs._validate import as_positive
from frictobs.controller.compensation import FR_FS, magnitude, magnitude_slope
from frictobs.errors import InputError, StructureError
from frictobs.model.friction import FrictionModel

__all__ = [
    "INCLUSION_MAXIT",
    "STUCK_BANDWIDTH",
    "ImplicitCertificate",
    "ImplicitMatrices",
    "branch_margins",
    "contraction_factor",
    "implicit_certificate",
    "implicit_matrices",
    "implicit_step",
    "inclusion",
]

#: Newton/bisection iterations of :func:`inclusion` at most (bisection alone needs ~1075 to
#: reach adjacent doubles from any bracket; Newton converges in a few).
INCLUSION_MAXIT = 200

#: ``omega / rho(A - L C)``: the rate [1/s] at which a stuck observer's compensation moves towards
#: its stiction estimate, in units of the observer's fastest pole. Chosen by measurement
#: (``benchmarks/bench_schemes.py``: 1 and 4 leave runs hunting or unsettled, 2 none of the
#: arm's designs at 1-20 kHz nor the servo at 5 and 20 kHz).
STUCK_BANDWIDTH = 2.0


@dataclass(frozen=True, eq=False)
class ImplicitMatrices:
    """The per-design, per-rate constants of the implicit step (module docstring).

    Attributes
    ----------
    h : float
        Sample period [s].
    G : (n, n) array
        ``(I - h (A - L C))^-1``.
    GB : (n,) array
        ``h G B``.
    GL : (n, m) array
        ``h G L``.
    H : (n,) array
        ``E - k C``: the friction argument is ``v = H xh + k y``.
    b : float
        ``H GB`` (> 0): how much the friction estimate moves v in one step.
    theta : float
        ``min(1, h omega)``, ``omega = STUCK_BANDWIDTH * rho(A - L C)``: the fraction of the way
        to the stiction estimate a stuck observer's compensation moves per sample (module
        docstring).
    """

    h: float
    G: np.ndarray
    GB: np.ndarray
    GL: np.ndarray
    H: np.ndarray
    b: float
    theta: float = 1.0

    def flat(self) -> tuple[list[float], list[float], list[float], list[float]]:
        """(G, GB, GL, H) as flat row-major lists of floats (the step's arguments)."""
        return (self.G.ravel().tolist(), self.GB.ravel().tolist(), self.GL.ravel().tolist(),
                self.H.ravel().tolist())  # fmt: skip

    def to_dict(self) -> dict[str, Any]:
        return {"h": self.h, "G": self.G.tolist(), "GB": self.GB.tolist(), "GL": self.GL.tolist(),
                "H": self.H.tolist(), "b": self.b, "theta": self.theta}  # fmt: skip

    @classmethod
    def from_dict(cls, data: Any, *, n: int, m: int, source: str = "controller") -> ImplicitMatrices:
        """The matrices of :meth:`to_dict` (shapes checked against ``n`` states, ``m`` outputs)."""
        if not isinstance(data, dict):
            raise InputError(f"{source}: implicit must be a JSON object, received {type(data).__name__}")
        shapes = {"G": (n, n), "GB": (n,), "GL": (n, m), "H": (n,)}
        missing = [key for key in (*shapes, "h", "b", "theta") if key not in data]
        if missing:
            raise InputError(f"{source}: implicit lacks {missing}; re-export the controller")
        arrays = {}
        for key, shape in shapes.items():
            try:
                a = np.array(data[key], dtype=float)
            except (TypeError, ValueError) as exc:
                raise InputError(f"{source}: implicit.{key} is malformed ({exc})") from None
            if a.shape != shape or not np.all(np.isfinite(a)):
                raise InputError(
                    f"{source}: implicit.{key} must be finite of shape {shape}, received {a.shape}"
                )
            a.setflags(write=False)
            arrays[key] = a
        h, b = (
            _finite_positive(data["h"], "implicit.h", source),
            _finite_positive(data["b"], "implicit.b", source),
        )
        theta = _finite_positive(data["theta"], "implicit.theta", source)
        if theta > 1.0:
            raise InputError(f"{source}: implicit.theta must lie in (0, 1], received {theta!r}")
        return cls(h=h, b=b, theta=theta, **arrays)


def _finite_positive(value: Any, name: str, source: str) -> float:
    return as_positive(f"{source}: {name}", value)


def implicit_matrices(A: Any, B: Any, C: Any, E: Any, L: Any, k: Any, h: float) -> ImplicitMatrices:
    """G, h G B, h G L, H, b and theta of the controller's model (A, B, C, E) and gains (L, k) at
    step ``h``.

    ``G`` is read from one LU factorisation of ``I - h (A - L C)`` (``scipy.linalg.lu_solve``).

    Raises
    ------
    InputError
        ``h`` not finite and positive, or ``I - h (A - L C)`` singular in double precision.
    StructureError
        ``b = h H G B <= 0``: the implicit step has no unique solution (T is not SPR).
    """
    from scipy.linalg import lu_factor, lu_solve

    h = float(h)
    if not (math.isfinite(h) and h > 0.0):
        raise InputError(f"h (the sample period) must be finite and > 0, received {h}")
    A, B, C, E, L = (np.asarray(x, dtype=float) for x in (A, B, C, E, L))
    kv = np.atleast_1d(np.asarray(k, dtype=float)).ravel()
    n = A.shape[0]
    Mh = np.eye(n) - h * (A - L @ C)
    if not np.all(np.isfinite(Mh)) or np.linalg.cond(Mh) > 1e14:
        raise InputError(
            f"I - h (A - L C) is singular at h = {h:.4g} s: the implicit observer step is not "
            "defined at this rate (a pole of A - L C at 1 / h); choose another rate"
        )
    lu = lu_factor(Mh)
    G = lu_solve(lu, np.eye(n))
    GB = h * lu_solve(lu, B).ravel()
    GL = h * lu_solve(lu, L)
    H = E.ravel() - kv @ C
    b = float(H @ GB)
    if not (math.isfinite(b) and b > 0.0):
        raise StructureError(
            f"b = h H (I - h (A - L C))^-1 B = {b:.4g} <= 0 at h = {h:.4g} s: the implicit step's "
            "friction inclusion has no unique solution; T(s) = H (sI - M)^-1 B is not SPR for these "
            "gains (certify L and k with frictobs synthesize)"
        )
    rho = float(np.max(np.abs(np.linalg.eigvals(A - L @ C))))
    theta = min(1.0, h * STUCK_BANDWIDTH * rho)
    if not theta > 0.0:
        raise InputError(
            f"A - L C has spectral radius {rho:.4g} at h = {h:.4g} s: the stuck compensation's rate "
            "h * omega is 0 in double precision; choose another rate"
        )
    for a in (G, GB, GL, H):
        a.setflags(write=False)
    return ImplicitMatrices(h=h, G=G, GB=GB, GL=GL, H=H, b=b, theta=theta)


def branch_margins(friction: FrictionModel, b: float) -> tuple[float, float]:
    """``1 + b lambda_b`` of the positive and negative branch (lambda_b the branch's infimum slope).

    Raises
    ------
    InputError
        A margin <= 0: ``s + b g_b(s)`` is not increasing, the inclusion may have several roots.
    """
    out = []
    for side, br in (("positive", friction.positive), ("negative", friction.negative)):
        lam = br.sector_constant()
        c = 1.0 + b * lam
        if not c > 0.0:
            raise InputError(
                f"1 + b lambda = {c:.4g} <= 0 on the {side} branch (b = {b:.4g}, lambda = {lam:.4g}): "
                "the implicit step's friction argument is not unique at this rate (T(1/h) = "
                "b / (1 + lambda b) must be positive, which SPR of T guarantees); certify the design "
                "for this friction's lambda"
            )
        out.append(c)
    return out[0], out[1]


def contraction_factor(beta: float, h: float) -> float:
    """``1 / (1 + 2 beta h)``: V(e+) <= this times V(e) for the implicit error map (module docstring)."""
    return 1.0 / (1.0 + 2.0 * beta * h)


# -- the per-sample step (scalar code: compiled by numba, written out in C) ------------------------
def inclusion(fc: Any, a: float, b: float, ib: float, icr0: float, icr1: float) -> tuple[float, float]:
    """(v, f) with ``v = a - b f`` and ``f in F(v)`` for the friction rows ``fc``.

    Parameters
    ----------
    fc : (2, NFR) array
        Friction rows (:func:`~frictobs.controller.compensation.friction_rows`).
    a : float
        The friction argument without friction, ``H r + k y``.
    b, ib : float
        ``b > 0`` and ``1 / b``.
    icr0, icr1 : float
        ``1 / (1 + b lambda_b)`` of the positive and negative branch (:func:`branch_margins`).

    Returns
    -------
    (float, float)
        The new argument v and the friction f (``f = a / b`` and ``v = 0`` when stuck); NaN for
        a NaN ``a``.
    """
    if a != a:
        return a, a
    if a <= b * fc[0, FR_FS] and a >= -b * fc[1, FR_FS]:
        return 0.0, a * ib
    br = 0 if a > 0.0 else 1
    aa = abs(a)
    lo = 0.0
    hi = (aa - b * fc[br, FR_FS]) * (icr0 if br == 0 else icr1)  # phi(hi) >= 0 since g >= Fs + lam s
    s = hi
    for _ in range(INCLUSION_MAXIT):
        g, dg = magnitude_slope(fc, br, s)
        phi = s + b * g - aa
        if abs(phi) <= 4.5e-16 * aa:
            break
        if phi > 0.0:
            hi = s
        else:
            lo = s
        sn = s - phi / (1.0 + b * dg)
        if sn > lo and sn < hi and abs(sn - s) <= 4.5e-16 * hi:
            s = sn  # a Newton step at the rounding level of s
            break
        if not (sn > lo and sn < hi):
            sn = 0.5 * (lo + hi)
            if not (sn > lo and sn < hi):
                break  # the bracket is two adjacent doubles
        s = sn
    f = magnitude(fc, br, s)  # g_b at the root (not (|a| - s) / b, which cancels for small b)
    if br == 0:
        return s, f
    return -s, -f


def implicit_step(
    G, GB, GL, H, kv, N, fc, b, ib, icr0, icr1, theta, c, xh, y, u_prev, xo, rho_prev=0.0, rho=0.0
):
    """One implicit sample (module docstring): writes xh+ into ``xo``, returns ``(N xh+ + rho, w, v)``.

    ``G`` (n*n), ``GL`` (n*m) flat row-major, ``GB``, ``H``, ``N`` (n), ``kv`` (m), ``xh`` the
    observer state before the sample (n), ``y`` the sample's measurement (m), ``u_prev`` the
    torque held over the period just ended, ``theta`` of :class:`ImplicitMatrices`, ``c`` the
    compensation gain; the sizes are read from ``H`` and ``kv``. ``rho`` is this sample's
    reference torque ``u_ff - N x_r`` and ``rho_prev`` the previous sample's
    (:mod:`frictobs.controller.tracking`; both 0 when regulating to the origin). The torque is
    ``N xh+ + rho + w``; the compensation held over the period just ended is
    ``w_prev = u_prev - rho_prev - N xh``.
    """
    n = len(H)
    m = len(kv)
    a = 0.0
    for io in range(m):
        a += kv[io] * y[io]
    wp = u_prev - rho_prev
    for j in range(n):
        wp -= N[j] * xh[j]
        acc = GB[j] * u_prev
        for jj in range(n):
            acc += G[j * n + jj] * xh[jj]
        for io in range(m):
            acc += GL[j * m + io] * y[io]
        xo[j] = acc
        a += H[j] * acc
    v, f = inclusion(fc, a, b, ib, icr0, icr1)
    ulin = 0.0
    for j in range(n):
        xo[j] = xo[j] - GB[j] * f
        ulin += N[j] * xo[j]
    ulin = ulin + rho
    if v == 0.0:
        w = wp + theta * (c * f - wp)
        hi = c * fc[0, FR_FS]
        lo = -c * fc[1, FR_FS]
        if w > hi:
            w = hi
        elif w < lo:
            w = lo
    else:
        w = c * f
    return ulin, w, v


@dataclass(frozen=True)
class ImplicitCertificate:
    """The discrete certificate of the implicit scheme at one rate (module docstring).

    Attributes
    ----------
    rate : float
        Sample rate [Hz]; ``h = 1 / rate``.
    beta : float
        The design's certified decay rate [1/s] (``P M + M'P + 2 beta P <= 0``, ``B'P = H``).
    factor : float
        ``1 / (1 + 2 beta h)``: ``V(e+) <= factor V(e)`` per sample, ``V = e'Pe``.
    b : float
        ``h H (I - h (A - L C))^-1 B`` (> 0).
    margin : float
        ``1 + b lambda`` (> 0) for the certified lambda.
    """

    rate: float
    beta: float
    factor: float
    b: float
    margin: float

    @property
    def scope(self) -> str:
        return (
            "the implicit scheme's discrete observer error map e = x - xh against a plant stepped by "
            "the same backward Euler, for every friction whose incremental slope is >= lambda; against "
            "the continuous plant it is an input-to-state statement (the intersample friction and the "
            "encoder quantum enter as a disturbance; no bound is stated here)"
        )

    def lines(self) -> list[str]:
        """Readable lines, labelled as the synthesize and verify summaries."""
        return [
            f"  implicit     at {self.rate:g} Hz: V(e+) <= V(e) / (1 + 2 beta h) = {self.factor:.9g} V(e) "
            f"per sample (V = e'Pe; b = {self.b:.6g}, 1 + b lambda = {self.margin:.6g} > 0)",
            f"    scope      {self.scope}",
        ]

    def to_dict(self) -> dict[str, Any]:
        return {"rate": self.rate, "beta": self.beta, "factor": self.factor, "b": self.b,
                "margin": self.margin, "scope": self.scope}  # fmt: skip


def implicit_certificate(
    A: Any, B: Any, C: Any, E: Any, L: Any, k: Any, *, beta: float, lam: float, rate: float
) -> ImplicitCertificate:
    """The contraction of the implicit error map at ``rate`` for a design certified at ``beta``
    with sector constant ``lam`` (its ``P`` must satisfy the decay LMI and ``B'P = H``, which the
    design's re-check establishes; ``b > 0`` and ``1 + b lam > 0`` are checked here).

    Raises
    ------
    InputError
        ``rate`` not finite and positive, or ``1 + b lam <= 0``.
    StructureError
        ``b <= 0`` (T is not SPR).
    """
    r = float(rate)
    if not (math.isfinite(r) and r > 0.0):
        raise InputError(f"rate must be finite and > 0, received {rate!r}")
    mats = implicit_matrices(A, B, C, E, L, k, 1.0 / r)
    margin = 1.0 + mats.b * float(lam)
    if not margin > 0.0:
        raise InputError(
            f"1 + b lambda = {margin:.4g} <= 0 at {r:g} Hz (b = {mats.b:.4g}, lambda = {lam:.4g}): "
            "T(1/h) = b / (1 + b lambda) is not positive, so T is not SPR for these gains"
        )
    return ImplicitCertificate(rate=r, beta=float(beta), factor=contraction_factor(beta, 1.0 / r), b=mats.b,
                               margin=margin)  # fmt: skip
