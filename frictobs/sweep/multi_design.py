"""Sweeps of a given p-element design: does one design keep working, and stay certified, when the
frictions of its elements are off?

:func:`sweep_multi_design` runs a design (its gains L, K and the feedback N, all fixed) on every
plant of a grid (``axes`` ``NAME[i]=LO:HI:N``) or of Monte Carlo draws (``monte_carlo`` with
``spreads`` ``NAME[i]=REL``) about the design's own plant, the runs' plants made exactly as in
the designed sweep (:mod:`frictobs.sweep.multi`, :func:`~frictobs.sweep.multi_params.vary_elements`).
For each run:

1. **Its certificate** (:func:`run_certificate`). With F_i = lambda_i v + phi_i (phi_i monotone,
   eq. 5), a run with the design's A, B, C, E (only frictions varied) whose every lambda_i is at
   or above the design's has F_i = lambda_i^d v + ((lambda_i - lambda_i^d) v + phi_i), the
   bracket monotone again: the design's (P, Theta) certifies the run at the design's beta
   (proven; the design was re-checked in numpy on load), status ``covered``. Otherwise (also
   for every run of an inertia axis ``J[i]``, which changes A and B)
   :func:`~frictobs.synthesis.multi.verify_multi` searches a (P, Theta) of the given L, K at the
   run's (A, B and) lambdas and re-checks it in numpy: status
   ``re-certified`` with its beta (proven); when it finds none, the design's own (P, Theta) is
   re-checked at the run's lambdas, and if that fails too the run is ``not certified``: the
   solver's answer, not a proof of failure, unless M = A - L C - B Lambda H of the run is not
   Hurwitz (proven: no certificate exists, the LMI needs M + beta I Hurwitz). Theorem 2
   (:func:`~frictobs.checks.multi.theorem2_multi`) is checked for the run's plant with the
   same N.
   The certificate is that of the gains with the run's friction models in the observer: what the
   design's L, K give when the frictions are re-identified and the observer's models updated,
   without new gains.
2. **Its simulation** (:func:`~frictobs.simulation.multi.simulate_multi` with ``plant=``): the
   design's controller as it is, its observer and compensation on the design's plant and friction
   models, against the run's plant (continuous time, or with ``rate`` / ``quantize`` the sampled
   controller): the machine whose friction is not what the controller assumes. No certificate
   covers that mismatch, so the discrete eq. (15) envelope is a measurement against the design's
   alpha and beta (proven only for a run whose plant is the design's own).

A drawn run is the same computation as its plant simulated alone:
``simulate_multi(design, N, plant=run_plant, ...)`` gives its trajectory bit for bit. The runs go
to the scheduler in ``chunk`` runs per task, as the designed sweep's; the table does not depend on
the scheduler.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from frictobs._validate import as_count, as_positive, as_vector
from frictobs.errors import InfeasibleError, InputError, NumericalError
from frictobs.model.multi import MultiPlant
from frictobs.sweep.multi import ChunkOfRuns, MultiDraws, _check_plants, _runs
from frictobs.sweep.multi_design_results import (
    COVERED,
    NOT_CERTIFIED,
    RECERTIFIED,
    DesignSweepResult,
    design_columns_of,
    summarize_design_sweep,
)
from frictobs.sweep.multi_params import vary_elements
from frictobs.sweep.multi_results import table_of

__all__ = ["DesignSweepTask", "RunCertificate", "run_certificate", "sweep_multi_design"]


@dataclass(frozen=True, eq=False)
class RunCertificate:
    """The certificate of a design's gains for one run's plant.

    Attributes
    ----------
    status : {"covered", "re-certified", "not certified"}
        (module docstring).
    design : MultiDesign
        The run's plant with the design's L, K and the certificate that holds: the design's
        (P, Theta, beta) when covered or not certified, the re-certified one otherwise; no upper
        bound and no limits
        (``max_pole_radius``, ``max_k`` None: the limits were the design's, not the
        certificate's).
    reason : str
        Why a run is not certified ("" otherwise); it starts with "proven" when the package
        proves that no certificate exists.
    """

    status: str
    design: Any
    reason: str = ""


def run_certificate(design: Any, plant: MultiPlant, *, rtol: float = 1e-3) -> RunCertificate:
    """The :class:`RunCertificate` of ``design``'s gains for ``plant`` (module docstring, step 1).

    Parameters
    ----------
    design : MultiDesign
        The design (re-checked by the caller); its plant is the nominal one.
    plant : MultiPlant
        The run's plant: the design's p, C and E; other frictions (or A and B, an inertia axis).
    rtol : float
        Relative tolerance of :func:`~frictobs.synthesis.multi.verify_multi`'s bisection.
    """
    from frictobs.checks.multi import error_matrices
    from frictobs.synthesis.multi import verify_multi

    own = replace(
        design, plant=plant, max_pole_radius=None, max_k=None, upper_bound=None, upper_bound_source=""
    )
    same = all(np.array_equal(getattr(plant, k), getattr(design.plant, k)) for k in ("A", "B", "C", "E"))
    if same and np.all(plant.lambdas >= design.plant.lambdas):
        return RunCertificate(COVERED, own)
    try:
        found = verify_multi(plant, design.L, design.K, multiplier=design.multiplier, rtol=rtol)
        return RunCertificate(RECERTIFIED, found)
    except (InfeasibleError, NumericalError) as exc:
        message = " ".join(str(exc).split())
    if own.recheck().passed:  # the design's own (P, Theta) still holds at the run's lambdas
        return RunCertificate(RECERTIFIED, own)
    M, _ = error_matrices(plant, design.L, design.K)
    abscissa = float(np.max(np.linalg.eigvals(M).real))
    if not abscissa < 0:
        reason = (f"proven: no certificate exists (M = A - L C - B Lambda H of the run is not Hurwitz, "
                  f"max Re eig M = {abscissa:.4g} 1/s)")  # fmt: skip
    else:
        reason = message if "not a proof" in message else f"{message} (not a proof of failure)"
    return RunCertificate(NOT_CERTIFIED, own, reason)


def _run(plant: MultiPlant, design: Any, N: np.ndarray, opts: dict, tolerance: float) -> dict[str, Any]:
    """The columns of one run (module docstring)."""
    from frictobs.simulation.multi import simulate_multi

    cert = run_certificate(design, plant)
    d = cert.design
    certified = cert.status != NOT_CERTIFIED
    row: dict[str, Any] = {f"lambda[{i + 1}]": float(v) for i, v in enumerate(plant.lambdas)}
    row.update(status=cert.status, reason=cert.reason, beta=d.beta if certified else math.nan,
               alpha=d.alpha if certified else math.nan)  # fmt: skip
    row.update({f"theta[{i + 1}]": float(t) if certified else math.nan for i, t in enumerate(d.theta)})
    rate, quantize, dt = opts["rate"], opts["quantize"], opts["dt"]
    if rate is not None:  # the largest plant step <= dt that makes the period whole
        dt = (1.0 / rate) / math.ceil((1.0 / rate) / dt * (1.0 - 1e-12))
    sim = simulate_multi(
        design,
        N,
        x0=opts["x0"],
        xh0=opts["xh0"],
        t_end=opts["T"],
        dt=dt,
        record_every=max(1, round(opts["T"] / dt / 1000)),
        rate=rate,
        quantize=quantize,
        plant=plant,
    )  # the design's controller on the run's plant
    diverged = sim.diverged_at is not None
    row.update(
        theorem2=bool(sim.theorem2), final_position_error=sim.final_position_error,
        envelope_ratio=sim.envelope_ratio, envelope_proven=bool(sim.envelope_proven),
        diverged=diverged, within=bool(not diverged and sim.final_position_error <= tolerance),
    )  # fmt: skip
    for i, el in enumerate(sim.elements):
        row.update({f"stuck_time[{i + 1}]": el.stuck_time, f"stick_events[{i + 1}]": el.stick_events,
                    f"slip_events[{i + 1}]": el.slip_events, f"final_velocity[{i + 1}]": el.final_velocity,
                    f"final_stuck[{i + 1}]": el.final_stuck})  # fmt: skip
        if rate is not None:
            row.update({f"hunting[{i + 1}]": el.hunting,
                        f"reversals_per_second[{i + 1}]": el.reversals_per_second})  # fmt: skip
    row.update({f"final_y[{i + 1}]": float(y) for i, y in enumerate(sim.final_output)})
    if sim.final_counts is not None:
        row.update({f"final_counts[{i + 1}]": float(c) for i, c in enumerate(sim.final_counts)})
    return row


@dataclass(frozen=True, eq=False)
class DesignSweepTask(ChunkOfRuns):
    """Everything a worker needs to run some runs of a design sweep: the design, N, the axes'
    labels and values (a grid) or the draws, the options and the tolerance (plain data: it
    pickles, so a chunk is a self-contained task for any scheduler)."""

    design: Any
    N: np.ndarray
    labels: tuple[str, ...]
    grids: tuple[tuple[float, ...], ...]
    opts: dict
    tolerance: float
    draws: MultiDraws | None = None

    def row(self, values: dict[str, float]) -> dict[str, Any]:
        """The columns of the run of these values (:func:`_run`): the design on its varied plant."""
        return _run(vary_elements(self.design.plant, values), self.design, self.N, self.opts, self.tolerance)


def _checked(design: Any, N: Any) -> tuple[Any, np.ndarray]:
    from frictobs.errors import CertificateError
    from frictobs.synthesis.multi import MultiDesign
    from frictobs.synthesis.multi_feedback import MultiFeedback

    if not isinstance(design, MultiDesign):
        raise InputError(f"design must be a MultiDesign (synthesize_multi), received {type(design).__name__}")
    plant = design.plant
    if plant.frictions is None:
        raise InputError(
            f"the design's plant {plant.name!r} has no friction models (its lambdas are given): a sweep "
            "varies and simulates them; design it from a plant file with [[friction]] tables"
        )
    report = design.recheck()
    if not report.passed:
        raise CertificateError(
            f"the design fails its re-check ({'; '.join(report.failures)}); a sweep states what its "
            "certificate covers, so it needs a certified design"
        )
    N = N.N if isinstance(N, MultiFeedback) else N
    try:
        N = np.array(N, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"`N` must be a ({plant.p}, {plant.n}) array of numbers, received {N!r}") from None
    if N.shape != (plant.p, plant.n) or not np.all(np.isfinite(N)):
        raise InputError(f"`N` must be a finite ({plant.p}, {plant.n}) array, received shape {N.shape}")
    return design, N


def sweep_multi_design(
    design: Any,
    axes: Any = (),
    *,
    N: Any,
    x0: Any,
    xh0: Any,
    monte_carlo: int = 0,
    spreads: Any = (),
    seed: int = 0,
    T: float = 10.0,
    dt: float = 1e-4,
    tolerance: float = 1e-3,
    max_runs: int = 10_000,
    rate: float | None = None,
    quantize: float | None = None,
    scheduler: str = "inline",
    workers: int | None = None,
    chunk: int = 1,
    progress: bool | str = False,
) -> DesignSweepResult:
    """Run one p-element design on a grid of its elements' parameters or on Monte Carlo draws of
    them: each run's certificate (proven, or said unknown) and simulation (module docstring).

    Parameters
    ----------
    design : MultiDesign
        The design (re-checked here); its plant, with friction models, is the nominal one.
    axes : sequence of ElementAxis
        The grid (:func:`~frictobs.sweep.multi_params.parse_element_axis`); empty with
        ``monte_carlo``.
    N : (p, n) array_like or MultiFeedback
        The state feedback u = N xh + w of every run.
    x0, xh0 : (n,) array_like
        Initial plant and observer states of every run.
    monte_carlo, spreads, seed
        Instead of a grid, ``monte_carlo`` runs drawn from ``spreads`` (``NAME[i]=REL``,
        :mod:`frictobs.sweep.multi_draws`), run j from ``SeedSequence([seed, j])``.
    T, dt : float
        Simulated time and the (largest) plant step [s].
    tolerance : float
        A run is within when it does not diverge and ends with max |y_i| <= tolerance [units of y].
    max_runs : int
        The run budget: a sweep of more runs is refused before any.
    rate, quantize : float, optional
        The sampled controller [Hz] and the encoder counts of every output (needs ``rate``), as
        :func:`~frictobs.sweep.multi.sweep_multi`'s.
    scheduler, workers, chunk, progress
        As :func:`~frictobs.sweep.multi.sweep_multi`'s: the table is the same on every scheduler.

    Returns
    -------
    DesignSweepResult
        Columns ``run``, the axes' or draws' labels, ``status`` ("covered", "re-certified" or
        "not certified"), ``reason``, ``lambda[i]``, ``beta`` [1/s] and ``alpha`` of the run's
        certificate (NaN: none), ``theta[i]``, ``theorem2``, ``final_position_error`` [units of
        y], ``envelope_ratio``, ``envelope_proven``, ``diverged``, ``within``, ``final_y[i]``
        and per element ``stuck_time[i]`` [s], ``stick_events[i]``, ``slip_events[i]``,
        ``final_velocity[i]``, ``final_stuck[i]``; with ``rate``: ``hunting[i]``,
        ``reversals_per_second[i]`` and, with ``quantize``, ``final_counts[i]``.

    Raises
    ------
    InputError
        Not a MultiDesign, a plant without friction models, a bad N, axis, spread, option or
        start, a grid corner or draw that makes no valid plant, more runs than ``max_runs``.
    CertificateError
        The design fails its re-check.
    """
    design, N = _checked(design, N)
    plant = design.plant
    monte_carlo = as_count("monte_carlo", monte_carlo, minimum=0, what="the number of Monte Carlo runs")
    axes, draws, labels, size = _runs(plant, axes, monte_carlo, spreads, seed)
    budget = as_count("max_runs", max_runs, what="the run budget")
    if size > budget:
        raise InputError(f"the sweep has {size} runs beyond the run budget `max_runs` = {budget}; raise "
                         "`max_runs` or sweep fewer values")  # fmt: skip
    if rate is None and quantize is not None:
        raise InputError("`quantize` describes the sampled measurement: give `rate` too")
    opts = {
        "x0": as_vector("x0", x0, plant.n).tolist(), "xh0": as_vector("xhat0", xh0, plant.n).tolist(),
        "T": as_positive("T", T), "dt": as_positive("dt", dt),
        "rate": None if rate is None else as_positive("rate", rate),
        "quantize": None if quantize is None else as_positive("quantize", quantize),
    }  # fmt: skip
    tolerance = as_positive("tolerance", tolerance)
    _check_plants(plant, axes, draws, labels)
    from frictobs.sweep.run import chunk_spans, run_chunks
    from frictobs.sweep.schedulers import check_scheduler

    check_scheduler(scheduler)
    workers = None if workers is None else as_count("workers", workers)
    spans = chunk_spans(size, chunk)
    grids = tuple(tuple(float(v) for v in a.values) for a in axes)
    task = DesignSweepTask(design, N, labels, grids, opts, tolerance, draws=draws)
    parts = run_chunks(task, spans, scheduler=scheduler, workers=workers, progress=progress)
    rows = [row for a, _ in spans for row in parts[a]["rows"]]
    sampled = None if rate is None else (opts["rate"], opts["quantize"])
    columns = table_of(rows, design_columns_of(plant.p, list(labels), plant.m, sampled))
    summary = summarize_design_sweep(plant, columns, tolerance, design.beta)
    return DesignSweepResult(design=design, N=N, axes=axes, columns=columns, summary=summary, options=opts,
                             draws=draws, scheduler=scheduler, chunk=spans.chunk)  # fmt: skip
