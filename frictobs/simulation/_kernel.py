"""The compiled time-stepping loop (numba, with its pure-Python twin), run in chunks.

:func:`run_chunk` advances one member over the outer steps ``k0 <= k < k1`` and leaves
everything the next chunk needs in ``z``, ``carry``, ``stats`` and ``ranges`` (layout in
:mod:`frictobs.simulation._layout`), so that a run cut into chunks is bit for bit the run in
one piece; :func:`batch_chunk` does so for every member (numba ``prange``). The friction's
branch formula and the compensation of eq. (11) are the controller's own
(:mod:`frictobs.controller.compensation`: ``magnitude``, ``magnitude_slope``, ``compensation``),
written once there for the simulator, the exported controller and the python-control bridge.
Everything here and there is scalar arithmetic, ``math`` and indexing of preallocated arrays:
numba compiles these functions unchanged (:func:`kernels`, which rebinds the helpers'
names to their compiled copies), and the plain functions are the fallback without numba.
numba's cache checks only the source file of the function it caches (this one), so
:func:`kernels` adds a digest of the helpers' source to that check: a change of either file
recompiles.

The step (derivation in :mod:`frictobs.simulation`) advances the linear part exactly with the
inputs held over the step, ``z~ = Phi z + Gam inp``, then solves for the friction force ``f``
implicitly in the new velocity, ``v+ = v~ - gam f, f in F(v+)``: the projection ``v+ = 0``
(stick) when ``-gam Fs- <= v~ <= gam Fs+``, otherwise the scalar equation ``s + gam g_b(s) =
|v~|`` on the branch of the sign of ``v~``, by safeguarded Newton (started from the previous
step's solution, bracket ``[0, (|v~| - gam Fs) / (1 + gam lambda_b)]``). With ``explicit`` the
friction is taken at the old velocity (sign(0) = 0): with ``Phi = I + h A``, forward Euler.
The plant's constant load torque d (``Members.load``) enters like the held input, through B
(``Gam`` is the response to a unit torque through the plant's B in every mode), so the
step stays exact for it; the controller and its observer never see d.
"""

from __future__ import annotations

import math
import types
from typing import Any, NamedTuple

import numpy as np

from frictobs.controller.compensation import FR_FS, compensation, magnitude, magnitude_slope, stribeck_shape
from frictobs.controller.implicit import implicit_step, inclusion
from frictobs.controller.saturation import saturate
from frictobs.simulation._layout import (  # fmt: skip
    CA_A_PREV,
    CA_BOUND,
    CA_DONE,
    CA_DPREV,
    CA_DRIFT,
    CA_IDPHI,
    CA_IR,
    CA_LAST_DIR,
    CA_LAST_SU,
    CA_LAST_SV,
    CA_MODE,
    CA_S_PREV,
    CA_U_PREV,
    RG_Y1_MIN,
    RG_YM_MAX,
    RG_YM_MIN,
    RG_YM_PREV,
    ST_DIVERGED,
    ST_ENV_RATIO,
    ST_ENV_T,
    ST_FINAL_MODE,
    ST_NEWTON_FAILS,
    ST_NEWTON_MAX_IT,
    ST_PEAK_DEMAND,
    ST_PEAK_U,
    ST_PEAK_Y,
    ST_SLIP,
    ST_STEPS,
    ST_STICK,
    ST_SUM_U2,
    ST_T_END,
    ST_T_LAST_OUT,
    ST_T_LAST_STICK,
    ST_T_SATURATED,
    ST_TR_MAX,
    ST_TR_REV_MAX,
    ST_TR_SAMPLES,
    ST_TR_STUCK,
    ST_TR_SUM2,
    ST_W_FLIPS,
    ST_W_FLIPS2,
    ST_W_REV,
    ST_W_REV2,
    ST_W_T_FIRST_REV,
    ST_W_T_LAST_REV,
    ST_W_TRANSITIONS,
    ST_W_U_MAX,
    ST_W_U_MIN,
    ST_W_U_REV,
    ST_W_U_REV2,
    ST_W_U_T_FIRST,
    ST_W_U_T_LAST,
    ST_W_VH_CROSS,
    ST_W_VH_MAX,
    ST_W_VH_MIN,
)

