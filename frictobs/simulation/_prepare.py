"""Preparation of a run: checks, budgets, and the discretised loop in the kernel's layout.

:func:`prepare` validates the plant, the controller's model, the gains and the initial state
against each other, refuses a duration shorter than one step or sample and a run beyond the
work budget, discretises the loop of eq. (9)-(12) for every member (zero-order hold by the
matrix exponential, or forward Euler for the explicit demonstration step), builds the exact
stuck dynamics, checks that the implicit friction step is unique, and returns a
:class:`Prepared` holding the kernel's named tuples (:mod:`frictobs.simulation._layout`).
"""

from __future__ import annotations

import math
import sys
import threading
from collections import OrderedDict
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from frictobs._validate import as_finite
from frictobs.controller.compensation import friction_rows
from frictobs.controller.implicit import ImplicitMatrices, branch_margins, implicit_matrices
from frictobs.controller.observer import loop_blocks, sampled_observer, sampled_observer_input
from frictobs.controller.reference import Reference
from frictobs.controller.tracking import sample_reference
from frictobs.controller.zoh import transition, zoh
from frictobs.errors import InputError, PlantFileError, StructureError
from frictobs.model.friction import FrictionModel
from frictobs.model.plant import Plant, as_plant
from frictobs.model.problem import Gains
from frictobs.simulation._friction import uniqueness
from frictobs.simulation._layout import Dims, Loop, Members, Watch
from frictobs.simulation.options import Compensation, Envelope, Integrator, Sampling, Window

__all__ = ["FEEDBACKS", "Member", "Prepared", "prepare", "resolve_backend"]

#: What the state feedback N acts on: ``"observer"`` the observer's estimate (eq. 12);
#: ``"difference"`` the velocity-feedback-only controller of equal bandwidth (the comparison of
#: tracking runs): the same N on ``[y_{k-1}, (y_{k-1} - y_{k-2}) / Ts] / c`` (position and its
#: backward difference, one sample old like the sampled observer's state), no friction estimate.
FEEDBACKS = ("observer", "difference")

#: The divergence bound is finite, so that an overflow to inf is caught as well.
_ZMAX = sys.float_info.max


@dataclass(frozen=True)
class Member:
    """One member: the simulated plant (its A, B and friction) and the compensator's friction."""

    plant: Plant
    friction: FrictionModel
    compensator: FrictionModel


@dataclass(frozen=True, eq=False)
class Prepared:
    """Everything a run needs, built and checked once (see :func:`prepare`)."""

    loop: Loop
    dims: Dims
    members: Members
    watch: Watch
    z0: np.ndarray  # (2n,) [x0; xh0]
    mode0: np.ndarray  # (B,) initial stick/slide mode of each member
    bound0: float  # alpha |e0| of the envelope check
    T: float  # duration run, K Ts [s]
    T_requested: float
    window: float
    window_start: float
    env_caveat: str  # why the eq. (15) envelope is not checked ("" when it is)
    envelope: Envelope | None
    scale: float  # the divergence bound is divergence * scale
    backend: str
    n: int
    m: int
    reference: Reference | None = None
    reversals: int = 0  # sign changes of v_r among the samples
    feedback: str = "observer"


def resolve_backend(backend: str) -> str:
    from frictobs.simulation._kernel import HAVE_NUMBA

    if backend == "numba" and not HAVE_NUMBA:
        raise InputError("backend='numba' needs the numba package; install it or use backend='python'")
    if backend == "auto":
        return "numba" if HAVE_NUMBA else "python"
    return backend


def _count(x: float) -> str:
    """A count for a message: 3 digits, "more than 1e308" beyond double precision."""
    return f"{x:.3g}" if math.isfinite(x) else "more than 1e308"


