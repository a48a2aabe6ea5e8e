"""A two-mass drive with friction on motor and load: design, feedback, set-valued simulation.

    python examples/two_mass.py [--out DIR]

Steps: the plant (motor and load on a compliant shaft, Stribeck friction on both, both angles
measured); the certified observer with a diagonal multiplier, and the same problem with a scalar
one for comparison; N by pole placement and Theorem 2; the closed loop from a paper-style start
(motor and load displaced, at rest) with and without compensation; a figure in DIR (default: a
new temporary folder).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

from frictobs.checks.multi import theorem2_multi
from frictobs.model.multi import two_mass_drive
from frictobs.plotting.multi import plot_multi
from frictobs.simulation.multi import simulate_multi
from frictobs.synthesis.multi import synthesize_multi
from frictobs.synthesis.multi_feedback import place_multi

POLES = [-10.0, -12.0, -14.0, -16.0]  # closed-loop poles of A + B N [rad/s]
X0 = [-1.57, 0.0, -1.2, 0.0]  # motor and load displaced [rad], at rest
XH0 = [-1.5, 0.0, -1.25, 0.0]  # the observer's start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=None, help="folder for the figure")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="frictobs-two-mass-"))
    out.mkdir(parents=True, exist_ok=True)

    # 1. the plant: x = [motor angle, motor velocity, load angle, load velocity]
    plant = two_mass_drive()
    print(f"1. {plant.name}: n = {plant.n} states, p = {plant.p} friction elements, m = {plant.m} outputs")
    for name, model, lam in zip(("motor", "load"), plant.frictions, plant.lambdas, strict=True):
        br = model.positive
        print(f"   {name}: Stribeck Fs = {br.Fs:g}, Fc = {br.Fc:g} N m, vs = {br.vs:g} rad/s, "
              f"lambda = {lam:g} N m s/rad")  # fmt: skip

    # 2. the observer: the fastest certified decay (pole disk R = 100, |K_ij| <= 1000), diagonal and
    #    scalar multiplier; then the best-conditioned certificate at half that rate for simulation
    for multiplier in ("diagonal", "scalar"):
        d = synthesize_multi(plant, multiplier=multiplier)
        print(f"2. {multiplier} multiplier: beta = {d.beta:.4f} 1/s certified "
              f"(proven bound {d.upper_bound:g} 1/s)")  # fmt: skip
    design = synthesize_multi(plant, decay_fraction=0.5)
    report = design.recheck()
    print(f"   design at half the rate: beta = {design.beta:.4f} 1/s, alpha = {design.alpha:.2f}, "
          f"theta = {design.theta.round(6).tolist()}")  # fmt: skip
    print(f"   re-check of (P, Theta): {'passed' if report.passed else 'FAILED'}")

    # 3. the state feedback for the two inputs (motor and load torque) and Theorem 2
    fb = place_multi(plant, POLES)
    th2 = theorem2_multi(plant, fb.N)
    print(f"3. N by pole placement at {POLES} rad/s (placement error {fb.placement_error:.1e})")
    print(f"   Theorem 2 (A + B N Hurwitz): {'passed' if th2.passed else 'FAILED'}")

    # 4. the closed loop, 10 s at dt = 1e-4 s, with and without compensation
    runs = []
    for comp in (True, False):
        r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=10.0, dt=1e-4, compensation=comp)
        runs.append(r)
        label = "with compensation" if comp else "without compensation"
        print(f"4. {label}: final position error {r.final_position_error:.3g} rad "
              f"(motor {r.final_output[0]:.3g}, load {r.final_output[1]:.3g} rad)")  # fmt: skip
        for name, el in zip(("motor", "load"), r.elements, strict=True):
            print(f"   {name}: stuck {el.stuck_time:.3f} s of {r.t_end:g} s, {el.stick_events} stick and "
                  f"{el.slip_events} slip events, final velocity {el.final_velocity:.2g} rad/s")  # fmt: skip
        print(f"   envelope respected: {r.envelope_respected} (max |e_k| / proven bound = "
              f"{r.envelope_ratio:.4f}; against eq. (15) in continuous time, not proven for the "
              f"scheme: {r.envelope_ratio_continuous:.4f})")  # fmt: skip

    # 5. the figure
    path = out / "two_mass.png"
    plot_multi(runs, outputs=("motor angle", "load angle"), elements=("motor", "load"), t_max=4.0,
               path=path)  # fmt: skip
    print(f"5. figure: {path}")


if __name__ == "__main__":
    main()