__all__ = [
    "HAVE_NUMBA",
    "Kernels",
    "batch_chunk",
    "kernels",
    "run_chunk",
]

_NEWTON_MAXIT = 60
_NEWTON_RTOL = 2e-15


# -- the loop --------------------------------------------------------------------------------------
def run_chunk(loop, nt, mt, nzt, mb, i, noise, zs, carry, stats, ranges, rec, watch, k0, k1):
    """Advance member ``i`` over the outer steps ``k0 <= k < k1`` (``k1 <= K + 1``) in place.

    ``loop`` (:class:`~frictobs.simulation._layout.Loop`), ``mb`` (``Members``), ``rec``
    (``Record``) and ``watch`` (``Watch``) are the named tuples of the layout and ``nt, mt,
    nzt`` the fields of its ``Dims``; ``noise`` is
    ``(B, k1 - k0, m)`` (used when ``loop.has_noise``), ``zs`` the states ``(B, 2n)``,
    ``carry``, ``stats`` and ``ranges`` the member rows of the layout. At ``k = K`` the
    controller is evaluated and the friction force the next step would use is probed, nothing
    is committed. A state beyond ``watch.zmax`` (or not finite) stops the member (diverged).
    """
    ca = carry[i]
    st = stats[i]
    if ca[CA_DONE] != 0.0:
        return
    K, sub, h, Ts, Ez, sampled = loop.K, loop.sub, loop.h, loop.Ts, loop.Ez, loop.sampled
    C, Cm, Em, N, kv, q = loop.C, loop.Cm, loop.Em, loop.N, loop.kv, loop.q
    comp_on, comp_gain, deadzone, explicit = loop.comp_on, loop.comp_gain, loop.deadzone, loop.explicit
    t_window, t_half, band, zmax = watch.t_window, watch.t_half, watch.band, watch.zmax
    z = zs[i]
    rg = ranges[i]
    Phi = mb.Phi[i]
    Gam = mb.Gam[i]
    Phis = mb.Phis[i]
    fr = mb.fr[i]
    fc = mb.fc[i]
    crow = mb.crow[i]
    gam = mb.gam[i]
    imp = mb.imp[i]
    Gamd = mb.Gamd[i]
    dl = mb.load[i]  # the constant load torque, held with the input through B (plant only)
    u_lo, u_hi = loop.u_lo, loop.u_hi
    n = len(nt)  # sizes as tuple lengths: compile-time constants, loops unrolled
    m = len(mt)
    nzs = len(nzt)
    # statistics and loop state kept in locals (stores to an array would alias the state)
    st_peak, st_u2, st_peak_y = st[ST_PEAK_U], st[ST_SUM_U2], st[ST_PEAK_Y]
    st_stick, st_slip, st_tstick, st_tout = st[ST_STICK], st[ST_SLIP], st[ST_T_LAST_STICK], st[ST_T_LAST_OUT]
    st_env, st_envt, st_nit, st_nfail, st_steps = (
        st[ST_ENV_RATIO], st[ST_ENV_T], st[ST_NEWTON_MAX_IT], st[ST_NEWTON_FAILS], st[ST_STEPS]
    )  # fmt: skip
    w_tr, w_rev, w_rev2, w_trev0, w_trev1 = (
        st[ST_W_TRANSITIONS], st[ST_W_REV], st[ST_W_REV2], st[ST_W_T_FIRST_REV], st[ST_W_T_LAST_REV]
    )  # fmt: skip
    w_urev, w_urev2, w_ut0, w_ut1, w_umin, w_umax = (
        st[ST_W_U_REV], st[ST_W_U_REV2], st[ST_W_U_T_FIRST], st[ST_W_U_T_LAST], st[ST_W_U_MIN], st[ST_W_U_MAX]
    )  # fmt: skip
    w_vcross, w_vmin, w_vmax, w_flips, w_flips2 = (
        st[ST_W_VH_CROSS], st[ST_W_VH_MIN], st[ST_W_VH_MAX], st[ST_W_FLIPS], st[ST_W_FLIPS2]
    )  # fmt: skip
    mode, last_dir, s_prev, a_prev = int(ca[CA_MODE]), int(ca[CA_LAST_DIR]), ca[CA_S_PREV], ca[CA_A_PREV]
    idphi, drift, dprev, bound, ir = ca[CA_IDPHI], ca[CA_DRIFT], ca[CA_DPREV], ca[CA_BOUND], int(ca[CA_IR])
    last_su, last_sv = int(ca[CA_LAST_SU]), int(ca[CA_LAST_SV])
    u_prev = ca[CA_U_PREV]
    st_dem, st_tsat = st[ST_PEAK_DEMAND], st[ST_T_SATURATED]
    track, ref = loop.track, loop.ref
    tr_max, tr_sum2, tr_n, tr_rev, tr_stuck = (
        st[ST_TR_MAX], st[ST_TR_SUM2], st[ST_TR_SAMPLES], st[ST_TR_REV_MAX], st[ST_TR_STUCK]
    )  # fmt: skip
    zt = np.empty(nzs)
    pz = np.empty(nzs)
    zp = np.empty(nzs)
    ym = np.empty(m)
    yprev = np.empty(m)  # the previous measurement (a local: stores to rg would alias z)
    for io in range(m):
        yprev[io] = rg[RG_YM_PREV, io]
    xo = np.empty(n)
    # reciprocals, so that the step's dependency chain has multiplications only
    igam = 1.0 / gam
    iee = 0.0
    for j in range(nzs):
        iee += Ez[j] * Ez[j]
    iee = 1.0 / iee
    icr0 = 1.0 / crow[0, 0]
    icr1 = 1.0 / crow[1, 0]
    decay = math.exp(-watch.beta * Ts) if watch.env_on else 1.0
    ev_s = 0.0
    t = k0 * Ts
    for k in range(k0, k1):
        t = k * Ts
        in_win = t >= t_window
        half2 = t >= t_half
        # -- divergence: stop, record the state that left the bound ------------------------
        bad = False
        for j in range(2 * n):
            if not abs(z[j]) <= zmax:
                bad = True
        if bad:
            st[ST_DIVERGED] = 1.0
            ca[CA_DONE] = 1.0
            if rec.on:
                rec.t[ir] = t
                for j in range(2 * n):
                    rec.z[ir, j] = z[j]
                rec.u[ir] = math.nan
                rec.f[ir] = math.nan
                rec.vh[ir] = math.nan
                for j in range(m):
                    rec.ym[ir, j] = math.nan
                rec.mode[ir] = mode
                ir += 1
            break
        # -- measurement, controller (eq. 10, 11) ---------------------------------------
        flip = False
        for io in range(m):
            yi = 0.0
            for j in range(n):
                yi += C[io, j] * z[j]
            ay = abs(yi)
            if ay > band:
                st_tout = t
            if ay > st_peak_y:
                st_peak_y = ay
            if in_win:
                row = RG_Y1_MIN + (2 if half2 else 0)
                if yi < rg[row, io]:
                    rg[row, io] = yi
                if yi > rg[row + 1, io]:
                    rg[row + 1, io] = yi
            if loop.has_noise:
                yi += noise[i, k - k0, io]
            if q > 0.0:
                yi = q * math.floor(yi / q + 0.5)
            ym[io] = yi
            if in_win:
                if yi != yprev[io] and k > 0:
                    flip = True
                if yi < rg[RG_YM_MIN, io]:
                    rg[RG_YM_MIN, io] = yi
                if yi > rg[RG_YM_MAX, io]:
                    rg[RG_YM_MAX, io] = yi
            yprev[io] = yi
        if flip:
            w_flips += 1
            if half2:
                w_flips2 += 1
        ulin = 0.0
        for j in range(n):
            ulin += N[j] * z[n + j]
        # the reference torque rho = u_ff - N x_r of this sample (frictobs.controller.tracking)
        rho = 0.0
        rho_prev = 0.0
        if track:
            rho = ref[k, n]
            if k > 0:
                rho_prev = ref[k - 1, n]
            ulin = ulin + rho
        if not sampled:
            for j in range(nzs):
                acc = 0.0
                for jj in range(nzs):
                    acc += Phi[j, jj] * z[jj]
                pz[j] = acc
        fimp = 0.0
        if loop.implicit:
            # the implicit step (frictobs.controller.implicit): xh advanced to this sample with
            # y_k and the torque held over the last period, the friction estimate set-valued
            ulin, fimp, vh = implicit_step(
                loop.Gi, loop.GBi, loop.GLi, loop.Hi, kv, N, fc, imp[0], imp[1], imp[2], imp[3],
                imp[4], comp_gain, z[n:], ym, u_prev, xo, rho_prev, rho,
            )  # fmt: skip
            for j in range(n):
                z[n + j] = xo[j]
            ulc = ulin
        elif sampled or explicit:
            # the controller sees y_k and its own state xh_k at the start of the step
            vh = 0.0
            for j in range(n):
                vh += Em[j] * z[n + j]
            for io in range(m):
                cx = 0.0
                for j in range(n):
                    cx += Cm[io, j] * z[n + j]
                vh += kv[io] * (ym[io] - cx)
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
                vh += Em[j] * zp[n + j]
                ulc += N[j] * zp[n + j]
            for io in range(m):
                cx = 0.0
                for j in range(n):
                    cx += C[io, j] * zp[j] - Cm[io, j] * zp[n + j]
                vh += kv[io] * cx
            ulc = ulc + rho
        w = 0.0
        if comp_on:
            w = fimp if loop.implicit else compensation(fc, vh, ulc, deadzone, comp_gain)
        ud = ulin + w
        u = saturate(ud, u_lo, u_hi)  # the applied torque; the observer is fed it too
        dsat = 0.0 if u == ud or u != u else u - ud  # the deficit sat(u) - u (0 without a limit)
        dext = dsat + rho  # the torque through B beyond N xh + w: deficit and reference torque
        u_prev = u
        inp = u if sampled else w
        if k < K:
            if abs(ud) > st_dem:
                st_dem = abs(ud)
            if dsat != 0.0:
                st_tsat += Ts
            au = abs(u)
            if au > st_peak:
                st_peak = au
            st_u2 += u * u * Ts
            su = 1 if u > 0.0 else (-1 if u < 0.0 else 0)
            if su != 0:
                if in_win and last_su != 0 and su != last_su:
                    w_urev += 1
                    if half2:
                        w_urev2 += 1
                    if w_ut0 < 0.0:
                        w_ut0 = t
                    w_ut1 = t
                last_su = su
            sv = 1 if vh > 0.0 else (-1 if vh < 0.0 else 0)
            if sv != 0:
                if in_win and last_sv != 0 and sv != last_sv:
                    w_vcross += 1
                last_sv = sv
            if track:
                e = z[0] - ref[k, 0]  # the position's tracking error
                ae = abs(e)
                if ae > tr_max:
                    tr_max = ae
                tr_sum2 += e * e
                tr_n += 1.0
                fl = ref[k, n + 1]
                if fl >= 2.0 and ae > tr_rev:
                    tr_rev = ae
                if (fl == 1.0 or fl == 3.0) and mode == 0:
                    tr_stuck += Ts
            if in_win:
                w_umin = min(w_umin, u)
                w_umax = max(w_umax, u)
                w_vmin = min(w_vmin, vh)
                w_vmax = max(w_vmax, vh)
        # -- observer-error envelope (eq. 15) ---------------------------------------------
        if watch.env_on:
            e2 = 0.0
            for j in range(n):
                d = z[j] - z[n + j]
                e2 += d * d
            ratio = math.sqrt(e2) / (bound + watch.env_atol)
            if ratio > st_env:
                st_env = ratio
                st_envt = t
            bound *= decay
        do_rec = rec.on and (k % rec.stride == 0 or k == K)
        if do_rec:
            rec.t[ir] = t
            for j in range(2 * n):
                rec.z[ir, j] = z[j]
            rec.u[ir] = u
            rec.vh[ir] = vh
            for io in range(m):
                rec.ym[ir, io] = ym[io]
        # -- plant substeps, friction implicit in the new velocity ------------------------
        fsum = 0.0
        for si in range(sub):
            vold = 0.0
            vt = 0.0
            for j in range(nzs):
                if sampled:
                    acc = Gam[j] * (inp + dl)
                    for jj in range(nzs):
                        acc += Phi[j, jj] * z[jj]
                else:
                    acc = pz[j] + Gam[j] * (inp + dl) + Gamd[j] * dext
                zt[j] = acc
                vt += Ez[j] * acc
                vold += Ez[j] * z[j]
            newmode = 0
            if explicit:
                # friction at the old velocity, sign(0) = 0: NOT a solver for stiction
                f = 0.0
                if vold > 0.0:
                    f = magnitude(fr, 0, vold)
                elif vold < 0.0:
                    f = -magnitude(fr, 1, -vold)
                vn = vt - gam * f
                newmode = 0 if vn == 0.0 else (1 if vn > 0.0 else -1)
            elif vt > gam * fr[0, FR_FS] or vt < -gam * fr[1, FR_FS]:
                # slide: s + gam g_b(s) = |v~|, s = |v+| > 0 (unique since crow[b, 0] > 0)
                b = 0 if vt > 0.0 else 1
                a = abs(vt)
                lo = 0.0
                hi = (a - gam * fr[b, FR_FS]) * (icr0 if b == 0 else icr1)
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
                        s = s1
                        ad = abs(dlt)
                        if ad * ad + 2.0 * ad * drift <= crow[b, 1] * a:
                            conv = True
                            drift += ad
                while not conv and it < _NEWTON_MAXIT:
                    it += 1
                    g, dg = magnitude_slope(fr, b, s)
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
                f = g if b == 0 else -g
                newmode = 1 if b == 0 else -1
            else:
                f = vt * igam  # stick: the force that keeps v+ = 0, inside [-Fs-, Fs+]
            if newmode == 0 and mode == 0 and not explicit and dsat == 0.0 and (sampled or rho == 0.0):
                # persisting stick: the exact stuck dynamics z' = A_s z (u and f drop out,
                # the velocity stays zero through the step, not only at its end; in continuous
                # mode the observer's input B rho must be zero as well)
                for j in range(nzs):
                    acc = 0.0
                    for jj in range(nzs):
                        acc += Phis[j, jj] * z[jj]
                    zt[j] = acc
            else:
                for j in range(nzs):
                    zt[j] -= Gam[j] * f
            if newmode == 0 and not explicit:
                r = 0.0  # remove the rounding residue so that v+ = 0 exactly
                for j in range(nzs):
                    r += Ez[j] * zt[j]
                r *= iee
                for j in range(nzs):
                    zt[j] -= r * Ez[j]
            fsum += f
            dprev = inp + dl - f
            if k == K:
                break  # probe only: the force the next step would use, nothing committed
            for j in range(nzs):
                z[j] = zt[j]
            st_steps += 1
            tn = t + (si + 1) * h
            if mode == 0 and newmode != 0:
                st_slip += 1
                if tn >= t_window:
                    w_tr += 1
            elif mode != 0 and newmode == 0:
                st_stick += 1
                st_tstick = tn
                if tn >= t_window:
                    w_tr += 1
            if newmode != 0:
                if last_dir != 0 and newmode != last_dir and tn >= t_window:
                    w_rev += 1
                    if tn >= t_half:
                        w_rev2 += 1
                    if w_trev0 < 0.0:
                        w_trev0 = tn
                    w_trev1 = tn
                last_dir = newmode
            mode = newmode
        if do_rec:
            rec.f[ir] = fsum / sub if k < K else fsum
            rec.mode[ir] = mode
            ir += 1
        # -- sampled observer update (eq. 12 discretised with y held) --------------------
        if sampled and k < K and not loop.implicit:
            for j in range(n):
                acc = 0.0
                for jj in range(n):
                    acc += loop.Phio[j, jj] * z[n + jj]
                for io in range(m):
                    acc += loop.Gamo[j, io] * ym[io]
                xo[j] = acc + loop.GamBo[j] * dext
            for j in range(n):
                z[n + j] = xo[j]
    st[ST_PEAK_U], st[ST_SUM_U2], st[ST_PEAK_Y] = st_peak, st_u2, st_peak_y
    st[ST_STICK], st[ST_SLIP], st[ST_T_LAST_STICK], st[ST_T_LAST_OUT] = st_stick, st_slip, st_tstick, st_tout
    st[ST_ENV_RATIO], st[ST_ENV_T], st[ST_NEWTON_MAX_IT] = st_env, st_envt, st_nit
    st[ST_NEWTON_FAILS], st[ST_STEPS], st[ST_FINAL_MODE], st[ST_T_END] = st_nfail, st_steps, mode, t
    st[ST_W_TRANSITIONS], st[ST_W_REV], st[ST_W_REV2] = w_tr, w_rev, w_rev2
    st[ST_W_T_FIRST_REV], st[ST_W_T_LAST_REV] = w_trev0, w_trev1
    st[ST_W_U_REV], st[ST_W_U_REV2], st[ST_W_U_T_FIRST], st[ST_W_U_T_LAST] = w_urev, w_urev2, w_ut0, w_ut1
    st[ST_W_U_MIN], st[ST_W_U_MAX], st[ST_W_VH_CROSS] = w_umin, w_umax, w_vcross
    st[ST_W_VH_MIN], st[ST_W_VH_MAX], st[ST_W_FLIPS], st[ST_W_FLIPS2] = w_vmin, w_vmax, w_flips, w_flips2
    ca[CA_MODE], ca[CA_LAST_DIR], ca[CA_S_PREV], ca[CA_A_PREV] = mode, last_dir, s_prev, a_prev
    ca[CA_IDPHI], ca[CA_DRIFT], ca[CA_DPREV], ca[CA_BOUND], ca[CA_IR] = idphi, drift, dprev, bound, ir
    ca[CA_LAST_SU], ca[CA_LAST_SV] = last_su, last_sv
    ca[CA_U_PREV] = u_prev
    st[ST_PEAK_DEMAND], st[ST_T_SATURATED] = st_dem, st_tsat
    st[ST_TR_MAX], st[ST_TR_SUM2], st[ST_TR_SAMPLES], st[ST_TR_REV_MAX], st[ST_TR_STUCK] = (
        tr_max,
        tr_sum2,
        tr_n,
        tr_rev,
        tr_stuck,
    )
    for io in range(m):
        rg[RG_YM_PREV, io] = yprev[io]


