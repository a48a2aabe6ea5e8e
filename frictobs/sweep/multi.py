"""Sweeps of a plant with p friction elements: a parameter of one element varied, a design per run.

A grid (:func:`sweep_multi`) is the product of axes ``NAME[i]=LO:HI:N`` (:func:`parse_element_axis`),
run j being the j-th point in C order (the last axis fastest), with i the element (1-based, the
order of B's columns and of the plant file's ``[[friction]]`` tables) and NAME

* a friction parameter of element i, ``Fs``, ``Fc``, ``vs``, ``Fv`` or ``delta`` (both branches),
  ``Fs+`` ... (one branch), or ``scale`` (Fs and Fc together, 1 nominal), as in the p = 1 sweep
  (:mod:`frictobs.sweep.params`), in the element's units;
* ``lambda``: the element's sector constant lambda_i itself (at most its model's, eq. 5);
* ``J``: the inertia element i sees, ``J_i = 1 / (E_i B_i)``: the rows of A and B that column i
  of B drives are scaled by ``J_i0 / J_i`` (for the two-mass drive, exactly the drive with that
  motor or load inertia), refused when another element drives one of those rows too.

Without ``lambda[i]`` the run's lambda_i is its varied model's closed form (eq. 5) when the
nominal lambda_i is the nominal model's; a lambda_i given below the model's is kept.

Each run is a new plant, so a new design: :func:`~frictobs.synthesis.multi.synthesize_multi`
under the limits (proven: its beta, the (P, Theta) re-checked in numpy, the closed-form bound),
N by :func:`~frictobs.synthesis.multi_feedback.place_multi` at ``poles`` (Theorem 2 re-checked),
and the closed loop with compensation from ``x0``, ``xh0`` by
:func:`~frictobs.simulation.multi.simulate_multi` (continuous-time plant and observer, backward
Euler; simulated: the final position error, stick and slip per element, and the discrete eq. (15)
envelope, proven for the scheme, checked along the run). A run whose design the solver cannot
certify is kept in the table with status ``no design`` and the reason (not a proof that none
exists); it is not simulated.

With ``rate`` (and ``quantize``) every run's controller is the sampled one of
:mod:`frictobs.controller.multi` at that rate (the implicit scheme) with the encoders of
``quantize`` counts per revolution on every output, as ``simulate --plant FILE --rate R
--quantize Q``: the plant steps at the largest step <= ``dt`` that makes the period a whole
number of steps. The table then also has, per element, ``hunting[i]`` (its sliding direction
keeps reversing in the final window) and ``reversals_per_second[i]``, and per output
``final_counts[i]`` (|y_i(T)| in encoder counts; with ``quantize``), all simulated; the
discrete eq. (15) envelope is proven only for a run sampled with exact measurements and one
plant step per period (``envelope_proven``), and is otherwise a measurement.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from frictobs._validate import as_count, as_finite, as_positive, as_vector
from frictobs.errors import FrictobsError, InfeasibleError, InputError
from frictobs.model.multi import MultiPlant
from frictobs.sweep.params import BRANCH_PARAMETERS, _friction

__all__ = [
    "ELEMENT_NAMES",
    "ElementAxis",
    "ElementSummary",
    "MultiSweepResult",
    "MultiSweepSummary",
    "MultiSweepTask",
    "parse_element_axis",
    "sweep_multi",
    "vary_elements",
]

#: The names a p-element sweep varies, each with an element index: NAME[i].
ELEMENT_NAMES = (
    *BRANCH_PARAMETERS,
    *(p + s for p in BRANCH_PARAMETERS for s in ("+", "-")),
    "scale",
    "lambda",
    "J",
)
_AXIS = re.compile(r"^\s*([^=\[\s]+)\s*\[\s*([^\]]*)\]\s*=\s*([^:]+):([^:]+):([^:]+)\s*$")
_NAMES_TEXT = (
    "Fs, Fc, vs, Fv, delta (both branches), Fs+, Fs- ... (one branch), scale (Fs and Fc together), "
    "lambda (the element's lambda_i) or J (the inertia it sees)"
)


@dataclass(frozen=True)
class ElementAxis:
    """One grid axis: ``count`` values of parameter ``name`` of element ``element`` (1-based) from
    ``low`` to ``high``, in the element's units (module docstring)."""

    name: str
    element: int
    low: float
    high: float
    count: int

    def __post_init__(self) -> None:
        if self.name not in ELEMENT_NAMES:
            raise InputError(
                f"unknown sweep parameter {self.name!r} of a friction element; use one of {_NAMES_TEXT}, "
                "with the element's index in brackets, e.g. Fs[2]=0.5:0.7:3"
            )
        element = as_count(f"{self.name}: the element index", self.element, what="1-based")
        object.__setattr__(self, "element", element)
        for what in ("low", "high"):
            object.__setattr__(self, what, as_finite(f"{self.label}: {what}", getattr(self, what)))
        object.__setattr__(self, "count", as_count(f"{self.label}: the number of values N", self.count))
        if self.low > self.high:
            raise InputError(
                f"{self.label}: LO = {self.low:g} is above HI = {self.high:g}; write "
                f"{self.label}=LO:HI:N with LO <= HI"
            )
        if self.count == 1 and self.low != self.high:
            raise InputError(
                f"{self.label}: one value (N = 1) needs LO = HI, received {self.low:g}:{self.high:g}"
            )

    @property
    def label(self) -> str:
        """``NAME[i]``, the column of the results table."""
        return f"{self.name}[{self.element}]"

    @property
    def values(self) -> np.ndarray:
        """The axis values (``numpy.linspace``)."""
        return np.linspace(self.low, self.high, self.count)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "element": self.element, "low": self.low, "high": self.high,
                "count": self.count}  # fmt: skip


