"""From measured friction to a C header: fit -> plant file -> synthesize -> verify -> simulate
at 5 kHz -> export, each step printing what it shows.

    python examples/walkthrough.py [--out DIR]

DIR (default: a new temporary folder) receives the plant file, the design, the exported C
header and controller JSON, and the figures.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

import frictobs
from frictobs.analysis.sampled import sampled_check
from frictobs.checks.verification import verify
from frictobs.controller.discrete import discrete_controller
from frictobs.identification import fit_friction, read_friction_csv
from frictobs.io.c_header import c_header
from frictobs.io.export import controller_json, load_controller
from frictobs.plotting.certificate import plot_design
from frictobs.simulation import Sampling, simulate_design
from frictobs.synthesis.observer import synthesize

HERE = Path(__file__).resolve().parent
RATE = 5000.0  # the paper's dSPACE rate [Hz]
COUNTS = 20000  # the paper's encoder [counts per revolution]

MAIN_C = """#include <stdio.h>
#include "frictobs_controller.h"
int main(void)
{
    frictobs_state s;
    double y;
    frictobs_reset(&s);
    while (scanf("%lf", &y) == 1) printf("%.17g\\n", frictobs_step(&s, y));
    return 0;
}
"""


def _fmt(x: np.ndarray) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in np.ravel(x)) + "]"


def step(title: str) -> None:
    print(f"\n== {title}")


def main(out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)

    step("1. fit the friction of eq. (28)-(30) to constant-velocity data (eq. 31)")
    data = read_friction_csv(HERE / "arm_friction.csv")
    fit = fit_friction(data.velocity, data.torque, source=data.source)
    for name, br in (("g+", fit.positive), ("g-", fit.negative)):
        print(
            f"   {name}: Fs = {br.value('Fs'):.4f}, Fc = {br.value('Fc'):.4f} N m, "
            f"vs = {br.value('vs'):.4f} rad/s, Fv = {br.value('Fv'):.4f} N m s/rad"
        )
    lam, se = fit.plant_sector_constant
    print(f"   lambda (friction element) = {lam:.4f} +/- {se:.2g} N m s/rad; identified: {fit.identifiable}")

    step("2. the plant file (eq. 27 with the fitted friction)")
    plant_file = out / "arm_fitted.toml"
    plant_file.write_text(fit.plant_toml(), encoding="utf-8")
    plant = frictobs.load_plant(plant_file)
    print(f"   wrote {plant_file.name}: n = {plant.n}, m = {plant.m}, A[1, 1] = {plant.A[1, 1]:.5g} 1/s")

    step("3. synthesize L, k (largest certified decay rate) and N (Theorems 1, 2)")
    design = synthesize(plant, max_pole_radius=50.0, decay_fraction=0.9)
    (out / "design.json").write_text(design.to_json(), encoding="utf-8")
    print(
        f"   beta = {design.beta:.6g} 1/s, alpha = {design.alpha:.4g} (eq. 15), binds: {design.binding.value}"
    )
    print(f"   k = {_fmt(design.k)}, L = {_fmt(design.L)}, N = {_fmt(design.N)}")
    print(f"   numpy re-check of the certificate: {'passed' if design.recheck().passed else 'FAILED'}")
    plot_design(design, path=out / "certificate.png")
    print("   wrote certificate.png (Re T(jw), Re T(jw - beta), poles of M and A + B N)")

    step("4. verify the gains exactly, without the solver")
    v = verify(plant, k=design.k, L=design.L, N=design.N, certificate=False)
    print(
        f"   Theorem 1: {v.theorem1}, Theorem 2: {v.theorem2}; the gains certify beta < {v.beta_sup:.6g} 1/s"
    )

    step(f"5. the design sampled at {RATE:g} Hz, then simulated with a {COUNTS}-count encoder")
    check = sampled_check(design.problem, design.gains, rate=RATE)
    print(f"   sampled-data check: {check.verdict}: {check.describe()}")
    r = simulate_design(design, sampling=Sampling(rate=RATE, quantize=COUNTS), T=2.0)
    m = r.metrics
    print(
        f"   steady-state error {m.steady_state_error:.3g} rad after {r.setup.T:g} s ({r.t.size} samples); "
        f"hunting: {m.hunting.hunting}"
    )

    step("6. export the controller: JSON and a C99 header, checked against the simulation")
    ctl = discrete_controller(design, RATE, xh0=r.setup.xhat0)  # the observer start (not xh of sample 0)
    (out / "controller.json").write_text(controller_json(design, ctl), encoding="utf-8")
    reloaded = load_controller(out / "controller.json")
    ys = r.y_meas[:, 0]
    u_py = reloaded.run(ys)
    same = np.array_equal(u_py, r.u)
    print(f"   controller.json re-loaded and stepped: bit for bit the simulator's torques: {same}")
    header = out / "frictobs_controller.h"
    header.write_text(c_header(ctl), encoding="utf-8")
    print(f"   wrote {header.name} ({header.stat().st_size} bytes)")
    cc = shutil.which("cc")
    if cc is None:
        print("   no C compiler (cc) here: the header was not compiled")
        return
    (out / "main.c").write_text(MAIN_C, encoding="utf-8")
    cmd = [cc, "-std=c99", "-Wall", "-Werror", "-O2", "main.c", "-o", "controller", "-lm"]
    subprocess.run(cmd, cwd=out, check=True)
    feed = "\n".join(f"{y:.17g}" for y in ys) + "\n"
    res = subprocess.run([str(out / "controller")], input=feed, capture_output=True, text=True, check=True)
    u_c = np.array([float(s) for s in res.stdout.split()])
    rel = float(np.max(np.abs(u_c - r.u) / np.maximum(np.abs(r.u), 1e-300)))
    print(
        f"   {' '.join(cmd[:-4])} ...: {u_c.size} samples, max relative difference to the simulator {rel:.3g}"
    )


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--out", type=Path, default=None, help="folder for the files (default: a new temporary one)"
    )
    args = parser.parse_args()
    folder = args.out if args.out is not None else Path(tempfile.mkdtemp(prefix="frictobs-walkthrough-"))
    main(folder)
    print(f"\nfiles in {folder}")
