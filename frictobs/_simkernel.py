"""Compiled time-stepping loop of :mod:`frictobs.simulate` (numba, with a pure-Python twin).

One function, :func:`run_py`, holds the whole algorithm; it uses nothing but scalar
arithmetic, ``math`` and indexing of preallocated arrays, so that numba compiles it unchanged
(:data:`run_numba`, ``cache=True``) and the plain function *is* the fallback used when numba
is not installed. :func:`batch_py` runs many members (different plant friction parameters)
and is compiled with ``parallel=True``.

The step (see :mod:`frictobs.simulate` for the derivation) advances the linear part exactly
with the inputs held over the step, ``z~ = Phi z + Gam * inp``, and then solves for the
friction force ``f`` implicitly in the new velocity,

    v+ = v~ - gam f,   f in F(v+),   gam = Ez . Gam > 0,

which is the projection ``v+ = 0`` (stick) when ``-gam Fs- <= v~ <= gam Fs+`` and otherwise a
scalar equation on the branch selected by the sign of ``v~``, solved by safeguarded Newton
(first guess from the previous step's force, bracket ``[0, (|v~| - gam Fs) / (1 + gam
lambda)]``, accepted when the residual is at the rounding level of ``|v~|`` or the quadratic
error bound of the last Newton step is). In continuous mode the compensation held over the
step is evaluated at the predicted end-of-step state, the instant at which the friction is
taken. With ``explicit`` the friction is evaluated at the old velocity (sign(0) = 0) and the
compensation at the old state: with ``Phi = I + h A``, ``Gam = h B`` this is forward Euler.

Friction rows ``fr[b]`` (``b = 0`` positive, ``b = 1`` negative velocity) hold
``[Fs, Fc, vs, delta, Fv, form]`` with ``form = 0`` for eq. (3) and ``1`` for eq. (4).
"""

from __future__ import annotations

import math
import types
from typing import Any

import numpy as np

__all__ = [
    "HAVE_NUMBA",
    "NSTAT",
    "STAT",
    "batch_py",
    "get_batch",
    "get_run",
    "run_py",
]

#: Names and positions of the entries of the ``stats`` vector the kernel fills in.
STAT = {
    "peak_u": 0,  # max |u| over the run [N m]
    "sum_u2": 1,  # integral of u^2 dt [N^2 m^2 s]
    "stick_events": 2,  # slide -> stick
    "slip_events": 3,  # stick -> slide
    "t_last_stick": 4,  # time of the last slide -> stick [s], -1 if none
    "t_last_out": 5,  # last sample time with |y|_inf > band [s], -1 if none
    "env_ratio": 6,  # max |e| / (alpha |e0| exp(-beta t) + atol) over samples
    "env_t": 7,  # time of that maximum [s]
    "w_reversals": 8,  # reversals of the sliding direction inside the final window
    "w_transitions": 9,  # stick/slip transitions inside the final window
    "final_mode": 10,  # 0 stick, +1 / -1 sliding at the end
    "w_t_first_rev": 11,  # first reversal time in the window [s], -1 if none
    "w_t_last_rev": 12,  # last reversal time in the window [s], -1 if none
    "newton_max_it": 13,  # most Newton iterations in one step
    "newton_fails": 14,  # steps whose Newton iteration did not meet the tolerance
    "steps": 15,  # integration steps taken
}
NSTAT = 16

_NEWTON_MAXIT = 60
_NEWTON_RTOL = 2e-15
_SIXTH = 1.0 / 6.0


