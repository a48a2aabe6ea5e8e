"""Set-valued simulation of the closed loop with p coupled friction elements.

The loop (the p-element form of eq. 9-11) is the plant ``x' = A x - B f + B u``, ``f_i in
F_i((E x)_i)``, ``y = C x``, the observer with its own set-valued friction estimate

    xh' = A xh + B u - B fh + L (y - C xh),   fh_i in F_i(z_i),   z = E xh + K (y - C xh),

and the controller ``u = N xh + w`` with the compensation w_i in F_i(z_i) per element (``w = 0``
without compensation). The observer does not depend on how u is chosen, so its error
``e = x - xh`` obeys ``e' = M e - B phi`` (``M = A - L C - B Lambda H``, ``(H e)_i phi_i >= 0``)
whatever the compensation: the certificate of :mod:`frictobs.synthesis.multi` applies.

Time stepping (backward Euler, friction implicit in the new state)
------------------------------------------------------------------
Plant and observer are stepped by the same backward-Euler map with u held over the step and
the observer fed the new measurement ``y+ = C x+``:

    x+  = G (x + h B u) - h G B f,                    f_i in F_i((E x+)_i),    G = (I - h A)^-1,
    xh+ = Go (xh + h B u + h L y+) - h Go B fh,       fh_i in F_i(z+_i),       Go = (I - h (A - L C))^-1.

Each is a p-dimensional inclusion ``v = a - W f``, ``f_i in F_i(v_i)`` (plant: a = E G (x + h B u),
W = h E G B; observer: a = H Go (xh + h B u + h L y+) + K y+, W = h H Go B, z+ = v). It is solved
by nonlinear (projected) Gauss-Seidel: element i solves its scalar inclusion
``v_i = a_i - sum_{j != i} W_ij f_j - W_ii f_i`` exactly (stick when the right side without f_i
lies within W_ii times the stiction band, else Newton on its branch;
:func:`frictobs.controller.implicit.inclusion`, the p = 1 step's own solver), then the next element.

**Why it converges.** With ``W_ii > 0`` and ``1 + W_ii lambda_i > 0`` (lambda_i the smallest
branch slope) the scalar solution f_i is a Lipschitz function of its right side a', with constant
``l_i = max(1 / W_ii, max(0, -lambda_i) / (1 + W_ii lambda_i))`` (slope 1 / W_ii while stuck,
``g' / (1 + W_ii g')`` while sliding, continuous at the switch). One Gauss-Seidel sweep is then a
contraction of the max-norm with factor at most ``kappa = max_i l_i sum_{j != i} |W_ij|`` (the
diagonal structure of F makes the elements interact only through W's off-diagonal entries), so for
kappa < 1 the inclusion has exactly one solution and the sweeps converge to it linearly; the
sweeps stop when ``kappa / (1 - kappa)`` times the last change (a bound on the remaining error) is
at the rounding level of f. kappa is computed before the run for both inclusions and a step with
kappa >= 1 is refused. As h -> 0, W = h S + O(h^2) with S = E B (plant) or H B (observer), so
kappa tends to ``max_i sum_{j != i} |S_ij| / S_ii``: a smaller dt helps where S is diagonal (the
two-mass drive: kappa = O(h)), not where the elements share inertia (a coupled stage keeps kappa
near that limit at every dt). For p = 1, kappa = 0 and one sweep is exact.

**The envelope, proven for the scheme.** With ``V = e'Pe`` of a certified design (B'P = Theta H,
``PM + M'P + 2 beta P <= 0``) the error map is ``e = e+ - h (M e+ - B phi)`` with
``(H e+)_i phi_i >= 0``, so ``V(e) >= (1 + 2 beta h) V(e+) + 2 h sum_i theta_i (H e+)_i phi_i``, i.e.
``|e_k| <= alpha |e_0| (1 + 2 beta h)^(-k/2)``, alpha = sqrt(cond P): the discrete form of eq. (15),
which tends to ``alpha |e_0| exp(-beta t)`` as h -> 0. The run records the largest ratio of |e_k|
to that bound (plus a floor of ``ENVELOPE_FLOOR`` times the initial state's size, for rounding):
at most 1 for a certified design, whatever N and the compensation. The ratio to the
continuous-time eq. (15) bound is recorded as well; it is not proven for the discrete scheme.

**The compensation.** While the observer's element i slides (z_i != 0), ``w_i = fh_i = F_i(z_i)``
(eq. 11). While it sticks (z_i = 0), w_i moves towards the observer's stiction estimate fh_i at
the rate ``omega = STUCK_BANDWIDTH * rho(A - L C)``, ``w_i += min(1, h omega) (fh_i - w_i)``,
clipped to ``[-Fs-_i, Fs+_i]`` (so w_i stays in F_i(0)): the rule of the p = 1 implicit scheme
(:mod:`frictobs.controller.implicit`), which avoids the false equilibria of the Remark 1 value and
the 1/h integrator of ``w = fh``.

The loop runs in a numba-compiled kernel (``backend="numba"``, the default where numba is
installed) or the same plain-Python functions (``"python"``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from frictobs._validate import as_count, as_positive, as_vector
from frictobs.checks.multi import theorem2_multi
from frictobs.controller.compensation import FR_FS, friction_rows, magnitude, magnitude_slope, stribeck_shape
from frictobs.controller.implicit import STUCK_BANDWIDTH, inclusion
from frictobs.errors import InputError, ShapeError, StructureError

__all__ = [
    "DIVERGENCE",
    "ENVELOPE_FLOOR",
    "MAX_RECORDS",
    "MAX_SWEEPS",
    "ElementMetrics",
    "MultiSimResult",
    "coupling_factor",
    "run_loop",
    "simulate_multi",
    "solve_coupled",
    "step_matrices",
]

#: The envelope check's absolute floor, relative to max(|e_0|, max |x_0|, max |xh_0|).
ENVELOPE_FLOOR = 1e-12
#: The run stops as diverged when a state exceeds this times max(|x_0|, |xh_0|, 1).
DIVERGENCE = 1e6
#: Recorded samples at most (``record_every`` must keep fewer).
MAX_RECORDS = 10_000_000
#: Gauss-Seidel sweeps at most per inclusion.
MAX_SWEEPS = 200
_EPS = float(np.finfo(float).eps)

Backend = Literal["numba", "python"]


# -- the step's constants -------------------------------------------------------------------------
def step_matrices(F: np.ndarray, B: np.ndarray, G_out: np.ndarray, h: float) -> tuple[np.ndarray, ...]:
    """(G, h G B, W) of one backward-Euler step of ``x' = F x + B (. - f)`` with friction argument
    ``v = G_out x + ...``: ``G = (I - h F)^-1``, ``W = h G_out G B``."""
    n = F.shape[0]
    Mh = np.eye(n) - h * F
    if np.linalg.cond(Mh) > 1e14:
        raise InputError(f"I - h F is singular at dt = {h:.4g} s (a pole at 1/dt); choose another dt")
    G = np.linalg.solve(Mh, np.eye(n))
    GB = h * (G @ B)
    return G, GB, G_out @ GB


def coupling_factor(W: np.ndarray, slopes: np.ndarray) -> float:
    """kappa = max_i l_i sum_{j != i} |W_ij| of the Gauss-Seidel sweep (module docstring), with
    ``slopes`` the smallest branch slope lambda_i of each element; requires W_ii > 0 and
    1 + W_ii lambda_i > 0 (checked by the caller)."""
    d = np.diag(W)
    lip = np.maximum(1.0 / d, np.maximum(0.0, -slopes) / (1.0 + d * slopes))
    off = np.sum(np.abs(W), axis=1) - np.abs(d)
    return float(np.max(lip * off))


def _inclusion_constants(W: np.ndarray, frictions: tuple, which: str) -> tuple[np.ndarray, np.ndarray, float]:
    """(1 / W_ii, 1 / (1 + W_ii lambda_b) per element and branch, kappa), checked (module docs)."""
    d = np.diag(W)
    if not np.all(d > 0):
        raise StructureError(
            f"the {which}'s step matrix W has diagonal {d.tolist()}: W_ii > 0 is needed for a unique "
            "friction force (E_i B_i > 0 for the plant, T(s) SPR for the observer); certify the design"
        )
    lam = np.array([[f.positive.sector_constant(), f.negative.sector_constant()] for f in frictions])
    margin = 1.0 + d[:, None] * lam
    if not np.all(margin > 0):
        raise InputError(
            f"1 + W_ii lambda_i = {margin.min():.4g} <= 0 in the {which}'s step: the friction force is "
            "not unique at this dt; choose a smaller dt"
        )
    kappa = coupling_factor(W, lam.min(axis=1))
    if not kappa < 1.0:
        limit = float(np.max((np.sum(np.abs(W), axis=1) - np.abs(d)) / d))  # ~ kappa as h -> 0
        hope = "and may help" if limit < 1 else "so no dt helps"
        raise InputError(
            f"the {which}'s friction elements are coupled too strongly within one step (kappa = "
            f"{kappa:.4g} >= 1, the Gauss-Seidel sweep is not proven to converge); a smaller dt brings "
            f"kappa towards about {limit:.4g} (module docs), {hope}"
        )
    return 1.0 / d, 1.0 / margin, kappa


# -- the kernel (scalar code: numba compiles it unchanged) ----------------------------------------
def solve_coupled(fr, a, W, iwd, icr, kfac, f, v):
    """Nonlinear Gauss-Seidel for ``v = a - W f``, ``f_i in F_i(v_i)`` (module docstring), started
    from ``f``; ``f`` and ``v`` are overwritten. Returns (sweeps, converged)."""
    p = a.shape[0]
    for it in range(1, MAX_SWEEPS + 1):
        delta = 0.0
        scale = 1e-300
        for i in range(p):
            ai = a[i]
            for j in range(p):
                if j != i:
                    ai -= W[i, j] * f[j]
            vi, fi = inclusion(fr[i], ai, W[i, i], iwd[i], icr[i, 0], icr[i, 1])
            d = abs(fi - f[i])
            if d > delta:
                delta = d
            if abs(fi) > scale:
                scale = abs(fi)
            f[i] = fi
            v[i] = vi
        if kfac * delta <= 8.0 * 2.220446049250313e-16 * scale:
            return it, True
    return MAX_SWEEPS, False


def run_loop(
    G, GB, E, Wp, iwp, icrp, kp,
    Go, GBo, GLo, H, Kz, Wo, iwo, icro, ko,
    C, N, fr, comp, theta, x, xh, fh, z, w, nsteps, h, stride, q, alpha_e0, beta, atol, zmax,
    rt, rx, rxh, ru, rf, rfh, rz, stuck, stuck_time, stick_events, slip_events, stats,
):  # fmt: skip
    """Advance the loop ``nsteps`` steps in place (module docstring); records every ``stride``-th
    step. ``stuck`` (p booleans) is the plant's stick state, in and out; ``stats`` = [max sweeps
    plant, max sweeps observer, failures, envelope ratio (discrete), its time, envelope ratio
    (continuous), its time, divergence time (-1: none), records written]. A state beyond ``zmax``
    (or not finite) stops the run as diverged."""
    n = x.shape[0]
    p = Wp.shape[0]
    m = C.shape[0]
    u = np.zeros(p)
    r = np.zeros(n)
    a = np.zeros(p)
    f = np.zeros(p)
    v = np.zeros(p)
    y = np.zeros(m)
    ro = np.zeros(n)
    ao = np.zeros(p)
    bound = alpha_e0
    ir = 0
    stats[7] = -1.0
    for k in range(nsteps + 1):
        t = k * h
        bad = False
        for j in range(n):
            if not (abs(x[j]) <= zmax and abs(xh[j]) <= zmax):
                bad = True
        if bad:
            stats[7] = t
            break
        # the controller: u = N xh + w (eq. 11 per element; module docstring)
        for i in range(p):
            if comp:
                if z[i] != 0.0:
                    w[i] = fh[i]
                else:
                    wi = w[i] + theta * (fh[i] - w[i])
                    w[i] = min(max(wi, -fr[i, 1, FR_FS]), fr[i, 0, FR_FS])
            acc = 0.0
            for j in range(n):
                acc += N[i, j] * xh[j]
            u[i] = acc + (w[i] if comp else 0.0)
        if k % stride == 0:
            rt[ir] = t
            for j in range(n):
                rx[ir, j] = x[j]
                rxh[ir, j] = xh[j]
            for i in range(p):
                ru[ir, i] = u[i]
                rf[ir, i] = f[i]
                rfh[ir, i] = fh[i]
                rz[ir, i] = z[i]
            ir += 1
        if k == nsteps:
            break
        # the plant: x+ = G x + GB u - GB f, f in F(E x+)
        for j in range(n):
            acc = 0.0
            for jj in range(n):
                acc += G[j, jj] * x[jj]
            for i in range(p):
                acc += GB[j, i] * u[i]
            r[j] = acc
        for i in range(p):
            acc = 0.0
            for j in range(n):
                acc += E[i, j] * r[j]
            a[i] = acc
        it, ok = solve_coupled(fr, a, Wp, iwp, icrp, kp, f, v)
        if it > stats[0]:
            stats[0] = it
        if not ok:
            stats[2] += 1
        for j in range(n):
            acc = r[j]
            for i in range(p):
                acc -= GB[j, i] * f[i]
            x[j] = acc
        for i in range(p):
            now = v[i] == 0.0
            if now:
                stuck_time[i] += h
            if now and not stuck[i]:
                stick_events[i] += 1
            if stuck[i] and not now:
                slip_events[i] += 1
            stuck[i] = now
        # the observer, fed y+ = C x+: xh+ = Go xh + GBo u + GLo y+ - GBo fh, fh in F(z+)
        for io in range(m):
            acc = 0.0
            for j in range(n):
                acc += C[io, j] * x[j]
            y[io] = acc
        for j in range(n):
            acc = 0.0
            for jj in range(n):
                acc += Go[j, jj] * xh[jj]
            for i in range(p):
                acc += GBo[j, i] * u[i]
            for io in range(m):
                acc += GLo[j, io] * y[io]
            ro[j] = acc
        for i in range(p):
            acc = 0.0
            for j in range(n):
                acc += H[i, j] * ro[j]
            for io in range(m):
                acc += Kz[i, io] * y[io]
            ao[i] = acc
        it, ok = solve_coupled(fr, ao, Wo, iwo, icro, ko, fh, z)
        if it > stats[1]:
            stats[1] = it
        if not ok:
            stats[2] += 1
        for j in range(n):
            acc = ro[j]
            for i in range(p):
                acc -= GBo[j, i] * fh[i]
            xh[j] = acc
        # the envelope: |e_k| <= alpha |e_0| q^k (proven), and alpha |e_0| exp(-beta t) (eq. 15)
        bound *= q
        e2 = 0.0
        for j in range(n):
            d = x[j] - xh[j]
            e2 += d * d
        en = math.sqrt(e2)
        tn = (k + 1) * h
        ratio = en / (bound + atol)
        if ratio > stats[3]:
            stats[3] = ratio
            stats[4] = tn
        ratio = en / (alpha_e0 * math.exp(-beta * tn) + atol)
        if ratio > stats[5]:
            stats[5] = ratio
            stats[6] = tn
    stats[8] = ir


_run_loop = run_loop
_COMPILED: list[Any] = []


def _kernel(backend: Backend) -> Any:
    """The loop of ``backend`` (numba: compiled on first use and cached)."""
    if backend == "python":
        return run_loop
    if not _COMPILED:
        import numba

        from frictobs.simulation._kernel import _rebound, _stamp_helpers, helper_digest

        jit = numba.njit(cache=True, nogil=True)
        inline = numba.njit(cache=True, nogil=True, inline="always")
        shape = inline(stribeck_shape)
        mag = inline(_rebound(magnitude, stribeck_shape=shape))
        slope = inline(_rebound(magnitude_slope, stribeck_shape=shape))
        incl = jit(_rebound(inclusion, magnitude=mag, magnitude_slope=slope))
        solve = jit(_rebound(solve_coupled, inclusion=incl))
        run = jit(_rebound(run_loop, solve_coupled=solve))
        digest = helper_digest()
        for dispatcher in (shape, mag, slope, incl, solve, run):
            _stamp_helpers(dispatcher, digest)
        _COMPILED.append(run)
    return _COMPILED[0]


def _have_numba() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:  # pragma: no cover - exercised only where numba is missing
        return False
    return True


# -- results --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ElementMetrics:
    """Stick-slip of one friction element over a run.

    Attributes
    ----------
    stuck_time : float
        Total time the element's velocity was exactly zero [s].
    stick_events, slip_events : int
        Transitions slip -> stick and stick -> slip.
    final_velocity : float
        (E x)_i at the end [rad/s].
    final_stuck : bool
        The element is stuck at the end.
    """

    stuck_time: float
    stick_events: int
    slip_events: int
    final_velocity: float
    final_stuck: bool

    def to_dict(self) -> dict[str, Any]:
        return {"stuck_time": self.stuck_time, "stick_events": self.stick_events,
                "slip_events": self.slip_events, "final_velocity": self.final_velocity,
                "final_stuck": self.final_stuck}  # fmt: skip


@dataclass(frozen=True, eq=False)
class MultiSimResult:
    """A run of :func:`simulate_multi` (records every ``stride``-th step).

    Attributes
    ----------
    t : (R,) array
        Recorded times [s].
    x, xh : (R, n) arrays
        Plant and observer states [rad, rad/s].
    u, f, fh, z : (R, p) arrays
        Torque u applied over the next step [N m], the plant's friction force f and the
        observer's estimate fh over the step ending at t [N m], the observer's friction argument z
        [rad/s].
    elements : tuple of ElementMetrics
        Stick-slip per element.
    final_output : (m,) array
        y = C x at the end (the set-point is 0) [rad].
    final_position_error : float
        max |y_i| at the end [rad].
    envelope_ratio : float
        max_k |e_k| / (alpha |e_0| (1 + 2 beta h)^(-k/2) + floor): proven <= 1 for a certified
        design (module docstring).
    envelope_ratio_continuous : float
        The same against alpha |e_0| exp(-beta t) (eq. 15; not proven for the discrete scheme).
    envelope_time, envelope_time_continuous : float
        Where each ratio peaked [s].
    envelope_floor : float
        The absolute floor added to both bounds [rad].
    alpha, beta : float
        The design's overshoot bound [-] and decay rate [1/s].
    certified : bool
        The design passed its re-check (:meth:`MultiDesign.recheck`), so the envelope is proven.
    theorem2 : bool
        A + B N is Hurwitz (:func:`frictobs.checks.multi.theorem2_multi`).
    compensation : bool
        Whether u included the friction compensation.
    dt, t_end : float
        Step and duration [s].
    kappa_plant, kappa_observer : float
        The Gauss-Seidel contraction factors (< 1: the sweep converges, module docstring).
    max_sweeps_plant, max_sweeps_observer, solver_failures : int
        Largest number of sweeps, and inclusions that did not converge in ``MAX_SWEEPS``.
    backend : str
        "numba" or "python".
    C, E : arrays
        The plant's output and friction-velocity matrices (for :attr:`y` and :attr:`v`).
    diverged_at : float or None
        When a state left ``DIVERGENCE`` times the initial scale (the run stopped there) [s];
        None: it did not. The metrics are then those of the run up to that time.
    """

    t: np.ndarray
    x: np.ndarray
    xh: np.ndarray
    u: np.ndarray
    f: np.ndarray
    fh: np.ndarray
    z: np.ndarray
    elements: tuple[ElementMetrics, ...]
    final_output: np.ndarray
    final_position_error: float
    envelope_ratio: float
    envelope_ratio_continuous: float
    envelope_time: float
    envelope_time_continuous: float
    envelope_floor: float
    alpha: float
    beta: float
    certified: bool
    theorem2: bool
    compensation: bool
    dt: float
    t_end: float
    kappa_plant: float
    kappa_observer: float
    max_sweeps_plant: int
    max_sweeps_observer: int
    solver_failures: int
    backend: str
    C: np.ndarray
    E: np.ndarray
    diverged_at: float | None = None

    @property
    def y(self) -> np.ndarray:
        """Recorded outputs y = C x, (R, m) [rad]."""
        return self.x @ self.C.T

    @property
    def v(self) -> np.ndarray:
        """Recorded element velocities v = E x, (R, p) [rad/s]."""
        return self.x @ self.E.T

    @property
    def envelope_respected(self) -> bool:
        """|e_k| stayed within the proven discrete envelope (ratio <= 1)."""
        return self.envelope_ratio <= 1.0

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON summary (metrics, not the recorded trajectories)."""
        keys = ("final_position_error", "envelope_ratio", "envelope_ratio_continuous", "envelope_time",
                "envelope_time_continuous", "envelope_floor", "alpha", "beta", "certified", "theorem2",
                "compensation", "dt", "t_end", "kappa_plant", "kappa_observer", "max_sweeps_plant",
                "max_sweeps_observer", "solver_failures", "backend", "diverged_at")  # fmt: skip
        out: dict[str, Any] = {key: getattr(self, key) for key in keys}
        out["final_output"] = self.final_output.tolist()
        out["elements"] = [e.to_dict() for e in self.elements]
        return out


