"""Closed-loop simulation with set-valued friction (eq. 9-12): Fig. 4, sampled data, metrics.

The loop is the plant (9) ``x' = A x - B F(E x) + B u``, ``y = C x``, the controller (10)
``u = N xh + F(v_hat, N xh)`` with ``v_hat = E xh + k (y - C xh)`` and the compensation term
of eq. (11) (``u = N xh`` without compensation), and the observer (12)
``xh' = (A + B N) xh + L (y - C xh)``. The compensator's friction model may differ from the
plant's (over- and under-compensation); by default it is the plant's.

Friction is set-valued (Remark 2): at v = 0 the force is any value in ``[-Fs-, Fs+]``, so the
plant really sticks, and solutions are Filippov solutions.

Integrator (time-stepping, implicit in the new velocity)
--------------------------------------------------------
Over one step of length h the inputs that are not part of the linear dynamics are held: the
compensation w (continuous mode) or the whole control u (sampled mode), and the friction
force f. The linear part is then advanced *exactly* by the matrix exponential (zero-order
hold discretisation),

    z+ = Phi z + Gam (w - f),   Phi = exp(A_z h),   Gam = int_0^h exp(A_z s) ds B_z,

with ``z = [x; xh]`` in continuous mode (plant and observer together, so ``N xh`` and
``L (y - C xh)`` act continuously) and ``z = x`` in sampled mode. The force f is taken at the
*end* of the step (implicit Euler for the friction, a Moreau-type time-stepping): with
``v~`` the velocity the step would reach without friction and ``gam = E_z Gam`` (= h E B to
first order), the new velocity solves

    v+ = v~ - gam f,   f in F(v+).

* Stick if ``-gam Fs- <= v~ <= gam Fs+``: ``v+ = 0`` and ``f = v~ / gam`` (the stiction force
  that keeps the plant at rest, inside the interval).
  While the plant stays stuck, the step uses the exact stuck dynamics instead,
  ``x' = (I - B E / (E B)) A x`` (the friction absorbs u), so that the velocity is zero
  through the whole step and the position does not creep.
* Otherwise slide on the branch of the sign of ``v~``: ``s + gam g(s) = |v~|`` for the speed
  ``s = |v+| > 0``, solved by Newton's method (started from the previous step's solution)
  safeguarded by bisection on the bracket ``[0, (|v~| - gam Fs) / (1 + gam lambda_b)]``; an
  iterate is accepted when the residual, or the quadratic error bound of the last Newton step
  (from the largest curvature of g), is at the rounding level of ``|v~|``. Iteration counts and
  any failure to converge are reported in the metrics.

The compensation w is a function of the *estimated* state; in continuous mode it is held
over the step at its value for the state predicted at the end of the step (free response plus
the previous step's held forces), the instant at which the friction force is taken, so that
plant friction and compensation change sign in the same step when the estimate is good.
(Taking w at the start of the step instead leaves, at every velocity reversal, an O(h) kick
in the observer error e = x - xh that the eq. (15) envelope of a fast design cannot absorb.)

The map ``v -> v + gam F(v)`` is strictly increasing, hence the new velocity unique, exactly
when ``1 + gam lambda_b > 0`` on both branches (lambda_b the branch's sector constant, eq. 5-7);
this is checked and an error names the largest admissible step. The scheme is exact for the
linear part, exact during sliding with Coulomb friction, and first order in h otherwise
(friction and compensation are held over a step); stick/slip switching needs no event
location, and sticking is exact: at rest the velocity is zero to the last bit, instead of
the spurious chattering of an explicit step.

Step control is by the fixed step ``dt`` (continuous mode) or the substeps ``ceil(Ts / dt)``
of the plant between two samples (sampled mode). The step convergence of a result can be
checked by halving ``dt``; the tests do so for the paper's Fig. 4 set-up.

Sampled-data mode
-----------------
With ``rate`` given, the controller and observer run at the sample times ``t_k = k / rate``:
the measurement ``y_k`` (true output plus optional Gaussian noise, then optionally quantised
to whole encoder counts, rounding to the nearest count) gives ``v_hat_k`` and ``u_k``, which is
held (zero-order hold) while the plant is integrated with the substeps above; the observer
(12) is advanced by its exact discretisation with ``y_k`` held, ``xh+ = exp(Ao Ts) xh +
int_0^Ts exp(Ao s) ds L y_k``, ``Ao = A + B N - L C``. No computation delay is modelled.
Quantisation: ``quantize`` counts per revolution of the measured coordinate times
``gear_ratio`` (motor revolutions per revolution of y; the paper's encoder has 2e4 counts per
*motor* revolution and does not give the transmission ratio, so the default ``gear_ratio=1``
treats the counts as per revolution of y, which is the coarsest reading). The quantum is
``2 pi / (quantize * gear_ratio)`` in units of y.

Implementation
--------------
This module holds the public functions; :mod:`frictobs._simprep` checks the options and
discretises the loop, :mod:`frictobs._simkernel` steps it (numba, with a pure-Python twin),
:mod:`frictobs._simmetrics` turns the kernel's statistics into metrics, and
:mod:`frictobs._simresult` holds the result classes (all importable from here).

References
----------
Remark 2 and eq. (9)-(12), (15) of the paper; J.J. Moreau, "Unilateral contact and dry
friction in finite freedom dynamics" (1988) for the time-stepping idea.
"""

