"""The plants: the paper's arm, seeded random plants, the named synthesis problems, a user's plant.

A design is synthesised once per run and shared by the cases that need it
(:func:`problem_design`); every design gives the same two figures (:func:`design_cases`): its
decay rate ``beta`` and the ratio of the exact decay rate its gains certify to ``beta``.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import PlantFileError
from ..plant import ARM_INERTIA, Plant
from ._model import AccuracyCase, Context, Mode, check_mode

__all__ = [
    "ARM_FV",
    "NOMINAL_K",
    "NOMINAL_L",
    "NOMINAL_N",
    "PAPER_LAMBDA",
    "SYNTHESIS_PROBLEMS",
    "SynthesisProblem",
    "design_cases",
    "plant_cases",
    "problem_design",
    "random_plant",
    "synthesis_problems",
]

#: The paper's lambda for the arm (section V.A) [N m s/rad].
PAPER_LAMBDA = -2.572
#: Viscous coefficient the arm keeps in A, Fv- of Table I [N m s/rad].
ARM_FV = 0.079
#: Nominal gains of Table II.
NOMINAL_K = 98.0
NOMINAL_L = (100.0, 80.0)
NOMINAL_N = (-8.0, -0.9)


# -- designs and their figures -----------------------------------------------------------------
def _memo_design(
    ctx: Context, key: Any, build: Callable[[], tuple[Plant, float]], limits: dict[str, float | None]
):
    """The design of ``build()`` = (plant, lambda) under ``limits``, synthesised once per run for ``key``."""

    def run():
        from ..synthesis import synthesize

        plant, lam = build()
        return synthesize(plant, lam=lam, binding=False, **limits)

    return ctx.memo(key, run)


def _certified_ratio(plant: Plant, lam: float, design) -> float:
    """Exact decay rate the designed gains certify (frequency domain, no solver) / design beta.

    0 when the design fails its own re-check or the gains fail Theorem 1.
    """
    from ..verification import verify

    if not design.verify().passed:
        return 0.0
    v = verify(plant, k=design.k, L=design.L, lam=lam, certificate=False)
    return v.beta_sup / design.beta if v.passed else 0.0


def design_cases(
    prefix: str,
    key: Any,
    build: Callable[[], tuple[Plant, float]],
    limits: dict[str, float | None],
    *,
    reference: float | None,
    rtol: float,
    source: str,
    quick: bool = True,
) -> tuple[AccuracyCase, AccuracyCase]:
    """``<prefix>.beta`` and ``<prefix>.certified`` of one design.

    Parameters
    ----------
    prefix : str
        Name of the cases before ``.beta`` and ``.certified``.
    key : hashable
        Memo key of the design: one synthesis per run for all cases with this key.
    build : callable
        ``build() -> (plant, lambda)``.
    limits : dict
        ``max_pole_radius`` and ``max_k`` of :func:`frictobs.synthesis.synthesize`.
    reference, rtol, source, quick
        Of the ``beta`` case (:class:`~frictobs.bench.AccuracyCase`); ``certified`` is judged
        ``at_least`` 1 (atol 1e-6) and shares ``quick``.
    """

    def design(ctx: Context):
        return _memo_design(ctx, key, build, limits)

    return (
        AccuracyCase(
            f"{prefix}.beta",
            lambda ctx: design(ctx).beta,
            reference,
            rtol=rtol,
            unit="1/s",
            source=source,
            quick=quick,
        ),
        AccuracyCase(
            f"{prefix}.certified",
            lambda ctx: _certified_ratio(*build(), design(ctx)),
            1.0,
            check="at_least",
            atol=1e-6,
            unit="ratio",
            source="exact decay rate of the designed gains (frequency domain, no solver) / beta >= 1",
            quick=quick,
        ),
    )


# -- named synthesis problems ------------------------------------------------------------------
def random_plant(n: int, seed: int) -> tuple[Plant, float]:
    """A seeded random plant of the paper's class with n states, one output, and its lambda.

    A, B, C, E have standard normal entries and lambda is uniform on [-2, 2], all drawn from
    ``numpy.random.default_rng([n, seed])``.
    """
    rng = np.random.default_rng([n, seed])
    plant = Plant(
        A=rng.normal(size=(n, n)),
        B=rng.normal(size=(n, 1)),
        C=rng.normal(size=(1, n)),
        E=rng.normal(size=(1, n)),
        name=f"random n={n} seed={seed}",
    )
    return plant, float(rng.uniform(-2.0, 2.0))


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
        Limits of :func:`frictobs.synthesis.synthesize`.
    reference : float or None
        Supremum of the decay rate when known in closed form [1/s].
    source : str
        Where the reference comes from.
    quick : bool
        Part of the quick mode.
    speed : bool
        Part of the quick speed workload.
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

    def build(self) -> tuple[Plant, float]:
        """(plant, lambda)."""
        if self.seed is None:
            from ..plant import rotating_arm

            return rotating_arm(), PAPER_LAMBDA
        return random_plant(self.n, self.seed)

    @property
    def limits(self) -> dict[str, float | None]:
        return {"max_pole_radius": self.max_pole_radius, "max_k": self.max_k}


def problem_design(ctx: Context, p: SynthesisProblem):
    """The design of a named problem, synthesised once per run (shared by accuracy and speed cases)."""
    return _memo_design(ctx, ("design", p.name), p.build, p.limits)


def _arm_k(K: float, *, quick: bool, speed: bool = False) -> SynthesisProblem:
    ref = K + (PAPER_LAMBDA + ARM_FV) / ARM_INERTIA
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


def _arm_r(r: float, *, quick: bool, speed: bool = False) -> SynthesisProblem:
    return SynthesisProblem(
        name=f"arm.r{r:g}",
        seed=None,
        n=2,
        max_pole_radius=r,
        max_k=1000.0,
        reference=r,
        source=f"pole disk |s| < {r:g}, loose k: supremum = the radius",
        quick=quick,
        speed=speed,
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


#: The fixed problem set. The random plants are the first seeds of :func:`random_plant` (two per n)
#: whose synthesis under |s| < 10, |k| <= 100 is feasible, has no solver failure, and gives the
#: same beta on the direct, dpp and rebuild paths. (Many random plants, most of those with
#: n = 6, make Clarabel fail near the feasibility boundary; their beta then depends on the path
#: and on the machine, which makes it no regression reference.)
SYNTHESIS_PROBLEMS: tuple[SynthesisProblem, ...] = (
    _arm_r(100.0, quick=True, speed=True),
    _arm_k(200.0, quick=True, speed=True),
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
      :func:`frictobs.verification.verify`, no solver) divided by beta, at least 1.

    Parameters
    ----------
    plant : path or Plant
        A plant file (TOML with a friction model) or a :class:`~frictobs.Plant`.
    label : str, optional
        Name in the case names; default the file's stem (or the plant's name).
    max_pole_radius, max_k : float or None
        Limits of the synthesis.

    Raises
    ------
    PlantFileError
        An unreadable plant file, or a plant without a friction model.
    """
    if isinstance(plant, Plant):
        p = plant
        default = p.name
    else:
        from ..plant import load_plant

        p = load_plant(plant)
        default = Path(plant).stem
    if p.friction is None:
        raise PlantFileError(
            f"plant {default!r} has no friction model; `frictobs bench --plant` needs its [friction] table"
        )
    tag = _STEM.sub("_", label if label is not None else default).strip("_") or "plant"
    lam = p.sector_constant
    limits = {"max_pole_radius": max_pole_radius, "max_k": max_k}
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
            lam,
            rtol=1e-4,
            unit="N m s/rad",
            source="closed form eq. (6, 7) of the same model",
        ),
        *design_cases(
            f"plant:{tag}",
            ("plant", tag),
            lambda: (p, lam),
            limits,
            reference=None,
            rtol=3e-3,
            source=f"synthesis under {where}: the baseline's value",
        ),
    )
