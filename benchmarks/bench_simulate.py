"""Benchmark of the set-valued closed-loop simulation (frictobs.simulation).

Prints, in one run:

1. accuracy: the Fig. 4 steady-state errors with and without compensation, continuous and
   sampled at 5 kHz (with the 2e4-count encoder), and the step convergence without
   compensation;
2. the spurious limit cycle of an explicit (forward Euler, sign(0) = 0) friction step at
   5 kHz next to the implicit step;
3. one 10 s simulation at 5 kHz: frictobs' run (``fig4``, the whole call: preparation, kernel,
   metrics, result) against a minimal compiled loop of the same plant, friction and controller
   written below (continuous Fig. 4 loop and the sampled ZOH controller at 5 kHz, one plant step
   per sample; both warm, interleaved, median of repeats), then its pure-Python twin and the
   plain baseline (scipy solve_ivp, RK45, on the same closed loop with the exact sign
   function), as ratios;
4. a batch of seeded randomly perturbed plant frictions (default 1000 members, +-10 % on
   Fs, Fc, vs), in parallel threads and in one thread, against the baselines.

Usage: python benchmarks/bench_simulate.py [--quick] [--members N] [--threads K]
(--quick keeps the whole run under about 30 s: shorter pure-Python and solve_ivp runs whose
times are scaled to 10 s and marked as such).
"""

from __future__ import annotations

import argparse
import math
import os
import time

import numpy as np

from frictobs import rotating_arm
from frictobs.model.paper import FIG4_X0, FIG4_XHAT0, NOMINAL_K, NOMINAL_L, NOMINAL_N
from frictobs.model.problem import Gains
from frictobs.simulation import (
    Integrator,
    Recording,
    Sampling,
    Window,
    fig4,
    perturbed_frictions,
    simulate_batch,
)

H_5KHZ = 2e-4  # one step per 5 kHz sample


class _StalledError(Exception):
    pass


def solve_ivp_fig4(T: float, *, friction=None, rtol: float = 1e-6, atol: float = 1e-9, budget: float = 30.0):
    """The same closed loop (eq. 9-12, compensation eq. 11) for scipy's RK45 with the exact sign.

    Returns (seconds, final state, reached time); stops after ``budget`` seconds of wall time.
    """
    from scipy.integrate import solve_ivp

    arm = rotating_arm()
    plant_f = arm.friction if friction is None else friction
    comp_f = arm.friction
    A, B, C = arm.A, arm.B, arm.C
    L = np.asarray(NOMINAL_L)
    N = np.asarray(NOMINAL_N)
    k = NOMINAL_K[0]
    Az = np.block([[A, B @ N], [L @ C, A + B @ N - L @ C]])
    Bz = np.concatenate([B.ravel(), np.zeros(2)])

    def g(b, s: float) -> float:
        return b.Fc + (b.Fs - b.Fc) * math.exp(-s / b.vs) + b.Fv * s

    def F(model, v: float) -> float:  # exact sign: F(0) = 0
        return g(model.positive, v) if v > 0 else (-g(model.negative, -v) if v < 0 else 0.0)

    start = time.perf_counter()
    reached = [0.0]

    def rhs(t: float, z: np.ndarray) -> np.ndarray:
        reached[0] = t
        if time.perf_counter() - start > budget:
            raise _StalledError
        vh = z[3] + k * (z[0] - z[2])
        ul = N[0, 0] * z[2] + N[0, 1] * z[3]
        w = F(comp_f, vh) if vh != 0 else min(max(ul, -comp_f.negative.Fs), comp_f.positive.Fs)
        return Az @ z + Bz * (w - F(plant_f, z[1]))

    z0 = np.array([*FIG4_X0, *FIG4_XHAT0])
    try:
        sol = solve_ivp(rhs, (0.0, T), z0, method="RK45", rtol=rtol, atol=atol)
        return time.perf_counter() - start, sol.y[:, -1], T
    except _StalledError:
        return time.perf_counter() - start, None, reached[0]