from __future__ import annotations

import inspect
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

from ._simmetrics import fresh_stats, fresh_wmm, metrics
from ._simprep import DEFAULT_DT, friction_rows, prepare, uniqueness
from ._simresult import BatchResult, SimulationMetrics, SimulationResult, SimulationSetup
from ._validate import as_positive
from .errors import InputError
from .friction import FrictionModel, StribeckBranch
from .plant import Plant

__all__ = [
    "DEFAULT_DT",
    "FIG4_X0",
    "FIG4_XHAT0",
    "NOMINAL_K",
    "NOMINAL_L",
    "NOMINAL_N",
    "BatchResult",
    "SimulationMetrics",
    "SimulationResult",
    "SimulationSetup",
    "envelope_caveat",
    "fig4",
    "perturbed_frictions",
    "simulate",
    "simulate_batch",
    "simulate_design",
]

#: Nominal gains of Table II: k [1/s], L [1/s, 1/s^2], N [N m/rad, N m s/rad].
NOMINAL_K = (98.0,)
NOMINAL_L = (100.0, 80.0)
NOMINAL_N = (-8.0, -0.9)
#: Initial state and estimate of the Fig. 4 experiment [rad, rad/s].
FIG4_X0 = (-1.57, 0.0)
FIG4_XHAT0 = (-1.5, 0.0)

Backend = Literal["auto", "numba", "python"]
FrictionStep = Literal["implicit", "explicit"]


