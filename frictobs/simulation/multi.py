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
contraction of the weighted max-norm ``max_i wt_i |e_i|`` with factor at most
``kappa = max_i sum_{j != i} l_i |W_ij| wt_i / wt_j`` (the diagonal structure of F makes the
elements interact only through W's off-diagonal entries; the weights, powers of two near the
inverse Perron vector of ``l_i |W_ij|``, are those of
:func:`~frictobs.controller.multi.sweep_weights`: for two elements ``kappa`` is then within
sqrt(2) of ``sqrt(T_12 T_21)``, where the unweighted ``max_i l_i sum_{j != i} |W_ij|`` is
``max(T_12, T_21)``), so for kappa < 1 the inclusion has exactly one solution and the sweeps
converge to it linearly; the sweeps stop when ``kappa / (1 - kappa)`` times the last weighted
change (a bound on the remaining error) is at the rounding level of the largest ``wt_i |f_i|``
met (start included), or, unconverged, when the
changes stop contracting beyond what rounding explains (a stall at the last bits, counted in
``solver_failures``). The cap on the sweeps is derived from kappa
(:func:`~frictobs.controller.multi.sweep_cap`: proven never to be reached); kappa and the cap
are computed before the run for both inclusions, and a step with kappa >= 1 or a cap above
:data:`~frictobs.controller.multi.SWEEP_CEILING` is refused. As h -> 0, W = h S + O(h^2) with
S = E B (plant) or H B (observer), so kappa tends to the weighted factor of ``|S_ij| / S_ii``: a
smaller dt helps where S is diagonal (the two-mass drive: kappa = O(h)), not where the elements
share inertia (a coupled stage keeps kappa near that limit at every dt: the two-joint stage,
0.488 weighted, 0.99995 unweighted). For p = 1, kappa = 0 and one sweep is exact.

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

**The controller, written once.** The observer step, the inclusion's solver, the compensation
and the torque limit are the functions of :mod:`frictobs.controller.multi`
(:func:`~frictobs.controller.multi.multi_observer`, :func:`~frictobs.controller.multi.multi_output`),
which the kernel compiles: in continuous mode with h = dt and y+ = C x+ (the step above), in
sampled mode at the controller's period. ``u_i = sat_i(N_i xh + w_i)`` with an optional torque
limit per element; the plant and the observer both receive the applied torque, so the error map
above, and the envelope, do not see the limit.

Sampled mode (``rate``)
-----------------------
The controller runs at ``rate``, period ``Ts = S dt`` (S a whole number of plant steps): at each
sample t_j = j Ts it receives y_j = C x(t_j), rounded to one count (``2 pi / quantize`` rad, or
``1 / quantize`` m on linear outputs) per output when quantised, advances its observer by one
backward-Euler step of length Ts with the torque held over the period just ended, and returns
``u_j``; the plant is stepped S times at dt with u_j held
(:class:`~frictobs.controller.multi.MultiDiscreteController` is this controller:
its ``run`` on the recorded y_j returns the recorded u_j bit for bit). The controller starts as
after its ``reset()``: xh0, fh = w = 0, u = 0 held before the first sample, whose observer step is
taken with y_0 (as p = 1's implicit controller).

**The envelope at the samples, and what is proven.** Let e_j = x(t_j) - xh_j, with xh_j the
observer's state after sample j. *With exact measurements and S = 1* (rate = 1 / dt) the plant's
step is the observer's backward Euler with the same held torque, ``x_j = x_{j-1} + Ts (A x_j +
B (u_{j-1} - f_j))``, ``f_j in F(E x_j)``, so e_j obeys the error map above with h = Ts and

    |e_j| <= alpha |e_0| (1 + 2 beta Ts)^(-j/2),    j >= 0,

proven for a certified design (``envelope_proven``), whatever N, the compensation and the limit.
*With S > 1* the plant's map over a period is S backward-Euler steps of dt, not one of Ts: e_j
obeys the same error map plus the difference of the two maps over the period (a disturbance
that vanishes with the state and the torque, not with j): an input-to-state statement with no
bound computed here. *With quantisation*
the observer is fed y_j + q_j (|q_j| <= quantum / 2), another disturbance through L and K, and
e_j cannot decay below the scale of the quantum. In both cases the recorded ratio of |e_j| to
the bound is a simulated measurement, not a proof (``envelope_proven`` False).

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
from frictobs.controller.compensation import friction_rows, magnitude, magnitude_slope, stribeck_shape
from frictobs.controller.implicit import STUCK_BANDWIDTH, inclusion
from frictobs.controller.multi import (
    coupling_factor,
    element_limits,
    inclusion_constants,
    multi_discrete_controller,
    multi_observer,
    multi_output,
    solve_coupled,
    step_matrices,
)
from frictobs.controller.multi_tracking import MultiReferenceSamples, sample_multi_reference
from frictobs.controller.saturation import saturate
from frictobs.errors import InputError, ShapeError
from frictobs.simulation.multi_tracking import MultiTrackingMetrics, OutputTracking