# -- a minimal compiled loop of the same closed loop, for the speed reference ----------------------
# Written here from the equations, sharing no code with frictobs: the arm (eq. 27), Table I
# friction (exp form, delta = 1), the nominal gains; the linear part by the exact hold (scipy's
# expm), the friction implicit in the new velocity (stick when |v~| <= gam Fs, else Newton on
# s + gam g(s) = |v~|), the compensation of eq. (11) held over the step. It records x1 at every
# step and nothing else.
def _njit(**kw):
    import numba

    return numba.njit(cache=True, **kw)


def _minimal_kernels():
    """(continuous loop, sampled ZOH loop), compiled on first use."""

    @_njit(inline="always")
    def g_slope(p, s):  # p = (Fs, Fc, 1/vs, Fv): g(s) = Fc + (Fs - Fc) exp(-s/vs) + Fv s, g'(s)
        e = (p[0] - p[1]) * math.exp(-s * p[2])
        return p[1] + e + p[3] * s, p[3] - e * p[2]

    @_njit(inline="always")
    def friction(vt, gam, igam, fp, fn, s):
        """f with v+ = vt - gam f, f in F(v+): (f, mode, |v+|)."""
        if vt > gam * fp[0] or vt < -gam * fn[0]:
            a = abs(vt)
            p = fp if vt > 0.0 else fn
            s = s if s > 0.0 else a
            for _ in range(60):
                g, dg = g_slope(p, s)
                sn = max(s - (s + gam * g - a) / (1.0 + gam * dg), 0.0)
                done = abs(sn - s) <= 1e-15 * a
                s = sn
                if done:
                    break
            f = (a - s) * igam
            return (f, 1, s) if vt > 0.0 else (-f, -1, s)
        return vt * igam, 0, 0.0

    @_njit(inline="always")
    def comp(fp, fn, vh, ulin):  # eq. (11)
        if vh > 0.0:
            return g_slope(fp, vh)[0]
        if vh < 0.0:
            return -g_slope(fn, -vh)[0]
        return min(max(ulin, -fn[0]), fp[0])

    @_njit()
    def continuous(Phi, Gam, Phis, N, k, fp, fn, z0, K, x1):
        """z = [x; xh] stepped together; the compensation at the state predicted for the step's end."""
        z = z0.copy()
        pz = np.empty(4)
        gam = Gam[1]
        igam = 1.0 / gam
        d = 0.0  # the last step's held compensation minus friction
        mode = 0 if z[1] == 0.0 else (1 if z[1] > 0.0 else -1)
        s = 0.0
        for j in range(K):
            x1[j] = z[0]
            for r in range(4):
                pz[r] = Phi[r, 0] * z[0] + Phi[r, 1] * z[1] + Phi[r, 2] * z[2] + Phi[r, 3] * z[3]
            p0, p2, p3 = pz[0] + Gam[0] * d, pz[2] + Gam[2] * d, pz[3] + Gam[3] * d
            w = comp(fp, fn, p3 + k * (p0 - p2), N[0] * p2 + N[1] * p3)
            f, new, s = friction(pz[1] + gam * w, gam, igam, fp, fn, s)
            if new == 0 and mode == 0:  # stays stuck: the stuck dynamics
                for r in range(4):
                    pz[r] = Phis[r, 0] * z[0] + Phis[r, 1] * z[1] + Phis[r, 2] * z[2] + Phis[r, 3] * z[3]
                z[:] = pz
            else:
                for r in range(4):
                    z[r] = pz[r] + Gam[r] * (w - f)
            if new == 0:
                z[1] = 0.0
            d = w - f
            mode = new
        x1[K] = z[0]
        return z

    @_njit()
    def sampled(Phi, Gam, Phis, Phio, Gamo, N, k, fp, fn, z0, K, x1):
        """u = N xh + F(v_hat) held over the sample, one plant step, xh by its own hold with y held."""
        a, v, h0, h1 = z0[0], z0[1], z0[2], z0[3]
        gam = Gam[1]
        igam = 1.0 / gam
        mode = 0 if v == 0.0 else (1 if v > 0.0 else -1)
        s = 0.0
        for j in range(K):
            x1[j] = a
            ulin = N[0] * h0 + N[1] * h1
            u = ulin + comp(fp, fn, h1 + k * (a - h0), ulin)
            t0 = Phi[0, 0] * a + Phi[0, 1] * v + Gam[0] * u
            t1 = Phi[1, 0] * a + Phi[1, 1] * v + Gam[1] * u
            f, new, s = friction(t1, gam, igam, fp, fn, s)
            y = a
            if new == 0 and mode == 0:
                a, v = Phis[0, 0] * a + Phis[0, 1] * v, 0.0
            elif new == 0:
                a, v = t0 - Gam[0] * f, 0.0
            else:
                a, v = t0 - Gam[0] * f, t1 - Gam[1] * f
            mode = new
            h0, h1 = (
                Phio[0, 0] * h0 + Phio[0, 1] * h1 + Gamo[0] * y,
                Phio[1, 0] * h0 + Phio[1, 1] * h1 + Gamo[1] * y,
            )
        x1[K] = a
        return np.array([a, v, h0, h1])

    return continuous, sampled