# -- public API -----------------------------------------------------------------------------
def simulate(
    plant: Plant,
    *,
    L: Any,
    k: Any,
    N: Any,
    x0: Any = None,
    xhat0: Any = None,
    T: float = 10.0,
    dt: float | None = None,
    rate: float | None = None,
    quantize: float | None = None,
    gear_ratio: float = 1.0,
    noise: float = 0.0,
    seed: int | None = 0,
    compensation: bool = True,
    compensator: FrictionModel | None = None,
    friction_step: FrictionStep = "implicit",
    alpha: float | None = None,
    beta: float | None = None,
    window: float | None = None,
    settle_fraction: float = 0.02,
    oscillation_tol: float = 1e-6,
    envelope_floor: float = 1e-9,
    record_every: int = 1,
    backend: Backend = "auto",
) -> SimulationResult:
    """Simulate the closed loop of eq. (9)-(12) with set-valued friction.

    Parameters
    ----------
    plant : Plant
        Plant of eq. (9) with its friction model (the friction that acts).
    L : (n, m) array_like
        Observer gain of eq. (12).
    k : (m,) array_like
        Weighting in the compensator's velocity, eq. (10).
    N : (1, n) array_like
        State-feedback gain, eq. (10).
    x0, xhat0 : (n,) array_like, optional
        Initial state and estimate (default: the origin). Fig. 4: :data:`FIG4_X0`,
        :data:`FIG4_XHAT0`.
    T : float
        Simulated time [s], rounded to a whole number of steps (samples).
    dt : float, optional
        Plant integration step [s] (default :data:`DEFAULT_DT`); in sampled mode the largest
        substep, the sample period is divided into ``ceil(1 / (rate dt))`` equal substeps.
    rate : float, optional
        Sample rate of controller and observer [Hz] (sampled-data mode, zero-order hold);
        None: continuous-time controller and observer.
    quantize : float, optional
        Encoder counts per revolution (sampled mode); the quantum is
        ``2 pi / (quantize * gear_ratio)`` [rad].
    gear_ratio : float
        Revolutions of the encoder shaft per revolution of y (default 1: counts per
        revolution of y).
    noise : float
        Standard deviation of Gaussian measurement noise [rad] (sampled mode).
    seed : int or None
        Seed of the noise (default 0: reproducible).
    compensation : bool
        Apply the compensation term of eq. (11); False gives ``u = N xh`` with the same observer.
    compensator : FrictionModel, optional
        Friction model of the compensator (default: the plant's).
    friction_step : {"implicit", "explicit"}
        ``"implicit"`` (default) is the set-valued time-stepping above. ``"explicit"`` is the
        forward Euler method on the whole loop with the friction at the old velocity and
        sign(0) = 0 (no matrix exponential); it cannot stick and exists only to show the
        spurious oscillation such a step produces.
    alpha, beta : float, optional
        Constants of eq. (15) (alpha [-], beta [1/s]); when given, |e(t)| is checked against
        ``alpha |e(0)| exp(-beta t)`` at every sample. Theorem 1 guarantees the envelope for
        the continuous-time loop with the compensator's model equal to the plant's; with
        sampling, quantisation, noise or a different compensator the check is informative.
    window : float, optional
        Final window for the limit-cycle test and ``final_window_error`` [s]; default T/5.
    settle_fraction : float
        Settling band as a fraction of |y(0)|_inf (default 2 %).
    oscillation_tol : float
        Amplitude below which an oscillation is not reported as a limit cycle [rad].
    envelope_floor : float
        Absolute slack of the envelope check relative to max(|e(0)|, |x0|, |xh0|): below it
        the check is not informative (rounding) [-].
    record_every : int
        Record every ``record_every``-th sample (metrics always use every step).
    backend : {"auto", "numba", "python"}
        Compiled kernel or its pure-Python twin (same algorithm); "auto" prefers numba.

    Returns
    -------
    SimulationResult

    Raises
    ------
    InputError
        Bad shapes, non-finite or out-of-range options, or a step too large for the
        implicit friction step to be unique.
    """
    p = prepare(
        plant, L=L, k=k, N=N, x0=x0, xhat0=xhat0, T=T, dt=dt, rate=rate, quantize=quantize,
        gear_ratio=gear_ratio, noise=noise, seed=seed, compensation=compensation,
        compensator=compensator, friction_step=friction_step, alpha=alpha, beta=beta, window=window,
        settle_fraction=settle_fraction, oscillation_tol=oscillation_tol,
        envelope_floor=envelope_floor, backend=backend,
    )  # fmt: skip
    if not isinstance(record_every, (int, np.integer)) or record_every < 1:
        raise InputError(f"record_every must be a positive integer, received {record_every!r}")
    from ._simkernel import get_run

    n, m, stride = p.n, p.m, int(record_every)
    nrec = p.K // stride + 1 + (1 if p.K % stride else 0)
    rec_t, rec_u, rec_f, rec_vh = (np.empty(nrec) for _ in range(4))
    rec_z = np.empty((nrec, 2 * n))
    rec_mode = np.empty(nrec, dtype=np.int8)
    rec = (stride, rec_t, rec_z, rec_u, rec_f, rec_vh, rec_mode, True)
    stats, wmm = fresh_stats(), fresh_wmm(m)
    z = p.z0.copy()
    has_noise = p.noise is not None
    noise = p.noise if has_noise else np.zeros((1, m))
    get_run(p.setup.backend)(p.loop, *p.dims, p.fr, p.crow, noise, has_noise, z, rec, p.watch, stats, wmm)
    x, xhat = rec_z[:, :n], rec_z[:, n:]
    return SimulationResult(
        t=rec_t, x=x, xhat=xhat, y=x @ p.C.T, u=rec_u, friction=rec_f, v_hat=rec_vh, mode=rec_mode,
        metrics=metrics(p, stats, wmm, z), setup=p.setup, E=p.E, C=p.C.copy(),
    )  # fmt: skip