def batch_chunk(loop, nt, mt, nzt, mb, noise, zs, carry, stats, ranges, rec, watch, k0, k1):
    """:func:`run_chunk` for every member (numba: in parallel threads)."""
    for i in _prange(zs.shape[0]):
        _run_chunk(loop, nt, mt, nzt, mb, i, noise, zs, carry, stats, ranges, rec, watch, k0, k1)


# The plain functions call each other through these names; the compiled copies below are the
# same code with the names bound to their compiled counterparts.
_run_chunk = run_chunk
_prange = range


class Kernels(NamedTuple):
    """The single-run and the batch kernel of one backend, and the controller steps they compile."""

    run_chunk: Any
    batch_chunk: Any
    compensation: Any
    implicit_step: Any


def _rebound(fn: Any, **names: Any) -> Any:
    """A copy of ``fn`` that sees ``names`` instead of the module globals of those names (numba
    resolves globals at compile time, so the copy compiles to calls of the compiled helpers)."""
    return types.FunctionType(fn.__code__, {**fn.__globals__, **names}, fn.__name__, fn.__defaults__)


#: The modules whose functions the kernels compile besides this one (their source is part of
#: the cache check, see :func:`_stamp_helpers`).
HELPER_MODULES = (compensation.__module__, implicit_step.__module__, saturate.__module__)


