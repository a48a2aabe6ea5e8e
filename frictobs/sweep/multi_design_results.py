"""The table and summary of a sweep of a given p-element design (:mod:`frictobs.sweep.multi_design`):
:class:`DesignSweepResult` and its :class:`DesignSweepSummary`.

A run's ``status`` says which certificate holds for its frictions: ``covered`` (the design's A,
B, C, E and every lambda_i of the run at or above the design's: the design's own (P, Theta) and
beta, proven),
``re-certified`` (a (P, Theta) of the given gains found at the run's lambdas and re-checked in
numpy: its beta, proven) or ``not certified`` (no certificate found: the solver's answer, not a
proof of failure, unless ``reason`` says it is proven).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs.model.multi import MultiPlant
from frictobs.sweep.multi_results import ElementSummary, element_summaries

__all__ = [
    "COVERED",
    "NOT_CERTIFIED",
    "RECERTIFIED",
    "STATUSES",
    "DesignSweepResult",
    "DesignSweepSummary",
    "design_columns_of",
    "summarize_design_sweep",
]

COVERED = "covered"
RECERTIFIED = "re-certified"
NOT_CERTIFIED = "not certified"
#: The values of the ``status`` column.
STATUSES = (COVERED, RECERTIFIED, NOT_CERTIFIED)
#: Runs named as the worst (the largest final |y_i|, a diverged run first).
WORST = 3


@dataclass(frozen=True)
class DesignSweepSummary:
    """What the table of a sweep of a given design says.

    Attributes
    ----------
    runs : int
        Runs (every run is simulated).
    covered : int
        Runs whose lambdas are all at or above the design's: the design's certificate holds
        (proven), with its beta ``design_beta``.
    recertified : int
        Runs with a lambda below the design's for which a certificate of the given gains was
        found and re-checked in numpy (proven), with betas ``beta_min``..``beta_max`` [1/s]
        (NaN: none).
    not_certified : int
        Runs with no certificate found; ``not_certified_proven`` of them proven to have none
        (M of the run not Hurwitz), the others the solver's answer, not a proof.
    design_beta : float
        The design's certified decay rate [1/s].
    within : int
        Runs that did not diverge and end with max |y_i| <= ``tolerance`` (simulated).
    tolerance : float
        [units of y].
    envelope_proven : int
        Runs whose discrete eq. (15) envelope is proven (a certificate holds, and continuous
        time or exact samples with one plant step per period).
    envelope_respected : bool
        Every run with a proven envelope stayed within it.
    theorem2 : bool
        A + B N is Hurwitz in every run (Theorem 2 with the run's certificate).
    elements : tuple of ElementSummary
        Per element, over all runs.
    hunting : int
        Sampled runs in which some element hunts (0 in continuous time).
    worst : tuple of int
        The runs with the largest final |y_i| (a diverged run first), at most 3.
    """

    runs: int
    covered: int
    recertified: int
    not_certified: int
    not_certified_proven: int
    design_beta: float
    beta_min: float
    beta_max: float
    within: int
    tolerance: float
    envelope_proven: int
    envelope_respected: bool
    theorem2: bool
    elements: tuple[ElementSummary, ...]
    hunting: int
    worst: tuple[int, ...]

    @property
    def designed(self) -> int:
        """Runs with a certificate (covered or re-certified)."""
        return self.covered + self.recertified

    def to_dict(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        out["elements"] = [e.to_dict() for e in self.elements]
        out["worst"] = list(self.worst)
        return out


@dataclass(frozen=True, eq=False)
class DesignSweepResult:
    """A sweep of a given p-element design: its table and summary.

    Attributes
    ----------
    design : MultiDesign
        The design swept (its plant is the nominal one).
    N : (p, n) ndarray
        The state feedback of every run.
    axes : tuple of ElementAxis
        The grid's axes (empty for Monte Carlo draws).
    columns : dict of str to ndarray
        One entry per run (:func:`~frictobs.sweep.multi_design.sweep_multi_design`).
    summary : DesignSweepSummary
    options : dict
        Start, T, dt, rate and quantize of every run.
    draws : MultiDraws or None
        The Monte Carlo law (None for a grid).
    scheduler : str
    chunk : int
    """

    design: Any
    N: np.ndarray
    axes: tuple[Any, ...]
    columns: dict
    summary: DesignSweepSummary
    options: dict
    draws: Any = None
    scheduler: str = "inline"
    chunk: int = 1

    @property
    def plant(self) -> MultiPlant:
        """The nominal plant, the design's."""
        return self.design.plant

    def __len__(self) -> int:
        return len(self.columns["run"])

    @property
    def labels(self) -> tuple[str, ...]:
        """The varied or drawn parameters ``NAME[i]``, the columns after ``run``."""
        return tuple(a.label for a in self.axes) if self.draws is None else self.draws.labels

    def to_dict(self, *, runs: bool = True) -> dict[str, Any]:
        """Plain JSON: plant, the design's lambdas, beta and gains, the axes or draws, options,
        summary and (``runs``) the table as columns."""
        d = self.design
        out: dict[str, Any] = {
            "kind": "p-element design grid" if self.draws is None else "p-element design Monte Carlo",
            "plant": self.plant.name,
            "units": list(self.plant.units),
            "design": {
                "lambdas": d.plant.lambdas.tolist(),
                "beta": d.beta,
                "alpha": d.alpha,
                "multiplier": d.multiplier,
                "L": d.L.tolist(),
                "K": d.K.tolist(),
                "N": self.N.tolist(),
            },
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


def design_columns_of(p: int, labels: list[str], m: int, sampled: tuple | None = None) -> dict[str, list]:
    """The empty columns of a design sweep's table (``sweep_multi_design``'s Returns)."""
    names = ["run", *labels, "status", "reason", *(f"lambda[{i + 1}]" for i in range(p)), "beta", "alpha",
             *(f"theta[{i + 1}]" for i in range(p)), "theorem2", "final_position_error", "envelope_ratio",
             "envelope_proven", "diverged", "within", *(f"final_y[{i + 1}]" for i in range(m))]  # fmt: skip
    for i in range(p):
        names += [f"{k}[{i + 1}]" for k in ("stuck_time", "stick_events", "slip_events", "final_velocity",
                                            "final_stuck")]  # fmt: skip
    if sampled is not None:
        names += [f"hunting[{i + 1}]" for i in range(p)]
        names += [f"reversals_per_second[{i + 1}]" for i in range(p)]
        if sampled[1] is not None:
            names += [f"final_counts[{i + 1}]" for i in range(m)]
    return {n: [] for n in names}


def _worst(cols: dict[str, np.ndarray]) -> tuple[int, ...]:
    err = np.where(cols["diverged"] == 1.0, math.inf, cols["final_position_error"])
    order = np.argsort(-err, kind="stable")[:WORST]
    return tuple(int(cols["run"][j]) for j in order)


def summarize_design_sweep(
    plant: MultiPlant, cols: dict[str, np.ndarray], tolerance: float, design_beta: float
) -> DesignSweepSummary:
    """The summary of a design sweep's table (:class:`DesignSweepSummary`)."""
    status = cols["status"]
    recert = status == RECERTIFIED
    none = status == NOT_CERTIFIED
    beta = cols["beta"][recert]
    proven = cols["envelope_proven"] == 1.0
    sampled = "hunting[1]" in cols
    hunt = [cols[f"hunting[{i + 1}]"] == 1.0 for i in range(plant.p)] if sampled else []
    proven_none = np.array([r.startswith("proven") for r in cols["reason"]], dtype=bool) & none
    everyone = np.ones(len(status), dtype=bool)
    return DesignSweepSummary(
        runs=len(status), covered=int(np.sum(status == COVERED)), recertified=int(np.sum(recert)),
        not_certified=int(np.sum(none)), not_certified_proven=int(np.sum(proven_none)),
        design_beta=float(design_beta),
        beta_min=float(np.min(beta)) if beta.size else math.nan,
        beta_max=float(np.max(beta)) if beta.size else math.nan,
        within=int(np.sum(cols["within"] == 1.0)), tolerance=tolerance,
        envelope_proven=int(np.sum(proven)),
        envelope_respected=bool(np.all(cols["envelope_ratio"][proven] <= 1.0)),
        theorem2=bool(np.all(cols["theorem2"] == 1.0)),
        elements=element_summaries(plant, cols, everyone),
        hunting=int(np.sum(np.any(hunt, axis=0))) if sampled else 0, worst=_worst(cols),
    )  # fmt: skip