def envelope_caveat(
    *,
    plant: Plant,
    compensator: FrictionModel | None,
    compensation: bool = True,
    rate: float | None = None,
    quantize: float | None = None,
    noise: float = 0.0,
) -> str:
    """Why the eq. (15) envelope does not apply to a simulation ("" when it does).

    Theorem 1 bounds the observer error for the continuous loop with exact position and the
    plant's own friction model in the compensator; sampling, quantisation, noise, a different
    compensator model or no compensation at all leave its assumptions.
    """
    reasons = []
    if rate is not None:
        reasons.append("sampled-data control")
    if quantize:
        reasons.append("quantised position")
    if noise:
        reasons.append("measurement noise")
    if not compensation:
        reasons.append("no compensation")
    if compensator is not None and compensator != plant.friction:
        reasons.append("the compensator's friction model differs from the plant's")
    return ", ".join(reasons)


def simulate_design(
    design: Any, *, plant: Plant | None = None, envelope: bool = True, **kwargs: Any
) -> SimulationResult:
    """Simulate a :class:`frictobs.design.Design` (the gains of ``frictobs synthesize``).

    The design's L, k and N are used, its plant's friction is the compensator's model, and
    (with ``envelope=True``) its certificate's alpha and beta are checked along the
    trajectory (eq. 15), when the envelope applies (see :func:`envelope_caveat`). ``plant``
    replaces the simulated plant (same n and m), for example
    one with perturbed friction; other keywords go to :func:`simulate` (``N`` overrides or
    supplies the feedback gain).
    """
    from .design import Design

    if not isinstance(design, Design):
        raise InputError(f"design must be a frictobs Design, received {type(design).__name__}")
    sim_plant = design.plant if plant is None else plant
    if not isinstance(sim_plant, Plant):
        raise InputError(f"plant must be a frictobs Plant, received {type(sim_plant).__name__}")
    if (sim_plant.n, sim_plant.m) != (design.plant.n, design.plant.m):
        raise InputError(
            f"the plant has n = {sim_plant.n}, m = {sim_plant.m} but the design is for "
            f"n = {design.plant.n}, m = {design.plant.m}"
        )
    N = kwargs.pop("N", None)
    if N is None:
        N = design.N
    if N is None:
        raise InputError("the design has no feedback gain N; give N=... (A + B N Hurwitz, Theorem 2)")
    kwargs.setdefault("compensator", design.plant.friction)
    caveat = envelope_caveat(
        plant=sim_plant, compensator=kwargs["compensator"], compensation=kwargs.get("compensation", True),
        rate=kwargs.get("rate"), quantize=kwargs.get("quantize"), noise=kwargs.get("noise", 0.0),
    )  # fmt: skip
    if envelope and not caveat:
        kwargs.setdefault("alpha", design.alpha)
        kwargs.setdefault("beta", design.beta)
    return simulate(sim_plant, L=design.L, k=design.k, N=N, **kwargs)


def fig4(*, compensation: bool = True, plant: Plant | None = None, **kwargs: Any) -> SimulationResult:
    """The paper's Fig. 4 set-up: the arm (eq. 27), Table II nominal gains, x0, xh0, T = 10 s.

    Keywords go to :func:`simulate` and override the defaults.
    """
    from .plant import rotating_arm

    opts: dict[str, Any] = {
        "L": NOMINAL_L, "k": NOMINAL_K, "N": NOMINAL_N, "x0": FIG4_X0, "xhat0": FIG4_XHAT0, "T": 10.0,
    }  # fmt: skip
    opts.update(kwargs)
    return simulate(rotating_arm() if plant is None else plant, compensation=compensation, **opts)


