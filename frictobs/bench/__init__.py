"""Regression benchmarks: accuracy against the paper and speed against baselines (``frictobs bench``).

Two kinds of cases, each with a dotted name whose first part is its group:

* **Accuracy cases** compute one figure and judge it against a reference with a tolerance
  (:class:`AccuracyCase`). The reference is either known in the run (a number of the paper,
  a closed form, an independent exact test), or, for figures that have no closed form (the
  decay rates of the seeded random plants, a user's plant), the value recorded in a
  baseline file: such a figure is ``recorded`` by a run and judged by :func:`compare`.
  A check is ``close`` (``|value - ref| <= atol + rtol |ref|``), ``at_most``
  (``value <= ref + tol``) or ``at_least`` (``value >= ref - tol``).
* **Speed cases** time a path and its baseline on the same workload in the same process,
  interleaved (unit by unit, alternating which of the two goes first), after one warm-up
  call of each (:class:`SpeedCase`). The figure is the ratio ``median baseline time / median
  path time`` over the repeats: a speed-up, larger is faster, never an absolute time. Both
  sides must give the same answer (checked on every unit); a disagreement is an error.

:func:`run_cases` runs a selection (:func:`cases`, ``mode="quick"`` for CI or ``"full"``)
into a :class:`BenchReport`; :func:`compare` judges a report against a baseline report
(a JSON file written by ``frictobs bench --out``): it fails when an accuracy figure leaves its
tolerance, when a speed ratio falls below the baseline's ratio divided by ``ratio_factor``
(default :data:`DEFAULT_RATIO_FACTOR` = 3, wide enough for the noise of a shared two-core
machine, where same-run ratios scatter by tens of per cent, and narrow enough to catch a path
that lost its advantage), when a case errs, or when a baseline case did not run.

:func:`plant_cases` turns a user's plant file into accuracy cases (its lambda, the decay rate
synthesised under fixed limits, and the exact re-verification of the designed gains), so a
lab can keep its design under regression in its own CI.

Adding a case: write a function ``ctx -> float`` (accuracy; use ``ctx.memo`` to share an
expensive computation between figures) or ``ctx -> list[SpeedUnit]`` (speed), wrap it in an
:class:`AccuracyCase` or :class:`SpeedCase` with a reference, a tolerance and the source of
the reference, and append it to the list of its group (``_accuracy.py``, ``_speed.py``; the
registry of ``_run.py`` joins them in the order of the report). Then regenerate the baseline
with ``frictobs bench --quick --out benchmarks/baseline.json``.

The modules, one concept each: ``_model`` (context, cases, judging a figure), ``_timing``
(interleaved timing, BLAS threads), ``_plants`` (the arm, random plants, named synthesis
problems, user plants), ``_accuracy`` and ``_speed`` (the built-in cases), ``_results``
(results, report, JSON), ``_run`` (registry, selection, running), ``_compare`` (baseline
comparison, table).
"""

from frictobs.bench._compare import Comparison, ComparisonRow, compare, format_report
from frictobs.bench._model import (
    DEFAULT_RATIO_FACTOR,
    FORMAT_VERSION,
    MODES,
    AccuracyCase,
    Context,
    SpeedCase,
    SpeedUnit,
    within,
)
from frictobs.bench._plants import (
    SYNTHESIS_PROBLEMS,
    SynthesisProblem,
    flexible_arm,
    plant_cases,
    random_plant,
    synthesis_problems,
)
from frictobs.bench._results import AccuracyResult, BenchReport, SpeedResult, load_report
from frictobs.bench._run import all_case_names, cases, run_cases, select_cases
from frictobs.bench._timing import Timings, single_threaded_blas, time_interleaved

__all__ = [
    "DEFAULT_RATIO_FACTOR",
    "FORMAT_VERSION",
    "MODES",
    "SYNTHESIS_PROBLEMS",
    "AccuracyCase",
    "AccuracyResult",
    "BenchReport",
    "Comparison",
    "ComparisonRow",
    "Context",
    "SpeedCase",
    "SpeedResult",
    "SpeedUnit",
    "SynthesisProblem",
    "Timings",
    "all_case_names",
    "cases",
    "compare",
    "flexible_arm",
    "format_report",
    "load_report",
    "plant_cases",
    "random_plant",
    "run_cases",
    "select_cases",
    "single_threaded_blas",
    "synthesis_problems",
    "time_interleaved",
    "within",
]