def _steps(T: float, sampling: Sampling, integrator: Integrator) -> tuple[int, int, float, float]:
    """(K, substeps, h, Ts) for T: a duration below one step is refused, K Ts within Ts / 2 of T."""
    dt = integrator.dt
    if sampling.rate is None:
        Ts, sub, what = dt, 1, f"one integration step (dt = {dt:.4g} s)"
    else:
        Ts = 1.0 / sampling.rate
        sub = 0  # counted below, once the period is known to be shorter than T
        what = f"one sample period (1 / rate = {Ts:.4g} s at {sampling.rate:.4g} Hz)"
    if not Ts * (1.0 - 1e-12) <= T:  # also a period of inf (a rate below 1/DBL_MAX)
        raise InputError(f"T = {T:.4g} s is shorter than {what}; give a longer T or a shorter step/period")
    if sub == 0:
        sub = max(1, math.ceil(Ts / dt - 1e-9))
    # counted in floats first: T / Ts may exceed every integer (inf for T = 1e308)
    if max(1.0, T / Ts) * sub > integrator.max_steps:
        K = max(1.0, T / Ts)
        steps = K * sub
    else:
        K = max(1, round(T / Ts))
        steps = K * sub
    if steps > integrator.max_steps:
        raise InputError(
            f"T = {T:.4g} s needs {_count(steps)} integration steps ({_count(K)} samples x "
            f"{_count(sub)} substeps of {Ts / sub:.3g} s), beyond the work budget of "
            f"{integrator.max_steps:.3g} steps; raise `max_steps`, "
            "or shorten T or lengthen the step"
        )
    return K, sub, Ts / sub, Ts


def _check_model(plant: Plant, model: Plant, gains: Gains) -> None:
    for name, p in (("plant", plant), ("model", model)):
        as_plant(name, p)
    if (plant.n, plant.m) != (model.n, model.m):
        raise InputError(
            f"the plant has n = {plant.n}, m = {plant.m} but the controller's model has "
            f"n = {model.n}, m = {model.m}"
        )
    if not isinstance(gains, Gains):
        raise InputError(f"gains must be a frictobs Gains, received {type(gains).__name__}")
    if gains.L.shape != (plant.n, plant.m):
        raise InputError(
            f"L has shape {gains.L.shape} but {plant.name!r} needs ({plant.n}, {plant.m}) "
            "(n states, m outputs)"
        )
    if gains.N is None:
        raise InputError(
            f"the gains have no feedback gain N; the simulation needs one (1 x {plant.n}, "
            "A + B N Hurwitz, Theorem 2)"
        )


#: Most discretisations :func:`_held` keeps (each a few small matrices).
_HOLD_CACHE_SIZE = 64
_hold_cache: OrderedDict[tuple, tuple] = OrderedDict()
_hold_lock = threading.Lock()


def _held(key: tuple, build: Callable[[], tuple]) -> tuple:
    """``build()``, kept for later runs under ``key`` (least recently used dropped first).

    The matrix exponentials of a run depend only on the matrices, the step and the step kind,
    all in ``key`` (arrays by shape and bytes): a later run with the same ones reuses them
    (the same numbers, bit for bit), so that repeated runs of one loop (sweeps, retries, a
    loop of :func:`~frictobs.simulation.simulate` calls) do not pay them again. Arrays are
    handed out as fresh writable copies.
    """
    with _hold_lock:
        hit = _hold_cache.get(key)
        if hit is not None:
            _hold_cache.move_to_end(key)
    if hit is None:
        hit = build()
        with _hold_lock:
            _hold_cache[key] = hit
            while len(_hold_cache) > _HOLD_CACHE_SIZE:
                _hold_cache.popitem(last=False)
    return tuple(a.copy() if isinstance(a, np.ndarray) else a for a in hit)


def _key(*arrays: np.ndarray) -> tuple:
    """The exact content of ``arrays``: shapes, dtypes and bytes."""
    return tuple((a.shape, a.dtype.str, a.tobytes()) for a in arrays)


def _member_matrices(
    mem: Member, model: Plant, gains: Gains, h: float, sampled: bool, explicit: bool, through_b: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]:
    """Phi, Gam (flattened), Phis, E B and the column Gamd of a torque through B (the saturation
    deficit, the reference torque; zeros unless ``through_b``) of one member's plant over one
    substep."""
    p = mem.plant
    arrays = (p.A, p.B, p.E) if sampled else (p.A, p.B, p.C, p.E, model.A, model.B, model.C, gains.L, gains.N)
    key = ("plant step", float(h), bool(sampled), bool(explicit), bool(through_b), *_key(*arrays))
    return _held(key, lambda: _member_step(mem, model, gains, h, sampled, explicit, through_b))


