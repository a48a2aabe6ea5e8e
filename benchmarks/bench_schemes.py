"""Hunting of the sampled controller: the ZOH scheme against the implicit scheme (issue 19).

For each design (the arm's default design ``frictobs synthesize --lambda -2.572``, its knee,
Table II's gains and the issue's small servo with ``--max-k 20000 --max-pole-radius 1000``), each
rate (1, 5, 20 kHz) and each scheme, simulates ``--starts`` seeded random starts (position
uniform in [-pi/2, pi/2] rad, velocity uniform in [-1, 1] rad/s, observer at 0) with the
2e4-count encoder for ``--T`` seconds and prints, over the starts: the runs that hunt (frictobs'
verdict in the final window, T / 5), the torque reversals per second in that window (mean and
max), the final error |y(T)| in counts (mean and max) and the peak torque (max). Every number
comes from frictobs' simulator and its metrics; nothing here is a proof.

Usage: python benchmarks/bench_schemes.py [--starts 8] [--T 2] [--designs arm,knee,table2,servo]
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

import frictobs
from frictobs import rotating_arm
from frictobs.model.friction import FrictionModel, StribeckBranch
from frictobs.model.plant import Plant
from frictobs.model.problem import Gains
from frictobs.simulation import Sampling, simulate

COUNTS = 20000
RATES = (1000.0, 5000.0, 20000.0)
SCHEMES = ("zoh", "implicit")


def servo() -> Plant:
    """The issue's servo: J = 2.5e-4 kg m^2, A = [[0, 1], [0, -7.2]], B = [[0], [4000]]."""
    fr = FrictionModel(
        StribeckBranch(Fs=0.080, Fc=0.050, vs=0.02, delta=1.0, form="exp"),
        StribeckBranch(Fs=0.075, Fc=0.046, vs=0.025, delta=1.0, form="exp"),
    )
    return Plant(
        A=[[0.0, 1.0], [0.0, -7.2]], B=[[0.0], [4000.0]], C=[[1.0, 0.0]], E=[[0.0, 1.0]], friction=fr,
        name="servo",
    )  # fmt: skip


def designs(names: list[str]) -> dict[str, tuple[Plant, Gains]]:
    arm = rotating_arm()
    out: dict[str, tuple[Plant, Gains]] = {}
    if "arm" in names:
        out["arm default"] = (arm, frictobs.synthesize(arm, lam=-2.572).gains)
    if "knee" in names:
        d = frictobs.synthesize(arm, lam=-2.572, max_pole_radius=24.1098, max_k=1000.0, poles=[-24.0, -20.0])
        out["arm knee"] = (arm, d.gains)
    if "table2" in names:
        out["arm Table II"] = (arm, Gains.for_plant(arm, k=[98.0], L=[100.0, 80.0], N=[-8.0, -0.9]))
    if "servo" in names:
        p = servo()
        out["servo R=1000"] = (p, frictobs.synthesize(p, max_k=20000.0, max_pole_radius=1000.0).gains)
    return out


def measure(plant: Plant, gains: Gains, rate: float, scheme: str, starts: int, T: float) -> dict[str, float]:
    rng = np.random.default_rng(19)
    q = 2.0 * math.pi / COUNTS
    hunt, rev, err, peak, div = 0, [], [], 0.0, 0
    for _ in range(starts):
        x0 = [rng.uniform(-math.pi / 2, math.pi / 2), rng.uniform(-1.0, 1.0)]
        r = simulate(
            plant, gains=gains, x0=x0, xhat0=[0.0, 0.0], T=T,
            sampling=Sampling(rate=rate, quantize=COUNTS, scheme=scheme),
        )  # fmt: skip
        m = r.metrics
        if m.diverged:
            div += 1
            continue
        hunt += int(m.hunting.hunting)
        rev.append(m.hunting.torque_reversals / m.window)
        err.append(m.steady_state_error / q)
        peak = max(peak, m.peak_torque)
    nan = float("nan")
    return {
        "hunt": hunt, "diverged": div, "rev_mean": float(np.mean(rev)) if rev else nan,
        "rev_max": float(np.max(rev)) if rev else nan, "err_mean": float(np.mean(err)) if err else nan,
        "err_max": float(np.max(err)) if err else nan, "peak": peak,
    }  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--starts", type=int, default=8)
    ap.add_argument("--T", type=float, default=2.0)
    ap.add_argument("--designs", default="arm,knee,table2,servo")
    args = ap.parse_args()
    t0 = time.perf_counter()
    table = designs(args.designs.split(","))
    print(f"{args.starts} seeded starts, T = {args.T:g} s, {COUNTS} counts; final window T/5")
    print(f"{'design':14s} {'rate':>6s} {'scheme':9s} {'hunt':>6s} {'rev/s mean/max':>15s} "
          f"{'|y(T)| counts mean/max':>23s} {'peak u':>8s}")  # fmt: skip
    for name, (plant, gains) in table.items():
        for rate in RATES:
            for scheme in SCHEMES:
                r = measure(plant, gains, rate, scheme, args.starts, args.T)
                hunt = f"{r['hunt']}/{args.starts}" + (f" ({r['diverged']} div)" if r["diverged"] else "")
                print(
                    f"{name:14s} {rate / 1000:5g}k {scheme:9s} {hunt:>6s} "
                    f"{r['rev_mean']:7.1f}/{r['rev_max']:<7.1f} "
                    f"{r['err_mean']:11.3f}/{r['err_max']:<11.3f} {r['peak']:8.4g}"
                )
    print(f"wall time {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
