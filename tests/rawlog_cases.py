"""Seeded per-sample friction logs shaped like a worm drive's EPOS logs (issue 21).

46 constant-velocity runs of 500 rows (23 speeds per side, log-spaced from 5 to 3000 rpm),
each starting with 8-13 rows at standstill (velocity 0); velocity in rpm quantised to whole
rpm (the speed plus AR(1) noise of 0.7 rpm marginal SD); torque in % of a 9.84 mN m nominal
torque, rounded to 0.01 %, the friction of :data:`WORM` at the run's speed plus AR(1) noise
(coefficient :data:`PHI`, marginal SD :data:`TORQUE_SD`); optionally a few hand-edited
samples (a decimal-point slip: the value times 100). Written with numpy and scipy.signal, sharing no
code with frictobs' reader, segmentation or estimator.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.signal import lfilter

NOMINAL = 9.84e-3  # N m
RUNS_PER_SIDE = 23
ROWS = 500
PHI = 0.9
TORQUE_SD = 0.3e-3  # N m, marginal SD of the within-run torque noise
RPM = 2.0 * math.pi / 60.0
#: Branch parameters (Fs, Fc, vs [rad/s], Fv [N m s/rad]) per side, delta = 1, exp form.
WORM = {"positive": (3.0e-3, 2.0e-3, 5.0, 1.0e-5), "negative": (2.8e-3, 1.9e-3, 4.0, 1.2e-5)}


def friction(side: str, speed: np.ndarray) -> np.ndarray:
    """Magnitude of the friction of ``side`` at speeds ``speed`` [rad/s] (eq. 28, delta = 1)."""
    Fs, Fc, vs, Fv = WORM[side]
    return Fc + (Fs - Fc) * np.exp(-speed / vs) + Fv * speed


def true_lambda() -> float:
    """lambda of eq. (5) for delta = 1: min over sides of -(Fs - Fc)/vs + Fv (rho(1) = 1)."""
    return min(-(Fs - Fc) / vs + Fv for Fs, Fc, vs, Fv in WORM.values())


def _ar1(rng: np.random.Generator, n: int, sd: float) -> np.ndarray:
    e = rng.normal(0.0, sd * math.sqrt(1.0 - PHI**2), n)
    e[0] = rng.normal(0.0, sd)  # x[0] in the stationary law, then x[i] = PHI x[i-1] + e[i]
    return lfilter([1.0], [1.0, -PHI], e)


def worm_log(seed: int, *, edited: int = 3) -> dict:
    """One log: rows of (time [s], velocity [rpm], torque [%]), run ids and the truth.

    Returns a dict with ``time``, ``rpm``, ``pct``, ``run`` (row arrays), ``moving`` (rows at
    constant velocity, not standstill), ``speed`` (the true speed of each run [rad/s], signed),
    ``edited_rows`` (row indices of the edited samples).
    """
    rng = np.random.default_rng([21, seed])
    s = np.geomspace(5.0, 3000.0, RUNS_PER_SIDE)
    speeds_rpm = np.concatenate([-s[::-1], s])
    rpm, pct, run, moving = [], [], [], []
    for k, w in enumerate(speeds_rpm):
        still = int(rng.integers(8, 14))
        n = ROWS - still
        v = np.round(w + _ar1(rng, n, 0.7))
        side = "positive" if w > 0 else "negative"
        tau = np.sign(w) * friction(side, np.array([abs(w) * RPM]))[0] + _ar1(rng, n, TORQUE_SD)
        rpm += [np.zeros(still), v]
        pct += [rng.normal(0.0, 2.0, still), np.round(tau / NOMINAL * 100.0, 2)]
        run += [np.full(ROWS, k)]
        moving += [np.zeros(still, bool), np.ones(n, bool)]
    out = {
        "rpm": np.concatenate(rpm),
        "pct": np.concatenate(pct),
        "run": np.concatenate(run),
        "moving": np.concatenate(moving),
        "speed": speeds_rpm * RPM,
    }
    out["time"] = np.arange(out["rpm"].size) * 1e-3
    cand = np.flatnonzero(out["moving"] & (np.abs(out["rpm"]) > 100))
    rows = np.sort(rng.choice(cand, size=edited, replace=False)) if edited else np.array([], int)
    out["pct"][rows] *= 100.0
    out["edited_rows"] = rows
    return out


def write_log(path, log: dict, *, run_column: bool = False) -> None:
    """The log as a CSV with columns ``t_s, vel_rpm, torque_pct`` (and ``run_id``)."""
    head = "t_s,vel_rpm,torque_pct" + (",run_id" if run_column else "")
    lines = [head]
    for j in range(log["rpm"].size):
        row = f"{log['time'][j]:.3f},{int(log['rpm'][j])},{log['pct'][j]:.2f}"
        if run_column:
            row += f",r{int(log['run'][j])}"
        lines.append(row)
    path.write_text("\n".join(lines) + "\n")


def reference_means(log: dict) -> tuple[np.ndarray, np.ndarray]:
    """Per-run (mean velocity [rad/s], mean torque [N m]) over the moving rows, by plain numpy."""
    v = log["rpm"] * RPM
    t = np.round(log["pct"], 2) / 100.0 * NOMINAL
    vm, tm = [], []
    for k in range(2 * RUNS_PER_SIDE):
        m = (log["run"] == k) & log["moving"]
        vm.append(v[m].mean())
        tm.append(t[m].mean())
    return np.array(vm), np.array(tm)