def run_py(
    loop: tuple,
    nt: tuple,
    mt: tuple,
    nzt: tuple,
    fr: np.ndarray,
    crow: np.ndarray,
    noise: np.ndarray,
    has_noise: bool,
    z: np.ndarray,
    rec: tuple,
    watch: tuple,
    stats: np.ndarray,
    wmm: np.ndarray,
) -> None:
    """Run one closed-loop simulation in place (``z``, the ``rec_*`` arrays, ``stats``, ``wmm``).

    Parameters
    ----------
    loop : tuple
        The discretised loop and the controller, common to all members of a batch (built
        once by the caller), in this order:

        K : int
            Number of outer steps (samples); times ``t_k = k Ts``, k = 0..K.
        sub : int
            Integration substeps per outer step (1 in continuous mode).
        h, Ts : float
            Substep and outer step [s] (``Ts = sub h``).
        Phi : (nzs, nzs) array
            Exact transition over one substep of the integrated part ``z[:nzs]``
            (``nzs = 2n``: plant and observer in continuous mode, ``nzs = n``: plant only
            when sampled).
        Gam : (nzs,) array
            Response over one substep to a unit input held constant (the direction of u
            and F).
        Ez : (nzs,) array
            Velocity row, v = Ez . z[:nzs].
        gam : float
            Ez . Gam > 0, velocity change per unit of held force over one substep.
        Phis : (nzs, nzs) array
            Exact transition of the stuck dynamics over one substep (v = 0 held by the
            friction: ``x' = (I - B E / (E B)) A x``, the observer unchanged), used while the
            plant sticks.
        sampled : bool
            Sampled-data mode: u = N xh + w is held over the sample and the observer is
            updated by ``xh <- Phio xh + Gamo y_meas`` at the end of each sample. Otherwise
            only the compensation w is held (N xh is part of Phi).
        Phio, Gamo : arrays
            The observer's transition over one sample (sampled mode).
        C, E, N, kv : arrays
            Output matrix (m, n), velocity row (n,), feedback gain (n,) and weighting k (m,).
        comp_on : bool
            Compensation eq. (11) on.
        fc : (2, 6) array
            Compensator friction rows, see the module docstring.
        explicit : bool
            Explicit friction step (forward Euler, demonstration only).
        q : float
            Quantum of the measured output (0: none).
    nt, mt, nzt : tuples
        Tuples of length n, m and nzs (their lengths are compile-time constants for numba,
        which then unrolls the small loops; separate arguments, since a tuple inside a tuple
        cannot be passed to the parallel batch).
    fr : (2, 6) array
        Plant friction rows, see the module docstring.
    crow : (2, 2) array
        Per branch of the plant friction: ``1 + gam lambda_b`` (> 0, checked by the caller)
        and the Newton acceptance constant ``2.2e-16 c / (2 gam max|g''|)`` (inf when g is
        affine): a Newton step ``d`` with ``d**2 <= crow[b, 1] |v~|`` leaves an error below the
        rounding level of ``|v~|``.
    noise : (K+1, m) array
        Measurement noise added before quantisation (used when ``has_noise``).
    z : (2n,) array
        State [x; xh], advanced in place.
    rec : tuple
        ``(stride, rec_t, rec_z, rec_u, rec_f, rec_vh, rec_mode, record)``: with ``record``,
        every ``stride``-th outer step and the last one are written to the arrays (time, state
        [x; xh], input, plant friction, v_hat, mode, as in
        :class:`frictobs.simulate.SimulationResult`).
    watch : tuple
        ``(t_window, t_half, band, env_on, alpha_e0, beta, env_atol)``: start and middle of
        the final window [s], settling band on |y|_inf, and the envelope check
        |e| <= alpha |e0| exp(-beta t) (+ env_atol) when ``env_on``.
    stats : (NSTAT,) array, wmm : (4, m) array
        Outputs: scalar statistics and (min, max) of y in both halves of the final window.
    """
    K, sub, h, Ts, Phi, Gam, Ez, gam, Phis, sampled, Phio, Gamo, C, E, N, kv, comp_on, fc, explicit, q = loop
    stride, rec_t, rec_z, rec_u, rec_f, rec_vh, rec_mode, record = rec
    t_window, t_half, band, env_on, alpha_e0, beta, env_atol = watch
    # statistics kept in locals (stores to an array would alias the state arrays)
    st_peak = stats[0]
    st_u2 = stats[1]
    st_stick = stats[2]
    st_slip = stats[3]
    st_tstick = stats[4]
    st_tout = stats[5]
    st_env = stats[6]
    st_envt = stats[7]
    st_wrev = stats[8]
    st_wtr = stats[9]
    st_trev0 = stats[11]
    st_trev1 = stats[12]
    st_nit = stats[13]
    st_nfail = stats[14]
    st_steps = stats[15]
    n = len(nt)  # sizes as tuple lengths: compile-time constants, loops unrolled
    m = len(mt)
    nzs = len(nzt)
    zt = np.empty(nzs)
    pz = np.empty(nzs)
    zp = np.empty(nzs)
    dprev = 0.0
    # reciprocals, so that the step's dependency chain has multiplications only
    igam = 1.0 / gam
    iee = 0.0
    for j in range(nzs):
        iee += Ez[j] * Ez[j]
    iee = 1.0 / iee
    ivp = np.empty(2)
    ivc = np.empty(2)
    icr = np.empty(2)
    for b in range(2):
        ivp[b] = 1.0 / fr[b, 2]
        ivc[b] = 1.0 / fc[b, 2]
        icr[b] = 1.0 / crow[b, 0]
    ym = np.empty(m)
    xo = np.empty(n)
    # initial mode from the initial velocity
    v0 = 0.0
    for j in range(nzs):
        v0 += Ez[j] * z[j]
    mode = 0 if v0 == 0.0 else (1 if v0 > 0.0 else -1)
    last_dir = mode
    s_prev = 0.0  # last sliding speed, the |v~| it solved, 1/phi' and the drift since
    a_prev = 0.0  # phi' was evaluated (Newton predictor of the next step)
    idphi = 1.0
    drift = 0.0
    ev_s = 0.0
    ir = 0
    decay = math.exp(-beta * Ts) if env_on else 1.0
    bound = alpha_e0
    for k in range(K + 1):
        t = k * Ts
        # -- measurement, controller (eq. 10, 11) ---------------------------------------
        for i in range(m):
            yi = 0.0
            for j in range(n):
                yi += C[i, j] * z[j]
            # statistics on the true output
            ay = abs(yi)
            if ay > band:
                st_tout = t
            if t >= t_window:
                row = 0 if t < t_half else 2
                if yi < wmm[row, i]:
                    wmm[row, i] = yi
                if yi > wmm[row + 1, i]:
                    wmm[row + 1, i] = yi
            if has_noise:
                yi += noise[k, i]
            if q > 0.0:
                yi = q * math.floor(yi / q + 0.5)
            ym[i] = yi
        ulin = 0.0
        for j in range(n):
            ulin += N[j] * z[n + j]
        if not sampled:
            for j in range(nzs):
                acc = 0.0
                for jj in range(nzs):
                    acc += Phi[j, jj] * z[jj]
                pz[j] = acc
        if sampled or explicit:
            # the controller sees y_k and its own state xh_k at the start of the step
            vh = 0.0
            for j in range(n):
                vh += E[j] * z[n + j]
            for i in range(m):
                cx = 0.0
                for j in range(n):
                    cx += C[i, j] * z[n + j]
                vh += kv[i] * (ym[i] - cx)
            ulc = ulin
        else:
            # continuous mode: the held compensation uses the state predicted for the end of
            # the step (free response plus the previous step's held forces), the instant at
            # which the friction force is taken, so that both switch in the same step
            for j in range(nzs):
                zp[j] = pz[j] + Gam[j] * dprev
            vh = 0.0
            ulc = 0.0
            for j in range(n):
                vh += E[j] * zp[n + j]
                ulc += N[j] * zp[n + j]
            for i in range(m):
                cx = 0.0
                for j in range(n):
                    cx += C[i, j] * (zp[j] - zp[n + j])
                vh += kv[i] * cx
        w = 0.0
        if comp_on:
            if vh == 0.0:
                w = min(max(ulc, -fc[1, 0]), fc[0, 0])
            else:
                b = 0 if vh > 0.0 else 1
                Fs_ = fc[b, 0]
                Fc_ = fc[b, 1]
                s = abs(vh)
                g = Fc_ + fc[b, 4] * s
                if Fs_ != Fc_:
                    uu = s * ivc[b]
                    ud = uu if fc[b, 3] == 1.0 else uu ** fc[b, 3]
                    if fc[b, 5] != 0.0:
                        g += (Fs_ - Fc_) / (1.0 + ud)
                    elif ud < 1e-4:
                        g += (Fs_ - Fc_) * (1.0 - ud * (1.0 - ud * (0.5 - ud * _SIXTH)))
                    else:
                        g += (Fs_ - Fc_) * math.exp(-ud)
                w = g if b == 0 else -g
        u = ulin + w
        inp = u if sampled else w
        # -- observer-error envelope (eq. 15) ---------------------------------------------
        if env_on:
            e2 = 0.0
            for j in range(n):
                d = z[j] - z[n + j]
                e2 += d * d
            ratio = math.sqrt(e2) / (bound + env_atol)
            if ratio > st_env:
                st_env = ratio
                st_envt = t
            bound *= decay
        do_rec = record and (k % stride == 0 or k == K)
        if do_rec:
            rec_t[ir] = t
            for j in range(2 * n):
                rec_z[ir, j] = z[j]
            rec_u[ir] = u
            rec_vh[ir] = vh
        if k < K:
            au = abs(u)
            if au > st_peak:
                st_peak = au
            st_u2 += u * u * Ts
        # -- plant substeps, friction implicit in the new velocity ------------------------
        fsum = 0.0
        for si in range(sub):
            vold = 0.0
            vt = 0.0
            for j in range(nzs):
                if sampled:
                    acc = Gam[j] * inp
                    for jj in range(nzs):
                        acc += Phi[j, jj] * z[jj]
                else:
                    acc = pz[j] + Gam[j] * inp
                zt[j] = acc
                vt += Ez[j] * acc
                vold += Ez[j] * z[j]
            newmode = 0
            if explicit:
                # friction at the old velocity, sign(0) = 0: NOT a solver for stiction
                f = 0.0
                if vold != 0.0:
                    b = 0 if vold > 0.0 else 1
                    s = abs(vold)
                    g = fr[b, 1] + fr[b, 4] * s
                    if fr[b, 0] != fr[b, 1]:
                        uu = s / fr[b, 2]
                        ud = uu if fr[b, 3] == 1.0 else uu ** fr[b, 3]
                        g += (fr[b, 0] - fr[b, 1]) * (math.exp(-ud) if fr[b, 5] == 0.0 else 1.0 / (1.0 + ud))
                    f = g if b == 0 else -g
                vn = vt - gam * f
                newmode = 0 if vn == 0.0 else (1 if vn > 0.0 else -1)
            elif vt > gam * fr[0, 0] or vt < -gam * fr[1, 0]:
                # slide: s + gam g_b(s) = |v~|, s = |v+| > 0 (unique since crow[b, 0] > 0)
                b = 0 if vt > 0.0 else 1
                a = abs(vt)
                Fs_ = fr[b, 0]
                Fc_ = fr[b, 1]
                ivs_ = ivp[b]
                dl = fr[b, 3]
                Fv_ = fr[b, 4]
                rat = fr[b, 5] != 0.0
                strib = Fs_ != Fc_
                lo = 0.0
                hi = (a - gam * Fs_) * icr[b]
                tol = _NEWTON_RTOL * a
                it = 0
                conv = False
                s = hi  # phi(hi) >= 0: Newton from there is monotone for convex g
                if (mode == 1 and b == 0) or (mode == -1 and b == 1):
                    # one (chord) Newton step from the previous solution: phi(s_prev) = a_prev - a;
                    # its error is below Kb (d^2 + 2 |d| drift), drift = distance from the point
                    # where the derivative was evaluated; accepted without evaluating g when
                    # that bound is at the rounding level of |v~|
                    dlt = (a_prev - a) * idphi
                    s1 = s_prev - dlt
                    if s1 > lo and s1 < hi:
                        ad = abs(dlt)
                        if ad * ad + 2.0 * ad * drift <= crow[b, 1] * a:
                            s = s1
                            conv = True
                            drift += ad
                        else:
                            s = s1
                while not conv and it < _NEWTON_MAXIT:
                    it += 1
                    g = Fc_ + Fv_ * s
                    dg = Fv_
                    if strib:
                        uu = s * ivs_
                        if dl == 1.0:
                            ud = uu
                            dud = 1.0
                        else:
                            ud = uu**dl
                            dud = dl * uu ** (dl - 1.0)
                        if rat:
                            sh = 1.0 / (1.0 + ud)
                            dsh = -dud * sh * sh
                        else:
                            # exp(-ud), by its Taylor polynomial below 1e-4 (error < 5e-18)
                            sh = 1.0 - ud * (1.0 - ud * (0.5 - ud * _SIXTH)) if ud < 1e-4 else math.exp(-ud)
                            dsh = -dud * sh
                        g += (Fs_ - Fc_) * sh
                        dg += (Fs_ - Fc_) * dsh * ivs_
                    phi = s + gam * g - a
                    ev_s = s
                    idphi = 1.0 / (1.0 + gam * dg)
                    if abs(phi) <= 4.5e-16 * a:
                        conv = True  # residual at the rounding level of |v~|
                        break
                    if phi > 0.0:
                        hi = s
                    else:
                        lo = s
                    dlt = phi * idphi
                    sn = s - dlt
                    if sn > lo and sn < hi and (abs(dlt) <= tol or dlt * dlt <= crow[b, 1] * a):
                        # converged: the Newton error after this step, <= Kb dlt^2 with
                        # Kb = gam max|g''| / (2 c), is below the rounding level of |v~|
                        s = sn
                        conv = True
                        break
                    if sn <= lo or sn >= hi:
                        sn = 0.5 * (lo + hi)
                        if hi - lo <= tol:
                            s = sn
                            conv = True
                            break
                    s = sn
                if it > 0:
                    drift = abs(s - ev_s)
                s_prev = s
                a_prev = a
                if it > st_nit:
                    st_nit = it
                if not conv:
                    st_nfail += 1
                g = (a - s) * igam  # = g_b(s) by the step equation, to rounding
                if b == 0:
                    f = g
                    newmode = 1
                else:
                    f = -g
                    newmode = -1
            else:
                # stick: the force that keeps v+ = 0, inside [-Fs-, Fs+]
                f = vt * igam
                newmode = 0
            if newmode == 0 and mode == 0 and not explicit:
                # persisting stick: the exact stuck dynamics z' = A_s z (u and f drop out,
                # the velocity stays zero through the step, not only at its end)
                for j in range(nzs):
                    acc = 0.0
                    for jj in range(nzs):
                        acc += Phis[j, jj] * z[jj]
                    zt[j] = acc
            else:
                for j in range(nzs):
                    zt[j] -= Gam[j] * f
            if newmode == 0 and not explicit:
                # remove the rounding residue so that v+ = 0 exactly
                r = 0.0
                for j in range(nzs):
                    r += Ez[j] * zt[j]
                r *= iee
                for j in range(nzs):
                    zt[j] -= r * Ez[j]
            fsum += f
            dprev = inp - f
            if k == K:
                break  # probe only: the force the next step would use, nothing committed
            for j in range(nzs):
                z[j] = zt[j]
            st_steps += 1
            tn = t + (si + 1) * h
            if mode == 0 and newmode != 0:
                st_slip += 1
                if tn >= t_window:
                    st_wtr += 1
            elif mode != 0 and newmode == 0:
                st_stick += 1
                st_tstick = tn
                if tn >= t_window:
                    st_wtr += 1
            if newmode != 0:
                if last_dir != 0 and newmode != last_dir and tn >= t_window:
                    st_wrev += 1
                    if st_trev0 < 0.0:
                        st_trev0 = tn
                    st_trev1 = tn
                last_dir = newmode
            mode = newmode
        if do_rec:
            rec_f[ir] = fsum / sub if k < K else fsum
            rec_mode[ir] = mode
            ir += 1
        # -- sampled observer update (eq. 12 discretised with y held) --------------------
        if sampled and k < K:
            for j in range(n):
                acc = 0.0
                for jj in range(n):
                    acc += Phio[j, jj] * z[n + jj]
                for i in range(m):
                    acc += Gamo[j, i] * ym[i]
                xo[j] = acc
            for j in range(n):
                z[n + j] = xo[j]
    stats[0] = st_peak
    stats[1] = st_u2
    stats[2] = st_stick
    stats[3] = st_slip
    stats[4] = st_tstick
    stats[5] = st_tout
    stats[6] = st_env
    stats[7] = st_envt
    stats[8] = st_wrev
    stats[9] = st_wtr
    stats[11] = st_trev0
    stats[12] = st_trev1
    stats[13] = st_nit
    stats[14] = st_nfail
    stats[15] = st_steps
    stats[10] = mode


