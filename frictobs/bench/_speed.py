"""The speed cases: each path timed against its baseline on the same workload, same answers checked."""

from __future__ import annotations

from collections.abc import Callable
from functools import partial
from typing import Any

import numpy as np

from frictobs.bench._model import Context, SpeedCase, SpeedUnit
from frictobs.bench._plants import SYNTHESIS_PROBLEMS, problem_design, synthesis_problems
from frictobs.model.paper import NOMINAL_K, NOMINAL_L, NOMINAL_N, PAPER_LAMBDA
from frictobs.model.plant import Plant
from frictobs.model.problem import Gains, Problem

__all__ = ["speed_cases"]


# -- synthesis ---------------------------------------------------------------------------------
def _beta_agree(a, b) -> str | None:
    if abs(a.beta - b.beta) > 1e-2 * max(a.beta, b.beta):
        return f"beta {a.beta:.6g} (path) and {b.beta:.6g} (baseline) differ by more than 1 %"
    return None


def _synthesis_units(path: str, baseline: str) -> Callable[[Context], list[SpeedUnit]]:
    def units(ctx: Context) -> list[SpeedUnit]:
        from frictobs.synthesis.observer import synthesize
        from frictobs.synthesis.solve import LMICache

        cache = LMICache()

        def call(which: str, pr: Problem) -> Callable[[], Any]:
            kw: dict[str, Any] = (
                {"path": "direct", "cache": cache} if which == "direct+cache" else {"path": which}
            )
            return lambda: synthesize(pr, binding=False, **kw)

        out = []
        for p in synthesis_problems(ctx.mode, speed=True):
            pr = p.build()
            out.append(SpeedUnit(p.name, call(path, pr), call(baseline, pr)))
        return out

    return units


def _solver_units(ctx: Context) -> list[SpeedUnit]:
    """One margin-LMI solve at half the design's decay rate, Clarabel and SCS, same data."""
    from frictobs.synthesis.lmi import initial_coordinates
    from frictobs.synthesis.solve import LMISolver

    names = ("arm.r100", "random.n4s4")
    if ctx.full:
        names += ("arm.k200", "random.n2s2", "random.n5s0")
    out = []
    for p in (q for q in SYNTHESIS_PROBLEMS if q.name in names):
        pr = p.build()
        d = problem_design(ctx, p)
        coords = initial_coordinates(pr)
        beta = 0.5 * d.beta
        solvers = {
            s: LMISolver("margin", coords.structure, path="direct", solver=s) for s in ("CLARABEL", "SCS")
        }

        def solve(s: str, solvers=solvers, beta=beta, coords=coords) -> str:
            solvers[s].solve(coords, beta)
            return solvers[s].last_status

        out.append(SpeedUnit(p.name, lambda solve=solve: solve("CLARABEL"), lambda solve=solve: solve("SCS")))
    return out


def _solver_agree(a: str, b: str) -> str | None:
    ok = ("optimal", "optimal_inaccurate")
    if a not in ok:
        return f"Clarabel returned {a!r} at half the maximal decay rate"
    if b not in ok:
        return f"SCS returned {b!r} at half the maximal decay rate"
    return None


# -- verification ------------------------------------------------------------------------------
def _verification_gains() -> list[tuple[str, Problem, Gains]]:
    from frictobs.model.plant import rotating_arm

    problem = Problem(rotating_arm(), PAPER_LAMBDA)
    l2 = NOMINAL_L[1][0]
    return [
        ("nominal", problem, Gains(L=NOMINAL_L, k=NOMINAL_K)),
        ("l1=97", problem, Gains(L=[[97.0], [l2]], k=NOMINAL_K)),
    ]


def _minimal_observer(problem: Problem, gains: Gains):
    """(M, H) of the observer error system when (M, B, H) is minimal, else None."""
    from frictobs.checks.linsys import siso_minimality

    M, H = problem.error_matrices(gains)
    return (M, H) if siso_minimality(M, problem.plant.B, H).minimal else None


def _grid_theorem1(problem: Problem, gains: Gains, *, points: int = 100_000) -> bool:
    """Theorem 1 by sampling: minimality, Hurwitz M, H B > 0, -H M B > 0, Re T(jw) > 0 on a
    dense grid. Not exact (a dip of Re T between grid points is missed); the baseline."""
    from frictobs.checks.spr import re_transfer

    minimal = _minimal_observer(problem, gains)
    if minimal is None:
        return False
    M, H = minimal
    B = problem.plant.B
    eig = np.linalg.eigvals(M)
    if np.max(eig.real) >= 0:
        return False
    w0 = float(np.max(np.abs(eig)))
    omega = np.concatenate(([0.0], np.geomspace(1e-4 * w0, 1e4 * w0, points)))
    hb = (H @ B).item()
    tail = -(H @ M @ B).item()
    return bool(hb > 0 and tail > 0 and np.all(re_transfer(M, B, H, omega) > 0))


def _sdp_theorem1(problem: Problem, gains: Gains) -> bool:
    """Theorem 1 by an SDP: minimality and a KYP matrix P for the gains (cvxpy + Clarabel: the
    LMI built by cvxpy for each decision, ``path="rebuild"``, as the baseline measured it; the
    store's direct path is the synthesis' business, not this reference's)."""
    from frictobs.synthesis.kyp import fixed_gain_certificate

    if _minimal_observer(problem, gains) is None:
        return False
    return fixed_gain_certificate(problem, gains, 1e-6, path="rebuild") is not None


