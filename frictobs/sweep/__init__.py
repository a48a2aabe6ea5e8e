"""Robustness sweeps: a design against friction mismatch and parameter uncertainty, at scale.

A sweep (:class:`SweepSpec`) is a grid of parameter values (``NAME=LO:HI:N`` axes combined as a
product) or Monte Carlo draws (a relative spread, or the covariance of a friction fit), over
the plant's friction (Fs, Fc, vs, Fv, delta, per branch, a common ``scale``), its inertia J,
or the compensator's friction (``comp.NAME``). :func:`sweep` cuts the runs into chunks, runs
each chunk through the compiled batch kernel on a scheduler (in this process, threads, a
Dask LocalCluster or a running Dask cluster) and returns one row per run with its parameters
and metrics (steady-state error, settling time, at rest / limit cycle / hunting with
amplitude and frequency, peak torque), the fraction within a tolerance, the worst runs, and
for a grid the robustness margin. Every run's randomness comes from (seed, run index), so the
table is identical bit for bit for every scheduler and chunk size.

Layout: :mod:`~frictobs.sweep.params` (names and how a value changes a plant),
:mod:`~frictobs.sweep.spec` (the runs), :mod:`~frictobs.sweep.task` (one chunk),
:mod:`~frictobs.sweep.schedulers`, :mod:`~frictobs.sweep.summary` (tolerance, worst runs,
margin), :mod:`~frictobs.sweep.table` (CSV / parquet), :mod:`~frictobs.plotting.sweep`.
"""

from __future__ import annotations

from frictobs.sweep.params import NAMES, apply, nominal_value
from frictobs.sweep.run import DEFAULT_CHUNK, DEFAULT_MAX_RUNS, ChunkSpans, SweepResult, chunk_spans, sweep
from frictobs.sweep.spec import Axis, SweepSpec, parse_axis
from frictobs.sweep.summary import Margin, SweepSummary, margin, summarize, within
from frictobs.sweep.task import METRIC_COLUMNS, VERDICTS, SweepTask, run_chunk

__all__ = [
    "DEFAULT_CHUNK",
    "DEFAULT_MAX_RUNS",
    "METRIC_COLUMNS",
    "NAMES",
    "VERDICTS",
    "Axis",
    "ChunkSpans",
    "Margin",
    "SweepResult",
    "SweepSpec",
    "SweepSummary",
    "SweepTask",
    "apply",
    "chunk_spans",
    "margin",
    "nominal_value",
    "parse_axis",
    "run_chunk",
    "summarize",
    "sweep",
    "within",
]
