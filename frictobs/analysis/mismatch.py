"""A proven ultimate bound of the observer error and of the position under compensation mismatch.

The compensation of eq. (11) uses a model F_hat (the fit's nominal, times a gain c), the plant
has some friction F of a band (:class:`~frictobs.identification.band.FrictionBand`), and the
design (L, k, N) is certified at the band's worst slope lambda (Theorem 1 holds for every F of
the band). Nothing here is simulated; the bounds are proven under this **scope**: continuous
time (controller and observer of eq. 10-12, no sampling, no quantisation, no noise), the plant's
friction a member of the band, no torque saturation, no dead-zone.

**The mismatch level** (:func:`mismatch_level`). For v != 0, ``F(v) - c F_hat(v) = [g(v) -
c g_hat(v)] + [Fv - c Fv_hat] v`` on each branch (viscous parts of the friction element), so
``|f - c F_hat(v)| <= d + eps |v|`` with ``d = sup |g - c g_hat|`` over the band and v > 0, and
``eps`` the largest ``|Fv - c Fv_hat|`` over the Fv intervals. At v = 0 the compensation is in
``[-c Fs_hat-, c Fs_hat+]`` (eq. 11) and F(0) = [-Fs-, Fs+]: the element of F(0) nearest to it
is within ``max(c Fs_hat - Fs, 0) <= d`` (the limit v -> 0+ of ``c g_hat - g``): the set-valued
part is covered. ``d`` is computed exactly in the parameters and rigorously in v: for fixed v,
``g = Fs s + Fc (1 - s)`` with the shape ``s(v / vs; delta)`` in [0, 1], decreasing in v / vs and
monotone in delta, so the largest g over the band is at ``(Fs hi, Fc hi, vs hi)`` and an end of
the delta interval, the smallest at ``(Fs lo, Fc lo, vs lo)`` (both corners are members). In
``t = ln v`` every such curve is Lipschitz with constant ``drop delta / e`` (exp form; ``/ 4``
rational), so on a grid of step h the supremum exceeds the grid's maximum by at most
``L h / 2``; the tails beyond the grid are bounded by ``1 - s <= (v / vs)`` near 0 and
``s <= exp(-v / vs)`` (``vs / v`` rational) far out. The grid's maximum itself is attained by a
corner model (reported as ``attained``).

**The bounds** (:func:`mismatch_bound`). With ``e = x - xh``, ``H = E - k C``, the element f of
F(v_hat) above and ``phi = f_x - f - lambda H e`` (``phi H e >= 0``, eq. 5, f_x in F(E x)):

    e'  = M e - B phi - B delta,    delta = w + Delta v_hat,  |w| <= d,  |Delta| <= eps,
    xh' = (A + B N) xh + L C e,     v_hat = E xh + k C e

(eq. 12: the compensation cancels in the observer, so xh is driven by the output error alone).
Two proofs are computed; each quantity reports the smaller of their bounds.

*The KYP route.* ``V = e'Pe`` with the design's P (``P M + M'P + 2 beta P <= 0``, ``B'P = H``)
gives ``V' <= -2 beta V + 2 |e'PB| |delta|``, ``|e'PB| <= b sqrt(V)``, ``b = sqrt(B'PB)``, and
``W = xh'Q xh`` with ``Q (A + B N) + (A + B N)'Q <= -2 mu Q`` gives ``W' <= -2 mu W + 2 sqrt(W)
|L C e|_Q``. With ``a_E = sqrt(E Q^-1 E')``, ``a_k = |k C P^-1/2|``, ``c_L = |Q^1/2 L C P^-1/2|``
the upper Dini derivatives of ``z = (sqrt V, sqrt W)`` obey the cooperative comparison system
``z' <= G z + (b d, 0)``, ``G = [[-beta + eps b a_k, eps b a_E], [c_L, -mu]]``; when G is Hurwitz,
z(t) is at most the comparison solution from z(0) and ultimately ``sqrt V <= mu b d / det G``,
``sqrt W <= c_L b d / det G``; ``|C e| <= sqrt(C P^-1 C') sqrt V`` and ``|C x| <= sqrt(C Q^-1 C')
sqrt W + sqrt(C P^-1 C') sqrt V``. Q solves ``(A_c + mu I) X + X (A_c + mu I)' + L L' = 0``,
``Q = X^-1`` (A_c = A + B N), mu scanned over (0, -max Re eig A_c) and recomputed from Q. With
eps = 0 this is ``sqrt V <= b d / beta``; with the viscous mismatch of a fit's band its
small-gain condition usually fails (the observer's large L makes ``c_L a_E`` large).

*The joint certificate.* ``U = e'P~e + xh'S xh`` with ``B'P~ = t H`` (``P~ = t P + T'Z T``,
``T B = 0``, so the sector term ``-2 t phi H e <= 0`` drops) and, at both vertices
``Delta = +-eps`` (the condition is affine in Delta),

    [[P~ M_D + M_D'P~ + a P~,   -Delta P~ B E + C'L'S,   -P~ B],
     [ .,                       S A_c + A_c'S + a S,      0   ],
     [ .,                       .,                       -a   ]]  <= 0,     M_D = M - Delta B k C,

so that ``U' <= -a U + omega w^2`` with ``omega = max over the vertices of g'(-X)^-1 g`` (X the
state block, g the last column: recomputed in numpy from (P~, S, a), never taken from the
solver), hence ``U(t) <= exp(-a t) U(0) + (1 - exp(-a t)) omega d^2 / a``, ultimately
``U <= omega d^2 / a`` and ``|C x| <= sqrt(U) sqrt(C P~^-1 C' + C S^-1 C')``, ``|C e| <=
sqrt(U) sqrt(C P~^-1 C')``. The LMI (cvxpy, Clarabel) minimises ``C P~^-1 C' + C S^-1 C'`` at each
a of a scan; the best re-checked a is reported.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from frictobs._validate import as_positive
from frictobs.errors import InputError
from frictobs.identification.band import FrictionBand
from frictobs.model.encoder import encoder_quantum
from frictobs.model.friction import FrictionModel, StribeckBranch, stribeck_shape
from frictobs.model.paper import ENCODER_COUNTS
from frictobs.model.units import units_of

__all__ = ["MismatchBound", "MismatchLevel", "best_compensation", "mismatch_bound", "mismatch_level"]

#: Grid step in ln v of the supremum over velocities.
_LOG_STEP = 2e-4


@dataclass(frozen=True)
class MismatchLevel:
    """``|f - c F_hat(v)| <= d + eps |v|`` over the band (module docstring).

    Attributes
    ----------
    d : float
        Proven upper bound of ``sup |g - c g_hat|`` over the band and v != 0, stiction included [N m].
    attained : float
        The largest value found on the grid, attained by a corner model of the band [N m]: the
        supremum lies in ``[attained, d]``.
    eps : float
        The largest ``|Fv - c Fv_hat|`` over the band [N m s/rad] (0: no viscous mismatch).
    gain : float
        The compensation gain c [-].
    compensator : FrictionModel
        F_hat with full viscous coefficients.
    where : str
        The branch and velocity of ``attained``.
    """

    d: float
    attained: float
    eps: float
    gain: float
    compensator: FrictionModel = field(repr=False)
    where: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {"d": self.d, "attained": self.attained, "eps": self.eps, "gain": self.gain,
                "where": self.where, "compensator": self.compensator.to_dict(),
                "units": {"d": "N m", "attained": "N m", "eps": "N m s/rad"}}  # fmt: skip


def _shape(v: np.ndarray, vs: float, delta: float, form: str) -> np.ndarray:
    return stribeck_shape(v / vs, delta, form)


def _branch_level(band, comp: StribeckBranch, c: float) -> tuple[float, float, float]:
    """(proven sup, grid max, velocity of the grid max) of |g - c g_hat| on one branch."""
    form = band.form
    fs_lo, fs_hi = band.intervals["Fs"]
    fc_lo, fc_hi = band.intervals["Fc"]
    vs_lo, vs_hi = band.intervals["vs"]
    deltas = sorted(set(band.intervals["delta"]))
    kappa = 1.0 / math.e if form == "exp" else 0.25
    vlo = 1e-6 * min(vs_lo, comp.vs)
    vhi = (50.0 if form == "exp" else 1e7) * max(vs_hi, comp.vs)
    t = np.arange(math.log(vlo), math.log(vhi) + _LOG_STEP, _LOG_STEP)
    v = np.exp(t)
    s_hi = np.max([_shape(v, vs_hi, dl, form) for dl in deltas], axis=0)
    s_lo = np.min([_shape(v, vs_lo, dl, form) for dl in deltas], axis=0)
    g_hi = fs_hi * s_hi + fc_hi * (1.0 - s_hi)
    g_lo = fs_lo * s_lo + fc_lo * (1.0 - s_lo)
    dh = comp.Fs - comp.Fc
    gh = c * (comp.Fc + dh * _shape(v, comp.vs, comp.delta, form))
    gap = np.maximum(g_hi - gh, gh - g_lo)
    i = int(np.argmax(gap))
    grid = float(gap[i])
    lip = kappa * (max(fs_hi - fc_hi, fs_lo - fc_lo, 0.0) * deltas[-1] + c * abs(dh) * comp.delta)
    interior = grid + lip * _LOG_STEP  # a step of the grid may hold its samples' max + L h / 2
    dmax = max(fs_hi - fc_lo, 0.0)
    left = max(fs_hi - c * (comp.Fs - abs(dh) * vlo / comp.vs), c * comp.Fs - (fs_lo - dmax * vlo / vs_lo))
    if form == "exp":
        tail, tail_hat = math.exp(-vhi / vs_hi), math.exp(-vhi / comp.vs)
    else:
        tail, tail_hat = vs_hi / vhi, comp.vs / vhi
    right = max(fc_hi + dmax * tail - c * comp.Fc, c * (comp.Fc + abs(dh) * tail_hat) - fc_lo)
    return max(interior, left, right, 0.0), max(grid, 0.0), float(v[i])


def mismatch_level(
    band: FrictionBand, compensator: FrictionModel | None = None, *, gain: float = 1.0
) -> MismatchLevel:
    """The mismatch level of compensating with ``gain`` times ``compensator`` (default the
    band's nominal; full viscous coefficients) against every model of ``band``.

    Raises
    ------
    InputError
        ``gain`` outside (0, 1], or a compensator of another form than the band.
    """
    if not isinstance(band, FrictionBand):
        raise InputError(f"band must be a FrictionBand (band_from_fit), received {band!r}"[:300])
    comp = band.nominal if compensator is None else compensator
    if not isinstance(comp, FrictionModel):
        raise InputError(f"compensator must be a FrictionModel, received {comp!r}"[:300])
    c = as_positive("compensation gain", gain)
    if c > 1.0:
        raise InputError(f"the compensation gain must satisfy 0 < c <= 1, received {c}")
    d, attained, eps, where = 0.0, 0.0, 0.0, ""
    fvA = band.viscous_in_A
    for b, cb, label in ((band.positive, comp.positive, "v > 0"), (band.negative, comp.negative, "v < 0")):
        if cb.form != b.form:
            raise InputError(
                f"the compensator's {label} branch is of form {cb.form!r}, the band's {b.form!r}"
            )
        sup, grid, at = _branch_level(b, cb, c)
        if grid >= attained:
            attained, where = grid, f"{label} branch at |v| = {at:.3g} {units_of(band.units).velocity}"
        d = max(d, sup)
        fv_hat = c * (cb.Fv - fvA)
        eps = max(eps, *(abs(fv - fvA - fv_hat) for fv in b.intervals["Fv"]))
    return MismatchLevel(d=d, attained=attained, eps=eps, gain=c, compensator=comp, where=where)


def _sym(X: np.ndarray) -> np.ndarray:
    return 0.5 * (X + X.T)


def _factor(X: np.ndarray) -> np.ndarray:
    """R with X = R'R (upper Cholesky factor of a symmetric positive definite X)."""
    return np.linalg.cholesky(_sym(X)).T


def _lyap_input(Ac: np.ndarray, L: np.ndarray, mu: float) -> np.ndarray | None:
    """Q = X^-1 with (Ac + mu I) X + X (Ac + mu I)' + L L' + eta I = 0, or None if not > 0."""
    from scipy.linalg import solve_continuous_lyapunov

    n = Ac.shape[0]
    LL = L @ L.T
    eta = 1e-9 * max(float(np.trace(LL)), 1e-300)
    X = solve_continuous_lyapunov(Ac + mu * np.eye(n), -(LL + eta * np.eye(n)))
    X = _sym(X)
    try:
        np.linalg.cholesky(X)
    except np.linalg.LinAlgError:
        return None
    return _sym(np.linalg.inv(X))


def certified_rate(Q: np.ndarray, Ac: np.ndarray) -> float:
    """The largest mu with ``Q Ac + Ac'Q + 2 mu Q <= 0`` [1/s] (Q > 0)."""
    R = _factor(Q)
    Ri = np.linalg.inv(R)
    S = _sym(Ri.T @ (Q @ Ac + Ac.T @ Q) @ Ri)
    return -0.5 * float(np.linalg.eigvalsh(S).max())


@dataclass(frozen=True)
class MismatchBound:
    """The proven bounds of the module docstring for one design, band and compensation.

    Attributes
    ----------
    level : MismatchLevel
        d and eps of the compensation against the band.
    beta, mu : float
        The observer's certified decay rate (the design's) and the rate of ``xh'Q xh`` [1/s].
    b, a_E, a_k, c_L : float
        The constants of the comparison system (module docstring).
    gamma : ndarray
        The 2 x 2 comparison matrix G [1/s].
    proven : bool
        Whether G is Hurwitz (else no bound is proven and the figures are NaN).
    sqrt_V, sqrt_W : float
        Ultimate bounds of ``sqrt(e'Pe)`` and ``sqrt(xh'Q xh)``.
    observer_error : float
        Ultimate bound of the observer's position error ``|C e|`` [rad].
    velocity_error : float
        Ultimate bound of ``|E e|`` [rad/s].
    position_error : float
        Ultimate bound of the position error ``|C x|`` [rad] (set-point 0).
    quantum : float
        One encoder count [rad] for the counts figures (NaN on a linear axis without ``quantize``:
        no counts).
    P, Q : ndarray
        The Lyapunov matrices used.
    """

    level: MismatchLevel
    beta: float
    mu: float
    b: float
    a_E: float
    a_k: float
    c_L: float
    gamma: np.ndarray = field(repr=False)
    proven: bool
    sqrt_V: float
    sqrt_W: float
    observer_error: float
    velocity_error: float
    position_error: float
    quantum: float
    P: np.ndarray = field(repr=False)
    Q: np.ndarray = field(repr=False)
    cp: float = field(default=math.nan, repr=False)  # sqrt(C P^-1 C')
    cq: float = field(default=math.nan, repr=False)  # sqrt(C Q^-1 C')
    c_row: np.ndarray = field(default=None, repr=False)  # type: ignore[assignment]  # C (first output)
    nu: float = math.nan
    omega: float = math.nan
    P_joint: np.ndarray | None = field(default=None, repr=False)
    S: np.ndarray | None = field(default=None, repr=False)
    joint_position: float = math.nan
    comparison_position: float = math.nan
    method: str = "comparison"
    units: str = "rotary"  # the plant's system of units (frictobs.model.units)

    @property
    def scope(self) -> str:
        return (
            "continuous-time controller and observer (eq. 10-12), plant friction any member of the band, "
            "compensation c F_hat, no torque saturation, no dead-zone, exact position measurement "
            "(no sampling, quantisation or noise)"
        )

    @property
    def observer_counts(self) -> float:
        return self.observer_error / self.quantum

    @property
    def position_counts(self) -> float:
        return self.position_error / self.quantum

    def transient(self, t: Any, e0: Any, xh0: Any) -> tuple[np.ndarray, np.ndarray]:
        """The proven bounds at times ``t`` [s] from ``e(0) = e0``, ``xh(0) = xh0``: (``|C e(t)|``
        [rad], ``|C x(t)|`` [rad]), from the comparison equation's solution (NaN if not proven)."""
        from frictobs.controller.zoh import transition

        t = np.atleast_1d(np.asarray(t, dtype=float))
        if not self.proven:
            nan = np.full(t.shape, math.nan)
            return nan, nan
        e0, xh0 = np.asarray(e0, dtype=float), np.asarray(xh0, dtype=float)
        obs = np.full(t.shape, math.inf)
        pos = np.full(t.shape, math.inf)
        if np.all(np.isfinite(self.gamma)):
            z0 = np.array(
                [math.sqrt(max(float(e0 @ self.P @ e0), 0.0)), math.sqrt(max(float(xh0 @ self.Q @ xh0), 0.0))]
            )
            u = np.array([self.b * self.level.d, 0.0])
            zinf = -np.linalg.solve(self.gamma, u)
            z = np.array([transition(self.gamma, float(ti)) @ (z0 - zinf) + zinf for ti in t])
            obs, pos = self.cp * z[:, 0], self.cq * z[:, 1] + self.cp * z[:, 0]
        if self.S is not None:
            u0 = max(float(e0 @ self.P_joint @ e0 + xh0 @ self.S @ xh0), 0.0)
            decay = np.exp(-self.nu * t)
            r = np.sqrt(decay * u0 + (1.0 - decay) * self.omega / self.nu * self.level.d**2)
            cpj = math.sqrt(float(self.c_row @ np.linalg.solve(self.P_joint, self.c_row)))
            cs = math.sqrt(float(self.c_row @ np.linalg.solve(self.S, self.c_row)))
            obs = np.minimum(obs, cpj * r)
            pos = np.minimum(pos, r * math.sqrt(cpj**2 + cs**2))
        return obs, pos

    @property
    def _kyp_route(self) -> str:
        head = "the KYP route (V' <= -2 beta V + 2 |e'PB| (d + eps |v_hat|), xh'Q xh of A + B N)"
        if math.isfinite(self.comparison_position):
            return f"{head}: |y| <= {self.comparison_position:.4g} {units_of(self.units).position}"
        return f"{head}: no bound (its small-gain condition fails with eps = {self.level.eps:.3g})"

    def _counts(self, value: float) -> str:
        """`` (N counts)``, or nothing without an encoder (a linear axis without ``quantize``)."""
        return f" ({value:.3g} counts)" if math.isfinite(self.quantum) else ""

    def lines(self) -> list[str]:
        """Readable lines, labelled as the synthesize summary (in the plant's units)."""
        lv, u = self.level, units_of(self.units)
        head = [
            f"  mismatch     |F - c F_hat| <= d + eps |v| over the band: d = {lv.d:.4g} {u.force} (stiction "
            f"included; {lv.attained:.4g} attained at a corner, {lv.where}), eps = {lv.eps:.3g} {u.viscous}, "
            f"c = {lv.gain:g} (proven)",
        ]
        scope = f"    scope      {self.scope}"
        if not self.proven:
            return [
                *head,
                "  band bound   none proven (" + self._kyp_route + "; the joint LMI found none)",
                scope,
            ]
        how = (
            f"joint Lyapunov function e'P~e + xh'S xh at rate {self.nu:.4g} 1/s; {self._kyp_route}"
            if self.method == "joint"
            else f"{self._kyp_route}, beta = {self.beta:.4g}, mu = {self.mu:.4g} 1/s"
        )
        return [
            *head,
            f"  band bound   ultimately: observer error |C e| <= {self.observer_error:.4g} {u.position}"
            f"{self._counts(self.observer_counts)}, |E e| <= {self.velocity_error:.4g} {u.velocity}; "
            f"position error |y| <= {self.position_error:.4g} {u.position}"
            f"{self._counts(self.position_counts)} (proven)",
            f"    how        {how}",
            scope,
        ]

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "level": self.level.to_dict(),
            **{f: getattr(self, f) for f in _REPORTED},
            "S": None if self.S is None else self.S.tolist(),
            "P_joint": None if self.P_joint is None else self.P_joint.tolist(),
            "gamma": self.gamma.tolist(),
            "Q": self.Q.tolist(),
            "observer_counts": self.observer_counts,
            "position_counts": self.position_counts,
            "scope": self.scope,
            "units": {"beta": "1/s", "mu": "1/s", "observer_error": "rad", "velocity_error": "rad/s",
                      "position_error": "rad", "quantum": "rad", "observer_counts": "counts",
                      "position_counts": "counts"},
        }  # fmt: skip
        if self.units != "rotary":
            u = units_of(self.units)
            for key in ("observer_error", "position_error", "quantum"):
                out["units"][key] = u.position
            out["units"]["velocity_error"] = u.velocity
            out["level"]["units"] = {"d": u.force, "attained": u.force, "eps": u.viscous}
            out["unit_system"] = self.units
        return out


