"""One chunk of a sweep: runs ``start..stop-1`` through the compiled batch kernel.

:class:`SweepTask` holds everything a worker needs (plant, gains, the controller's model, the
spec, the simulation options); it is small and pickles, so each chunk is a self-contained task
for any scheduler. :func:`run_chunk` returns the chunk's columns of the results table.
"""

from __future__ import annotations

import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs.model.friction import FrictionModel
from frictobs.model.plant import Plant
from frictobs.model.problem import Gains
from frictobs.sweep.params import apply
from frictobs.sweep.spec import SweepSpec

__all__ = [
    "METRIC_COLUMNS",
    "TRACKING_COLUMNS",
    "VERDICTS",
    "CancelledError",
    "SweepTask",
    "run_chunk",
    "verdict",
]

#: Metric columns of the results table, with their units.
METRIC_COLUMNS = {
    "steady_state_error": "rad", "final_window_error": "rad", "settling_time": "s", "at_rest": "-",
    "limit_cycle": "-", "limit_cycle_amplitude": "rad", "limit_cycle_frequency": "Hz", "hunting": "-",
    "hunting_frequency": "Hz", "hunting_amplitude": "rad", "peak_torque": "N m", "diverged": "-",
}  # fmt: skip
#: The further columns of a sweep that follows a reference (``reference`` option).
TRACKING_COLUMNS = {
    "tracking_max_error": "rad", "tracking_rms_error": "rad", "tracking_reversal_error": "rad",
    "tracking_stuck_time": "s",
}  # fmt: skip
#: Verdicts of a run, in order of precedence.
VERDICTS = ("diverged", "limit cycle", "hunting", "at rest", "sliding")


class CancelledError(Exception):
    """The sweep was cancelled while this chunk ran (raised from the progress callback)."""


def verdict(m: Any) -> str:
    """The verdict of one run's :class:`~frictobs.simulation.SimulationMetrics`."""
    if m.diverged:
        return "diverged"
    if m.limit_cycle:
        return "limit cycle"
    if m.hunting.hunting:
        return "hunting"
    return "at rest" if m.at_rest else "sliding"


@dataclass(frozen=True, eq=False)
class SweepTask:
    """A sweep's common set-up, shipped whole to every chunk.

    Attributes
    ----------
    plant : Plant
        The nominal simulated plant (every run starts from it).
    model : Plant
        The controller's model (observer matrices).
    compensator : FrictionModel
        The compensator's nominal friction (eq. 11).
    gains : Gains
    spec : SweepSpec
    options : dict
        Keywords of :func:`frictobs.simulation.simulate_batch` common to every run
        (x0, xhat0, T, sampling, integrator, compensation).
    """

    plant: Plant
    model: Plant
    compensator: FrictionModel
    gains: Gains
    spec: SweepSpec
    options: dict

    def members(self, start: int, stop: int) -> tuple[list[dict[str, float]], list, list, list]:
        """Parameter values, plants, frictions and compensators of runs ``start..stop-1``."""
        values, plants, frictions, comps = [], [], [], []
        for i in range(start, stop):
            v = self.spec.values(i, self.plant.friction)
            p, f, c = apply(self.plant, self.compensator, v)
            values.append(v)
            plants.append(p)
            frictions.append(f)
            comps.append(c)
        return values, plants, frictions, comps


def run_chunk(
    task: SweepTask,
    start: int,
    stop: int,
    *,
    threads: int | None = None,
    cancel: threading.Event | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> dict[str, np.ndarray]:
    """The columns of runs ``start..stop-1`` (``run``, the parameters, the metrics, ``verdict``).

    ``threads`` limits numba's threads (1 in a worker that runs chunks side by side);
    ``cancel``, when set, stops the chunk within one kernel chunk (:class:`CancelledError`).
    A task of another kind (:class:`frictobs.sweep.multi.MultiSweepTask`) runs its own chunk.
    """
    from frictobs.simulation import simulate_batch

    if not isinstance(task, SweepTask):
        return task.run_chunk(start, stop, cancel=cancel)

    values, plants, frictions, comps = task.members(start, stop)

    def tick(done: int, total: int) -> None:
        if cancel is not None and cancel.is_set():
            raise CancelledError("sweep cancelled")
        if progress is not None:
            progress(done, total)

    batch = simulate_batch(
        task.plant, gains=task.gains, model=task.model, plants=plants, frictions=frictions,
        compensators=comps, seeds=[(task.spec.seed, i) for i in range(start, stop)], threads=threads,
        progress=tick, **task.options,
    )  # fmt: skip
    ms = batch.metrics
    nan = float("nan")

    def col(fn: Callable[[Any], Any], dtype: Any = float) -> np.ndarray:
        return np.array([fn(m) for m in ms], dtype=dtype)

    out: dict[str, np.ndarray] = {"run": np.arange(start, stop, dtype=np.int64)}
    for name in task.spec.names:
        out[name] = np.array([v[name] for v in values], dtype=float)
    out.update(
        verdict=np.array([verdict(m) for m in ms], dtype=object),
        steady_state_error=col(lambda m: m.steady_state_error),
        final_window_error=col(lambda m: m.final_window_error),
        settling_time=col(lambda m: nan if m.settling_time is None else m.settling_time),
        at_rest=col(lambda m: m.at_rest, bool),
        limit_cycle=col(lambda m: m.limit_cycle, bool),
        limit_cycle_amplitude=col(lambda m: m.oscillation_amplitude if m.limit_cycle else nan),
        limit_cycle_frequency=col(
            lambda m: 1.0 / m.oscillation_period if m.limit_cycle and m.oscillation_period else nan
        ),
        hunting=col(lambda m: m.hunting.hunting, bool),
        hunting_frequency=col(
            lambda m: m.hunting.frequency if m.hunting.hunting and m.hunting.frequency is not None else nan
        ),
        hunting_amplitude=col(lambda m: m.hunting.amplitude if m.hunting.hunting else nan),
        peak_torque=col(lambda m: m.peak_torque),
        diverged=col(lambda m: m.diverged, bool),
    )
    if task.options.get("reference") is not None:
        tr = [m.tracking for m in ms]
        out.update(
            tracking_max_error=np.array([t.max_error for t in tr]),
            tracking_rms_error=np.array([t.rms_error for t in tr]),
            tracking_reversal_error=np.array(
                [nan if t.reversal_error is None else t.reversal_error for t in tr]
            ),
            tracking_stuck_time=np.array([t.stuck_time for t in tr]),
        )
    return out