def _hold(A, B, h):
    """exp of [[A, B], [0, 0]] h: the transition and the held-input response over h."""
    from scipy.linalg import expm

    n, p = A.shape[0], B.shape[1]
    aug = np.zeros((n + p, n + p))
    aug[:n, :n], aug[:n, n:] = A * h, B * h
    ex = expm(aug)
    return ex[:n, :n], ex[:n, n:].ravel()


def minimal_arm(h: float):
    """The minimal loops' data for the arm at step h: (continuous args, sampled args, tail args)."""
    from scipy.linalg import expm

    J, fv = 0.026, 0.079  # eq. (27) with Table I: Fv- in A, the rest on the positive branch
    A = np.array([[0.0, 1.0], [0.0, -fv / J]])
    B = np.array([[0.0], [1.0 / J]])
    C = np.array([[1.0, 0.0]])
    L = np.array([[100.0], [80.0]])
    N = np.array([[-8.0, -0.9]])
    fp = np.array([0.57, 0.39, 1.0 / 0.07, 0.082 - fv])  # Fs, Fc, 1/vs, Fv (Table I)
    fn = np.array([0.51, 0.38, 1.0 / 0.08, 0.0])
    Ao = A + B @ N - L @ C
    As = np.array([[0.0, 1.0], [0.0, 0.0]])  # stuck: velocity row zero
    Phi, Gam = _hold(np.block([[A, B @ N], [L @ C, Ao]]), np.vstack([B, np.zeros((2, 1))]), h)
    Phis = expm(np.block([[As, np.zeros((2, 2))], [L @ C, Ao]]) * h)
    Pp, Gp = _hold(A, B, h)
    Po, Go = _hold(Ao, L, h)
    tail = (N.ravel(), 98.0, fp, fn, np.array([-1.57, 0.0, -1.5, 0.0]))
    return (Phi, Gam, Phis), (Pp, Gp, expm(As * h), Po, Go), tail


def paired(fa, fb, repeats: int) -> tuple[float, float]:
    """Medians of the wall times of ``fa`` and ``fb``, called alternately ``repeats`` times."""
    ta, tb = [], []
    for _ in range(repeats):
        for fn, out in ((fa, ta), (fb, tb)):
            t0 = time.perf_counter()
            fn()
            out.append(time.perf_counter() - t0)
    return float(np.median(ta)), float(np.median(tb))