def _verification_units(baseline: Callable[..., bool]) -> Callable[[Context], list[SpeedUnit]]:
    def units(ctx: Context) -> list[SpeedUnit]:
        from frictobs.checks.verification import theorem1_holds

        return [
            SpeedUnit(
                label,
                lambda pr=pr, g=g: theorem1_holds(pr, g),
                lambda pr=pr, g=g: baseline(pr, g),
            )
            for label, pr, g in _verification_gains()
        ]

    return units


def _same_decision(a: bool, b: bool) -> str | None:
    return None if a == b else f"the decisions differ: {a} (path) and {b} (baseline)"


# -- simulation --------------------------------------------------------------------------------
def _simulation_one_units(ctx: Context) -> list[SpeedUnit]:
    from frictobs.simulation import Integrator, Recording, fig4

    T = 10.0

    def run(backend: str):
        m = fig4(
            compensation=True, T=T, integrator=Integrator(backend=backend), recording=Recording(every=100)
        ).metrics
        return (m.steady_state_error, m.steps)

    return [SpeedUnit(f"fig4 T={T:g}", lambda: run("numba"), lambda: run("python"))]


def _same_metrics(a, b) -> str | None:
    a, b = np.atleast_2d(np.asarray(a, dtype=float)), np.atleast_2d(np.asarray(b, dtype=float))
    if a.shape != b.shape or not np.allclose(a, b, rtol=1e-9, atol=1e-12):
        return "path and baseline simulations differ (steady-state errors or step counts)"
    return None


def _simulation_batch_units(baseline: str) -> Callable[[Context], list[SpeedUnit]]:
    """A batch of perturbed frictions (seeded) against ``baseline``: "loop" or "one thread".

    The loop pays the set-up of :func:`frictobs.simulation.simulate` (matrix exponentials) once
    per member and runs the members one after the other; one thread isolates the gain of the
    parallel threads (about 1 when other processes load the cores, so full mode only).
    """

    def units(ctx: Context) -> list[SpeedUnit]:
        from frictobs.model.paper import FIG4_X0, FIG4_XHAT0
        from frictobs.model.plant import rotating_arm
        from frictobs.simulation import Compensation, Recording, perturbed_frictions, simulate, simulate_batch

        arm = rotating_arm()
        count, T = (32, 5.0) if ctx.full else (16, 5.0)
        frictions = perturbed_frictions(arm.friction, count, spread=0.1, seed=0)
        plants = [Plant(A=arm.A, B=arm.B, C=arm.C, E=arm.E, friction=f, name=arm.name) for f in frictions]
        gains = Gains(L=NOMINAL_L, k=NOMINAL_K, N=NOMINAL_N)
        common = {"x0": FIG4_X0, "xhat0": FIG4_XHAT0, "T": T, "gains": gains}

        def batch(threads: int | None = None):
            b = simulate_batch(arm, frictions=frictions, threads=threads, **common)
            return [(m.steady_state_error, m.steps) for m in b.metrics]

        def loop():
            out = []
            comp = Compensation(model=arm.friction)
            for p in plants:
                m = simulate(p, compensation=comp, recording=Recording(every=1000), **common).metrics
                out.append((m.steady_state_error, m.steps))
            return out

        other = loop if baseline == "loop" else (lambda: batch(1))
        return [SpeedUnit(f"{count} members T={T:g}", batch, other)]

    return units


# -- the cases ---------------------------------------------------------------------------------
def speed_cases() -> list[SpeedCase]:
    """Every speed case, in the order of the report."""
    synthesis = partial(SpeedCase, agree=_beta_agree)
    verification = partial(
        SpeedCase, path="exact decision: PBH + frequency-domain SPR", repeats=(15, 41), agree=_same_decision
    )
    batch = partial(
        SpeedCase, path="simulate_batch: members in parallel threads", repeats=(5, 7), agree=_same_metrics
    )
    return [
        synthesis(
            "synthesis.compile_once",
            path="direct: compiled once, conic data to Clarabel",
            baseline="rebuild: cvxpy problem built at every bisection step",
            units=_synthesis_units("direct", "rebuild"),
            repeats=(5, 7),
        ),
        synthesis(
            "synthesis.dpp",
            path="dpp: compiled once, problem.solve with a Parameter",
            baseline="rebuild",
            units=_synthesis_units("dpp", "rebuild"),
            repeats=(3, 5),
            quick=False,
        ),
        synthesis(
            "synthesis.cache",
            path="direct with an LMICache across syntheses",
            baseline="direct, compiled per synthesis",
            units=_synthesis_units("direct+cache", "direct"),
            repeats=(3, 5),
            quick=False,
        ),
        SpeedCase(
            "synthesis.solver",
            path="Clarabel, one LMI solve at beta/2",
            baseline="SCS (eps 1e-9), same compiled data",
            units=_solver_units,
            repeats=(5, 9),
            agree=_solver_agree,
        ),
        verification(
            "verification.exact_vs_sdp",
            baseline="PBH + KYP LMI feasibility (cvxpy + Clarabel)",
            units=_verification_units(_sdp_theorem1),
        ),
        verification(
            "verification.exact_vs_grid",
            baseline="PBH + Re T(jw) > 0 on 1e5 log-spaced frequencies",
            units=_verification_units(_grid_theorem1),
        ),
        SpeedCase(
            "simulation.one",
            path="numba kernel",
            baseline="the same algorithm in pure Python",
            units=_simulation_one_units,
            repeats=(3, 5),
            agree=_same_metrics,
        ),
        batch(
            "simulation.batch",
            baseline="a loop of simulate() calls (same kernel)",
            units=_simulation_batch_units("loop"),
        ),
        batch(
            "simulation.batch_threads",
            baseline="the same batch in one thread",
            units=_simulation_batch_units("one thread"),
            quick=False,
        ),
    ]