__all__ = [
    "DIVERGENCE",
    "ENVELOPE_FLOOR",
    "MAX_RECORDS",
    "MIN_REVERSALS",
    "VELOCITY_FLOOR",
    "ElementMetrics",
    "MultiSimResult",
    "coupling_factor",
    "run_loop",
    "simulate_multi",
    "solve_coupled",
    "step_matrices",
]

#: The envelope check's absolute floor, relative to max(|e_0|, max |x_0|, max |xh_0|): below it
#: |e_k| is rounding, not information (the p = 1 simulator's ``Envelope.floor``). Rounding of
#: x and xh (each of the size of the state) enters e at every step and is amplified by up to
#: alpha = sqrt(cond P) and summed over ~1 / (beta h) steps: with alpha ~ 1e2-1e4 and beta h ~ 1e-3
#: that reaches 1e-11-1e-9 of the state, so a floor of 1e-12 called a rounding-level error a
#: violation (a torque-limited two-mass run: |e| = 2.7e-12 at t = 0.69 s against a bound of 1.6e-12).
ENVELOPE_FLOOR = 1e-9
#: A slip (and a sliding direction, for the reversals) is counted beyond this times the element's
#: Stribeck velocity vs: stuck, the step's velocity is exactly 0, but at an applied torque equal to
#: the stiction level the element can creep at |v| ~ 1e-18 rad/s (a knife edge of the step, of no
#: physical meaning, that flipped between stick and slip thousands of times per run).
VELOCITY_FLOOR = 1e-9
#: The run stops as diverged when a state exceeds this times max(|x_0|, |xh_0|, 1).
DIVERGENCE = 1e6
#: Hunting: at least this many reversals in the final window, half as many in each half.
MIN_REVERSALS = 4
#: Recorded samples at most (``record_every`` must keep fewer).
MAX_RECORDS = 10_000_000
_EPS = float(np.finfo(float).eps)

Backend = Literal["numba", "python"]


# -- the kernel (scalar code: numba compiles it unchanged) ----------------------------------------
_inclusion_constants = inclusion_constants


