"""The table and summary of a sweep of a plant with p friction elements (:mod:`frictobs.sweep.multi`):
:class:`MultiSweepResult`, its :class:`MultiSweepSummary` and one :class:`ElementSummary` per
element."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs.model.multi import MultiPlant

__all__ = [
    "ElementSummary",
    "MultiSweepResult",
    "MultiSweepSummary",
    "columns_of",
    "element_summaries",
    "summarize_multi",
    "table_of",
]


@dataclass(frozen=True)
class ElementSummary:
    """One element over the runs that were designed and simulated.

    Attributes
    ----------
    element : int
        1-based index.
    units : str
        Its system of units ("rotary": N m s/rad, rad/s; "linear": N s/m, m/s).
    lambda_min, lambda_max : float
        Its lambda_i over all runs [N m s/rad].
    stuck_at_end : int
        Simulated runs in which it is stuck at the end.
    stuck_time_max : float
        The longest time it was stuck in a run [s] (NaN: no run simulated).
    stick_events_max, slip_events_max : int
        The most slip -> stick and stick -> slip transitions in a run.
    """

    element: int
    units: str
    lambda_min: float
    lambda_max: float
    stuck_at_end: int
    stuck_time_max: float
    stick_events_max: int
    slip_events_max: int

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


@dataclass(frozen=True)
class MultiSweepSummary:
    """What the table of a p-element sweep says.

    Attributes
    ----------
    runs, designed : int
        Runs, and runs with a certified design (re-checked).
    no_design : int
        Runs for which the solver certified no rate (not a proof that none exists).
    beta_min, beta_max : float
        The certified decay rates over the designed runs [1/s] (proven, each re-checked).
    within : int
        Simulated runs that did not diverge and end with max |y_i| <= ``tolerance``.
    tolerance : float
        [units of y].
    envelope_respected : bool
        Every simulated run stayed within its discrete eq. (15) envelope (proven for the run
        when ``envelope_proven``; otherwise measured).
    elements : tuple of ElementSummary
        Per element.
    hunting : int
        Sampled runs in which some element hunts (0 for continuous-time runs).
    envelope_proven : bool
        The envelope is proven for every simulated run (continuous-time runs; sampled ones with
        exact measurements and one plant step per period).
    """

    runs: int
    designed: int
    no_design: int
    beta_min: float
    beta_max: float
    within: int
    tolerance: float
    envelope_respected: bool
    elements: tuple[ElementSummary, ...]
    hunting: int = 0
    envelope_proven: bool = True

    def to_dict(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        out["elements"] = [e.to_dict() for e in self.elements]
        return out


@dataclass(frozen=True, eq=False)
class MultiSweepResult:
    """A p-element sweep's table and summary.

    Attributes
    ----------
    plant : MultiPlant
        The nominal plant.
    axes : tuple of ElementAxis
        The grid's axes (empty for Monte Carlo draws).
    columns : dict of str to ndarray
        One entry per run, in run order (:func:`~frictobs.sweep.multi.sweep_multi`).
    summary : MultiSweepSummary
    options : dict
        The limits, multiplier, decay fraction, poles, start, T and dt of every run.
    draws : MultiDraws or None
        The Monte Carlo law, seed and nominal values (:mod:`frictobs.sweep.multi_draws`); None
        for a grid.
    scheduler : str
        Where the chunks ran.
    chunk : int
        Runs per chunk.
    """

    plant: MultiPlant
    axes: tuple[Any, ...]
    columns: dict
    summary: MultiSweepSummary
    options: dict
    draws: Any = None
    scheduler: str = "inline"
    chunk: int = 1

    def __len__(self) -> int:
        return len(self.columns["run"])

    @property
    def labels(self) -> tuple[str, ...]:
        """The varied or drawn parameters ``NAME[i]``, the columns after ``run``."""
        return tuple(a.label for a in self.axes) if self.draws is None else self.draws.labels

    def to_dict(self, *, runs: bool = True) -> dict[str, Any]:
        """Plain JSON: the plant's name and units per element, the axes (a grid) or the draws'
        law, seed and nominal values (Monte Carlo), options, summary and (``runs``) the table as
        columns."""
        out: dict[str, Any] = {
            "kind": "p-element grid" if self.draws is None else "p-element Monte Carlo",
            "plant": self.plant.name,
            "units": list(self.plant.units),
            "axes": [a.to_dict() for a in self.axes],
            "monte_carlo": None if self.draws is None else self.draws.to_dict(),
            "scheduler": self.scheduler,
            "chunk": self.chunk,
            "options": self.options,
            "summary": self.summary.to_dict(),
        }
        if runs:
            out["runs"] = {n: c.tolist() for n, c in self.columns.items()}
        return out


def table_of(rows: list, cols: dict[str, list]) -> dict[str, np.ndarray]:
    """The columns ``cols`` (names, empty lists) filled from the runs' rows: ``status`` and
    ``reason`` as text, ``run`` as integers, the rest as floats (NaN, or "" for a reason, where a
    row lacks the column)."""
    for row in rows:
        for name, col in cols.items():
            col.append(row.get(name, "" if name == "reason" else math.nan))
    out = {}
    for name, col in cols.items():
        if name in ("status", "reason"):
            out[name] = np.array(col, dtype=object)
        elif name == "run":
            out[name] = np.array(col, dtype=np.int64)
        else:
            out[name] = np.array(col, dtype=float)
    return out


def columns_of(p: int, labels: list[str], m: int = 0, sampled: tuple | None = None) -> dict[str, list]:
    """The empty columns of a table (:func:`~frictobs.sweep.multi.sweep_multi`'s Returns)."""
    names = ["run", *labels, "status", "reason", *(f"lambda[{i + 1}]" for i in range(p)), "beta", "alpha",
             "upper_bound", *(f"theta[{i + 1}]" for i in range(p)), "theorem2", "final_position_error",
             "envelope_ratio", "diverged", "within", *(f"final_y[{i + 1}]" for i in range(m))]  # fmt: skip
    for i in range(p):
        names += [f"{k}[{i + 1}]" for k in ("stuck_time", "stick_events", "slip_events", "final_velocity",
                                            "final_stuck")]  # fmt: skip
    if sampled is not None:
        names += ["envelope_proven", *(f"hunting[{i + 1}]" for i in range(p)),
                  *(f"reversals_per_second[{i + 1}]" for i in range(p))]  # fmt: skip
        if sampled[1] is not None:
            names += [f"final_counts[{i + 1}]" for i in range(m)]
    return {n: [] for n in names}


def summarize_multi(plant: MultiPlant, cols: dict[str, np.ndarray], tolerance: float) -> MultiSweepSummary:
    """The summary of a table (:class:`MultiSweepSummary`)."""
    designed = cols["status"] == "designed"
    sampled = "envelope_proven" in cols
    hunt = [cols[f"hunting[{i + 1}]"][designed] == 1.0 for i in range(plant.p)] if sampled else []
    hunting = int(np.sum(np.any(hunt, axis=0))) if sampled and designed.any() else 0
    proven = bool(np.all(cols["envelope_proven"][designed] == 1.0)) if sampled else True
    beta = cols["beta"][designed]
    elements = element_summaries(plant, cols, designed)
    return MultiSweepSummary(
        runs=len(cols["run"]), designed=int(np.sum(designed)), no_design=int(np.sum(~designed)),
        beta_min=float(np.min(beta)) if beta.size else math.nan,
        beta_max=float(np.max(beta)) if beta.size else math.nan,
        within=int(np.sum(cols["within"][designed] == 1.0)), tolerance=tolerance,
        envelope_respected=bool(np.all(cols["envelope_ratio"][designed] <= 1.0)), elements=elements,
        hunting=hunting, envelope_proven=proven,
    )  # fmt: skip


def element_summaries(
    plant: MultiPlant, cols: dict[str, np.ndarray], simulated: np.ndarray
) -> tuple[ElementSummary, ...]:
    """One :class:`ElementSummary` per element: lambda over all runs, stick and slip over the
    ``simulated`` runs (a boolean mask)."""
    elements = []
    for i in range(plant.p):
        k = f"[{i + 1}]"
        lam = cols["lambda" + k]
        stuck = cols["stuck_time" + k][simulated]
        elements.append(
            ElementSummary(
                element=i + 1,
                units=plant.units[i],
                lambda_min=float(np.min(lam)),
                lambda_max=float(np.max(lam)),
                stuck_at_end=int(np.sum(cols["final_stuck" + k][simulated] == 1.0)),
                stuck_time_max=float(np.max(stuck)) if stuck.size else math.nan,
                stick_events_max=int(np.max(cols["stick_events" + k][simulated], initial=0)),
                slip_events_max=int(np.max(cols["slip_events" + k][simulated], initial=0)),
            )
        )
    return tuple(elements)