_REPORTED = (
    "beta", "mu", "b", "a_E", "a_k", "c_L", "proven", "sqrt_V", "sqrt_W", "observer_error", "velocity_error",
    "position_error", "quantum", "nu", "omega", "joint_position", "comparison_position", "method",
)  # fmt: skip


def _comparison(level: MismatchLevel, consts: dict[str, float]) -> tuple[np.ndarray, bool, float, float]:
    b, beta, mu = consts["b"], consts["beta"], consts["mu"]
    G = np.array(
        [[-beta + level.eps * b * consts["a_k"], level.eps * b * consts["a_E"]], [consts["c_L"], -mu]]
    )
    det = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
    if not (G[0, 0] < 0 and G[1, 1] < 0 and det > 0):
        return G, False, math.nan, math.nan
    return G, True, mu * b * level.d / det, consts["c_L"] * b * level.d / det


def mismatch_bound(
    design: Any,
    band: FrictionBand,
    *,
    compensator: FrictionModel | None = None,
    gain: float = 1.0,
    quantize: float | None = None,
    gear_ratio: float = 1.0,
    level: MismatchLevel | None = None,
) -> MismatchBound:
    """The proven ultimate bounds of the module docstring.

    Parameters
    ----------
    design : Design
        A certified design whose lambda is at most the band's worst slope (Theorem 1 for every
        model of the band); its re-checked P and beta are used.
    band : FrictionBand
        The band the plant's friction lies in.
    compensator, gain
        F_hat (default the band's nominal) and the gain c in (0, 1].
    quantize, gear_ratio
        Encoder counts per revolution (default the paper's 20000) and gear ratio, for counts.
    level : MismatchLevel, optional
        A precomputed :func:`mismatch_level` of the same compensation.

    Raises
    ------
    InputError
        The design's lambda above the band's worst slope (Theorem 1 would not cover the band), or
        a design with more than one friction element.
    """
    lam_band, _ = band.worst_slope()
    if design.lam > lam_band + 1e-12 * abs(lam_band):
        raise InputError(
            f"the design's lambda {design.lam:.6g} is above the band's worst slope {lam_band:.6g} "
            f"{design.plant.unit.viscous}: "
            "Theorem 1 does not cover the band; synthesise at the band's lambda"
        )
    if level is None:
        level = mismatch_level(band, compensator, gain=gain)
    p = design.problem.plant
    A, B, C, E = (np.asarray(x, dtype=float) for x in (p.A, p.B, p.C, p.E))
    if B.shape[1] != 1:
        raise InputError("the mismatch bound is for one friction element (B with one column)")
    L = np.asarray(design.gains.L, dtype=float).reshape(p.n, -1)
    k = np.asarray(design.gains.k, dtype=float).reshape(1, -1)
    N = np.asarray(design.gains.N, dtype=float).reshape(1, -1)
    P = _sym(np.asarray(design.certificate.P, dtype=float))
    Pi = np.linalg.inv(P)
    Rp = _factor(P)
    Rpi = np.linalg.inv(Rp)  # P^-1/2 up to a rotation: |X P^-1/2| = |X Rp^-1|
    Bv, Ev = B[:, 0], E.reshape(-1)
    b = math.sqrt(float(Bv @ P @ Bv))
    kC = (k @ C).reshape(-1)
    a_k = math.sqrt(max(float(kC @ Pi @ kC), 0.0))
    C1 = C[0]
    cp = math.sqrt(float(C1 @ Pi @ C1))
    Ac = A + B @ N
    abscissa = float(np.max(np.linalg.eigvals(Ac).real))
    if not abscissa < 0:
        raise InputError(
            f"A + B N is not Hurwitz (spectral abscissa {abscissa:.4g}): no position bound (Theorem 2)"
        )
    best = None
    for frac in np.linspace(0.02, 0.98, 49):
        Q = _lyap_input(Ac, L, -frac * abscissa)
        if Q is None:
            continue
        mu = certified_rate(Q, Ac) * (1.0 - 1e-9)
        if not mu > 0:
            continue
        Rq = _factor(Q)
        Qi = np.linalg.inv(Q)
        consts = {
            "b": b, "beta": float(design.beta), "mu": mu, "a_k": a_k,
            "a_E": math.sqrt(float(Ev @ Qi @ Ev)), "c_L": float(np.linalg.norm(Rq @ L @ C @ Rpi, 2)),
        }  # fmt: skip
        G, ok, sV, sW = _comparison(level, consts)
        if not ok:
            continue
        cq = math.sqrt(float(C1 @ Qi @ C1))
        pos = cq * sW + cp * sV
        if best is None or pos < best[0]:
            best = (pos, Q, consts, G, sV, sW, cq)
    joint = _joint(design, P, Rp, Rpi, Ac, L, C, Ev, lam=design.lam, eps=level.eps, abscissa=abscissa)
    if p.units == "rotary" or quantize is not None:
        counts = ENCODER_COUNTS if quantize is None else quantize  # the paper's encoder on a rotary axis
        quantum = encoder_quantum(counts, gear_ratio, units=p.units)
    else:  # a linear axis has no default encoder: no counts
        quantum = math.nan
    nan = math.nan
    fields: dict[str, Any] = {
        "level": level, "beta": float(design.beta), "b": b, "a_k": a_k, "P": P, "quantum": quantum, "cp": cp,
        "c_row": C1, "mu": nan, "a_E": nan, "c_L": nan, "gamma": np.full((2, 2), nan),
        "Q": np.full_like(P, nan),
        "sqrt_V": nan, "sqrt_W": nan, "observer_error": math.inf, "velocity_error": math.inf,
        "position_error": math.inf, "units": p.units,
    }  # fmt: skip
    ve = math.sqrt(float(Ev @ Pi @ Ev))
    if best is not None:
        pos, Q, consts, G, sV, sW, cq = best
        fields.update(mu=consts["mu"], a_E=consts["a_E"], c_L=consts["c_L"], gamma=G, Q=Q, cq=cq, sqrt_V=sV,
                      sqrt_W=sW, observer_error=cp * sV, velocity_error=ve * sV, position_error=pos,
                      comparison_position=pos)  # fmt: skip
    if joint is not None:
        a, omega, Pj, S = joint
        r = math.sqrt(omega / a) * level.d  # ultimately sqrt(e'P~e + xh'S xh) <= r
        cpj = math.sqrt(float(C1 @ np.linalg.solve(Pj, C1)))
        jpos = r * math.sqrt(cpj**2 + float(C1 @ np.linalg.solve(S, C1)))
        fields.update(nu=a, omega=omega, P_joint=Pj, S=S, joint_position=jpos)
        fields["observer_error"] = min(fields["observer_error"], cpj * r)
        fields["velocity_error"] = min(
            fields["velocity_error"], math.sqrt(float(Ev @ np.linalg.solve(Pj, Ev))) * r
        )
        if jpos < fields["position_error"]:
            fields.update(position_error=jpos, method="joint")
    proven = best is not None or joint is not None
    if not proven:
        fields.update(observer_error=nan, velocity_error=nan, position_error=nan)
    return MismatchBound(proven=proven, **fields)