def best_of(fn, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="short baselines (CI); the whole run under ~30 s")
    ap.add_argument("--members", type=int, default=1000, help="batch size (default 1000)")
    ap.add_argument("--threads", type=int, default=None, help="threads for the batch (default: all cores)")
    args = ap.parse_args()
    import numba

    threads = args.threads or numba.config.NUMBA_NUM_THREADS
    print(f"frictobs simulate benchmark ({'quick' if args.quick else 'full'}); cores: {os.cpu_count()}, "
          f"numba {numba.__version__}, batch threads: {threads}")  # fmt: skip

    gains = Gains(L=NOMINAL_L, k=NOMINAL_K, N=NOMINAL_N)
    t0 = time.perf_counter()
    fig4(T=0.01)
    simulate_batch(
        rotating_arm(), frictions=perturbed_frictions(rotating_arm().friction, 2), gains=gains,
        x0=FIG4_X0, xhat0=FIG4_XHAT0, T=0.01,
    )  # fmt: skip
    print(f"\nkernel compilation or cache load: {time.perf_counter() - t0:.2f} s (once per machine)")

    # 1. accuracy -------------------------------------------------------------------------------
    print("\n1. Fig. 4 set-up, friction exactly as modelled (|x1(10 s)| in rad)")
    rows = [
        ("continuous, dt 1e-4", {}),
        ("sampled 5 kHz (ZOH), 2 plant steps/sample", {"sampling": Sampling(rate=5000, scheme="zoh")}),
        ("sampled 5 kHz (implicit), 2 plant steps", {"sampling": Sampling(rate=5000, scheme="implicit")}),
        ("5 kHz, encoder 2e4 counts/rev, ZOH", {"sampling": Sampling(rate=5000, quantize=2e4, scheme="zoh")}),
        (
            "5 kHz, encoder 2e4 counts/rev, implicit",
            {"sampling": Sampling(rate=5000, quantize=2e4, scheme="implicit")},
        ),
    ]
    print(f"   {'mode':44s} {'with compensation':>18s} {'without':>10s}")
    for label, kw in rows:
        w = fig4(**kw).metrics
        wo = fig4(compensation=False, **kw).metrics
        print(f"   {label:44s} {w.steady_state_error:18.3e} {wo.steady_state_error:10.5f}")
    q = 2 * math.pi / 2e4
    print(f"   (encoder quantum {q:.4e} rad; half a count = {q / 2:.4e} rad)")
    print("   step convergence without compensation (first order in h):")
    prev = None
    for dt in (4e-4, 2e-4, 1e-4, 5e-5, 2.5e-5):
        e = fig4(compensation=False, integrator=Integrator(dt=dt), recording=Recording(every=10_000))
        e = e.metrics.steady_state_error
        diff = "" if prev is None else f"   change {e - prev:+.3e}"
        print(f"     dt = {dt:.2e} s: e_ss = {e:.7f} rad{diff}")
        prev = e

    # 2. explicit vs implicit friction step -------------------------------------------------------
    print("\n2. friction step at 5 kHz (dt = 2e-4 s), T = 30 s, with compensation")
    for fs in ("explicit", "implicit"):
        # the explicit step's oscillation comes in bursts about 9 s apart: a 20 s window holds two
        r = fig4(integrator=Integrator(friction_step=fs, dt=H_5KHZ), T=30.0, window=Window(length=20.0))
        m = r.metrics
        late = np.abs(r.x[r.t >= 2.0, 0]).max()
        lc = "YES" if m.limit_cycle else "no "
        print(f"   {fs:9s}: limit cycle {lc}  amplitude (half p-p, last 10 s) "
              f"{m.oscillation_amplitude:.2e} rad  max|x1| for t >= 2 s {late:.2e} rad  |x1(T)| "
              f"{m.steady_state_error:.1e} rad")  # fmt: skip

    # 3. one run -------------------------------------------------------------------------------
    T = 10.0
    print(f"\n3. one {T:g} s simulation at 5 kHz (50000 steps), Fig. 4 with compensation")
    step = Integrator(dt=H_5KHZ)
    cont, samp, tail = minimal_arm(H_5KHZ)
    loop_c, loop_s = _minimal_kernels()
    K = round(T / H_5KHZ)
    x1 = np.empty(K + 1)
    reps = 9 if args.quick else 31
    rows3 = []
    for label, loop, data, sampling in (
        ("continuous (Fig. 4)", loop_c, cont, None),
        ("sampled 5 kHz, ZOH scheme", loop_s, samp, Sampling(rate=5000, scheme="zoh")),
    ):
        run_f = lambda s=sampling: fig4(integrator=step, T=T, sampling=s)  # noqa: E731
        run_m = lambda lp=loop, d=data: lp(*d, *tail, K, x1)  # noqa: E731
        ref = run_f()  # warm both (compilation or cache load), and check that they agree
        run_m()
        dx = float(np.abs(ref.x[:, 0] - x1).max())
        t_f, t_m = paired(run_f, run_m, reps)
        rows3.append((label, t_f, t_m, dx))
    t_nb = rows3[0][1]
    print(f"   frictobs fig4() against a minimal loop written here (same plant, friction, controller; "
          f"median of {reps}, interleaved):")  # fmt: skip
    for label, t_f, t_m, dx in rows3:
        print(f"   {label:27s} frictobs {t_f * 1e3:7.2f} ms  minimal loop {t_m * 1e3:7.2f} ms  ratio "
              f"{t_f / t_m:5.2f}  (max |x1 difference| {dx:.1e} rad)")  # fmt: skip
    T_py = 1.0 if args.quick else T
    py = Integrator(dt=H_5KHZ, backend="python")
    t_py = best_of(lambda: fig4(integrator=py, T=T_py), 1) * T / T_py
    T_iv = T  # the hard part (transient, creeping at v ~ 0) is early: no scaling from a short run
    t_iv, z_iv, _ = solve_ivp_fig4(T_iv)
    scaled = " (scaled from a {:g} s run)"
    print(f"   numba kernel (fig4)          {t_nb * 1e3:9.2f} ms   1x")
    print(f"   pure-Python twin             {t_py * 1e3:9.1f} ms   {t_py / t_nb:6.0f}x"
          + (scaled.format(T_py) if T_py != T else ""))  # fmt: skip
    print(f"   solve_ivp RK45 exact sign    {t_iv * 1e3:9.1f} ms   {t_iv / t_nb:6.0f}x"
          + (scaled.format(T_iv) if T_iv != T else f"   |x1(T)| = {abs(z_iv[0]):.1e} rad"))  # fmt: skip

    # 4. batch -----------------------------------------------------------------------------------
    arm = rotating_arm()
    members = perturbed_frictions(arm.friction, args.members, spread=0.1, seed=0)
    kw = {"gains": gains, "x0": FIG4_X0, "xhat0": FIG4_XHAT0, "T": T, "integrator": Integrator(dt=H_5KHZ)}
    print(f"\n4. batch of {len(members)} runs, plant friction Fs, Fc, vs perturbed +-10 % (seed 0), "
          "nominal compensator, 10 s at 5 kHz each")  # fmt: skip
    t0 = time.perf_counter()
    batch = simulate_batch(arm, frictions=members, threads=threads, **kw)
    t_par = time.perf_counter() - t0
    t0 = time.perf_counter()
    simulate_batch(arm, frictions=members, threads=1, **kw)
    t_ser = time.perf_counter() - t0
    ess = batch.steady_state_error
    print(f"   numba, {threads} threads             {t_par:8.3f} s   1x")
    print(f"   numba, 1 thread              {t_ser:8.3f} s   {t_ser / t_par:6.2f}x")
    ideal = t_nb * len(members) / threads
    print(f"   one fig4() run x {len(members)} / {threads} threads {ideal:8.3f} s   {ideal / t_par:6.2f}x"
          "   (the batch at the single run's speed, perfect threads)")  # fmt: skip
    b_py, b_iv = t_py * len(members), t_iv * len(members)
    print(f"   pure-Python twin (estimate)  {b_py:8.1f} s   {b_py / t_par:6.0f}x   (1 run x members)")
    print(f"   solve_ivp (lower bound)      {b_iv:8.1f} s   {b_iv / t_par:6.0f}x"
          "   (the compensated nominal run x members)")  # fmt: skip
    stuck = int(np.argmax(ess > 1e-3)) if np.any(ess > 1e-3) else None
    if stuck is not None:
        budget = 3.0 if args.quick else 20.0
        t_s, z_s, reached = solve_ivp_fig4(T, friction=members[stuck], budget=budget)
        status = (
            "finished" if z_s is not None else f"stopped after {t_s:.1f} s at t = {reached:.3f} s of {T:g} s"
        )
        print(
            f"   solve_ivp on member {stuck} (sticks at {ess[stuck]:.2e} rad): {status} "
            "(the exact sign chatters at v = 0: steps collapse)"
        )
    print(
        f"   results: median |x1(T)| {np.median(ess):.2e} rad, max {ess.max():.2e} rad, "
        f"{int(batch.limit_cycle.sum())} limit cycles, {int(sum(m.at_rest for m in batch.metrics))} at rest"
    )
    print(f"   per run: {t_par / len(members) * 1e3:.2f} ms in parallel, {t_ser / len(members) * 1e3:.2f} ms "
          "in one thread")  # fmt: skip


if __name__ == "__main__":
    main()