def _member(
    i: int,
    loop: tuple,
    nt: tuple,
    mt: tuple,
    nzt: tuple,
    frs: np.ndarray,
    crows: np.ndarray,
    z0: np.ndarray,
    watch: tuple,
    zf: np.ndarray,
    stats: np.ndarray,
    wmm: np.ndarray,
) -> None:
    """Member ``i`` of a batch: :func:`run_py` from ``z0`` with the plant friction ``frs[i]``,
    no noise, nothing recorded, the final state in ``zf[i]``."""
    n2 = z0.size
    e1 = np.zeros(1)
    e2 = np.zeros((1, n2))  # also the (unused) noise
    em = np.zeros(1, dtype=np.int8)
    rec = (1, e1, e2, e1, e1, e1, em, False)
    z = z0.copy()
    _run(loop, nt, mt, nzt, frs[i], crows[i], e2, False, z, rec, watch, stats[i], wmm[i])
    for j in range(n2):
        zf[i, j] = z[j]


def batch_py(
    loop: tuple,
    nt: tuple,
    mt: tuple,
    nzt: tuple,
    frs: np.ndarray,
    crows: np.ndarray,
    z0: np.ndarray,
    watch: tuple,
    zf: np.ndarray,
    stats: np.ndarray,
    wmm: np.ndarray,
) -> None:
    """Run every member of a batch (:func:`_member`); they differ in their plant friction rows
    ``frs[i]`` and Newton constants ``crows[i]``. Outputs per member in ``zf``, ``stats``, ``wmm``."""
    for i in _prange(frs.shape[0]):
        _member(i, loop, nt, mt, nzt, frs, crows, z0, watch, zf, stats, wmm)


