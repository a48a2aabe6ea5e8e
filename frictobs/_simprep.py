"""Preparation of a closed-loop simulation (:mod:`frictobs.simulate`): checks and discretisation.

:func:`prepare` validates the options of :func:`frictobs.simulate.simulate`, discretises the
loop of eq. (9)-(12) over one step (zero-order hold by the matrix exponential, or forward Euler
for the explicit demonstration step), builds the exact stuck dynamics, checks that the
implicit friction step has a unique solution (``1 + gam lambda_b > 0`` on both branches, eq.
5-7) and returns everything the kernel (:mod:`frictobs._simkernel`) needs as a
:class:`Prepared`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._simresult import SimulationSetup
from ._validate import as_finite, as_matrix, as_positive, as_vector
from .errors import InputError, PlantFileError, StructureError
from .friction import FrictionModel, StribeckBranch
from .plant import Plant

__all__ = ["DEFAULT_DT", "Prepared", "friction_rows", "prepare", "uniqueness"]

#: Default integration step [s] (continuous mode; largest plant substep when sampled).
DEFAULT_DT = 1e-4


def _zoh(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """exp(A h) and int_0^h exp(A s) ds B, from one exponential of the augmented matrix."""
    from scipy.linalg import expm

    n, p = A.shape[0], B.shape[1]
    aug = np.zeros((n + p, n + p))
    aug[:n, :n] = A * h
    aug[:n, n:] = B * h
    ex = expm(aug)
    return ex[:n, :n].copy(), ex[:n, n:].copy()


def _euler(A: np.ndarray, B: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    """Forward Euler: I + A h and B h (only for ``friction_step="explicit"``)."""
    return np.eye(A.shape[0]) + A * h, B * h


def friction_rows(model: FrictionModel) -> np.ndarray:
    """Friction rows [Fs, Fc, vs, delta, Fv, form] for the positive and negative branch."""

    def row(b: StribeckBranch) -> list[float]:
        return [b.Fs, b.Fc, b.vs, b.delta, b.Fv, 0.0 if b.form == "exp" else 1.0]

    return np.array([row(model.positive), row(model.negative)], dtype=float)


def _curvature(b: StribeckBranch) -> float:
    """max over s >= 0 of |g''(s)| of a branch [N m s^2/rad^2] (inf if unbounded at s = 0)."""
    if b.is_coulomb:
        return 0.0
    d = b.delta
    if d == 1.0:
        peak = 1.0 if b.form == "exp" else 2.0  # e^-u and 2 / (1 + u)^3 at u = 0
    elif d < 2.0:
        return math.inf  # u^(delta - 2) at u = 0
    else:
        u = np.linspace(0.0, 20.0, 40001)
        w, w1, w2 = u**d, d * u ** (d - 1.0), d * (d - 1.0) * u ** (d - 2.0)
        if b.form == "exp":
            s2 = np.exp(-w) * (w1 * w1 - w2)
        else:
            s2 = -w2 / (1.0 + w) ** 2 + 2.0 * w1 * w1 / (1.0 + w) ** 3
        peak = 1.5 * float(np.abs(s2).max())  # grid safety factor
    return (b.Fs - b.Fc) / b.vs**2 * peak


def uniqueness(model: FrictionModel, gam: float, EB: float, what: str) -> np.ndarray:
    """Per branch: 1 + gam lambda_b (an error if <= 0) and the Newton acceptance constant."""
    out = np.empty((2, 2))
    for i, (side, b) in enumerate((("positive", model.positive), ("negative", model.negative))):
        lam = b.sector_constant()
        c = 1.0 + gam * lam
        if c <= 0.0:
            hmax = 1.0 / (EB * -lam)
            raise InputError(
                f"the step is too large for the implicit friction step of {what}: "
                f"1 + gam lambda = {c:.4g} <= 0 on the {side} branch (lambda = {lam:.4g}, "
                f"gam = {gam:.4g} ~ h E B), so the new velocity is not unique; use a plant step "
                f"below about {hmax:.3g} s (dt, or more substeps per sample)"
            )
        kb = gam * _curvature(b) / (2.0 * c)
        out[i, 0] = c
        out[i, 1] = math.inf if kb == 0.0 else 2.2e-16 / (4.0 * kb)
    return out


def _resolve_backend(backend: str) -> str:
    from ._simkernel import HAVE_NUMBA

    if backend not in ("auto", "numba", "python"):
        raise InputError(f"backend must be 'auto', 'numba' or 'python', received {backend!r}")
    if backend == "numba" and not HAVE_NUMBA:
        raise InputError("backend='numba' needs the numba package; install it or use backend='python'")
    if backend == "auto":
        return "numba" if HAVE_NUMBA else "python"
    return backend


@dataclass(frozen=True, eq=False)
class Prepared:
    """Everything the kernel needs, built and checked once (see :func:`prepare`).

    ``loop`` and ``watch`` are the kernel's tuples of the same names (discretised loop and
    controller; final window, settling band and envelope check) and ``dims`` its ``(nt, mt,
    nzt)``, see :func:`frictobs._simkernel.run_py`; the other fields are what the caller
    needs besides.
    """

    setup: SimulationSetup
    loop: tuple
    dims: tuple
    watch: tuple
    fr: np.ndarray
    crow: np.ndarray
    explicit: bool
    noise: np.ndarray | None
    z0: np.ndarray
    window: float
    band: float
    env_on: bool
    alpha: float | None
    beta: float | None
    oscillation_tol: float
    K: int
    Ts: float
    gam: float
    EB: float
    C: np.ndarray
    E: np.ndarray
    n: int
    m: int


def prepare(
    plant: Plant,
    *,
    L: Any,
    k: Any,
    N: Any,
    x0: Any,
    xhat0: Any,
    T: float,
    dt: float | None,
    rate: float | None,
    quantize: float | None,
    gear_ratio: float,
    noise: float,
    seed: int | None,
    compensation: bool,
    compensator: FrictionModel | None,
    friction_step: str,
    alpha: float | None,
    beta: float | None,
    window: float | None,
    settle_fraction: float,
    oscillation_tol: float,
    envelope_floor: float,
    backend: str,
) -> Prepared:
    """Check the options of :func:`frictobs.simulate.simulate` and discretise the loop.

    Parameters are those of :func:`frictobs.simulate.simulate` (without ``record_every``),
    all given. In continuous mode the plant and observer are discretised together, ``z = [x;
    xh]`` with ``A_z = [[A, B N], [L C, A + B N - L C]]``; in sampled mode the plant over a
    substep and the observer (12) over a sample, ``Ao = A + B N - L C`` with y held. The stuck
    dynamics are ``x' = (I - B E / (E B)) A x``.

    Raises
    ------
    InputError, PlantFileError, StructureError
        Bad options, a plant without friction, ``E B <= 0``, or a step too large for the
        implicit friction step to be unique.
    """
    if not isinstance(plant, Plant):
        raise InputError(f"plant must be a frictobs Plant, received {type(plant).__name__}")
    if plant.friction is None:
        raise PlantFileError(
            f"plant {plant.name!r} has no friction model; simulation needs one (a [friction] table)"
        )
    if compensator is None:
        compensator = plant.friction
    if not isinstance(compensator, FrictionModel):
        raise InputError(f"compensator must be a FrictionModel or None, received {compensator!r}")
    n, m = plant.n, plant.m
    A, B, C, E = plant.A, plant.B, plant.C, plant.E
    L = as_matrix("L", L, (n, m))
    kv = as_vector("k", k, m)
    Nm = as_matrix("N", N, (1, n))
    x0 = np.zeros(n) if x0 is None else as_vector("x0", x0, n)
    xhat0 = np.zeros(n) if xhat0 is None else as_vector("xhat0", xhat0, n)
    T = as_positive("T", T)
    dt = DEFAULT_DT if dt is None else as_positive("dt", dt)
    noise = as_positive("noise", noise, allow_zero=True)
    gear_ratio = as_positive("gear_ratio", gear_ratio)
    settle_fraction = as_positive("settle_fraction", settle_fraction, allow_zero=True)
    oscillation_tol = as_positive("oscillation_tol", oscillation_tol, allow_zero=True)
    envelope_floor = as_positive("envelope_floor", envelope_floor, allow_zero=True)
    if friction_step not in ("implicit", "explicit"):
        raise InputError(f"friction_step must be 'implicit' or 'explicit', received {friction_step!r}")
    if seed is not None and not isinstance(seed, (int, np.integer)):
        raise InputError(f"seed must be an integer or None, received {seed!r}")
    backend = _resolve_backend(backend)
    EB = float((E @ B).item())
    if EB <= 0:
        raise StructureError(
            f"E B = {EB:.4g}: the friction must act on the velocity it depends on (E B > 0) "
            "for the plant to stick; check B and E"
        )
    q = 0.0
    if quantize is not None:
        quantize = as_positive("quantize", quantize)
        q = 2.0 * math.pi / (quantize * gear_ratio)
    if rate is None:
        if quantize is not None or noise > 0:
            raise InputError(
                "quantize and noise describe the sampled measurement; give a sample rate "
                "(rate=..., --rate HZ) to use them"
            )
        mode = "continuous"
        Ts = h = dt
        sub = 1
        Az = np.block([[A, B @ Nm], [L @ C, A + B @ Nm - L @ C]])
        Bz = np.vstack([B, np.zeros((n, 1))])
        Phi, Gam = _euler(Az, Bz, h) if friction_step == "explicit" else _zoh(Az, Bz, h)
        Ez = np.concatenate([E.ravel(), np.zeros(n)])
        Phio = np.zeros((n, n))
        Gamo = np.zeros((n, m))
    else:
        rate = as_positive("rate", rate)
        mode = "sampled"
        Ts = 1.0 / rate
        sub = max(1, math.ceil(Ts / dt - 1e-9))
        h = Ts / sub
        disc = _euler if friction_step == "explicit" else _zoh
        Phi, Gam = disc(A, B, h)
        Ez = E.ravel().copy()
        Phio, Gamo = disc(A + B @ Nm - L @ C, L, Ts)
    # stuck dynamics: E x' = 0 with the friction absorbing u, x' = (I - B E / (E B)) A x
    As = (np.eye(n) - B @ E / EB) @ A
    Ast = As if mode == "sampled" else np.block([[As, np.zeros((n, n))], [L @ C, A + B @ Nm - L @ C]])
    if friction_step == "explicit":
        Phis = np.eye(Ast.shape[0]) + Ast * h
    else:
        from scipy.linalg import expm

        Phis = expm(Ast * h)
    Gam = Gam.ravel()
    K = max(1, round(T / Ts))
    T_eff = K * Ts
    gam = float(Ez @ Gam)
    if gam <= 0:
        raise InputError(f"gam = E_z Gam = {gam:.4g} <= 0 for step {h:.3g} s; use a smaller dt")
    explicit = friction_step == "explicit"
    crow = uniqueness(plant.friction, gam, EB, "the plant friction") if not explicit else np.ones((2, 2))
    if window is None:
        window = T_eff / 5.0
    window = as_positive("window", window)
    if window > T_eff:
        raise InputError(f"window must not exceed T = {T_eff:g} s, received {window:g}")
    t_window = T_eff - window
    y0 = np.abs(C @ x0).max()
    band = settle_fraction * float(y0)
    env_on = alpha is not None or beta is not None
    alpha_e0 = 0.0
    env_atol = 0.0
    if env_on:
        if alpha is None or beta is None:
            raise InputError("the envelope check (eq. 15) needs both alpha and beta")
        alpha = as_positive("alpha", alpha)
        beta = as_finite("beta", beta)
        e0 = float(np.linalg.norm(x0 - xhat0))
        scale = max(e0, float(np.abs(x0).max()), float(np.abs(xhat0).max()), 1e-300)
        alpha_e0 = alpha * e0
        env_atol = envelope_floor * scale
        if alpha_e0 + env_atol <= 0.0:
            env_atol = 1e-300
    noise_arr = None
    if noise > 0:
        noise_arr = noise * np.random.default_rng(seed).standard_normal((K + 1, m))
    setup = SimulationSetup(
        plant=plant.name, mode=mode, T=T_eff, dt=h, rate=rate, substeps=sub, quantize=quantize,
        gear_ratio=gear_ratio, quantum=q, noise=noise, seed=seed, compensation=bool(compensation),
        compensator_matches_plant=compensator == plant.friction, friction_step=friction_step,
        L=L.tolist(), k=kv.tolist(), N=Nm.ravel().tolist(), x0=x0.tolist(), xhat0=xhat0.tolist(),
        backend=backend,
    )  # fmt: skip
    c = np.ascontiguousarray
    loop = (
        K, sub, h, Ts, c(Phi), c(Gam), c(Ez), gam, c(Phis), mode == "sampled", c(Phio), c(Gamo), c(C),
        c(E.ravel()), c(Nm.ravel()), c(kv), bool(compensation), friction_rows(compensator), explicit, q,
    )  # fmt: skip
    watch = (
        t_window, T_eff - 0.5 * window, band, env_on, alpha_e0, 0.0 if beta is None else beta, env_atol,
    )  # fmt: skip
    return Prepared(
        setup=setup, loop=loop, dims=((0,) * n, (0,) * m, (0,) * Phi.shape[0]), watch=watch,
        fr=friction_rows(plant.friction), crow=crow, explicit=explicit, noise=noise_arr,
        z0=np.concatenate([x0, xhat0]), window=window, band=band, env_on=env_on, alpha=alpha,
        beta=beta, oscillation_tol=oscillation_tol, K=K, Ts=Ts, gam=gam, EB=EB, C=C, E=E.ravel().copy(),
        n=n, m=m,
    )  # fmt: skip
