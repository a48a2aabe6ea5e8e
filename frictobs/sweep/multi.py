"""Sweeps of a plant with p friction elements: parameters of its elements varied on a grid or drawn
at random, a design per run.

A grid (:func:`sweep_multi` with ``axes``) is the product of axes ``NAME[i]=LO:HI:N``
(:func:`parse_element_axis`), run j being the j-th point in C order (the last axis fastest),
with i the element (1-based, the order of B's columns and of the plant file's ``[[friction]]``
tables) and NAME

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

Monte Carlo (``monte_carlo`` = N runs with ``spreads`` ``NAME[i]=REL``, :mod:`frictobs.sweep.multi_draws`)
draws each named parameter as nominal * (1 + REL U(-1, 1)), run j from the generator of
(``seed``, j); every draw is checked to make a valid plant before any run, and a drawn run is
designed and simulated exactly as the grid point of its values. The runs go to the scheduler in
``chunk`` runs per task (:func:`frictobs.sweep.run.run_chunks`, as the p = 1 sweep's); the table
is the same for every scheduler and chunk size.

Layout: :mod:`~frictobs.sweep.multi_params` (the names NAME[i], a run's plant),
:mod:`~frictobs.sweep.multi_draws` (the Monte Carlo law), :mod:`~frictobs.sweep.multi_results`
(the table and its summary), :mod:`~frictobs.plotting.sweep_multi` (the figure).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs._validate import as_count, as_finite, as_positive, as_vector
from frictobs.errors import FrictobsError, InfeasibleError, InputError
from frictobs.model.multi import MultiPlant
from frictobs.sweep.multi_draws import ElementSpread, MultiDraws, monte_carlo_draws, parse_element_spread
from frictobs.sweep.multi_params import (
    ELEMENT_NAMES,
    ElementAxis,
    check_axes,
    parse_element_axis,
    vary_elements,
)
from frictobs.sweep.multi_results import (
    ElementSummary,
    MultiSweepResult,
    MultiSweepSummary,
    columns_of,
    summarize_multi,
    table_of,
)

__all__ = [
    "ELEMENT_NAMES",
    "ChunkOfRuns",
    "ElementAxis",
    "ElementSpread",
    "ElementSummary",
    "MultiDraws",
    "MultiSweepResult",
    "MultiSweepSummary",
    "MultiSweepTask",
    "parse_element_axis",
    "parse_element_spread",
    "sweep_multi",
    "vary_elements",
]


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
    row.update({f"final_y[{i + 1}]": float(y) for i, y in enumerate(sim.final_output)})
    if rate is not None:
        row["envelope_proven"] = sim.envelope_proven
        if sim.final_counts is not None:
            row.update({f"final_counts[{i + 1}]": float(c) for i, c in enumerate(sim.final_counts)})
    return row


class ChunkOfRuns:
    """The runs of a sweep task by index: :meth:`point` (the values of run j) and
    :meth:`run_chunk` (the rows of a range), for a task with ``labels``, ``grids``, ``draws`` and
    a method ``row(values)`` giving the columns of one run (each task defines its own)."""

    labels: tuple[str, ...]
    grids: tuple[tuple[float, ...], ...]
    draws: MultiDraws | None

    def point(self, j: int) -> dict[str, float]:
        """The values of run j: its drawn values, or its grid point (C order, the last axis
        fastest)."""
        if self.draws is not None:
            return self.draws.point(j)
        index = np.unravel_index(j, tuple(len(g) for g in self.grids))
        return {n: float(g[i]) for n, g, i in zip(self.labels, self.grids, index, strict=True)}

    def run_chunk(self, start: int, stop: int, *, cancel: Any = None) -> dict[str, list]:
        """``{"rows": [...]}``: the row of each run ``start..stop-1`` (:meth:`row`)."""
        from frictobs.sweep.task import CancelledError

        rows = []
        for j in range(start, stop):
            if cancel is not None and cancel.is_set():
                raise CancelledError("sweep cancelled")
            values = self.point(j)
            rows.append({"run": j, **values, **self.row(values)})
        return {"rows": rows}


@dataclass(frozen=True, eq=False)
class MultiSweepTask(ChunkOfRuns):
    """Everything a worker needs to run some runs of a p-element sweep: the nominal plant, the
    axes' labels and values (a grid) or the draws (Monte Carlo), the options of every run and the
    tolerance (plain data: it pickles, so a chunk is a self-contained task for any scheduler of
    :mod:`frictobs.sweep.schedulers`)."""

    plant: MultiPlant
    labels: tuple[str, ...]
    grids: tuple[tuple[float, ...], ...]
    opts: dict
    tolerance: float
    draws: MultiDraws | None = None

    def row(self, values: dict[str, float]) -> dict[str, Any]:
        """The columns of the run of these values (:func:`_run`)."""
        return _run(vary_elements(self.plant, values), self.opts, self.tolerance)


def _runs(plant: MultiPlant, axes: Any, monte_carlo: int, spreads: Any, seed: int) -> tuple:
    """``(axes, draws, labels, size)`` of a grid or of Monte Carlo draws, each checked."""
    if bool(axes) == bool(monte_carlo):
        raise InputError(
            "a sweep is either a grid (`axes`: NAME[i]=LO:HI:N ...) or `monte_carlo` = N draws of `spreads` "
            "NAME[i]=REL, exactly one"
        )
    if not monte_carlo:
        if spreads:
            raise InputError("`spreads` apply to `monte_carlo` = N draws, not to a grid (`axes`)")
        axes = check_axes(plant, axes)
        return axes, None, tuple(a.label for a in axes), math.prod(a.count for a in axes)
    draws = monte_carlo_draws(plant, spreads, runs=monte_carlo, seed=seed)
    return (), draws, draws.labels, draws.runs


def _options(plant: MultiPlant, **o: Any) -> dict[str, Any]:
    """The checked options of every run (:func:`sweep_multi`'s)."""
    R, K, multiplier = o["max_pole_radius"], o["max_k"], o["multiplier"]
    rate, quantize = o["rate"], o["quantize"]
    opts = {
        "x0": as_vector("x0", o["x0"], plant.n).tolist(),
        "xh0": as_vector("xhat0", o["xh0"], plant.n).tolist(),
        "T": as_positive("T", o["T"]), "dt": as_positive("dt", o["dt"]),
        "max_pole_radius": None if R is None else as_positive("max_pole_radius", R),
        "max_k": None if K is None else as_positive("max_k", K), "multiplier": multiplier,
        "decay_fraction": as_finite("decay_fraction", o["decay_fraction"]),
        "poles": None if o["poles"] is None else [complex(z) for z in np.atleast_1d(o["poles"])],
    }  # fmt: skip
    if multiplier not in ("diagonal", "scalar"):
        raise InputError(f"multiplier must be 'diagonal' or 'scalar', received {multiplier!r}")
    if not 0 < opts["decay_fraction"] <= 1:
        raise InputError(f"decay_fraction must be a number in (0, 1], received {o['decay_fraction']!r}")
    if rate is None and quantize is not None:
        raise InputError("`quantize` describes the sampled measurement: give `rate` too")
    opts["rate"] = None if rate is None else as_positive("rate", rate)
    opts["quantize"] = None if quantize is None else as_positive("quantize", quantize)
    return opts


def _check_plants(plant: MultiPlant, axes: tuple, draws: MultiDraws | None, labels: tuple) -> None:
    """Refuse a sweep with a run that makes no valid plant before any run: a grid at its corners
    (the conditions are monotone in each parameter), Monte Carlo at every draw."""
    if draws is None:
        for corner in itertools.product(*[(a.low, a.high) for a in axes]):
            vary_elements(plant, dict(zip(labels, corner, strict=True)))
        return
    for j in range(draws.runs):
        try:
            vary_elements(plant, draws.point(j))
        except FrictobsError as exc:
            raise type(exc)(
                f"Monte Carlo draw {j} of {draws.runs} (`seed` = {draws.seed}) makes no valid plant: {exc}; "
                "lower the spread (or spread scale[i], which moves Fs and Fc together)"
            ) from None


def _table(rows: list, p: int, m: int, labels: tuple, sampled: tuple | None) -> dict[str, np.ndarray]:
    return table_of(rows, columns_of(p, list(labels), m, sampled))


def sweep_multi(
    plant: MultiPlant,
    axes: Any = (),
    *,
    x0: Any,
    xh0: Any,
    monte_carlo: int = 0,
    spreads: Any = (),
    seed: int = 0,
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
    chunk: int = 1,
    progress: bool | str = False,
) -> MultiSweepResult:
    """Design and simulate every run of a grid over the elements' parameters, or of Monte Carlo
    draws of them (module docstring).

    Parameters
    ----------
    plant : MultiPlant
        The nominal plant, with its friction models (each run is simulated).
    axes : sequence of ElementAxis
        The grid (:func:`parse_element_axis`), a product in C order; empty with ``monte_carlo``.
    x0, xh0 : (n,) array_like
        Initial plant and observer states of every run.
    monte_carlo : int
        Instead of a grid, this many runs drawn from ``spreads``.
    spreads : sequence of ElementSpread
        With ``monte_carlo``: the relative spreads ``NAME[i]=REL`` (:func:`parse_element_spread`),
        each parameter drawn as nominal * (1 + REL U(-1, 1)) (:mod:`frictobs.sweep.multi_draws`).
    seed : int
        With ``monte_carlo``: run j draws from ``SeedSequence([seed, j])``.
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
        The run budget: every run is a synthesis; a sweep of more runs is refused before any.
    rate : float, optional
        The controller's sample rate [Hz] (module docstring); None: continuous time.
    quantize : float, optional
        Encoder counts per revolution of every output (needs ``rate``).
    scheduler : str
        Where the chunks go (:mod:`frictobs.sweep.schedulers`: ``inline``, ``threads``,
        ``processes`` or ``tcp://HOST:PORT``); the table is the same.
    workers : int, optional
        Threads or local worker processes (default: one per core).
    chunk : int
        Runs per chunk, the unit of work of a scheduler (default 1: every run is a synthesis).
    progress : bool or str
        Progress of the runs on stderr, as :func:`frictobs.sweep.sweep`'s.

    Returns
    -------
    MultiSweepResult
        Columns ``run``, the axes' or draws' labels, ``status`` ("designed" or "no design"),
        ``reason``, ``lambda[i]``, ``beta`` [1/s], ``alpha``, ``upper_bound`` [1/s, NaN: none
        proven], ``theta[i]``, ``theorem2``, ``final_position_error`` [units of y],
        ``envelope_ratio``, ``diverged``, ``within``, per output ``final_y[i]`` (y_i(T) [units of
        y_i]) and per element ``stuck_time[i]`` [s], ``stick_events[i]``, ``slip_events[i]``,
        ``final_velocity[i]``, ``final_stuck[i]`` (NaN where not simulated); with ``rate``:
        ``envelope_proven``, ``hunting[i]``, ``reversals_per_second[i]`` [1/s] and, with
        ``quantize``, ``final_counts[i]`` per output.

    Raises
    ------
    InputError
        A bad axis or spread (an element the plant has not, an unknown name, a spread outside
        (0, 1)), option or start; a grid corner or a draw that makes no valid plant (checked
        before any run); more runs than ``max_runs``; a plant without friction models.
    """
    if not isinstance(plant, MultiPlant):
        raise InputError(f"plant must be a frictobs MultiPlant, received {type(plant).__name__}")
    if plant.frictions is None:
        raise InputError(
            f"{plant.name!r} has no friction models (its lambdas are given): a sweep simulates every run; "
            "give one [[friction]] table per element"
        )
    monte_carlo = as_count("monte_carlo", monte_carlo, minimum=0, what="the number of Monte Carlo runs")
    axes, draws, labels, size = _runs(plant, axes, monte_carlo, spreads, seed)
    budget = as_count("max_runs", max_runs, what="the run budget")
    if size > budget:
        raise InputError(
            f"the sweep has {size} runs, each a synthesis, beyond the run budget `max_runs` = {budget}; "
            "raise `max_runs` or sweep fewer values"
        )
    opts = _options(plant, x0=x0, xh0=xh0, T=T, dt=dt, max_pole_radius=max_pole_radius, max_k=max_k,
                    multiplier=multiplier, decay_fraction=decay_fraction, poles=poles, rate=rate,
                    quantize=quantize)  # fmt: skip
    tolerance = as_positive("tolerance", tolerance)
    _check_plants(plant, axes, draws, labels)
    from frictobs.sweep.run import chunk_spans, run_chunks
    from frictobs.sweep.schedulers import check_scheduler

    check_scheduler(scheduler)
    workers = None if workers is None else as_count("workers", workers)
    spans = chunk_spans(size, chunk)
    grids = tuple(tuple(float(v) for v in a.values) for a in axes)
    task = MultiSweepTask(plant, labels, grids, opts, tolerance, draws=draws)
    parts = run_chunks(task, spans, scheduler=scheduler, workers=workers, progress=progress)
    rows = [row for a, _ in spans for row in parts[a]["rows"]]
    sampled = None if rate is None else (opts["rate"], opts["quantize"])
    columns = _table(rows, plant.p, plant.m, labels, sampled)
    opts["poles"] = None if opts["poles"] is None else [[z.real, z.imag] for z in opts["poles"]]
    summary = summarize_multi(plant, columns, tolerance)
    return MultiSweepResult(plant=plant, axes=axes, columns=columns, summary=summary, options=opts,
                            draws=draws, scheduler=scheduler, chunk=spans.chunk)  # fmt: skip
