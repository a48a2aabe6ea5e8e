"""Run a sweep: cut its runs into chunks, run them on a scheduler, assemble the table.

:func:`sweep` is the Python entry point of ``frictobs sweep``. The table has one row per run in
run order, whatever the order in which the chunks completed; every run's randomness comes from
(seed, run index) and the members of a batch never interact, so the table is the same bit for
bit for every scheduler and chunk size.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs._validate import as_count, as_positive
from frictobs.errors import InputError
from frictobs.model.friction import FrictionModel
from frictobs.model.plant import Plant, as_plant
from frictobs.model.problem import Gains
from frictobs.sweep.params import apply, nominal_value
from frictobs.sweep.schedulers import check_scheduler, execute
from frictobs.sweep.spec import SweepSpec
from frictobs.sweep.summary import SweepSummary, summarize, within
from frictobs.sweep.task import SweepTask

__all__ = [
    "DEFAULT_CHUNK",
    "DEFAULT_MAX_RUNS",
    "ChunkSpans",
    "SweepResult",
    "chunk_spans",
    "run_chunks",
    "sweep",
]

#: Runs per chunk by default.
DEFAULT_CHUNK = 32
#: The run budget of a sweep by default (``max_runs``, ``--max-runs``): the table of a million
#: runs holds about 200 MB.
DEFAULT_MAX_RUNS = 1_000_000


class ChunkSpans(Sequence):
    """The chunks ``(0, chunk), (chunk, 2 chunk), ...`` covering runs ``0..size-1``, made on
    demand (nothing is stored, however many chunks there are)."""

    def __init__(self, size: int, chunk: int) -> None:
        self.size, self.chunk = int(size), int(chunk)
        self._starts = range(0, self.size, self.chunk)

    def __len__(self) -> int:
        return len(self._starts)

    def __getitem__(self, i):  # type: ignore[override]
        if isinstance(i, slice):
            raise TypeError("ChunkSpans does not slice; iterate it (itertools.islice)")
        a = self._starts[i]
        return (a, min(a + self.chunk, self.size))

    def __iter__(self) -> Iterator[tuple[int, int]]:
        for a in self._starts:
            yield (a, min(a + self.chunk, self.size))

    def __repr__(self) -> str:
        return f"ChunkSpans(size={self.size}, chunk={self.chunk})"


def chunk_spans(size: int, chunk: int) -> ChunkSpans:
    """The chunks ``(0, chunk), (chunk, 2 chunk), ...`` covering ``0..size-1``, lazily."""
    chunk = as_count("chunk", chunk, what="runs per chunk")
    size = as_count("size", size, minimum=0, what="runs")
    return ChunkSpans(size, chunk)


@dataclass(frozen=True, eq=False)
class SweepResult:
    """A sweep's table and summary.

    Attributes
    ----------
    spec : SweepSpec
    columns : dict of str to ndarray
        One entry per run, in run order: ``run``, the parameters, ``verdict``, ``within`` and
        the metrics (units in :data:`frictobs.sweep.task.METRIC_COLUMNS`).
    summary : SweepSummary
    scheduler : str
    chunk : int
        Runs per chunk.
    """

    spec: SweepSpec
    columns: dict
    summary: SweepSummary
    scheduler: str
    chunk: int

    def __len__(self) -> int:
        return len(self.columns["run"])

    def recheck(self) -> list[str]:
        """What does not hold (empty when all does): every run 0..N-1 present once in order,
        ``within`` re-derived from the metrics and the tolerance, and the summary (counts,
        worst runs, margin) re-derived from the table."""
        cols, s = self.columns, self.summary
        failures = []
        if not np.array_equal(cols["run"], np.arange(self.spec.size)):
            failures.append(f"the run column is not 0..{self.spec.size - 1} in order")
            return failures
        if not np.array_equal(cols["within"], within(cols, s.tolerance)):
            failures.append(
                "the within column does not follow from final_window_error, diverged and the tolerance"
            )
        if self.spec.fit is not None:
            band = np.array([self.spec.in_band(i) for i in range(self.spec.size)], dtype=bool)
            if "in_band" not in cols or not np.array_equal(cols["in_band"], band):
                failures.append("the in_band column does not follow from the draws and the fit's band")
        nominal = None if s.margin is None else s.margin.nominal
        again = summarize(
            cols, self.spec.names, s.tolerance, axes=self.spec.axes, nominal=nominal,
            band_level=self.spec.band_level,
        )  # fmt: skip
        if again.to_dict() != s.to_dict():
            failures.append("the summary does not follow from the table")
        return failures

    def to_dict(self, *, runs: bool = True) -> dict[str, Any]:
        """Plain JSON: spec, summary and (``runs``) the table as columns."""
        out: dict[str, Any] = {
            "spec": self.spec.to_dict(),
            "scheduler": self.scheduler,
            "chunk": self.chunk,
            "summary": self.summary.to_dict(),
        }
        if runs:
            out["runs"] = {n: c.tolist() for n, c in self.columns.items()}
        return out


def sweep(
    plant: Plant,
    spec: SweepSpec,
    *,
    gains: Gains,
    model: Plant | None = None,
    compensator: FrictionModel | None = None,
    tolerance: float = 1e-3,
    scheduler: str = "inline",
    chunk: int = DEFAULT_CHUNK,
    workers: int | None = None,
    progress: bool | str = False,
    max_runs: int = DEFAULT_MAX_RUNS,
    **options: Any,
) -> SweepResult:
    """Run every run of ``spec`` against the nominal ``plant`` with ``gains``.

    Parameters
    ----------
    plant : Plant
        The nominal simulated plant; the spec's parameters change it run by run.
    spec : SweepSpec
    gains : Gains
        L, k, N of eq. (10)-(12).
    model : Plant, optional
        The controller's model (default ``plant``).
    compensator : FrictionModel, optional
        The compensator's nominal friction (default the model's, eq. 11).
    tolerance : float
        [rad] on the final-window error (:func:`frictobs.sweep.summary.within`).
    scheduler : str
        ``inline``, ``threads``, ``processes`` or ``tcp://HOST:PORT``
        (:mod:`frictobs.sweep.schedulers`).
    chunk : int
        Runs per chunk (the unit of work of a scheduler).
    workers : int, optional
        Threads or LocalCluster workers (default: the cores).
    progress : bool or str
        Progress of the runs on stderr: True for a tqdm bar when stderr is a terminal, False for
        none, or a mode of :data:`frictobs._progress.MODES` (``"lines"``: plain lines for logs).
    max_runs : int
        The run budget: a spec with more runs is refused before anything is built or run
        (default :data:`DEFAULT_MAX_RUNS`; ``--max-runs``).
    **options
        ``x0``, ``xhat0``, ``T``, ``sampling``, ``integrator``, ``compensation``, ``reference`` of
        :func:`frictobs.simulation.simulate_batch` (with a reference the table has the tracking
        columns of :data:`frictobs.sweep.task.TRACKING_COLUMNS`).

    Raises
    ------
    InputError
        A bad spec, scheduler, chunk or tolerance; more runs than ``max_runs``; a run whose
        parameters make no valid friction model (a grid is checked at its corners, which
        decide it, before anything runs; a Monte Carlo spec on its first chunk).
    """
    if not isinstance(spec, SweepSpec):
        raise InputError(f"spec must be a frictobs.sweep.SweepSpec, received {type(spec).__name__}")
    plant = as_plant("plant", plant)
    check_scheduler(scheduler)
    tolerance = as_positive("tolerance [rad]", tolerance)
    max_runs = as_count("max_runs", max_runs, what="the run budget")
    if spec.size > max_runs:
        shape = " x ".join(str(n) for n in spec.shape)
        raise InputError(
            f"the sweep has {spec.size:.4g} runs ({shape}), beyond the run budget `max_runs` = "
            f"{int(max_runs):.4g}; raise `max_runs` or sweep fewer runs"
        )
    allowed = {"x0", "xhat0", "T", "sampling", "integrator", "compensation", "reference"}
    extra = set(options) - allowed
    if extra:
        raise InputError(f"unknown sweep options {sorted(extra)}; allowed: {sorted(allowed)}")
    model = plant if model is None else model
    if compensator is None:
        compensator = model.friction or plant.friction
    if compensator is None:
        raise InputError(f"no friction model for the compensator: {model.name!r} has none")
    task = SweepTask(
        plant=plant, model=model, compensator=compensator, gains=gains, spec=spec, options=options
    )
    spans = chunk_spans(spec.size, chunk)
    _precheck(task, spans[0])
    parts = run_chunks(task, spans, scheduler=scheduler, workers=workers, progress=progress)
    ordered = [parts[a] for a, _ in spans]
    columns = {n: np.concatenate([p[n] for p in ordered]) for n in ordered[0]}
    columns = _with_within(columns, tolerance)
    if spec.fit is not None:
        columns["in_band"] = np.array([spec.in_band(i) for i in range(spec.size)], dtype=bool)
    nominal = {n: nominal_value(n, plant, compensator) for n in spec.names} if spec.is_grid else None
    summary = summarize(
        columns, spec.names, tolerance, axes=spec.axes, nominal=nominal, band_level=spec.band_level
    )
    return SweepResult(spec=spec, columns=columns, summary=summary, scheduler=scheduler, chunk=int(chunk))


def run_chunks(
    task: Any, spans: ChunkSpans, *, scheduler: str, workers: int | None, progress: bool | str
) -> dict[int, Any]:
    """The result of every chunk of ``spans``, keyed by its first run, computed on ``scheduler``
    (:func:`frictobs.sweep.schedulers.execute`); a chunk computed twice (a lost worker) is kept
    once, the first. ``progress`` (as :func:`sweep`'s) drives a bar of runs on stderr as the
    chunks complete. ``task`` is a :class:`~frictobs.sweep.task.SweepTask` or any task that runs
    its own chunks (:func:`frictobs.sweep.task.run_chunk`)."""
    parts: dict[int, Any] = {}
    shown = None
    if progress is not False:
        from frictobs._progress import bar

        mode = "auto" if progress is True else progress
        shown = bar(spans.size, unit="run", mode=mode, desc=f"frictobs sweep ({scheduler})")

    def on_chunk(a: int, b: int, result: Any) -> None:
        if a in parts:
            return
        parts[a] = result
        if shown is not None:
            shown.update(b - a)

    try:
        execute(task, spans, scheduler=scheduler, on_chunk=on_chunk, workers=workers)
    finally:
        if shown is not None:
            shown.close()
    return parts


def _precheck(task: SweepTask, first: tuple[int, int]) -> None:
    """Refuse a spec with an invalid run before anything runs: a grid's validity conditions
    (Fs >= Fc >= 0, vs > 0, delta >= 1, J > 0) are monotone in every parameter, so the corners
    of the grid decide them; a Monte Carlo spec is checked on its first chunk (a spread is
    always valid; a shifted fit draw that is not raises in its chunk)."""
    spec = task.spec
    if spec.is_grid:
        for corner in itertools.product(*[(a.low, a.high) for a in spec.axes]):
            apply(task.plant, task.compensator, dict(zip(spec.names, corner, strict=True)))
    else:
        task.members(*first)


def _with_within(columns: dict, tolerance: float) -> dict:
    out = {}
    for n, c in columns.items():
        out[n] = c
        if n == "verdict":
            out["within"] = within(columns, tolerance)
    return out