def run_loop(
    G, GB, E, Wp, frp, iwp, icrp, wtp, kp, kap, capp,
    Go, GBo, GLo, H, Kz, Wo, iwo, icro, wto, ko, kao, capo,
    C, N, fr, comp, theta, lo, hi, act, x, xh, fh, z, w, u, nsteps, h, sub, sampled, quantum, stride, q,
    alpha, alpha_e0, beta, atol, floor, zmax, t_window, t_half,
    rt, rx, rxh, ru, rf, rfh, rz, sy, su, vmin, stuck, stuck_time, stick_events, slip_events,
    peak, t_sat, rev, rev2, urev, urev2, stats,
    track, rseq, yrs, aft, mov, terr, tstuck,
):  # fmt: skip
    """Advance the loop ``nsteps`` steps of ``h`` in place (module docstring); records every
    ``stride``-th step.

    Continuous mode (``sampled`` False, ``sub`` = 1): the controller step of
    :mod:`frictobs.controller.multi` at h with y = C x (the observer step at k > 0, then the
    output). Sampled mode: every ``sub``-th step a sample, y quantised to ``quantum`` (0: exact),
    the observer step and the output of the controller's matrices (``Go`` ... at Ts = sub h),
    recorded in ``sy``, ``su``; u held in between. ``stuck`` (p booleans) is the plant's stick
    state, in and out; ``peak``, ``t_sat`` (p) the largest |u_i| and the time saturated,
    ``rev``, ``rev2``, ``urev``, ``urev2`` (p) the reversals of the sign of v_i = (E x)_i and of
    u_i after ``t_window`` and after ``t_half``; ``stats`` = [max sweeps plant, max sweeps
    observer, failures, envelope ratio (discrete), its time, envelope ratio (continuous), its
    time, divergence time (-1: none), records written, samples written, alpha |e_0|, floor].
    A state beyond ``zmax`` (or not finite) stops the run as diverged.

    With ``track`` (a reference, :mod:`frictobs.controller.multi_tracking`) the controller's j-th
    sample adds the reference torques ``rseq[j]`` (p) and, for samples before the end, records per
    output the tracking error ``(C x)_i - yrs[j, i]`` in ``terr`` (m, 3: its largest magnitude,
    its sum of squares, its largest magnitude where ``aft[j, i]``) and per element the time stuck
    while asked to move (``mov[j, i]``) in ``tstuck`` (p); without, these are not read."""
    n = x.shape[0]
    p = Wp.shape[0]
    m = C.shape[0]
    ud = np.zeros(p)
    r = np.zeros(n)
    a = np.zeros(p)
    f = np.zeros(p)
    v = np.zeros(p)
    y = np.zeros(m)
    ro = np.zeros(n)
    ao = np.zeros(p)
    sv = np.zeros(p)
    sgu = np.zeros(p)
    rrow = np.zeros(p)
    for i in range(p):
        vi = 0.0
        for j in range(n):
            vi += E[i, j] * x[j]
        sv[i] = 0.0 if abs(vi) <= vmin[i] else (1.0 if vi > 0.0 else -1.0)
    bound = alpha_e0
    ir = 0
    isamp = 0
    stats[7] = -1.0
    for k in range(nsteps + 1):
        t = k * h
        # the controller step (frictobs.controller.multi): observer, then compensation and torque
        sample = k % sub == 0
        if sample:
            if sampled or k > 0:
                for io in range(m):
                    acc = 0.0
                    for j in range(n):
                        acc += C[io, j] * x[j]
                    if quantum > 0.0:
                        acc = quantum * math.floor(acc / quantum + 0.5)
                    y[io] = acc
                it, ok = multi_observer(
                    Go, GBo, GLo, H, Kz, Wo, iwo, icro, wto, ko, kao, capo, fr, xh, fh, z, u, y, ro, ao
                )
                if it > stats[1]:
                    stats[1] = it
                if not ok:
                    stats[2] += 1
            js = k // sub
            if track:
                for i in range(p):
                    rrow[i] = rseq[js, i]
                if k < nsteps:
                    for io in range(m):
                        acc = 0.0
                        for j in range(n):
                            acc += C[io, j] * x[j]
                        d = abs(acc - yrs[js, io])
                        if d > terr[io, 0]:
                            terr[io, 0] = d
                        terr[io, 1] += d * d
                        if aft[js, io] and d > terr[io, 2]:
                            terr[io, 2] = d
                    for i in range(p):
                        if mov[js, i]:
                            vi = 0.0
                            for j in range(n):
                                vi += E[i, j] * x[j]
                            if vi == 0.0:
                                tstuck[i] += sub * h
            multi_output(N, fr, comp, theta, lo, hi, act, xh, fh, z, w, ud, u, track, rrow)
            # the envelope at the controller's steps: |e_j| <= alpha |e_0| q^j (module docstring)
            e2 = 0.0
            for j in range(n):
                d = x[j] - xh[j]
                e2 += d * d
            en = math.sqrt(e2)
            if sampled and k == 0:
                bound = alpha * en
                sc = en
                for j in range(n):
                    if abs(x[j]) > sc:
                        sc = abs(x[j])
                    if abs(xh[j]) > sc:
                        sc = abs(xh[j])
                atol = floor * max(sc, 1e-300)
                stats[10] = bound
                stats[11] = atol
                alpha_e0 = bound
            elif k > 0:
                bound *= q
                ratio = en / (bound + atol)
                if ratio > stats[3]:
                    stats[3] = ratio
                    stats[4] = t
                ratio = en / (alpha_e0 * math.exp(-beta * t) + atol)
                if ratio > stats[5]:
                    stats[5] = ratio
                    stats[6] = t
            if sampled:
                for io in range(m):
                    sy[isamp, io] = y[io]
                for i in range(p):
                    su[isamp, i] = u[i]
                isamp += 1
        bad = False
        for j in range(n):
            if not (abs(x[j]) <= zmax and abs(xh[j]) <= zmax):
                bad = True
        if bad:
            stats[7] = t
            break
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
        for i in range(p):
            au = abs(u[i])
            if au > peak[i]:
                peak[i] = au
            if u[i] != ud[i] and u[i] == u[i]:
                t_sat[i] += h
            s = 1.0 if u[i] > 0.0 else (-1.0 if u[i] < 0.0 else 0.0)
            if s != 0.0:
                if sgu[i] != 0.0 and s != sgu[i] and t >= t_window:
                    urev[i] += 1
                    if t >= t_half:
                        urev2[i] += 1
                sgu[i] = s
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
        it, ok = solve_coupled(frp, a, Wp, iwp, icrp, wtp, kp, kap, capp, f, v)
        if it > stats[0]:
            stats[0] = it
        if not ok:
            stats[2] += 1
        for j in range(n):
            acc = r[j]
            for i in range(p):
                acc -= GB[j, i] * f[i]
            x[j] = acc
        tn = (k + 1) * h
        for i in range(p):
            moving = abs(v[i]) > vmin[i]  # beyond the rounding-level creep of a knife edge
            if not moving:
                stuck_time[i] += h
            if stuck[i] and moving:
                slip_events[i] += 1
            elif not stuck[i] and not moving:
                stick_events[i] += 1
            stuck[i] = not moving
            s = 0.0 if not moving else (1.0 if v[i] > 0.0 else -1.0)
            if s != 0.0:
                if sv[i] != 0.0 and s != sv[i] and tn >= t_window:
                    rev[i] += 1
                    if tn >= t_half:
                        rev2[i] += 1
                sv[i] = s
    stats[8] = ir
    stats[9] = isamp


