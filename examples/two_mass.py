"""A two-mass drive with friction on motor and load: design, feedback, set-valued simulation.

    python examples/two_mass.py [--out DIR]

Steps: the plant (motor and load on a compliant shaft, Stribeck friction on both, both angles
measured); the certified observer with a diagonal multiplier, and the same problem with a scalar
one for comparison; N by pole placement and Theorem 2; the closed loop from a paper-style start
(motor and load displaced, at rest) with and without compensation; a figure in DIR (default: a
new temporary folder); the same start with the controller sampled at 5 kHz and an encoder of
2^14 counts per revolution on both angles, and its figure. Step 7: the same drive with ONE motor
(the usual machine: no torque on the load, ``two_mass_drive(actuated="motor")``,
``examples/two_mass_one_motor.toml``): its design, N through the motor alone, the closed-loop
certificate for the load's friction (proven not certifiable: a stuck load holds the shaft
twisted), and the runs with and without the motor's compensation, continuous and at 5 kHz.
Steps 1-6 are the drive with a torque on both sides (``examples/two_mass.toml``).
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import numpy as np

from frictobs.checks.multi import theorem2_multi
from frictobs.controller.multi import multi_discrete_controller
from frictobs.model.multi import two_mass_drive
from frictobs.plotting.multi import plot_multi
from frictobs.simulation.multi import simulate_multi
from frictobs.synthesis.closed_loop_multi import closed_loop_certificate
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

    # 6. the sampled controller (frictobs.controller.multi) at 5 kHz with an encoder of 2^14 counts
    #    per revolution on both angles: the plant stepped at dt = 2e-5 s with the torque held over
    #    each sample (simulated, not proven: the envelope is proven only for exact measurements)
    counts = 2**14
    sampled = []
    for comp in (True, False):
        r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=10.0, dt=2e-5, rate=5000, quantize=counts,
                           compensation=comp, record_every=10)  # fmt: skip
        sampled.append(r)
        label = "with compensation" if comp else "without compensation"
        c = ", ".join(f"{v:.2f}" for v in r.final_counts)
        print(f"6. 5 kHz, {counts} counts/rev, {label}: final error [{c}] counts (motor, load; simulated)")
        for name, el in zip(("motor", "load"), r.elements, strict=True):
            hunt = "yes" if el.hunting else "no"
            print(f"   {name}: hunting {hunt} ({el.reversals} reversals of the sliding direction in the last "
                  f"{el.window:g} s), peak torque {el.peak_torque:.3g} N m, stuck "
                  f"{el.stuck_time:.2f} s")  # fmt: skip
    ctl = multi_discrete_controller(design, fb, 5000, xh0=XH0)
    same = np.array_equal(ctl.run(sampled[0].sample_y), sampled[0].sample_u)
    print(f"   the controller alone (MultiDiscreteController.run on the run's counts) gives the run's "
          f"torques bit for bit: {same}")  # fmt: skip
    path = out / "two_mass_5khz.png"
    plot_multi(sampled, outputs=("motor angle", "load angle"), elements=("motor", "load"), t_max=4.0,
               path=path)  # fmt: skip
    print(f"   figure: {path}")
    one_motor(out, counts)


def one_motor(out: Path, counts: int) -> None:
    """Step 7: the drive with one motor (module docstring)."""
    plant = two_mass_drive(actuated="motor")
    design = synthesize_multi(plant, decay_fraction=0.5)  # the observer does not see u (eq. 13)
    print(f"7. {plant.name}: the load element has no actuator (u_2 = 0)")
    print(f"   observer at half the rate: beta = {design.beta:.4f} 1/s, alpha = {design.alpha:.2f}, "
          f"re-check {'passed' if design.recheck().passed else 'FAILED'}")  # fmt: skip
    fb = place_multi(plant, POLES)
    print(f"   N by pole placement through the motor alone: N = {np.round(fb.N, 4).tolist()}")
    cert = closed_loop_certificate(plant, fb.N)
    print(f"   closed-loop certificate for the load's friction: {cert.reason}")
    Fs = plant.frictions[1].positive.Fs
    x_eq = np.linalg.solve(plant.A + plant.B @ fb.N, plant.B[:, 1]) * Fs
    print(f"   proven: every x = (A + B N)^-1 B_2 f with |f| <= Fs_2 = {Fs:g} N m is an equilibrium of "
          f"that loop (the load stuck at up to |q2| = {abs(x_eq[2]):.4g} rad, the motor at |q1| = "
          f"{abs(x_eq[0]):.4g} rad, the shaft's torque within the load's stiction)")  # fmt: skip
    runs = []
    for rate in (None, 5000):
        for comp in (True, False):
            kw = {"dt": 1e-4} if rate is None else {"dt": 2e-5, "rate": rate, "quantize": counts}
            r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=10.0, compensation=comp, **kw)
            label = ("continuous" if rate is None else f"5 kHz, {counts} counts/rev") + (
                ", motor compensated" if comp else ", no compensation"
            )
            motor, load = r.elements
            print(f"   {label}: final |y| = [{abs(r.final_output[0]):.4g}, {abs(r.final_output[1]):.4g}] rad "
                  f"(motor, load; simulated), peak motor torque {motor.peak_torque:.3g} N m, load: no "
                  f"actuator, stuck at the end {load.final_stuck}")  # fmt: skip
            if rate is None:
                runs.append(r)
    path = out / "two_mass_one_motor.png"
    plot_multi(runs, outputs=("motor angle", "load angle"), elements=("motor", "load"), t_max=4.0,
               path=path)  # fmt: skip
    print(f"   figure: {path}")


if __name__ == "__main__":
    main()