def _blocks(M, Bh, kC, E, L, C, Ac, Ph, S, delta, a):
    """The state block X (2n x 2n) and the w column g of the joint LMI at one vertex Delta = delta."""
    Md = M - delta * Bh @ kC
    X11 = Ph @ Md + Md.T @ Ph + a * Ph
    X12 = -delta * Ph @ Bh @ E + C.T @ L.T @ S
    X22 = S @ Ac + Ac.T @ S + a * S
    return X11, X12, X22, -(Ph @ Bh)


def _joint_lmi(M, Bh, kC, E, L, C, Ac, T, eps, rates):
    """For each trial rate a: (a, P^, S) from the joint LMI in coordinates where the design's P
    is I (P^ = t I + T'Z T, so that B^'P^ = t H^ exactly), or nothing where none is found."""
    import cvxpy as cp

    n = M.shape[0]
    r = T.shape[0]
    t = cp.Variable(nonneg=True)
    Z = cp.Variable((r, r), symmetric=True) if r else None
    S = cp.Variable((n, n), symmetric=True)
    tau = cp.Variable(2)
    a = cp.Parameter(nonneg=True)
    Ph = t * np.eye(n) + (T.T @ Z @ T if r else 0)
    eye = 1e-8 * np.eye(n)
    c = C[:1]
    cons = [Ph >> eye, S >> eye, cp.bmat([[cp.reshape(tau[0], (1, 1), order="C"), c], [c.T, Ph]]) >> 0,
            cp.bmat([[cp.reshape(tau[1], (1, 1), order="C"), c @ np.eye(n)], [c.T, S]]) >> 0]  # fmt: skip
    for delta in (eps, -eps) if eps > 0 else (0.0,):
        X11, X12, X22, g = _blocks(M, Bh, kC, E, L, C, Ac, Ph, S, delta, a)
        zero = np.zeros((n, 1))
        big = cp.bmat([[X11, X12, g], [X12.T, X22, zero], [g.T, zero.T, cp.reshape(-a, (1, 1), order="C")]])
        cons.append(big << -1e-9 * np.eye(2 * n + 1))
    prob = cp.Problem(cp.Minimize(cp.sum(tau)), cons)
    out = []
    for value in rates:
        a.value = float(value)
        try:
            prob.solve(solver="CLARABEL")
        except BaseException as exc:  # a Clarabel PanicException is one
            if isinstance(exc, (KeyboardInterrupt, SystemExit)):
                raise
            continue
        if t.value is not None and S.value is not None and prob.status in ("optimal", "optimal_inaccurate"):
            ph = float(t.value) * np.eye(n) + (T.T @ Z.value @ T if r else 0.0)
            out.append((float(value), _sym(ph), _sym(np.asarray(S.value))))
    return out