def perturbed_frictions(
    model: FrictionModel, count: int, *, spread: float = 0.1, seed: int = 0
) -> tuple[FrictionModel, ...]:
    """``count`` friction models with Fs, Fc and vs of each branch scaled by 1 + U(-spread, spread).

    Fc is capped at the perturbed Fs (a Stribeck curve needs Fs >= Fc); delta, Fv and the form
    are kept. Seeded: the same arguments give the same models.
    """
    if not isinstance(model, FrictionModel):
        raise InputError(f"model must be a FrictionModel, received {model!r}")
    if not isinstance(count, (int, np.integer)) or count < 1:
        raise InputError(f"count must be a positive integer, received {count!r}")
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


def simulate_batch(
    plant: Plant, frictions: Sequence[FrictionModel], *, threads: int | None = None, **options: Any
) -> BatchResult:
    """Many runs of :func:`simulate` that differ only in the plant's friction, in parallel.

    Each member uses ``frictions[i]`` as the plant friction and the common compensator
    (default: ``plant.friction``, i.e. the nominal model: a robustness study of over- and
    under-compensation). No time series are kept. With numba the members run in parallel
    threads.

    Parameters
    ----------
    plant : Plant
        The plant of eq. (9); its friction is replaced by each member's.
    frictions : sequence of FrictionModel
        Plant friction of each member.
    threads : int, optional
        Threads of the numba backend (default: all cores).
    **options
        The keyword options of :func:`simulate`, with its defaults (``L``, ``k`` and ``N`` are
        required), except ``noise``, ``seed`` and ``record_every``: measurement noise is not
        offered here (loop over :func:`simulate` with different seeds) and nothing is recorded.

    Returns
    -------
    BatchResult

    Raises
    ------
    InputError
        As :func:`simulate`, for an empty ``frictions`` or a bad ``threads``.
    TypeError
        A keyword that :func:`simulate` does not take, or one of those three.
    """
    frictions = tuple(frictions)
    if not frictions:
        raise InputError("frictions is empty; give at least one FrictionModel")
    for i, f in enumerate(frictions):
        if not isinstance(f, FrictionModel):
            raise InputError(f"frictions[{i}] must be a FrictionModel, received {f!r}")
    for key in ("noise", "seed", "record_every"):
        if key in options:
            raise TypeError(f"simulate_batch() got an unexpected keyword argument {key!r} (see simulate)")
    # the options and defaults of simulate, checked by the same code
    bound = inspect.signature(simulate).bind(plant, **options)
    bound.apply_defaults()
    kwargs = {**bound.arguments, "noise": 0.0, "seed": None}
    del kwargs["record_every"]
    p = prepare(**kwargs)
    nb, n, m = len(frictions), p.n, p.m
    frs = np.ascontiguousarray(np.stack([friction_rows(f) for f in frictions]))
    if p.explicit:
        crows = np.ones((nb, 2, 2))
    else:
        crows = np.stack([uniqueness(f, p.gam, p.EB, f"member {i}") for i, f in enumerate(frictions)])
    stats = np.stack([fresh_stats() for _ in range(nb)])
    wmm = np.stack([fresh_wmm(m) for _ in range(nb)])
    zf = np.empty((nb, 2 * n))
    from ._simkernel import get_batch

    batch = get_batch(p.setup.backend)
    args = (p.loop, *p.dims, frs, crows, p.z0, p.watch, zf, stats, wmm)
    if threads is not None and p.setup.backend == "numba":
        import numba

        if not isinstance(threads, (int, np.integer)) or not 1 <= threads <= numba.config.NUMBA_NUM_THREADS:
            raise InputError(
                f"threads must be an integer in 1..{numba.config.NUMBA_NUM_THREADS}, received {threads!r}"
            )
        before = numba.get_num_threads()
        numba.set_num_threads(int(threads))
        try:
            batch(*args)
        finally:
            numba.set_num_threads(before)
    else:
        batch(*args)
    return BatchResult(
        frictions=frictions, x_final=zf[:, :n].copy(), xhat_final=zf[:, n:].copy(),
        metrics=tuple(metrics(p, stats[i], wmm[i], zf[i]) for i in range(nb)), setup=p.setup,
    )  # fmt: skip
