"""The problems: the paper's arm, seeded random plants, the named synthesis problems, a user's plant.

A design is synthesised once per run and shared by the cases that need it
(:func:`problem_design`); every design gives the same figures (:func:`design_cases`): its
decay rate ``beta`` and the ratio of the exact decay rate its gains certify to ``beta``.
Problems travel whole (:class:`frictobs.model.problem.Problem`: plant, lambda, limits).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from frictobs.bench._model import AccuracyCase, Context, Mode, check_mode
from frictobs.errors import PlantFileError
from frictobs.model.paper import ARM_FV_IN_A, ARM_INERTIA, PAPER_LAMBDA
from frictobs.model.plant import Plant, as_plant
from frictobs.model.problem import Problem

__all__ = [
    "SYNTHESIS_PROBLEMS",
    "SynthesisProblem",
    "arm_problem",
    "design_cases",
    "flexible_arm",
    "plant_cases",
    "problem_design",
    "random_plant",
    "synthesis_problems",
]


def arm_problem(
    *,
    lam: float = PAPER_LAMBDA,
    max_pole_radius: float | None = None,
    max_k: float | None = None,
    J: float = 1.0,
) -> Problem:
    """The arm (eq. 27) with inertia and friction scaled by ``J`` (the same problem in other units)."""
    from frictobs.model.plant import rotating_arm

    arm = rotating_arm()
    if J != 1.0:  # J and every friction parameter times J: A is unchanged, B / J
        arm = Plant(A=arm.A, B=arm.B / J, C=arm.C, E=arm.E, friction=None, name=f"arm, units x{J:g}")
    return Problem.of(arm, lam=lam * J, max_pole_radius=max_pole_radius, max_k=max_k)


# -- designs and their figures -----------------------------------------------------------------
def _memo_design(ctx: Context, key: Any, build: Callable[[], Problem]):
    """The design of ``build()``, synthesised once per run for ``key``."""

    def run():
        from frictobs.synthesis.observer import synthesize

        return synthesize(build(), binding=False)

    return ctx.memo(key, run)


def _certified_ratio(problem: Problem, design) -> float:
    """Exact decay rate the designed gains certify (frequency domain, no solver) / design beta.

    0 when the design fails its own re-check or the gains fail Theorem 1.
    """
    from frictobs.checks.verification import verify

    if not design.recheck().passed:
        return 0.0
    v = verify(problem, design.gains.with_N(None), certificate=False)  # Theorem 1 alone
    return v.beta_sup / design.beta if v.passed else 0.0


def design_cases(
    prefix: str,
    key: Any,
    build: Callable[[], Problem],
    *,
    reference: float | None,
    rtol: float,
    source: str,
    quick: bool = True,
    check: str = "close",
    max_solves: int | None = None,
) -> tuple[AccuracyCase, ...]:
    """``<prefix>.beta`` and ``<prefix>.certified`` of one design.

    Parameters
    ----------
    prefix : str
        Name of the cases before ``.beta`` and ``.certified``.
    key : hashable
        Memo key of the design: one synthesis per run for all cases with this key.
    build : callable
        ``build() -> Problem``.
    reference, rtol, source, quick, check
        Of the ``beta`` case (:class:`~frictobs.bench.AccuracyCase`); ``certified`` is judged
        ``at_least`` 1 (atol 1e-6) and shares ``quick``.
    max_solves : int, optional
        Also ``<prefix>.solves``: the SDP solves of the synthesis, at most this many (None: the
        baseline's count, within 50 %).
    """

    def design(ctx: Context):
        return _memo_design(ctx, key, build)

    solves = AccuracyCase(
        f"{prefix}.solves",
        lambda ctx: float(design(ctx).stats.solves),
        None if max_solves is None else float(max_solves),
        check="close" if max_solves is None else "at_most",
        rtol=0.5 if max_solves is None else 0.0,
        unit="solves",
        source="SDP solves of the synthesis (search and certificate)"
        + ("" if max_solves is None else f": at most {max_solves}"),
        quick=quick,
    )
    return (
        AccuracyCase(
            f"{prefix}.beta",
            lambda ctx: design(ctx).beta,
            reference,
            check=check,  # type: ignore[arg-type]
            rtol=rtol,
            unit="1/s",
            source=source,
            quick=quick,
        ),
        AccuracyCase(
            f"{prefix}.certified",
            lambda ctx: _certified_ratio(build(), design(ctx)),
            1.0,
            check="at_least",
            atol=1e-6,
            unit="ratio",
            source="exact decay rate of the designed gains (frequency domain, no solver) / beta >= 1",
            quick=quick,
        ),
        solves,
    )


# -- named synthesis problems ------------------------------------------------------------------
def random_plant(n: int, seed: int, *, m: int = 1) -> Problem:
    """A seeded random plant of the paper's class with n states, m outputs, and its lambda.

    A, B, C, E have standard normal entries and lambda is uniform on [-2, 2], all drawn from
    ``numpy.random.default_rng([n, seed])`` (m > 1: ``[n, seed, m]``); no limits.
    """
    rng = np.random.default_rng([n, seed] if m == 1 else [n, seed, m])
    plant = Plant(
        A=rng.normal(size=(n, n)),
        B=rng.normal(size=(n, 1)),
        C=rng.normal(size=(m, n)),
        E=rng.normal(size=(1, n)),
        name=f"random n={n} seed={seed}" + ("" if m == 1 else f" m={m}"),
    )
    return Problem(plant, float(rng.uniform(-2.0, 2.0)))


def flexible_arm(modes: int, seed: int) -> Problem:
    """The arm with ``modes`` lightly damped flexible modes, collocated: n = 2 + 2 modes.

    A motor of the paper's inertia J drives a structure with modal frequencies drawn
    log-uniformly from [5, 60] rad/s, damping ratios from [0.01, 0.05] and modal gains from
    [0.2, 1] / sqrt(J) (``numpy.random.default_rng([modes, seed])``); the encoder reads the
    motor angle y = q + sum b_i eta_i, the friction acts on its velocity E x = y'. Collocation
    makes every such plant one of the class at any size (random dense plants with many states
    almost never are); its slow, lightly damped modes make the LMI hard. lambda = -2.572.
    """
    rng = np.random.default_rng([modes, seed])
    n = 2 + 2 * modes
    A, B = np.zeros((n, n)), np.zeros((n, 1))
    C, E = np.zeros((1, n)), np.zeros((1, n))
    A[0, 1], B[1, 0], C[0, 0], E[0, 1] = 1.0, 1.0 / ARM_INERTIA, 1.0, 1.0
    w = np.sort(np.exp(rng.uniform(np.log(5.0), np.log(60.0), modes)))
    zeta = rng.uniform(0.01, 0.05, modes)
    b = rng.uniform(0.2, 1.0, modes) / np.sqrt(ARM_INERTIA)
    for i in range(modes):
        j = 2 + 2 * i
        A[j, j + 1], A[j + 1, j], A[j + 1, j + 1] = 1.0, -(w[i] ** 2), -2.0 * zeta[i] * w[i]
        B[j + 1, 0], C[0, j], E[0, j + 1] = b[i], b[i], b[i]
    plant = Plant(A=A, B=B, C=C, E=E, name=f"flexible arm, {modes} modes, seed {seed}")
    return Problem(plant, PAPER_LAMBDA)


@dataclass(frozen=True)
class SynthesisProblem:
    """A named synthesis problem: a plant, lambda, the limits and the known supremum if any.

    Attributes
    ----------
    name : str
        ``arm.r100``, ``random.n3s9``, ...
    seed : int or None
        None: the paper's arm; else the seed of :func:`random_plant` with ``n`` states.
    n : int
    max_pole_radius, max_k : float or None
        Limits of :func:`frictobs.synthesis.observer.synthesize`.
    reference : float or None
        Supremum of the decay rate when known in closed form [1/s].
    source : str
        Where the reference comes from.
    quick : bool
        Part of the quick mode.
    speed : bool
        Part of the quick speed workload.
    lam : float
        lambda of the arm problems [N m s/rad].
    """

    name: str
    seed: int | None
    n: int
    max_pole_radius: float | None
    max_k: float | None
    reference: float | None
    source: str
    quick: bool
    speed: bool = False
    lam: float = PAPER_LAMBDA

    def build(self) -> Problem:
        """The problem with its limits."""
        if self.seed is None:
            return arm_problem(lam=self.lam, max_pole_radius=self.max_pole_radius, max_k=self.max_k)
        pr = random_plant(self.n, self.seed)
        return Problem.of(pr.plant, lam=pr.lam, max_pole_radius=self.max_pole_radius, max_k=self.max_k)


def problem_design(ctx: Context, p: SynthesisProblem):
    """The design of a named problem, synthesised once per run (shared by accuracy and speed cases)."""
    return _memo_design(ctx, ("design", p.name), p.build)


def _arm_k(K: float, *, quick: bool, speed: bool = False) -> SynthesisProblem:
    ref = K + (PAPER_LAMBDA + ARM_FV_IN_A) / ARM_INERTIA
    return SynthesisProblem(
        name=f"arm.k{K:g}",
        seed=None,
        n=2,
        max_pole_radius=None,
        max_k=K,
        reference=ref,
        source=f"|k| <= K only: supremum K + (lambda + Fv)/J = {ref:.6g} (closed form of the arm)",
        quick=quick,
        speed=speed,
    )


def _arm_r(r: float, *, quick: bool, speed: bool = False, lam: float = PAPER_LAMBDA) -> SynthesisProblem:
    return SynthesisProblem(
        name=f"arm.r{r:g}" + ("" if lam == PAPER_LAMBDA else f".lam{lam:g}"),
        seed=None,
        n=2,
        max_pole_radius=r,
        max_k=1000.0 if r <= 100 else 1e5,
        reference=r,
        source=f"pole disk |s| < {r:g}, loose k: supremum = the radius",
        quick=quick,
        speed=speed,
        lam=lam,
    )


def _random(n: int, seed: int, *, quick: bool, speed: bool = False) -> SynthesisProblem:
    return SynthesisProblem(
        name=f"random.n{n}s{seed}",
        seed=seed,
        n=n,
        max_pole_radius=10.0,
        max_k=100.0,
        reference=None,
        source="no closed form: the baseline's value",
        quick=quick,
        speed=speed,
    )


#: The fixed problem set: the arm under each kind of limit (the closed forms are references),
#: including the thin disks of radius 1 and 10 and the lambdas 0, 0.5 and -10, and seeded
#: random plants (two per n) whose synthesis under |s| < 10, |k| <= 100 is feasible.
SYNTHESIS_PROBLEMS: tuple[SynthesisProblem, ...] = (
    _arm_r(100.0, quick=True, speed=True),
    _arm_k(200.0, quick=True, speed=True),
    _arm_r(1.0, quick=True),
    _arm_r(10.0, quick=True, lam=-10.0),
    _arm_r(1000.0, quick=True, lam=0.5),
    _arm_r(100.0, quick=False, lam=0.0),
    _arm_r(50.0, quick=False),
    _arm_k(150.0, quick=False),
    _random(2, 2, quick=True),
    _random(3, 9, quick=True),
    _random(4, 4, quick=True, speed=True),
    _random(5, 0, quick=True),
    _random(6, 57, quick=True, speed=True),
    _random(2, 7, quick=False),
    _random(3, 14, quick=False),
    _random(4, 5, quick=False),
    _random(5, 12, quick=False),
)


def synthesis_problems(mode: Mode = "full", *, speed: bool = False) -> tuple[SynthesisProblem, ...]:
    """The named problems of a mode; ``speed=True``: the quick speed workload in quick mode."""
    check_mode(mode)
    if mode == "full":
        return SYNTHESIS_PROBLEMS
    return tuple(p for p in SYNTHESIS_PROBLEMS if (p.speed if speed else p.quick))


# -- user plants -------------------------------------------------------------------------------
_STEM = re.compile(r"[^A-Za-z0-9_-]+")


def plant_cases(
    plant: str | Path | Plant,
    *,
    label: str | None = None,
    max_pole_radius: float | None = 100.0,
    max_k: float | None = 1000.0,
) -> tuple[AccuracyCase, ...]:
    """Accuracy cases for a user's plant: ``plant:<label>.{lambda, lambda_numeric, beta, certified}``.

    * ``lambda``: the closed-form sector constant of the plant's friction model, judged
      against the baseline's value (rtol 1e-6);
    * ``lambda_numeric``: the model-agnostic numeric sector constant, against the closed form;
    * ``beta``: the decay rate synthesised under the limits (defaults of ``frictobs
      synthesize``), against the baseline's value (rtol 3e-3, three bisection tolerances);
    * ``certified``: the exact decay rate of the designed gains (frequency-domain test of
      :func:`frictobs.checks.verification.verify`, no solver) divided by beta, at least 1.

    Raises
    ------
    PlantFileError
        An unreadable plant file, or a plant without a friction model.
    """
    if isinstance(plant, (str, Path)):
        from frictobs.model.plant import load_plant

        p = load_plant(plant)
        default = Path(plant).stem
    else:
        p = as_plant("plant", plant, accepted="a frictobs Plant or a plant file's path")
        default = p.name
    if p.friction is None:
        raise PlantFileError(
            f"plant {default!r} has no friction model; the benchmarks (`plant`) need its [friction] table"
        )
    tag = _STEM.sub("_", label if label is not None else default).strip("_") or "plant"
    problem = Problem.of(p, max_pole_radius=max_pole_radius, max_k=max_k)
    where = "|s| < " + ("none" if max_pole_radius is None else f"{max_pole_radius:g}")
    where += ", |k| <= " + ("none" if max_k is None else f"{max_k:g}")
    return (
        AccuracyCase(
            f"plant:{tag}.lambda",
            lambda ctx: p.sector_constant,
            None,
            rtol=1e-6,
            unit="N m s/rad",
            source="closed form of the plant's friction model: the baseline's value",
        ),
        AccuracyCase(
            f"plant:{tag}.lambda_numeric",
            lambda ctx: p.friction.sector_constant(method="numeric"),
            problem.lam,
            rtol=1e-4,
            unit="N m s/rad",
            source="closed form eq. (6, 7) of the same model",
        ),
        *design_cases(
            f"plant:{tag}",
            ("plant", tag),
            lambda: problem,
            reference=None,
            rtol=3e-3,
            source=f"synthesis under {where}: the baseline's value",
        ),
    )