def joint_gain(M, Bh, kC, E, L, C, Ac, eps, Ph, S, a) -> float:
    """omega: ``U' <= -a U + omega w^2`` for ``U = e^'P^ e^ + x^'S x^`` at both vertices (numpy;
    inf when the state block is not negative definite or P^, S are not positive definite)."""
    n = M.shape[0]
    try:
        _factor(Ph), _factor(S)
    except np.linalg.LinAlgError:
        return math.inf
    omega = 0.0
    for delta in (eps, -eps) if eps > 0 else (0.0,):
        X11, X12, X22, g = _blocks(M, Bh, kC, E, L, C, Ac, Ph, S, delta, a)
        X = _sym(np.block([[X11, X12], [X12.T, X22]]))
        if not float(np.linalg.eigvalsh(X).max()) < 0:
            return math.inf
        gg = np.vstack([g, np.zeros((n, 1))])
        omega = max(omega, float((gg.T @ np.linalg.solve(-X, gg))[0, 0]))
    return omega


def _joint(design, P, Rp, Rpi, Ac, L, C, Ev, *, lam: float, eps: float, abscissa: float):
    """(a, omega, P~, S) of the joint Lyapunov function ``e'P~e + xh'S xh`` (best position bound
    over a scan of the rate a, each re-checked in numpy), or None."""
    p = design.problem.plant
    A, B, E = (np.asarray(x, dtype=float) for x in (p.A, p.B, p.E))
    k = np.asarray(design.gains.k, dtype=float).reshape(1, -1)
    H = E - k @ C
    M = A - L @ C - lam * B @ H
    Q0 = _lyap_input(Ac, L, -0.5 * abscissa)
    if Q0 is None:
        return None
    Rq = _factor(Q0)
    Rqi = np.linalg.inv(Rq)
    Bh = Rp @ B
    _, _, Vt = np.linalg.svd(Bh.T)
    T = Vt[1:]  # rows orthonormal, orthogonal to B^: T B^ = 0
    args = (Rp @ M @ Rpi, Bh, k @ C @ Rpi, E @ Rqi, Rq @ L, C @ Rpi, Rq @ Ac @ Rqi)
    top = 2.0 * min(float(design.beta), -abscissa)
    Ce, Cx = (C @ Rpi)[0], (C @ Rqi)[0]
    best = None
    for a, Ph, S in _joint_lmi(*args, T, eps, np.geomspace(0.01, 0.95, 16) * top):
        omega = joint_gain(*args, eps, Ph, S, a)
        if not math.isfinite(omega):
            continue
        ce2 = float(Ce @ np.linalg.solve(Ph, Ce))
        cx2 = float(Cx @ np.linalg.solve(S, Cx))
        score = math.sqrt(omega / a) * math.sqrt(ce2 + cx2)
        if best is None or score < best[0]:
            best = (score, a, omega, Ph, S)
    if best is None:
        return None
    _, a, omega, Ph, S = best
    return a, omega, Rp.T @ Ph @ Rp, Rq.T @ S @ Rq


def best_compensation(
    design: Any, band: FrictionBand, *, gains: Any = (1.0, 0.98, 0.95), **kwargs: Any
) -> tuple[MismatchBound, list[tuple[str, MismatchBound]]]:
    """(the compensation with the smallest proven position bound, every candidate as (label,
    bound)): F_hat the band's nominal (the fit's estimate) or, when it differs, the band's centre,
    times each gain c of ``gains``."""
    models = [("", band.nominal)]
    if band.centre != band.nominal:
        models.append(("centre, ", band.centre))
    out = []
    for label, model in models:
        for c in gains:
            bound = mismatch_bound(design, band, compensator=model, gain=c, **kwargs)
            out.append((f"{label}c = {c:g}", bound))
    ranked = [x for x in out if x[1].proven]
    if not ranked:
        return out[0][1], out
    return min(ranked, key=lambda x: x[1].position_error)[1], out
