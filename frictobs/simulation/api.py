"""The public simulation functions: one run, a design's run, a batch, and the Fig. 4 set-up."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from typing import Any

import numpy as np

from frictobs._validate import MAX_ENTRY, as_count, as_positive, as_vector, check_magnitude
from frictobs.controller.reference import Reference
from frictobs.errors import CertificateError, InputError
from frictobs.model.friction import FrictionModel, StribeckBranch
from frictobs.model.paper import FIG4_T, FIG4_X0, FIG4_XHAT0, NOMINAL_K, NOMINAL_L, NOMINAL_N
from frictobs.model.plant import Plant, as_plant
from frictobs.model.problem import Gains
from frictobs.simulation import _driver
from frictobs.simulation._evaluate import metrics
from frictobs.simulation._layout import CA_IR
from frictobs.simulation._prepare import Member, Prepared, envelope_reasons, prepare
from frictobs.simulation.options import (
    Compensation,
    Envelope,
    Integrator,
    Recording,
    Sampling,
    Window,
    recorded_count,
)
from frictobs.simulation.results import SimulationResult, SimulationSetup

__all__ = ["envelope_caveat", "fig4", "initial_state", "perturbed_frictions", "simulate", "simulate_design"]


def _option(name: str, value: Any, cls: type) -> Any:
    """``value`` checked to be a ``cls`` option object; None gives ``cls()``, its defaults."""
    if value is None:
        return cls()
    if not isinstance(value, cls):
        raise InputError(f"{name} must be a frictobs.simulation.{cls.__name__}, received {value!r}")
    return value


#: Largest initial state entry: 1e6 times it (the divergence bound), times gains and the
#: plant's entries, stays far inside double precision.
MAX_INITIAL = MAX_ENTRY  # the entry bound of the plant's matrices


#: Most friction models :func:`perturbed_frictions` draws (each a batch member).
MAX_MODELS = 10**6


def initial_state(
    plant: Plant, x0: Any = None, xhat0: Any = None, *, reference: Reference | None = None
) -> np.ndarray:
    """``[x0; xh0]``; each defaults to the Fig. 4 experiment's for a rotary plant with 2 states
    (x(0) = [-1.57, 0], xh(0) = [-1.5, 0]) and must be given otherwise (a linear axis has no
    default start: the arm's 1.57 rad is no move of a stage); with a ``reference`` both default
    to the reference's start ``[p_r, v_r]`` (the origin for a step)."""
    out = []
    d_x0, d_xh0 = FIG4_X0, FIG4_XHAT0
    if reference is not None and plant.n == 2:
        d_x0 = d_xh0 = list(reference.start())
    for name, value, default in (("x0", x0, d_x0), ("xhat0", xhat0, d_xh0)):
        if value is None:
            if plant.n != 2:
                raise InputError(
                    f"{name} is needed: the default (the Fig. 4 experiment) is for 2 states, "
                    f"{plant.name!r} has n = {plant.n} (give `{name}` with {plant.n} numbers)"
                )
            if plant.units != "rotary" and reference is None:
                u = plant.unit
                raise InputError(
                    f"{name} is needed: the default start (the Fig. 4 experiment's) is the paper's "
                    f"arm's, and {plant.name!r} is a linear axis (give `{name}` with {plant.n} numbers, "
                    f"in {u.position} and {u.velocity})"
                )
            value = default
        vec = as_vector(name, value, plant.n)
        check_magnitude(
            name, vec, action="follow in a simulation",
            remedy="the divergence bound is 1e6 times the initial scale: change the units",
        )  # fmt: skip
        out.append(vec)
    return np.concatenate(out)


def _compensator(compensation: Compensation, model: Plant, plant: Plant) -> FrictionModel:
    comp = compensation.model or model.friction or plant.friction
    if comp is None:
        raise InputError(
            f"no friction model for the compensator: {model.name!r} has none; give Compensation(model=...)"
        )
    return comp


def _setup(
    p: Prepared, plant: Plant, model: Plant, gains: Gains, options: dict[str, Any], stride: int,
    matches: bool, certified: bool | None, failures: Sequence[str],
) -> SimulationSetup:  # fmt: skip
    s, i, c = options["sampling"], options["integrator"], options["compensation"]
    z0 = p.z0
    return SimulationSetup(
        plant=plant.name, model=model.name, mode="sampled" if s.sampled else "continuous", T=p.T,
        T_requested=p.T_requested, dt=p.loop.h, rate=s.rate, substeps=p.loop.sub, quantize=s.quantize,
        gear_ratio=s.gear_ratio, quantum=s.quantum, noise=s.noise, seed=s.seed, compensation=c.enabled,
        compensation_gain=c.gain, deadzone=c.deadzone, compensator_matches_plant=matches,
        friction_step=i.friction_step, L=gains.L.tolist(), k=gains.k.tolist(), N=gains.N.ravel().tolist(),
        x0=z0[: p.n].tolist(), xhat0=z0[p.n :].tolist(), backend=p.backend, record_every=stride,
        max_steps=i.max_steps, divergence_bound=p.watch.zmax, envelope_caveat=p.env_caveat,
        certified=certified, certificate_failures=tuple(failures), scheme=s.scheme if s.sampled else None,
        reference=None if p.reference is None else p.reference.to_dict(), feedback=p.feedback,
        load_torque=plant.load_torque, load_state=model.load_state, units=plant.units,
    )  # fmt: skip


def _single(
    plant: Plant, gains: Gains, *, model: Plant | None, z0: np.ndarray, T: float, options: dict[str, Any],
    recording: Recording, envelope: Envelope | None, progress: Any, certified: bool | None = None,
    failures: Sequence[str] = (), caveats: Sequence[str] = (), reference: Reference | None = None,
    feedback: str = "observer",
) -> SimulationResult:  # fmt: skip
    model = plant if model is None else model  # plant: checked by the callers (as_plant)
    if model.units != plant.units:
        raise InputError(
            f"the controller's model {model.name!r} is in {model.units} units, the simulated plant "
            f"{plant.name!r} in {plant.units}: simulate a plant of the same axis"
        )
    comp = _compensator(options["compensation"], model, plant)
    member = Member(plant=plant, friction=plant.friction, compensator=comp)
    p = prepare(
        plant, gains, [member], model=model, z0=z0, T=T, envelope=envelope, caveats=caveats,
        reference=reference, feedback=feedback, **options,
    )  # fmt: skip
    stride = recording.stride(p.loop.K)
    rec = _driver.new_record(p.n, p.m, recorded_count(p.loop.K, stride), stride)
    s = options["sampling"]
    out = _driver.run(p, seeds=[s.seed], noise=s.noise, record=rec, progress=progress)
    R = int(out.carry[0, CA_IR])
    n = p.n
    x, xhat = rec.z[:R, :n], rec.z[:R, n:]
    setup = _setup(p, plant, model, gains, options, stride, comp == plant.friction, certified, failures)
    return SimulationResult(
        t=rec.t[:R], x=x, xhat=xhat, y=x @ plant.C.T, y_meas=rec.ym[:R], u=rec.u[:R], friction=rec.f[:R],
        v_hat=rec.vh[:R], mode=rec.mode[:R],
        metrics=metrics(p, out.stats[0], out.ranges[0], out.z[0], options["window"]), setup=setup,
        E=plant.E.ravel().copy(), C=plant.C.copy(), x_ref=_recorded_reference(p, rec.t[:R]),
    )  # fmt: skip


def _recorded_reference(p: Prepared, t: np.ndarray) -> np.ndarray | None:
    """x_r at the recorded times (rows of the kernel's reference, k = t / Ts), None without one."""
    if not p.loop.track:
        return None
    k = np.minimum(np.rint(t / p.loop.Ts).astype(np.int64), p.loop.K)
    return p.loop.ref[k, : p.n].copy()


def _reference(reference: Any) -> Reference | None:
    return None if reference is None else Reference.parse(reference)


def _options(
    sampling: Any, integrator: Any, compensation: Any, window: Any, *, units: str = "rotary"
) -> dict[str, Any]:
    return {
        "sampling": _option("sampling", sampling, Sampling).for_units(units),
        "integrator": _option("integrator", integrator, Integrator),
        "compensation": Compensation.of(compensation),
        "window": _option("window", window, Window),
    }


def simulate(
    plant: Plant,
    *,
    gains: Gains,
    model: Plant | None = None,
    x0: Any = None,
    xhat0: Any = None,
    T: float = FIG4_T,
    sampling: Sampling | None = None,
    integrator: Integrator | None = None,
    compensation: Compensation | bool = True,
    recording: Recording | None = None,
    window: Window | None = None,
    envelope: Envelope | None = None,
    progress: _driver.Progress | None = None,
    reference: Reference | str | None = None,
    feedback: str = "observer",
) -> SimulationResult:
    """Simulate the closed loop of eq. (9)-(12) with set-valued friction.

    Parameters
    ----------
    plant : Plant
        The simulated plant of eq. (9) with the friction that acts.
    gains : Gains
        L, k and N of eq. (10)-(12) (N is needed).
    model : Plant, optional
        The plant the controller was designed for: its A, B, C, E in the observer (12) and
        v_hat, its friction in the compensation (11). Default: ``plant`` (exact model).
    x0, xhat0 : (n,) array_like, optional
        Initial state and estimate; default the Fig. 4 experiment's for n = 2 (an error
        otherwise: give them).
    T : float
        Duration [s], run as a whole number K of steps (continuous) or samples (sampled):
        ``K = round(T / Ts)``, so the run differs from T by at most half a step
        (``setup.T``); a T below one step or sample is refused.
    sampling, integrator, compensation, recording, window : option objects, optional
        See :mod:`frictobs.simulation.options`; None gives the option's defaults
        (``Sampling()``: continuous time; ``Integrator()``: dt = 1e-4 s, implicit friction
        step; ...). ``compensation`` may be a bool (on / off).
    envelope : Envelope, optional
        alpha and beta of eq. (15), checked along the run when Theorem 1's assumptions hold
        (continuous, exact position, the plant's friction and matrices in the controller,
        no remedies); otherwise ``metrics.envelope_not_checked`` says why.
    progress : callable, optional
        ``progress(done, total)`` in integration steps, after every chunk (~0.04 s).
    reference : Reference or str, optional
        A trajectory to follow (:class:`~frictobs.controller.reference.Reference`, or its text
        ``step:A``, ``ramp:V``, ``scurve:A,V,ACC``, ``triangle:A,V`` or a CSV file): the control
        is ``u = N (xh - x_r) + u_ff + c F(v_hat)`` (:mod:`frictobs.controller.tracking`), the
        reference sampled at the controller's samples (every step in continuous mode);
        ``x0`` and ``xhat0`` default to its start. ``metrics.tracking`` holds the tracking
        error. None: regulation to the origin.
    feedback : {"observer", "difference"}
        What N acts on: the observer's estimate, or (``"difference"``, sampled ZOH without
        compensation) the position and its backward difference, the velocity-feedback-only
        controller of equal bandwidth (:data:`frictobs.simulation._prepare.FEEDBACKS`).

    Returns
    -------
    SimulationResult

    Raises
    ------
    InputError
        Bad shapes or options, a T below one step, a run beyond ``integrator.max_steps``, or a
        step too large for the implicit friction step to be unique.

    Notes
    -----
    The run stops early as diverged when ``|[x; xh]|_inf`` exceeds ``integrator.divergence``
    times the initial scale, ``max(|[x0; xh0]|_inf, |(A + B N)^-1 B| max(Fs+, Fs-))`` (the
    displacement the static friction causes through the loop), or is not finite.
    """
    plant = as_plant("plant", plant)
    ref = _reference(reference)
    z0 = initial_state(plant, x0, xhat0, reference=ref)
    env = None if envelope is None else _option("envelope", envelope, Envelope)
    return _single(
        plant, gains, model=model, z0=z0, T=T,
        options=_options(sampling, integrator, compensation, window, units=plant.units),
        recording=_option("recording", recording, Recording), envelope=env, progress=progress,
        reference=ref, feedback=feedback,
    )  # fmt: skip


def _recheck(design: Any) -> tuple[bool, list[str]]:
    """Whether ``design`` passes its independent re-check, and what failed."""
    report = design.recheck(plant_friction=True)
    return bool(report.passed), list(report.failures)


def simulate_design(
    design: Any,
    *,
    plant: Plant | None = None,
    N: Any = None,
    x0: Any = None,
    xhat0: Any = None,
    T: float = FIG4_T,
    sampling: Sampling | None = None,
    integrator: Integrator | None = None,
    compensation: Compensation | bool = True,
    recording: Recording | None = None,
    window: Window | None = None,
    envelope: bool = True,
    uncertified: bool = False,
    progress: _driver.Progress | None = None,
    reference: Reference | str | None = None,
    feedback: str = "observer",
) -> SimulationResult:
    """Simulate a :class:`frictobs.synthesis.design.Design` (the gains of ``frictobs synthesize``).

    The design is re-checked first (independently of the solver): one that fails is refused
    with a :class:`~frictobs.errors.CertificateError` naming the failed check, unless
    ``uncertified=True``, which runs it and marks the result (``setup.certified`` False, the
    failures in ``setup.certificate_failures``; no envelope verdict). The design's plant is
    the controller's model (observer matrices, compensator friction); ``plant`` replaces the
    simulated plant (same n and m), e.g. with other friction or inertia. ``N`` replaces or
    supplies the feedback gain; a given ``N`` joins the re-check (Theorem 2: A + B N Hurwitz for
    the design's plant), so an unstable one is refused like a failing design. With
    ``envelope=True`` the certificate's alpha and beta are checked along the run (eq. 15) when
    Theorem 1's assumptions hold. ``x0`` and ``xhat0`` default to the Fig. 4 experiment's for a
    2-state plant (as ``frictobs simulate``), or to the start of a ``reference``; other
    keywords (``reference``, ``feedback``) are those of :func:`simulate`.
    """
    from frictobs.synthesis.design import Design

    if not isinstance(design, Design):
        raise InputError(f"design must be a frictobs Design, received {type(design).__name__}")
    passed, failures = _recheck(design)
    model = design.plant
    sim = model if plant is None else as_plant("plant", plant)
    given_N = N is not None
    if N is None:
        N = design.N
    if N is None:
        raise InputError("the design has no feedback gain N; give `N`, A + B N Hurwitz (Theorem 2)")
    gains = design.gains if not given_N else design.problem.check(design.gains.with_N(N))
    if given_N:  # the re-check covered the design's own N: Theorem 2 for the one that runs
        from frictobs.checks.recheck import hurwitz_check

        theorem2 = hurwitz_check(model.A, model.B, gains.N)
        if not theorem2.passed:
            passed, failures = False, [*failures, "with the given N: " + theorem2.describe()]
    if not passed and not uncertified:
        raise CertificateError(
            "the design fails its independent re-check (" + "; ".join(failures) + "); "
            "simulate it anyway with `uncertified`, marked as uncertified"
        )
    env = Envelope(alpha=design.alpha, beta=design.beta) if envelope else None
    ref = _reference(reference)
    return _single(
        sim, gains, model=model, z0=initial_state(model, x0, xhat0, reference=ref), T=T,
        options=_options(sampling, integrator, compensation, window, units=sim.units),
        recording=_option("recording", recording, Recording), envelope=env, progress=progress,
        certified=passed, failures=failures, caveats=() if passed else ["the design failed its re-check"],
        reference=ref, feedback=feedback,
    )  # fmt: skip


@functools.cache
def _fig4_parts() -> tuple[Plant, Gains]:
    """The arm of eq. (27) and the Table II gains, built (and checked) once: both are immutable
    (frozen, read-only arrays), so every :func:`fig4` call may share them."""
    from frictobs.model.plant import rotating_arm

    return rotating_arm(), Gains(L=NOMINAL_L, k=NOMINAL_K, N=NOMINAL_N)


def fig4(
    *,
    compensation: Compensation | bool = True,
    plant: Plant | None = None,
    T: float = FIG4_T,
    sampling: Sampling | None = None,
    integrator: Integrator | None = None,
    recording: Recording | None = None,
    window: Window | None = None,
    progress: _driver.Progress | None = None,
) -> SimulationResult:
    """The paper's Fig. 4 set-up: the arm (eq. 27), Table II nominal gains, x(0), xh(0), 10 s."""
    arm, gains = _fig4_parts()
    return simulate(
        arm if plant is None else plant, gains=gains,
        x0=FIG4_X0, xhat0=FIG4_XHAT0, T=T, sampling=sampling, integrator=integrator,
        compensation=compensation, recording=recording, window=window, progress=progress,
    )  # fmt: skip


def envelope_caveat(
    plant: Plant,
    *,
    model: Plant | None = None,
    sampling: Sampling | None = None,
    compensation: Compensation | bool = True,
) -> str:
    """Why the eq. (15) envelope does not apply to a run ("" when it does).

    Theorem 1 bounds the observer error of the continuous loop with exact position and the
    plant's own friction and matrices in the controller; sampling, quantisation, noise, another
    compensator model, a remedy (gain, dead-zone) or no compensation leave its assumptions.
    """
    model = plant if model is None else model
    comp = Compensation.of(compensation)
    compensator = _compensator(comp, model, plant)
    return ", ".join(
        envelope_reasons(
            plant, plant.friction, model, _option("sampling", sampling, Sampling), comp, compensator
        )
    )


def perturbed_frictions(
    model: FrictionModel, count: int, *, spread: float = 0.1, seed: int = 0
) -> tuple[FrictionModel, ...]:
    """``count`` friction models with Fs, Fc and vs of each branch scaled by 1 + U(-spread, spread).

    Fc is capped at the perturbed Fs (a Stribeck curve needs Fs >= Fc); delta, Fv and the form
    are kept. Seeded: the same arguments give the same models.
    """
    if not isinstance(model, FrictionModel):
        raise InputError(f"model must be a FrictionModel, received {model!r}")
    count = as_count("count", count)
    if count > MAX_MODELS:
        shown = count if count < 1e15 else "more than 1e15"
        raise InputError(f"count must be at most {MAX_MODELS:g} friction models, received {shown}")
    seed = as_count("seed", seed, minimum=0)
    spread = as_positive("spread", spread, allow_zero=True)
    if spread >= 1:
        raise InputError(f"spread must be below 1 (a relative perturbation), received {spread}")
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(int(count)):
        fac = 1.0 + spread * rng.uniform(-1.0, 1.0, size=(2, 3))
        branches = []
        for b, f in zip((model.positive, model.negative), fac, strict=True):
            Fs = b.Fs * f[0]
            branches.append(
                StribeckBranch(
                    Fs=Fs, Fc=min(b.Fc * f[1], Fs), vs=b.vs * f[2], delta=b.delta, Fv=b.Fv, form=b.form
                )
            )
        out.append(FrictionModel(branches[0], branches[1]))
    return tuple(out)