_run_loop = run_loop
_COMPILED: list[Any] = []


def _kernel(backend: Backend) -> Any:
    """The loop of ``backend`` (numba: compiled on first use and cached; the cache is valid only
    for the helpers' present source, :mod:`frictobs.controller.multi` and this module, which
    says how they are compiled, included)."""
    if backend == "python":
        return run_loop
    if not _COMPILED:
        import hashlib

        import numba

        from frictobs.controller import multi as controller_multi
        from frictobs.simulation._kernel import _rebound, _stamp_helpers, helper_digest

        jit = numba.njit(cache=True, nogil=True)
        inline = numba.njit(cache=True, nogil=True, inline="always")
        shape = inline(stribeck_shape)
        mag = inline(_rebound(magnitude, stribeck_shape=shape))
        slope = inline(_rebound(magnitude_slope, stribeck_shape=shape))
        sat = inline(saturate)
        incl = jit(_rebound(inclusion, magnitude=mag, magnitude_slope=slope))
        solve = inline(_rebound(solve_coupled, inclusion=incl))
        observe = jit(_rebound(multi_observer, solve_coupled=solve))
        output = jit(_rebound(multi_output, saturate=sat))
        run = jit(_rebound(run_loop, solve_coupled=solve, multi_observer=observe, multi_output=output))
        h = hashlib.sha256(helper_digest().encode())
        for path in (controller_multi.__file__, __file__):  # this file: how the helpers are compiled
            with open(path, "rb") as fh:
                h.update(fh.read())
        digest = h.hexdigest()
        for dispatcher in (shape, mag, slope, sat, incl, solve, observe, output, run):
            _stamp_helpers(dispatcher, digest)
        _COMPILED.append(run)
    return _COMPILED[0]


def _persistent(total: int, second_half: int) -> bool:
    """At least MIN_REVERSALS reversals, and half as many in each half of the window."""
    return total >= MIN_REVERSALS and 2 * min(second_half, total - second_half) >= MIN_REVERSALS


def _have_numba() -> bool:
    try:
        import numba  # noqa: F401
    except ImportError:  # pragma: no cover - exercised only where numba is missing
        return False
    return True