def helper_digest() -> str:
    """SHA-256 of the source files of :data:`HELPER_MODULES` (hex)."""
    import hashlib
    import importlib

    h = hashlib.sha256()
    for name in HELPER_MODULES:
        with open(importlib.import_module(name).__file__, "rb") as f:
            h.update(f.read())
    return h.hexdigest()


def _stamp_helpers(dispatcher: Any, digest: str) -> Any:
    """``dispatcher`` with its cache valid only for helpers of source ``digest``: numba compares
    the stamp of the kernel's own file; the stamp becomes (that stamp, digest). Where numba's
    cache does not have that shape, the dispatcher does not cache (rather than load a kernel
    compiled from other helpers)."""
    cache_file = getattr(getattr(dispatcher, "_cache", None), "_cache_file", None)
    if cache_file is not None and hasattr(cache_file, "_source_stamp"):
        cache_file._source_stamp = (cache_file._source_stamp, digest)
    else:  # pragma: no cover - another numba layout
        from numba.core.caching import NullCache

        dispatcher._cache = NullCache()
    return dispatcher


try:  # numba is optional: without it the same functions run as plain Python
    import numba as _numba
except ImportError:  # pragma: no cover - exercised only where numba is missing
    _numba = None

HAVE_NUMBA = _numba is not None
_COMPILED: list[Kernels] = []


