"""Benchmark of the set-valued closed-loop simulation (frictobs.simulation).

Prints, in one run:

1. accuracy: the Fig. 4 steady-state errors with and without compensation, continuous and
   sampled at 5 kHz (with the 2e4-count encoder), and the step convergence without
   compensation;
2. the spurious limit cycle of an explicit (forward Euler, sign(0) = 0) friction step at
   5 kHz next to the implicit step;
3. one 10 s simulation at 5 kHz: compiled kernel, its pure-Python twin and the plain baseline
   (scipy solve_ivp, RK45, on the same closed loop with the exact sign function), as ratios;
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
        ("sampled 5 kHz (ZOH), 2 plant steps/sample", {"sampling": Sampling(rate=5000)}),
        ("sampled 5 kHz, encoder 2e4 counts/rev", {"sampling": Sampling(rate=5000, quantize=2e4)}),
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
    t_nb = best_of(lambda: fig4(integrator=step, T=T), 5 if args.quick else 20)
    T_py = 1.0 if args.quick else T
    py = Integrator(dt=H_5KHZ, backend="python")
    t_py = best_of(lambda: fig4(integrator=py, T=T_py), 1) * T / T_py
    T_iv = T  # the hard part (transient, creeping at v ~ 0) is early: no scaling from a short run
    t_iv, z_iv, _ = solve_ivp_fig4(T_iv)
    scaled = " (scaled from a {:g} s run)"
    print(f"   numba kernel                 {t_nb * 1e3:9.2f} ms   1x      (target < 5 ms)")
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
    print(f"   numba, {threads} threads             {t_par:8.3f} s   1x      (target < 2 s)")
    print(f"   numba, 1 thread              {t_ser:8.3f} s   {t_ser / t_par:6.2f}x")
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