def _member_step(
    mem: Member, model: Plant, gains: Gains, h: float, sampled: bool, explicit: bool, through_b: bool
) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]:
    A, B, E = mem.plant.A, mem.plant.B, mem.plant.E
    EB = float((E @ B).item())
    if EB <= 0:
        raise StructureError(
            f"E B = {EB:.4g}: the friction must act on the velocity it depends on (E B > 0) "
            "for the plant to stick; check B and E"
        )
    As = (np.eye(A.shape[0]) - B @ E / EB) @ A  # stuck: E x' = 0, the friction absorbs u
    if sampled:
        Az, Bz, Ast = A, B, As
    else:
        Az, Bz, Ast = loop_blocks(mem.plant, model, gains, As)
    Phi, Gam = zoh(Az, Bz, h, explicit=explicit)
    Phis = transition(Ast, h, explicit=explicit)
    Gamd = np.zeros(Gam.size)
    if not sampled and through_b:  # the deficit sat(u) - u and rho enter plant and observer
        Gamd = zoh(Az, np.vstack([B, model.B]), h, explicit=explicit)[1].ravel()
    return Phi, Gam.ravel(), Phis, EB, Gamd


def _members(
    members: Sequence[Member],
    model: Plant,
    gains: Gains,
    h: float,
    sampled: bool,
    explicit: bool,
    implicit: ImplicitMatrices | None = None,
    through_b: bool = False,
) -> Members:
    Phi, Gam, gam, Phis, fr, fc, crow, imp, Gamd = [], [], [], [], [], [], [], [], []
    # per plant and per friction model object, built once (the members of a batch share them)
    plants: dict[int, tuple] = {}
    rows: dict[int, np.ndarray] = {}
    comp_rows: dict[int, np.ndarray] = {}
    no_imp = np.zeros(5)
    for i, mem in enumerate(members):
        key = id(mem.plant)
        if key not in plants:
            P, G, S, EB, Gd = _member_matrices(mem, model, gains, h, sampled, explicit, through_b)
            Ez = np.concatenate([mem.plant.E.ravel(), np.zeros(0 if sampled else mem.plant.n)])
            g = float(Ez @ G)
            if g <= 0:
                raise InputError(f"gam = E Gam = {g:.4g} <= 0 for the step {h:.3g} s; use a smaller dt")
            plants[key] = (P, G, S, EB, Gd, g)
        P, G, S, EB, Gd, g = plants[key]
        what = "the plant friction" if len(members) == 1 else f"the plant friction of member {i}"
        crow.append(np.ones((2, 2)) if explicit else uniqueness(mem.friction, g, EB, what))
        Phi.append(P)
        Gam.append(G)
        Gamd.append(Gd)
        gam.append(g)
        Phis.append(S)
        for model_f, out in ((mem.friction, fr), (mem.compensator, fc)):
            if id(model_f) not in rows:
                rows[id(model_f)] = friction_rows(model_f)
            out.append(rows[id(model_f)])
        if implicit is None:
            imp.append(no_imp)
        else:
            ck = id(mem.compensator)
            if ck not in comp_rows:
                cr0, cr1 = branch_margins(mem.compensator, implicit.b)
                comp_rows[ck] = np.array([implicit.b, 1.0 / implicit.b, 1.0 / cr0, 1.0 / cr1, implicit.theta])
            imp.append(comp_rows[ck])
    c = np.ascontiguousarray
    return Members(
        Phi=c(np.stack(Phi)), Gam=c(np.stack(Gam)), gam=np.array(gam), Phis=c(np.stack(Phis)),
        fr=c(np.stack(fr)), fc=c(np.stack(fc)), crow=c(np.stack(crow)), imp=c(np.stack(imp)),
        Gamd=c(np.stack(Gamd)), load=np.array([mem.plant.load_torque for mem in members], dtype=float),
    )  # fmt: skip


def _reference_rows(
    reference: Reference, model: Plant, N: np.ndarray, K: int, Ts: float
) -> tuple[np.ndarray, int]:
    """The kernel's reference rows (K + 1, n + 2): x_r, rho and the flags at t_k = k Ts, and the
    number of sign changes of v_r."""
    from frictobs.simulation._layout import REF_AFTER_REVERSAL, REF_MOVING

    smp = sample_reference(reference, model, N.ravel(), np.arange(K + 1) * Ts)
    flags = REF_MOVING * smp.moving + REF_AFTER_REVERSAL * smp.after_reversal
    return np.column_stack([smp.xr, smp.rho, flags]), smp.reversals