def kernels(backend: str) -> Kernels:
    """The kernels of ``backend``: ``"python"`` (the plain functions) or ``"numba"`` (compiled
    on first use, ``cache=True``, so later processes load them from numba's cache)."""
    if backend == "python":
        return Kernels(run_chunk, batch_chunk, compensation, implicit_step)
    if not _COMPILED:
        digest = helper_digest()
        jit = _numba.njit(cache=True, nogil=True)
        inline = _numba.njit(cache=True, nogil=True, inline="always")
        shape = inline(stribeck_shape)
        mag = inline(_rebound(magnitude, stribeck_shape=shape))
        slope = inline(_rebound(magnitude_slope, stribeck_shape=shape))
        comp = inline(_rebound(compensation, magnitude=mag))
        sat = inline(saturate)
        incl = jit(_rebound(inclusion, magnitude=mag, magnitude_slope=slope))
        istep = jit(_rebound(implicit_step, inclusion=incl))
        helpers = {"magnitude": mag, "magnitude_slope": slope, "compensation": comp, "implicit_step": istep}
        run = jit(_rebound(run_chunk, saturate=sat, **helpers))
        batch = _numba.njit(cache=True, parallel=True)(
            _rebound(batch_chunk, _run_chunk=run, _prange=_numba.prange)
        )
        for dispatcher in (shape, mag, slope, comp, sat, incl, istep, run, batch):
            _stamp_helpers(dispatcher, digest)
        _COMPILED.append(Kernels(run, batch, comp, istep))
    return _COMPILED[0]