# -- the entry point ------------------------------------------------------------------------------
def simulate_multi(
    design: Any,
    N: Any,
    *,
    x0: Any,
    xh0: Any,
    t_end: float = 1.0,
    dt: float = 1e-4,
    compensation: bool = True,
    record_every: int = 10,
    backend: Backend | None = None,
) -> MultiSimResult:
    """Simulate the closed loop of a p-element design (module docstring).

    Parameters
    ----------
    design : MultiDesign
        Observer gains and certificate (:func:`frictobs.synthesis.multi.synthesize_multi`); its
        plant must carry ``frictions``.
    N : (p, n) array or MultiFeedback
        State feedback u = N xh + w (:func:`frictobs.synthesis.multi_feedback.place_multi`).
    x0, xh0 : (n,) array_like
        Initial plant and observer states.
    t_end : float
        Duration [s].
    dt : float
        Step [s].
    compensation : bool
        Add the compensation w (else u = N xh).
    record_every : int
        Record every this many steps (>= 1).
    backend : {"numba", "python"}, optional
        Default: numba where installed.

    Raises
    ------
    InputError
        Not a MultiDesign, a plant without frictions, bad states or options, or a step at which
        the inclusions are not proven uniquely solvable (choose a smaller dt).
    """
    from frictobs.synthesis.multi import MultiDesign
    from frictobs.synthesis.multi_feedback import MultiFeedback

    if not isinstance(design, MultiDesign):
        raise InputError(f"design must be a MultiDesign (synthesize_multi), received {type(design).__name__}")
    plant = design.plant
    if plant.frictions is None:
        raise InputError(
            f"the plant {plant.name!r} has no friction models: build it with frictions=(F_1, ..., F_p) "
            "to simulate it"
        )
    n, p = plant.n, plant.p
    if isinstance(N, MultiFeedback):
        N = N.N
    try:
        N = np.array(N, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"N must be a ({p}, {n}) array of numbers, received {N!r}") from None
    if N.shape != (p, n) or not np.all(np.isfinite(N)):
        raise ShapeError(f"N must be a finite ({p}, {n}) array, received shape {N.shape}")
    x = as_vector("x0", x0, n).copy()
    xh = as_vector("xh0", xh0, n).copy()
    T = as_positive("t_end", t_end)
    h = as_positive("dt", dt)
    record_every = as_count("record_every", record_every)
    if not isinstance(compensation, bool):
        raise InputError(f"compensation must be True or False, received {compensation!r}")
    if backend is None:
        backend = "numba" if _have_numba() else "python"
    if backend not in ("numba", "python"):
        raise InputError(f"backend must be 'numba' or 'python', received {backend!r}")
    if backend == "numba" and not _have_numba():  # pragma: no cover - numba is installed here
        raise InputError("backend 'numba' needs numba installed; install it or use backend='python'")
    nsteps = round(T / h)
    if nsteps < 1 or nsteps > 10**9:
        raise InputError(f"t_end / dt = {T / h:.4g} steps; choose t_end and dt for 1 to 1e9 steps")
    A, B, C, E = plant.A, plant.B, plant.C, plant.E
    L, K = design.L, design.K
    H = E - K @ C
    frictions = plant.frictions
    G, GB, Wp = step_matrices(A, B, E, h)
    Go, GBo, Wo = step_matrices(A - L @ C, B, H, h)
    GLo = h * (Go @ L)
    iwp, icrp, kp = _inclusion_constants(Wp, frictions, "plant")
    iwo, icro, ko = _inclusion_constants(Wo, frictions, "observer")
    fr = np.stack([friction_rows(f) for f in frictions])
    rho = float(np.max(np.abs(np.linalg.eigvals(A - L @ C))))
    theta = min(1.0, h * STUCK_BANDWIDTH * rho)
    # the observer's friction argument and estimate at t = 0 (F_i(z_i), 0 where z_i = 0)
    z = H @ xh + K @ (C @ x)
    fh = np.array([float(fm.force(zi)) for fm, zi in zip(frictions, z, strict=True)])
    w = fh.copy()
    e0 = float(np.linalg.norm(x - xh))
    alpha, beta = design.alpha, design.beta
    atol = ENVELOPE_FLOOR * max(e0, float(np.max(np.abs(x))), float(np.max(np.abs(xh))), 1e-300)
    q = 1.0 / math.sqrt(1.0 + 2.0 * beta * h)
    R = nsteps // record_every + 1
    if R > MAX_RECORDS:
        raise InputError(
            f"record_every = {record_every} would record {R} samples (at most {MAX_RECORDS}); "
            f"choose record_every >= {nsteps // MAX_RECORDS + 1}"
        )
    rec = [np.zeros(R), np.zeros((R, n)), np.zeros((R, n))] + [np.zeros((R, p)) for _ in range(4)]
    stuck = E @ x == 0.0
    stuck_time = np.zeros(p)
    stick_events = np.zeros(p, dtype=np.int64)
    slip_events = np.zeros(p, dtype=np.int64)
    stats = np.zeros(9)
    zmax = DIVERGENCE * max(float(np.max(np.abs(x))), float(np.max(np.abs(xh))), 1.0)
    kfac = lambda kappa: kappa / (1.0 - kappa)  # noqa: E731
    run = _kernel(backend)
    run(
        G, GB, E, Wp, iwp, icrp, kfac(kp), Go, GBo, GLo, H, K, Wo, iwo, icro, kfac(ko),
        C, N, fr, compensation, theta, x, xh, fh, z, w, nsteps, h, record_every, q, alpha * e0, beta,
        atol, zmax, *rec, stuck, stuck_time, stick_events, slip_events, stats,
    )  # fmt: skip
    v_end = E @ x
    elements = tuple(
        ElementMetrics(
            float(stuck_time[i]), int(stick_events[i]), int(slip_events[i]), float(v_end[i]), bool(stuck[i])
        )
        for i in range(p)
    )
    y = C @ x
    rec = [a[: int(stats[8])] for a in rec]
    for a in rec:
        a.setflags(write=False)
    y.setflags(write=False)
    return MultiSimResult(
        t=rec[0], x=rec[1], xh=rec[2], u=rec[3], f=rec[4], fh=rec[5], z=rec[6], elements=elements,
        final_output=y, final_position_error=float(np.max(np.abs(y))), envelope_ratio=float(stats[3]),
        envelope_ratio_continuous=float(stats[5]), envelope_time=float(stats[4]),
        envelope_time_continuous=float(stats[6]), envelope_floor=atol, alpha=alpha, beta=beta,
        certified=design.recheck().passed, theorem2=theorem2_multi(plant, N).passed,
        compensation=compensation, dt=h, t_end=nsteps * h, kappa_plant=kp, kappa_observer=ko,
        max_sweeps_plant=int(stats[0]), max_sweeps_observer=int(stats[1]),
        solver_failures=int(stats[2]), backend=backend, C=C, E=E,
        diverged_at=None if stats[7] < 0 else float(stats[7]),
    )  # fmt: skip