def parse_element_axis(text: str) -> ElementAxis:
    """An :class:`ElementAxis` from ``NAME[i]=LO:HI:N`` (``Fs[2]=0.5:0.7:3``)."""
    m = _AXIS.match(text) if isinstance(text, str) else None
    if m is None:
        raise InputError(
            f"`axes`: a plant with several friction elements takes axes NAME[i]=LO:HI:N, i the element "
            f"(1-based, e.g. Fs[2]=0.5:0.7:3), received {text!r}"
        )
    name, index, lo, hi, n = m.groups()
    if name not in ELEMENT_NAMES:
        raise InputError(f"`axes`: {text!r}: unknown parameter {name!r}; use one of {_NAMES_TEXT}")
    if not re.fullmatch(r"\s*\d+\s*", index) or int(index) < 1:
        raise InputError(
            f"`axes`: {text!r}: the element index must be a whole number >= 1 (1-based, in the order of "
            f"B's columns), received {index.strip()!r}"
        )
    try:
        low, high, count = float(lo), float(hi), float(n)
    except ValueError:
        raise InputError(f"`axes`: {text!r}: LO, HI and N must be numbers (e.g. Fs[2]=0.5:0.7:3)") from None
    if not count.is_integer():
        raise InputError(f"`axes`: {text!r}: N must be a whole number >= 1, received {n.strip()}")
    return ElementAxis(name, int(index), low, high, int(count))


def _check_axes(plant: MultiPlant, axes: Any) -> tuple[ElementAxis, ...]:
    axes = tuple(axes)
    if not axes:
        raise InputError("`axes`: nothing to sweep: give at least one axis NAME[i]=LO:HI:N")
    for a in axes:
        if not isinstance(a, ElementAxis):
            raise InputError(f"`axes` must be ElementAxis objects (parse_element_axis), received {a!r}")
        if a.element > plant.p:
            raise InputError(
                f"{a.label}: {plant.name!r} has no element {a.element}: it has p = {plant.p} friction "
                f"elements (indices 1..{plant.p}, in the order of B's columns)"
            )
    labels = [a.label for a in axes]
    if len(set(labels)) != len(labels):
        raise InputError(f"`axes`: a parameter is varied twice: {labels}; give each NAME[i] once")
    return axes


def _scaled_inertia(plant: MultiPlant, i: int, J: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) with element i's inertia J_i = 1 / (E_i B_i) set to ``J`` (module docstring)."""
    label = f"J[{i + 1}]"
    if not J > 0:
        raise InputError(f"{label} must be positive, received {J:g}")
    rows = np.abs(plant.B[:, i]) > 0
    others = [j + 1 for j in range(plant.p) if j != i and np.any(plant.B[rows, j] != 0)]
    if others:
        raise InputError(
            f"{label}: the rows of A and B that element {i + 1} drives are driven by element(s) {others} "
            f"too (a shared inertia, as in {plant.name!r}): its inertia is not one number; vary the "
            "plant file's matrices instead"
        )
    ratio = float(plant.E[i] @ plant.B[:, i]) * J  # J_i0 / J with J_i0 = 1 / (E_i B_i)
    A, B = plant.A.copy(), plant.B.copy()
    A[rows] /= ratio
    B[rows] /= ratio
    return A, B