# -- results --------------------------------------------------------------------------------------
@dataclass(frozen=True)
class ElementMetrics:
    """Stick-slip, torque and hunting of one friction element over a run (simulated).

    Attributes
    ----------
    stuck_time : float
        Total time the element was stuck: |v_i| within ``VELOCITY_FLOOR`` times its Stribeck
        velocity (exactly 0 but at a knife edge of the step) [s].
    stick_events, slip_events : int
        Transitions slip -> stick and stick -> slip (stuck as in ``stuck_time``).
    final_velocity : float
        (E x)_i at the end [rad/s].
    final_stuck : bool
        The element is stuck at the end (as in ``stuck_time``).
    peak_torque : float
        max |u_i| applied [N m] (0 for an element without an actuator: see ``actuated``).
    time_saturated : float
        Time u_i was held at its torque limit [s] (0 without a limit).
    reversals : int
        Reversals of the sliding direction (the sign of v_i = (E x)_i, steps with |v_i| within the
        slip threshold skipped) in the final window.
    torque_reversals : int
        Sign reversals of u_i in the final window.
    window : float
        Length of the final window [s] (``t_end / 5`` unless given).
    hunting : bool
        A persistent back and forth in the final window: at least ``MIN_REVERSALS`` reversals of
        the sliding direction and at least half as many in each half of the window (the
        persistence rule of the p = 1 metrics, so that a decaying transient is not reported).
    actuated : bool
        The element has an input; False: u_i = 0 throughout (no torque to report, ``to_dict``
        gives ``peak_torque`` and ``time_saturated`` as None).
    """

    stuck_time: float
    stick_events: int
    slip_events: int
    final_velocity: float
    final_stuck: bool
    peak_torque: float = 0.0
    time_saturated: float = 0.0
    reversals: int = 0
    torque_reversals: int = 0
    window: float = 0.0
    hunting: bool = False
    actuated: bool = True

    @property
    def reversals_per_second(self) -> float:
        """Sliding-direction reversals per second in the final window [1/s]."""
        return self.reversals / self.window if self.window > 0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        out = {"stuck_time": self.stuck_time, "stick_events": self.stick_events,
               "slip_events": self.slip_events, "final_velocity": self.final_velocity,
               "final_stuck": self.final_stuck, "peak_torque": self.peak_torque,
               "time_saturated": self.time_saturated, "reversals": self.reversals,
               "reversals_per_second": self.reversals_per_second,
               "torque_reversals": self.torque_reversals, "window": self.window,
               "hunting": self.hunting}  # fmt: skip
        if not self.actuated:
            out.update(actuated=False, peak_torque=None, time_saturated=None, torque_reversals=None)
        return out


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
        Largest number of sweeps, and inclusions whose sweeps stopped unconverged (a rounding
        stall: :func:`~frictobs.controller.multi.solve_coupled`).
    backend : str
        "numba" or "python".
    C, E : arrays
        The plant's output and friction-velocity matrices (for :attr:`y` and :attr:`v`).
    diverged_at : float or None
        When a state left ``DIVERGENCE`` times the initial scale (the run stopped there) [s];
        None: it did not. The metrics are then those of the run up to that time.
    rate : float or None
        The controller's sample rate [Hz] (sampled mode); None: it stepped at dt.
    quantum : float
        The encoders' resolution [rad] (0: exact measurements).
    sample_y, sample_u : arrays or None
        Sampled mode: the measurements y_k (K, m) the controller received (quantised) and the
        torques u_k (K, p) it returned, one row per sample.
    max_torque : tuple of p (lo, hi) or None
        The torque limits [N m].
    envelope_proven : bool
        The discrete envelope is proven for this run (certified design; continuous mode, or
        sampled with exact measurements and dt = Ts: module docstring). Otherwise
        ``envelope_ratio`` is a simulated measurement.
    tracking : MultiTrackingMetrics or None
        With a reference: the tracking errors per output and the time stuck per element
        (simulated, :mod:`frictobs.simulation.multi_tracking`); None without one.
    y_ref : (R, m) array or None
        With a reference: y_r at the recorded times [rad or m].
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
    rate: float | None = None
    quantum: float = 0.0
    sample_y: np.ndarray | None = None
    sample_u: np.ndarray | None = None
    max_torque: tuple[tuple[float, float], ...] | None = None
    envelope_proven: bool = False
    tracking: MultiTrackingMetrics | None = None
    y_ref: np.ndarray | None = None

    @property
    def final_counts(self) -> np.ndarray | None:
        """|y_i| at the end in encoder counts (m,), None without quantisation."""
        return None if self.quantum <= 0.0 else np.abs(self.final_output) / self.quantum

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
                "max_sweeps_observer", "solver_failures", "backend", "diverged_at", "rate", "quantum",
                "envelope_proven")  # fmt: skip
        out: dict[str, Any] = {key: getattr(self, key) for key in keys}
        out["max_torque"] = None if self.max_torque is None else [list(v) for v in self.max_torque]
        out["final_output"] = self.final_output.tolist()
        fc = self.final_counts
        out["final_counts"] = None if fc is None else fc.tolist()
        out["elements"] = [e.to_dict() for e in self.elements]
        out["tracking"] = None if self.tracking is None else self.tracking.to_dict()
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
    rate: float | None = None,
    quantize: float | None = None,
    max_torque: Any = None,
    window: float | None = None,
    reference: Any = None,
    plant: Any = None,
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
        Duration [s] (sampled mode: rounded to whole samples).
    dt : float
        Plant step [s] (continuous mode: the controller's as well).
    compensation : bool
        Add the compensation w (else u = N xh).
    record_every : int
        Record every this many steps (>= 1).
    backend : {"numba", "python"}, optional
        Default: numba where installed.
    rate : float, optional
        Sample rate of the controller [Hz] (sampled mode: :mod:`frictobs.controller.multi`, one
        step per sample, u held over the period); ``1 / rate`` must be a whole number of ``dt``.
        None: the controller steps at dt with y = C x.
    quantize : float, optional
        Encoder counts of each measured output (sampled mode), per revolution (rotary outputs) or
        per metre (linear outputs), as p = 1's ``Sampling(quantize=...)``: y_i is rounded to the
        nearest multiple of one count (2 pi / quantize rad, or 1 / quantize m;
        :func:`frictobs.model.multi_units.output_quantum`, which refuses outputs of both systems).
    max_torque : None, float, or p entries
        Torque limit per element [N m] (:func:`frictobs.controller.multi.element_limits`); the
        observer is fed the applied torque. An element without an actuator gets u_i = 0 whatever
        its entry (its metrics say "no actuator").
    window : float, optional
        Length of the final window of the hunting metrics [s] (default t_end / 5).
    reference : Reference, spec text, or m of them, optional
        References for the outputs (one for all, or one per output;
        :mod:`frictobs.controller.multi_tracking`): ``u = (N xh + rho) + w`` with the reference
        torques rho at each controller sample, and the tracking metrics in ``tracking``. The
        observer error, and so the envelope, is unchanged by it. Start x0, xh0 on x_r(0) to
        follow from rest on the reference.
    plant : MultiPlant, optional
        The simulated plant (default: the design's own). Another plant of the same shape (n, p, m,
        the same actuated elements and units), e.g. with other frictions or inertias, runs the
        design's controller, its observer and compensation built on the design's plant and
        friction models, against it: the machine whose friction is not what the controller
        assumes. The envelope is then not proven (the certificate is the design plant's).

    Raises
    ------
    InputError
        Not a MultiDesign, a plant without frictions, bad states or options, a rate that is not a
        whole number of steps, a step at which the inclusions are not proven uniquely
        solvable (choose a smaller dt, or a higher rate), or a reference for a plant whose
        reference state is not defined.
    """
    from frictobs.model.multi_units import output_quantum
    from frictobs.synthesis.multi import MultiDesign
    from frictobs.synthesis.multi_feedback import MultiFeedback

    if not isinstance(design, MultiDesign):
        raise InputError(f"design must be a MultiDesign (synthesize_multi), received {type(design).__name__}")
    model = design.plant  # the controller's
    plant = _simulated_plant(model, plant)
    if model.frictions is None or plant.frictions is None:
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
    off = list(plant.unactuated_indices)
    if off and np.any(N[off] != 0.0):
        raise InputError(
            f"N's rows of the unactuated element(s) {[i + 1 for i in off]} must be zero (no input), "
            f"received {N[off].tolist()}; place N with place_multi for the plant's actuated"
        )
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
    limits = element_limits(max_torque, p)
    sampled = rate is not None
    quantum = 0.0
    if quantize is not None:
        if not sampled:
            raise InputError(
                "quantize describes the sampled measurement; give a sample rate (`rate`) to use it"
            )
        quantum = output_quantum(plant, quantize)
    sub = 1
    if sampled:
        rate = as_positive("rate", rate)
        ratio = 1.0 / (rate * h)
        sub = round(ratio)
        if sub < 1 or abs(sub - ratio) > 1e-9 * ratio:
            raise InputError(
                f"rate = {rate:g} Hz is not a whole number of plant steps dt = {h:g} s (1 / (rate dt) = "
                f"{ratio:.6g}); choose dt = 1 / (k rate), e.g. dt = {1.0 / (rate * math.ceil(ratio)):.6g}"
            )
        nsteps = sub * round(T / (sub * h))
    else:
        nsteps = round(T / h)
    if nsteps < 1 or nsteps > 10**9:
        raise InputError(f"t_end / dt = {T / h:.4g} steps; choose t_end and dt for 1 to 1e9 steps")
    T_run = nsteps * h
    win = T_run / 5.0 if window is None else as_positive("window", window)
    A, B, C, E = plant.A, plant.B, plant.C, plant.E
    L, K = design.L, design.K
    G, GB, Wp = step_matrices(A, B, E, h)
    iwp, icrp, wtp, kp, capp = _inclusion_constants(Wp, plant.frictions, "plant")
    frp = np.stack([friction_rows(f) for f in plant.frictions])
    frictions = model.frictions  # the observer's and the compensation's
    fr = np.stack([friction_rows(f) for f in frictions])
    alpha, beta = design.alpha, design.beta
    if sampled:
        ctl = multi_discrete_controller(design, N, rate, xh0=xh, max_torque=limits, compensation=compensation)
        args = (np.array(a) if isinstance(a, np.ndarray) else a for a in ctl.kernel_arguments())
        Go, GBo, GLo, H, Kz, Wo, iwo, icro, wto, kfo, ko, capo, _, _, _, theta, lo, hi, act = args  # writable
        st = ctl.initial_state()
        fh, z, w, u = (np.array(a) for a in st[1:])
        q = 1.0 / math.sqrt(1.0 + 2.0 * beta * ctl.Ts)
        alpha_e0 = atol = 0.0
    else:
        Ac, Bc, Cc = model.A, model.B, model.C
        H = model.E - K @ Cc
        Go, GBo, Wo = step_matrices(Ac - L @ Cc, Bc, H, h)
        GLo = h * (Go @ L)
        Kz = K
        iwo, icro, wto, ko, capo = _inclusion_constants(Wo, frictions, "observer")
        kfo = ko / (1.0 - ko)
        rho = float(np.max(np.abs(np.linalg.eigvals(Ac - L @ Cc))))
        theta = min(1.0, h * STUCK_BANDWIDTH * rho)
        # the observer's friction argument and estimate at t = 0 (F_i(z_i), 0 where z_i = 0)
        z = H @ xh + K @ (C @ x)
        fh = np.array([float(fm.force(zi)) for fm, zi in zip(frictions, z, strict=True)])
        w = fh.copy()
        u = np.zeros(p)
        if limits is None:
            lo, hi = np.full(p, -math.inf), np.full(p, math.inf)
        else:
            lo, hi = np.array([v[0] for v in limits]), np.array([v[1] for v in limits])
        act = np.array(model.actuated, dtype=np.bool_)
        w[~act] = 0.0
        e0 = float(np.linalg.norm(x - xh))
        atol = ENVELOPE_FLOOR * max(e0, float(np.max(np.abs(x))), float(np.max(np.abs(xh))), 1e-300)
        q = 1.0 / math.sqrt(1.0 + 2.0 * beta * h)
        alpha_e0 = alpha * e0
    track = reference is not None
    n_ctl = nsteps // sub + 1
    if track:
        t_ctl = np.arange(n_ctl) / rate if sampled else np.arange(n_ctl) * h  # the samples t_j = j Ts
        smp = sample_multi_reference(reference, model, N, t_ctl)
        rseq, yrs, aft, mov = smp.rho, smp.yr, smp.after_reversal, smp.moving
    else:
        rseq, yrs = np.zeros((1, p)), np.zeros((1, plant.m))
        aft, mov = np.zeros((1, plant.m), dtype=np.bool_), np.zeros((1, p), dtype=np.bool_)
    terr = np.zeros((plant.m, 3))
    tstuck = np.zeros(p)
    R = nsteps // record_every + 1
    if R > MAX_RECORDS:
        raise InputError(
            f"record_every = {record_every} would record {R} samples (at most {MAX_RECORDS}); "
            f"choose record_every >= {nsteps // MAX_RECORDS + 1}"
        )
    rec = [np.zeros(R), np.zeros((R, n)), np.zeros((R, n))] + [np.zeros((R, p)) for _ in range(4)]
    S = nsteps // sub + 1 if sampled else 1
    sy, su = np.zeros((S, plant.m)), np.zeros((S, p))
    # an element slips (and its direction counts) only beyond VELOCITY_FLOOR times its Stribeck
    # velocity: at a torque equal to stiction the backward-Euler step can leave |v| ~ 1e-18
    vmin = np.array([VELOCITY_FLOOR * min(fm.positive.vs, fm.negative.vs) for fm in plant.frictions])
    stuck = np.abs(E @ x) <= vmin
    per = [np.zeros(p), np.zeros(p)] + [np.zeros(p, dtype=np.int64) for _ in range(4)]
    stuck_time = np.zeros(p)
    stick_events = np.zeros(p, dtype=np.int64)
    slip_events = np.zeros(p, dtype=np.int64)
    stats = np.zeros(12)
    zmax = DIVERGENCE * max(float(np.max(np.abs(x))), float(np.max(np.abs(xh))), 1.0)
    run = _kernel(backend)
    run(
        G, GB, E, Wp, frp, iwp, icrp, wtp, kp / (1.0 - kp), kp, capp,
        Go, GBo, GLo, H, Kz, Wo, iwo, icro, wto, kfo, ko, capo,
        C, N, fr, compensation, theta, lo, hi, act, x, xh, fh, z, w, u, nsteps, h, sub, sampled, quantum,
        record_every, q, alpha, alpha_e0, beta, atol, ENVELOPE_FLOOR, zmax, T_run - win, T_run - 0.5 * win,
        *rec, sy, su, vmin, stuck, stuck_time, stick_events, slip_events, *per, stats,
        track, rseq, yrs, aft, mov, terr, tstuck,
    )  # fmt: skip
    if sampled:
        atol = float(stats[11])
    peak, t_sat, rev, rev2, urev, _ = per
    v_end = E @ x
    elements = tuple(
        ElementMetrics(
            float(stuck_time[i]),
            int(stick_events[i]),
            int(slip_events[i]),
            float(v_end[i]),
            bool(stuck[i]),
            peak_torque=float(peak[i]),
            time_saturated=float(t_sat[i]),
            reversals=int(rev[i]),
            torque_reversals=int(urev[i]),
            window=win,
            hunting=_persistent(int(rev[i]), int(rev2[i])),
            actuated=plant.actuated[i],
        )
        for i in range(p)
    )
    y = C @ x
    rec = [a[: int(stats[8])] for a in rec]
    ns = int(stats[9])
    samples = (sy[:ns], su[:ns]) if sampled else (None, None)
    for a in (*rec, *(s for s in samples if s is not None)):
        a.setflags(write=False)
    y.setflags(write=False)
    own = plant is model or _same_plant(plant, model)
    certified = design.recheck().passed
    tracking = _tracking_metrics(smp, terr, tstuck, nsteps // sub, sub * h, C @ x) if track else None
    y_ref = sample_multi_reference(smp.references, model, N, rec[0]).yr if track else None
    if y_ref is not None:
        y_ref.setflags(write=False)
    return MultiSimResult(
        t=rec[0], x=rec[1], xh=rec[2], u=rec[3], f=rec[4], fh=rec[5], z=rec[6], elements=elements,
        final_output=y, final_position_error=float(np.max(np.abs(y))), envelope_ratio=float(stats[3]),
        envelope_ratio_continuous=float(stats[5]), envelope_time=float(stats[4]),
        envelope_time_continuous=float(stats[6]), envelope_floor=atol, alpha=alpha, beta=beta,
        certified=certified, theorem2=theorem2_multi(plant, N).passed,
        compensation=compensation, dt=h, t_end=nsteps * h, kappa_plant=kp, kappa_observer=ko,
        max_sweeps_plant=int(stats[0]), max_sweeps_observer=int(stats[1]),
        solver_failures=int(stats[2]), backend=backend, C=C, E=E,
        diverged_at=None if stats[7] < 0 else float(stats[7]), rate=rate, quantum=quantum,
        sample_y=samples[0], sample_u=samples[1], max_torque=limits,
        envelope_proven=certified and own and (not sampled or (quantum == 0.0 and sub == 1)),
        tracking=tracking, y_ref=y_ref,
    )  # fmt: skip


def _simulated_plant(model: Any, plant: Any) -> Any:
    """``plant`` checked against the design's ``model`` (same n, p, m, actuated elements and
    units: the controller's signals must fit it), or ``model`` when None."""
    from frictobs.model.multi import MultiPlant

    if plant is None:
        return model
    if not isinstance(plant, MultiPlant):
        raise InputError(
            f"plant must be a MultiPlant (the simulated machine), received {type(plant).__name__}"
        )
    shape, want = (plant.n, plant.p, plant.m), (model.n, model.p, model.m)
    if shape != want or plant.actuated != model.actuated or plant.units != model.units:
        raise InputError(
            f"the simulated plant {plant.name!r} (n, p, m = {shape}, actuated {plant.actuated}, units "
            f"{plant.units}) does not fit the design's controller for {model.name!r} (n, p, m = {want}, "
            f"actuated {model.actuated}, units {model.units})"
        )
    return plant


def _same_plant(a: Any, b: Any) -> bool:
    """Whether two plants are the same machine (matrices, frictions and lambdas equal)."""
    return (
        all(np.array_equal(getattr(a, k), getattr(b, k)) for k in ("A", "B", "C", "E", "lambdas"))
        and a.frictions == b.frictions
    )


def _tracking_metrics(
    smp: MultiReferenceSamples, terr: np.ndarray, tstuck: np.ndarray, K: int, Ts: float, y_end: np.ndarray
) -> MultiTrackingMetrics:
    """The kernel's tracking sums over the K samples t_k < T as :class:`MultiTrackingMetrics`."""
    outs = tuple(
        OutputTracking(
            reference=r.source or r.kind,
            max_error=float(terr[i, 0]),
            rms_error=math.sqrt(float(terr[i, 1]) / max(K, 1)),
            reversal_error=float(terr[i, 2]) if smp.reversals[i] else None,
            reversals=smp.reversals[i],
        )
        for i, r in enumerate(smp.references)
    )
    moving = tuple(float(np.count_nonzero(smp.moving[:K, i])) * Ts for i in range(smp.moving.shape[1]))
    return MultiTrackingMetrics(
        outputs=outs, stuck_time=tuple(float(v) for v in tstuck), moving_time=moving, residual=smp.residual,
        final_error=tuple(float(v) for v in y_end - smp.yr[K]),
    )  # fmt: skip
