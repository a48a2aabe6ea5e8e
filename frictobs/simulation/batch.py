"""Many runs that differ per member, in parallel: the entry point of robustness sweeps.

Layout
------
A batch has ``B`` members. Everything not listed here is common (gains, the controller's
model, x0, xh0, T, sampling, integrator, compensation, window). Per member ``i``, each column
is optional and, when given, has length B:

* ``plants[i]``: the simulated plant, its A and B (so the inertia J can vary; C and E must be
  the nominal plant's) and, unless ``frictions`` is given, its friction. Default: ``plant``.
* ``frictions[i]``: the plant friction that acts (Fs, Fc, vs, Fv, delta per branch).
  Default: the member's plant's friction.
* ``compensators[i]``: the compensator's friction model (eq. 11). Default:
  ``compensation.model``, else the model's friction, else the plant's.
* ``seeds[i]``: the seed of the member's measurement noise, ``numpy.random.default_rng(seeds[i])``
  (an int or a sequence of ints, e.g. ``(seed, run_index)`` for a sweep). Default:
  ``sampling.seed`` for every member.

Member i is exactly (bit for bit, same backend) the run of :func:`frictobs.simulation.simulate`
with its plant, friction, compensator and seed: members never interact, so the results do not
depend on the order of the members, on how a sweep cuts them into batches, or on how a run is
cut into chunks in time. A sweep that cuts its runs into batches therefore derives every run's
randomness from (seed, global run index) and passes it in ``seeds``.

Outputs (:class:`~frictobs.simulation.results.BatchResult`): ``metrics[i]`` (with the
hunting verdict), ``x_final[i]``, ``xhat_final[i]`` and the members' inputs. No time series
are kept; the work budget ``integrator.max_steps`` applies per member.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from frictobs._validate import as_count
from frictobs.controller.reference import Reference
from frictobs.errors import InputError
from frictobs.model.friction import FrictionModel
from frictobs.model.paper import FIG4_T
from frictobs.model.plant import Plant, as_plant
from frictobs.model.problem import Gains
from frictobs.simulation import _driver
from frictobs.simulation._evaluate import metrics
from frictobs.simulation._prepare import Member, prepare
from frictobs.simulation.api import _compensator, _option, _options, _setup, initial_state
from frictobs.simulation.options import Compensation, Envelope, Integrator, Sampling, Window
from frictobs.simulation.results import BatchResult

__all__ = ["simulate_batch"]


def _columns(
    frictions: Any, plants: Any, compensators: Any, seeds: Any
) -> tuple[int, dict[str, tuple | None]]:
    cols = {"frictions": frictions, "plants": plants, "compensators": compensators, "seeds": seeds}
    sizes = {}
    for name, col in cols.items():
        if col is not None:
            if isinstance(col, (str, bytes)) or not isinstance(col, Sequence):
                raise InputError(
                    f"{name} must be a sequence (one entry per member), received {type(col).__name__}"
                )
            cols[name] = tuple(col)
            sizes[name] = len(cols[name])
    if not sizes:
        raise InputError(
            "a batch needs at least one of frictions, plants, compensators or seeds (one per member)"
        )
    if len(set(sizes.values())) != 1:
        raise InputError(f"the member columns differ in length: {sizes}")
    B = next(iter(sizes.values()))
    if B == 0:
        raise InputError("the batch is empty; give at least one member")
    for name, cls in (("frictions", FrictionModel), ("plants", Plant), ("compensators", FrictionModel)):
        for i, v in enumerate(cols[name] or ()):
            if not isinstance(v, cls):
                raise InputError(f"{name}[{i}] must be a {cls.__name__}, received {v!r}")
    return B, cols


def _threads(threads: int | None, backend: str) -> int | None:
    if threads is None or backend != "numba":
        return None
    import numba

    top = numba.config.NUMBA_NUM_THREADS
    return as_count("threads", threads, minimum=1, maximum=top)


def simulate_batch(
    plant: Plant,
    *,
    gains: Gains,
    model: Plant | None = None,
    frictions: Sequence[FrictionModel] | None = None,
    plants: Sequence[Plant] | None = None,
    compensators: Sequence[FrictionModel] | None = None,
    seeds: Sequence[Any] | None = None,
    x0: Any = None,
    xhat0: Any = None,
    T: float = FIG4_T,
    sampling: Sampling | None = None,
    integrator: Integrator | None = None,
    compensation: Compensation | bool = True,
    window: Window | None = None,
    envelope: Envelope | None = None,
    threads: int | None = None,
    progress: _driver.Progress | bool | str | None = None,
    reference: Any = None,
) -> BatchResult:
    """Many closed-loop runs that differ per member (layout in :mod:`frictobs.simulation.batch`).

    ``plant`` is the nominal plant (C, E, and the default of every column); ``model`` the
    controller's (default ``plant``). With numba the members run in parallel threads
    (``threads``, default all cores). ``progress(done, total)`` is called after every chunk
    (integration steps over all members); ``progress=True`` shows a tqdm bar on stderr when it
    is a terminal, a mode of :data:`frictobs._progress.MODES` chooses (``"lines"``: plain lines).
    Other keywords as :func:`frictobs.simulation.simulate` (``reference``: every member follows it).

    Raises
    ------
    InputError
        As :func:`~frictobs.simulation.simulate`, for missing or unequal member columns, or a
        bad ``threads``.
    """
    plant = as_plant("plant", plant)
    B, cols = _columns(frictions, plants, compensators, seeds)
    model = plant if model is None else model
    options = _options(sampling, integrator, compensation, window, units=plant.units)
    env = None if envelope is None else _option("envelope", envelope, Envelope)
    members = []
    for i in range(B):
        p_i = cols["plants"][i] if cols["plants"] else plant
        f_i = cols["frictions"][i] if cols["frictions"] else p_i.friction
        c_i = (
            cols["compensators"][i]
            if cols["compensators"]
            else _compensator(options["compensation"], model, plant)
        )
        members.append(Member(plant=p_i, friction=f_i, compensator=c_i))
    seed_col = cols["seeds"] or (options["sampling"].seed,) * B
    ref = None if reference is None else Reference.parse(reference)
    p = prepare(
        plant, gains, members, model=model, z0=initial_state(plant, x0, xhat0, reference=ref), T=T,
        envelope=env, reference=ref, **options,
    )  # fmt: skip
    n_threads = _threads(threads, p.backend)
    shown = None
    if progress is True or isinstance(progress, str):
        from frictobs._progress import step_progress

        mode = "auto" if progress is True else progress
        progress, shown = step_progress(f"simulate_batch ({B} runs)", mode=mode)
    elif progress is False:
        progress = None
    run = lambda: _driver.run(p, seeds=seed_col, noise=options["sampling"].noise, progress=progress)  # noqa: E731
    try:
        if n_threads is None:
            out = run()
        else:
            import numba

            before = numba.get_num_threads()
            numba.set_num_threads(n_threads)
            try:
                out = run()
            finally:
                numba.set_num_threads(before)
    finally:
        if shown is not None:
            shown.close()
    n = p.n
    matches = all(m.compensator == m.friction for m in members)
    setup = _setup(p, plant, model, gains, options, 1, matches, None, ())
    return BatchResult(
        frictions=tuple(m.friction for m in members), compensators=tuple(m.compensator for m in members),
        seeds=tuple(seed_col), x_final=out.z[:, :n].copy(), xhat_final=out.z[:, n:].copy(),
        metrics=tuple(metrics(p, out.stats[i], out.ranges[i], out.z[i], options["window"]) for i in range(B)),
        setup=setup,
    )  # fmt: skip