# The Python twins call the Python kernel through these names; the compiled functions below are
# the same code with the names bound to their compiled counterparts.
_run = run_py
_prange = range


def _rebound(fn: Any, **names: Any) -> Any:
    """A copy of ``fn`` that sees ``names`` instead of the module's globals of those names (numba
    resolves globals at compile time, so the copy compiles to calls of the compiled kernels)."""
    return types.FunctionType(fn.__code__, {**fn.__globals__, **names}, fn.__name__, fn.__defaults__)


try:  # numba is optional: without it the same functions run as plain Python
    import numba as _numba
except ImportError:  # pragma: no cover - exercised only where numba is missing
    _numba = None

HAVE_NUMBA = _numba is not None

if HAVE_NUMBA:
    run_numba = _numba.njit(cache=True, nogil=True)(run_py)
    _member_numba = _numba.njit(cache=True, nogil=True)(_rebound(_member, _run=run_numba))
    #: Members in parallel threads (numba ``prange``).
    batch_numba = _numba.njit(cache=True, parallel=True)(
        _rebound(batch_py, _prange=_numba.prange, _member=_member_numba)
    )


def get_run(backend: str) -> Any:
    """The single-run kernel: compiled (``"numba"``) or :func:`run_py` (``"python"``)."""
    return run_numba if backend == "numba" else run_py


def get_batch(backend: str) -> Any:
    """The batch kernel: numba ``parallel=True`` over members, or :func:`batch_py`."""
    return batch_numba if backend == "numba" else batch_py