def _difference(model: Plant, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """(Phi, Gam) of the backward difference xh_{k+1} = [y_k / c, (y_k / c - xh_k[0]) / Ts]."""
    from frictobs.controller.tracking import check_tracking_plant

    check_tracking_plant(model)
    c0 = float(model.C[0, 0])
    Phi = np.array([[0.0, 0.0], [-1.0 / Ts, 0.0]])
    Gam = np.array([[1.0 / c0], [1.0 / (c0 * Ts)]])
    return Phi, Gam


def _scale(z0: np.ndarray, model: Plant, gains: Gains, friction: FrictionModel, load: float = 0.0) -> float:
    """The initial scale of the divergence bound: max(|[x0; xh0]|_inf, the displacement the
    static friction level and the largest load cause through the loop, |(A + B N)^-1 B|
    (max(Fs+, Fs-) + |d|))."""
    scale = float(np.abs(z0).max())
    G, Bm = model.A + model.B @ gains.N, model.B
    if model.load_state:  # the load state is constant: the displacement is that of the plant's states
        G, Bm = G[:-1, :-1], Bm[:-1]
    if np.linalg.cond(G) < 1e12:
        force = max(friction.static_limits) + abs(load)
        scale = max(scale, float(np.abs(np.linalg.solve(G, Bm)).max()) * force)
    return scale if scale > 0.0 else 1.0


def envelope_reasons(
    plant: Plant,
    friction: FrictionModel,
    model: Plant,
    sampling: Sampling,
    compensation: Compensation,
    compensator: FrictionModel,
) -> list[str]:
    """Why Theorem 1's eq. (15) does not apply to this run (empty when it does)."""
    reasons = []
    if sampling.rate is not None:
        reasons.append("sampled-data control")
    if sampling.quantize is not None:
        reasons.append("quantised position")
    if sampling.noise > 0:
        reasons.append("measurement noise")
    if not compensation.enabled:
        reasons.append("no compensation")
    else:
        if compensator != friction:
            reasons.append("the compensator's friction model differs from the plant's")
        if compensation.remedies:
            reasons.append(compensation.remedies)
    if model.load_state:
        reasons.append("an observer with a load state (outside Theorem 1: no KYP certificate exists for it)")
    elif plant.load_torque != 0.0:
        u = plant.unit
        reasons.append(
            f"a load {u.force_noun} of {plant.load_torque:g} {u.force} that the observer does not model"
        )
    same = plant is model or all(np.array_equal(getattr(plant, a), getattr(model, a)) for a in "ABCE")
    if not same:
        reasons.append("the plant's matrices differ from the controller's model")
    return reasons


def prepare(
    plant: Plant,
    gains: Gains,
    members: Sequence[Member],
    *,
    model: Plant,
    z0: np.ndarray,
    T: float,
    sampling: Sampling,
    integrator: Integrator,
    compensation: Compensation,
    window: Window,
    envelope: Envelope | None,
    caveats: Sequence[str] = (),
    reference: Reference | None = None,
    feedback: str = "observer",
) -> Prepared:
    """Check a run and discretise it (plant and observer together in continuous mode, ``z = [x;
    xh]`` with ``A_z = [[A, B N], [L C, Am + Bm N - L Cm]]``; plant over a substep and observer
    over a sample when sampled); ``caveats`` are further reasons not to check the envelope.

    ``reference`` is sampled at the controller's samples (every step in continuous mode) into
    the reference state and the reference torque (:mod:`frictobs.controller.tracking`);
    ``feedback="difference"`` replaces the observer by the backward difference of the
    measurement (:data:`FEEDBACKS`)."""
    _check_model(plant, model, gains)
    for mem in members:
        if mem.friction is None:
            raise PlantFileError(f"plant {mem.plant.name!r} has no friction model; simulation needs one")
        if mem.plant is not plant and not (
            np.array_equal(mem.plant.C, plant.C) and np.array_equal(mem.plant.E, plant.E)
        ):
            raise InputError("every member's plant needs the C and E of the nominal plant")
    n, m = plant.n, plant.m
    T_req = as_finite("T", T)
    K, sub, h, Ts = _steps(T_req, sampling, integrator)
    T_eff = K * Ts
    length = T_eff / 5.0 if window.length is None else window.length
    if length > T_eff * (1 + 1e-12) or length < Ts:
        raise InputError(
            f"window must lie between one sample ({Ts:.4g} s) and T = {T_eff:.6g} s, received {length:g}"
        )
    sampled, explicit = sampling.rate is not None, integrator.explicit
    imp = None
    if sampled and sampling.scheme == "implicit":
        if compensation.deadzone > 0.0:
            raise InputError(
                "`deadzone` must be 0 with `scheme` = implicit (its observer sticks by itself); "
                "use `scheme` = zoh for the dead-zone remedy"
            )
        imp = implicit_matrices(model.A, model.B, model.C, model.E, gains.L, gains.k, Ts)
    if feedback not in FEEDBACKS:
        raise InputError(f"feedback must be one of {list(FEEDBACKS)}, received {feedback!r}")
    difference = feedback == "difference"
    if difference and (not sampled or imp is not None):
        raise InputError(
            "feedback 'difference' (the velocity-feedback-only controller) is a sampled ZOH controller: "
            "give a rate and scheme 'zoh'"
        )
    if difference and compensation.enabled:
        raise InputError("feedback 'difference' has no friction estimate: run it without compensation")
    track = reference is not None
    through_b = track or model.max_torque is not None
    mb = _members(members, model, gains, h, sampled, explicit, imp, through_b)
    N = gains.N
    GamBo = np.zeros(n)
    ref = np.zeros((1, n + 2))
    reversals = 0
    if track:
        ref, reversals = _reference_rows(reference, model, N, K, Ts)
    if difference:
        Phio, Gamo = _difference(model, Ts)
    elif sampled:
        key = ("observer", float(Ts), bool(explicit), *_key(model.A, model.B, model.C, gains.L, gains.N))
        Phio, Gamo = _held(key, lambda: sampled_observer(model, gains, Ts, explicit=explicit))
        if through_b:
            GamBo = _held(
                ("observer input", *key[1:]),
                lambda: (sampled_observer_input(model, gains, Ts, explicit=explicit),),
            )[0]
    else:
        Phio, Gamo = np.zeros((n, n)), np.zeros((n, m))
    u_lo, u_hi = model.torque_bounds
    if imp is None:
        Gi, GBi, GLi, Hi = np.zeros(n * n), np.zeros(n), np.zeros(n * m), np.zeros(n)
    else:
        Gi, GBi, GLi, Hi = (np.array(a, dtype=float) for a in imp.flat())
    Ez = np.concatenate([plant.E.ravel(), np.zeros(0 if sampled else n)])
    c = np.ascontiguousarray
    loop = Loop(
        K=K, sub=sub, h=h, Ts=Ts, Ez=c(Ez), sampled=sampled, Phio=c(Phio), Gamo=c(Gamo), C=c(plant.C),
        Cm=c(model.C), Em=c(model.E.ravel()), N=c(N.ravel()), kv=c(gains.k), comp_on=compensation.enabled,
        comp_gain=compensation.gain, deadzone=compensation.deadzone, explicit=explicit, q=sampling.quantum,
        has_noise=sampling.noise > 0, implicit=imp is not None, Gi=c(Gi), GBi=c(GBi), GLi=c(GLi), Hi=c(Hi),
        u_lo=u_lo, u_hi=u_hi, GamBo=c(GamBo), track=track, ref=c(ref),
    )  # fmt: skip
    reasons = list(caveats)
    if difference:
        reasons.append("velocity by backward difference, no observer")
    for mem in members:
        for r in envelope_reasons(mem.plant, mem.friction, model, sampling, compensation, mem.compensator):
            if r not in reasons:
                reasons.append(r)
    caveat = ", ".join(reasons)
    first = members[0]
    env_on = envelope is not None and not caveat
    x0, xh0 = z0[:n], z0[n:]
    with np.errstate(over="ignore"):
        e0 = float(np.linalg.norm(x0 - xh0))
    alpha_e0, atol = 0.0, 0.0
    if env_on:
        alpha_e0 = envelope.alpha * e0
        atol = envelope.floor * max(e0, float(np.abs(z0).max()), 1e-300)
        if alpha_e0 + atol <= 0.0:
            atol = 1e-300
    scale = _scale(z0, model, gains, first.friction, max(abs(mem.plant.load_torque) for mem in members))
    watch = Watch(
        t_window=T_eff - length, t_half=T_eff - 0.5 * length,
        band=window.settle_fraction * float(np.abs(plant.C @ x0).max()),
        env_on=env_on, alpha_e0=alpha_e0, beta=0.0 if envelope is None else envelope.beta, env_atol=atol,
        zmax=min(integrator.divergence * scale, _ZMAX),
    )  # fmt: skip
    v0 = np.array([float(mem.plant.E.ravel() @ x0) for mem in members])
    return Prepared(
        loop=loop, dims=Dims((0,) * n, (0,) * m, (0,) * Ez.size), members=mb, watch=watch, z0=z0,
        mode0=np.sign(v0), bound0=alpha_e0, T=T_eff, T_requested=T_req, window=length,
        window_start=T_eff - length, env_caveat=caveat, envelope=envelope, scale=scale,
        backend=resolve_backend(integrator.backend), n=n, m=m, reference=reference, reversals=reversals,
        feedback=feedback,
    )  # fmt: skip