def vary_elements(plant: MultiPlant, values: dict[str, float]) -> MultiPlant:
    """The plant of one run: ``values`` maps ``NAME[i]`` (:class:`ElementAxis` labels) to values;
    the others keep their nominal values. Raises InputError (or the plant's own error), prefixed
    with the run's values, when they make no valid plant."""
    try:
        return _varied(plant, values)
    except FrictobsError as exc:
        where = ", ".join(f"{k} = {v:g}" for k, v in values.items())
        raise type(exc)(f"the run with {where}: {exc}") from None


def _varied(plant: MultiPlant, values: dict[str, float]) -> MultiPlant:
    changes: dict[int, dict[str, float]] = {}
    for label, value in values.items():
        m = re.fullmatch(r"([^\[]+)\[(\d+)\]", label)
        if m is None or m.group(1) not in ELEMENT_NAMES or not 1 <= int(m.group(2)) <= plant.p:
            raise InputError(f"{label!r} is not a parameter NAME[i] of an element of {plant.name!r}")
        changes.setdefault(int(m.group(2)) - 1, {})[m.group(1)] = as_finite(label, value)
    A, B = plant.A, plant.B
    frictions = None if plant.frictions is None else list(plant.frictions)
    lambdas = plant.lambdas.copy()
    for i, change in sorted(changes.items()):
        change = dict(change)
        lam = change.pop("lambda", None)
        J = change.pop("J", None)
        if J is not None:
            A, B = _scaled_inertia(replace(plant, A=A, B=B), i, J)
        if change:
            if frictions is None:
                raise InputError(
                    f"{plant.name!r} has no friction models (its lambdas are given): element {i + 1}'s "
                    f"{sorted(change)} cannot be varied"
                )
            nominal = frictions[i]
            follow = float(nominal.sector_constant()) == float(plant.lambdas[i])
            frictions[i] = _friction(nominal, change, f"element {i + 1}'s friction:")
            if follow:
                lambdas[i] = frictions[i].sector_constant()
        if lam is not None:
            lambdas[i] = lam
    models = None if frictions is None else tuple(frictions)
    return MultiPlant(A=A, B=B, C=plant.C, E=plant.E, lambdas=lambdas, name=plant.name, frictions=models,
                      units=plant.units)  # fmt: skip


# -- results -------------------------------------------------------------------------------------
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
    columns : dict of str to ndarray
        One entry per run, in run order (:func:`sweep_multi`).
    summary : MultiSweepSummary
    options : dict
        The limits, multiplier, decay fraction, poles, start, T and dt of every run.
    """

    plant: MultiPlant
    axes: tuple[ElementAxis, ...]
    columns: dict
    summary: MultiSweepSummary
    options: dict

    def __len__(self) -> int:
        return len(self.columns["run"])

    def to_dict(self, *, runs: bool = True) -> dict[str, Any]:
        """Plain JSON: the plant's name and units per element, the axes, options, summary and
        (``runs``) the table as columns."""
        out: dict[str, Any] = {
            "kind": "p-element grid",
            "plant": self.plant.name,
            "units": list(self.plant.units),
            "axes": [a.to_dict() for a in self.axes],
            "options": self.options,
            "summary": self.summary.to_dict(),
        }
        if runs:
            out["runs"] = {n: c.tolist() for n, c in self.columns.items()}
        return out


def _columns_of(p: int, labels: list[str], m: int = 0, sampled: tuple | None = None) -> dict[str, list]:
    names = ["run", *labels, "status", "reason", *(f"lambda[{i + 1}]" for i in range(p)), "beta", "alpha",
             "upper_bound", *(f"theta[{i + 1}]" for i in range(p)), "theorem2", "final_position_error",
             "envelope_ratio", "diverged", "within"]  # fmt: skip
    for i in range(p):
        names += [f"{k}[{i + 1}]" for k in ("stuck_time", "stick_events", "slip_events", "final_velocity",
                                            "final_stuck")]  # fmt: skip
    if sampled is not None:
        names += ["envelope_proven", *(f"hunting[{i + 1}]" for i in range(p)),
                  *(f"reversals_per_second[{i + 1}]" for i in range(p))]  # fmt: skip
        if sampled[1] is not None:
            names += [f"final_counts[{i + 1}]" for i in range(m)]
    return {n: [] for n in names}


def _run(plant: MultiPlant, opts: dict, tolerance: float) -> dict[str, Any]:
    """The columns of one run (module docstring)."""
    from frictobs.simulation.multi import simulate_multi
    from frictobs.synthesis.multi import synthesize_multi
    from frictobs.synthesis.multi_feedback import default_poles_multi, place_multi

    nan = math.nan
    row: dict[str, Any] = {f"lambda[{i + 1}]": float(v) for i, v in enumerate(plant.lambdas)}
    try:
        design = synthesize_multi(
            plant, max_pole_radius=opts["max_pole_radius"], max_k=opts["max_k"],
            multiplier=opts["multiplier"], decay_fraction=opts["decay_fraction"],
        )  # fmt: skip
    except InfeasibleError as exc:
        row.update(status="no design", reason=" ".join(str(exc).split()))
        return row
    poles = opts["poles"]
    if poles is None:
        R = opts["max_pole_radius"]
        poles = default_poles_multi(plant.n, R / 5.0 if R is not None else 10.0)
    fb = place_multi(plant, poles)
    rate, quantize, dt = opts.get("rate"), opts.get("quantize"), opts["dt"]
    if rate is not None:  # the largest plant step <= dt that makes the period whole
        dt = (1.0 / rate) / math.ceil((1.0 / rate) / dt * (1.0 - 1e-12))
    sim = simulate_multi(design, fb, x0=opts["x0"], xh0=opts["xh0"], t_end=opts["T"], dt=dt,
                         record_every=max(1, round(opts["T"] / dt / 1000)), rate=rate,
                         quantize=quantize)  # fmt: skip
    diverged = sim.diverged_at is not None
    row.update(
        status="designed", reason="", beta=design.beta, alpha=design.alpha,
        upper_bound=nan if design.upper_bound is None else design.upper_bound,
        theorem2=bool(sim.theorem2), final_position_error=sim.final_position_error,
        envelope_ratio=sim.envelope_ratio, diverged=diverged,
        within=bool(not diverged and sim.final_position_error <= tolerance),
    )  # fmt: skip
    row.update({f"theta[{i + 1}]": float(t) for i, t in enumerate(design.theta)})
    for i, el in enumerate(sim.elements):
        row.update({f"stuck_time[{i + 1}]": el.stuck_time, f"stick_events[{i + 1}]": el.stick_events,
                    f"slip_events[{i + 1}]": el.slip_events, f"final_velocity[{i + 1}]": el.final_velocity,
                    f"final_stuck[{i + 1}]": el.final_stuck})  # fmt: skip
        if rate is not None:
            row.update({f"hunting[{i + 1}]": el.hunting,
                        f"reversals_per_second[{i + 1}]": el.reversals_per_second})  # fmt: skip
    if rate is not None:
        row["envelope_proven"] = sim.envelope_proven
        if sim.final_counts is not None:
            row.update({f"final_counts[{i + 1}]": float(c) for i, c in enumerate(sim.final_counts)})
    return row


@dataclass(frozen=True, eq=False)
class MultiSweepTask:
    """Everything a worker needs to run some runs of a p-element grid: the nominal plant, the
    axes' labels and values, the options of every run and the tolerance (plain data: it pickles,
    so a chunk is a self-contained task for any scheduler of :mod:`frictobs.sweep.schedulers`)."""

    plant: MultiPlant
    labels: tuple[str, ...]
    grids: tuple[tuple[float, ...], ...]
    opts: dict
    tolerance: float

    def point(self, j: int) -> dict[str, float]:
        """The axis values of run j (C order, the last axis fastest)."""
        index = np.unravel_index(j, tuple(len(g) for g in self.grids))
        return {n: float(g[i]) for n, g, i in zip(self.labels, self.grids, index, strict=True)}

    def run_chunk(self, start: int, stop: int, *, cancel: Any = None) -> dict[str, list]:
        """``{"rows": [...]}``: the row of each run ``start..stop-1`` (:func:`_run`)."""
        from frictobs.sweep.task import CancelledError

        rows = []
        for j in range(start, stop):
            if cancel is not None and cancel.is_set():
                raise CancelledError("sweep cancelled")
            values = self.point(j)
            row = _run(vary_elements(self.plant, values), self.opts, self.tolerance)
            rows.append({"run": j, **values, **row})
        return {"rows": rows}


def _summary(plant: MultiPlant, cols: dict[str, np.ndarray], tolerance: float) -> MultiSweepSummary:
    designed = cols["status"] == "designed"
    sampled = "envelope_proven" in cols
    hunt = [cols[f"hunting[{i + 1}]"][designed] == 1.0 for i in range(plant.p)] if sampled else []
    hunting = int(np.sum(np.any(hunt, axis=0))) if sampled and designed.any() else 0
    proven = bool(np.all(cols["envelope_proven"][designed] == 1.0)) if sampled else True
    beta = cols["beta"][designed]
    elements = []
    for i in range(plant.p):
        k = f"[{i + 1}]"
        lam = cols["lambda" + k]
        stuck = cols["stuck_time" + k][designed]
        elements.append(
            ElementSummary(
                element=i + 1,
                units=plant.units[i],
                lambda_min=float(np.min(lam)),
                lambda_max=float(np.max(lam)),
                stuck_at_end=int(np.sum(cols["final_stuck" + k][designed] == 1.0)),
                stuck_time_max=float(np.max(stuck)) if stuck.size else math.nan,
                stick_events_max=int(np.max(cols["stick_events" + k][designed], initial=0)),
                slip_events_max=int(np.max(cols["slip_events" + k][designed], initial=0)),
            )
        )
    return MultiSweepSummary(
        runs=len(cols["run"]), designed=int(np.sum(designed)), no_design=int(np.sum(~designed)),
        beta_min=float(np.min(beta)) if beta.size else math.nan,
        beta_max=float(np.max(beta)) if beta.size else math.nan,
        within=int(np.sum(cols["within"][designed] == 1.0)), tolerance=tolerance,
        envelope_respected=bool(np.all(cols["envelope_ratio"][designed] <= 1.0)), elements=tuple(elements),
        hunting=hunting, envelope_proven=proven,
    )  # fmt: skip


def sweep_multi(
    plant: MultiPlant,
    axes: Any,
    *,
    x0: Any,
    xh0: Any,
    T: float = 10.0,
    dt: float = 1e-4,
    max_pole_radius: float | None = 100.0,
    max_k: float | None = 1000.0,
    multiplier: str = "diagonal",
    decay_fraction: float = 1.0,
    poles: Any = None,
    tolerance: float = 1e-3,
    max_runs: int = 10_000,
    rate: float | None = None,
    quantize: float | None = None,
    scheduler: str = "inline",
    workers: int | None = None,
) -> MultiSweepResult:
    """Design and simulate every run of a grid over the elements' parameters (module docstring).

    Parameters
    ----------
    plant : MultiPlant
        The nominal plant, with its friction models (each run is simulated).
    axes : sequence of ElementAxis
        The grid (:func:`parse_element_axis`), a product in C order.
    x0, xh0 : (n,) array_like
        Initial plant and observer states of every run.
    T, dt : float
        Simulated time and backward-Euler step [s].
    max_pole_radius, max_k, multiplier, decay_fraction
        Of :func:`~frictobs.synthesis.multi.synthesize_multi`, for every run.
    poles : sequence of complex, optional
        eig(A + B N) of every run [rad/s]; default -R/5 (1, 1.2, 1.4, ...) (10 without R), as
        ``frictobs synthesize --plant``.
    tolerance : float
        A simulated run is within when it does not diverge and ends with max |y_i| <= tolerance
        [units of y].
    max_runs : int
        The run budget: every run is a synthesis; a grid of more runs is refused before any.
    rate : float, optional
        The controller's sample rate [Hz] (module docstring); None: continuous time.
    quantize : float, optional
        Encoder counts per revolution of every output (needs ``rate``).
    scheduler : str
        Where the runs go (:mod:`frictobs.sweep.schedulers`: ``inline``, ``threads``,
        ``processes`` or ``tcp://HOST:PORT``), one run per chunk; the table is the same.
    workers : int, optional
        Threads or local worker processes (default: one per core).

    Returns
    -------
    MultiSweepResult
        Columns ``run``, the axes' labels, ``status`` ("designed" or "no design"), ``reason``,
        ``lambda[i]``, ``beta`` [1/s], ``alpha``, ``upper_bound`` [1/s, NaN: none proven],
        ``theta[i]``, ``theorem2``, ``final_position_error`` [units of y], ``envelope_ratio``,
        ``diverged``, ``within`` and per element ``stuck_time[i]`` [s], ``stick_events[i]``,
        ``slip_events[i]``, ``final_velocity[i]``, ``final_stuck[i]`` (NaN where not simulated);
        with ``rate``: ``envelope_proven``, ``hunting[i]``, ``reversals_per_second[i]`` [1/s] and,
        with ``quantize``, ``final_counts[i]`` per output.

    Raises
    ------
    InputError
        A bad axis (an element the plant has not, an unknown name), option or start; a grid
        corner that makes no valid plant (checked before any run: the conditions are monotone in
        each parameter); more runs than ``max_runs``; a plant without friction models.
    """
    if not isinstance(plant, MultiPlant):
        raise InputError(f"plant must be a frictobs MultiPlant, received {type(plant).__name__}")
    if plant.frictions is None:
        raise InputError(
            f"{plant.name!r} has no friction models (its lambdas are given): a sweep simulates every run; "
            "give one [[friction]] table per element"
        )
    axes = _check_axes(plant, axes)
    size = math.prod(a.count for a in axes)
    budget = as_count("max_runs", max_runs, what="the run budget")
    if size > budget:
        raise InputError(
            f"the sweep has {size} runs, each a synthesis, beyond the run budget `max_runs` = {budget}; "
            "raise `max_runs` or sweep fewer values"
        )
    opts = {
        "x0": as_vector("x0", x0, plant.n).tolist(), "xh0": as_vector("xhat0", xh0, plant.n).tolist(),
        "T": as_positive("T", T), "dt": as_positive("dt", dt),
        "max_pole_radius": None if max_pole_radius is None else as_positive("max_pole_radius",
                                                                            max_pole_radius),
        "max_k": None if max_k is None else as_positive("max_k", max_k), "multiplier": multiplier,
        "decay_fraction": as_finite("decay_fraction", decay_fraction),
        "poles": None if poles is None else [complex(z) for z in np.atleast_1d(poles)],
    }  # fmt: skip
    if multiplier not in ("diagonal", "scalar"):
        raise InputError(f"multiplier must be 'diagonal' or 'scalar', received {multiplier!r}")
    if not 0 < opts["decay_fraction"] <= 1:
        raise InputError(f"decay_fraction must be a number in (0, 1], received {decay_fraction!r}")
    tolerance = as_positive("tolerance", tolerance)
    if rate is None and quantize is not None:
        raise InputError("`quantize` describes the sampled measurement: give `rate` too")
    opts["rate"] = None if rate is None else as_positive("rate", rate)
    opts["quantize"] = None if quantize is None else as_positive("quantize", quantize)
    labels = [a.label for a in axes]
    for corner in itertools.product(*[(a.low, a.high) for a in axes]):
        vary_elements(plant, dict(zip(labels, corner, strict=True)))
    from frictobs.sweep.schedulers import check_scheduler, execute

    check_scheduler(scheduler)
    workers = None if workers is None else as_count("workers", workers)
    sampled = None if rate is None else (opts["rate"], opts["quantize"])
    task = MultiSweepTask(plant, tuple(labels), tuple(tuple(float(v) for v in a.values) for a in axes),
                          opts, tolerance)  # fmt: skip
    done: list = [None] * size

    def keep(a: int, b: int, result: dict) -> None:
        done[a:b] = result["rows"]

    execute(task, ((j, j + 1) for j in range(size)), scheduler=scheduler, on_chunk=keep, workers=workers)
    cols = _columns_of(plant.p, labels, plant.m, sampled)
    for row in done:
        for name, col in cols.items():
            col.append(row.get(name, "" if name == "reason" else math.nan))
    columns = {}
    for name, col in cols.items():
        if name in ("status", "reason"):
            columns[name] = np.array(col, dtype=object)
        elif name == "run":
            columns[name] = np.array(col, dtype=np.int64)
        else:
            columns[name] = np.array(col, dtype=float)
    opts["poles"] = None if opts["poles"] is None else [[z.real, z.imag] for z in opts["poles"]]
    summary = _summary(plant, columns, tolerance)
    return MultiSweepResult(plant=plant, axes=axes, columns=columns, summary=summary, options=opts)
