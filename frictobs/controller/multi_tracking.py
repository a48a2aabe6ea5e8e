"""Reference tracking for p friction elements: the reference state, the feedforward, written once.

The p-element form of :mod:`frictobs.controller.tracking`. Each measured output y_i = (C x)_i
follows its own reference y_r,i (a p = 1 :class:`~frictobs.controller.reference.Reference`,
position, velocity and acceleration at every t). The controller demands

    u = N (xh - x_r) + u_ff + w,   u_ff = B_a^+ (x_r' - A x_r),

evaluated as ``u = (N xh + rho) + w`` with the *reference torques* ``rho = u_ff - N x_r``
(p values, :func:`reference_torque_multi`: ``N_i x_r`` summed left to right from 0), w the
compensation of :mod:`frictobs.controller.multi`.

**The reference state (construction, and when it is exact).** The plants served are those whose
outputs measure positions: each row i of C has one non-zero entry c_i, at a state j_i whose
derivative is another state, ``x_{j_i}' = x_{k_i}`` (row j_i of A is the unit row e_{k_i}, row j_i
of B is zero), and the 2 m states j_1 .. j_m, k_1 .. k_m are all n states, distinct. Then

    x_r[j_i] = y_r,i / c_i,   x_r[k_i] = y_r,i' / c_i,   so   x_r' [j_i] = y_r,i' / c_i,
    x_r'[k_i] = y_r,i'' / c_i,

and ``C x_r = y_r`` exactly, ``x_r' = (d/dt) x_r`` exactly (the references' own derivatives); the
position rows of ``x_r' - A x_r`` vanish by construction. A plant whose state is not so
determined by its outputs (the two-mass drive with one encoder: n = 4, m = 1; a shaft state not
measured) is refused: the reference state is not defined there (:func:`reference_map`).

**The feedforward, and what it cannot do.** ``u_ff = B_a^+ (x_r' - A x_r)`` is the least-squares
solution on the actuated columns B_a of B (unactuated elements get 0); it makes x_r a trajectory
of ``x' = A x + B u`` exactly only when ``x_r' - A x_r`` lies in the range of B_a. The residual
``max_t |x_r' - A x_r - B u_ff|`` is reported (:attr:`MultiReferenceSamples.residual`): a
reference the plant cannot follow exactly (the velocity rows of a coupled plant, an unactuated
axis asked to move) is said, not hidden. For the XY stage (A, B block-diagonal, both actuated) it
is zero up to rounding.

**The observer error is unchanged by a reference** (as for p = 1): plant and observer receive
the same applied torque, so ``e = x - xh`` obeys ``e' = M e - B phi`` of
:mod:`frictobs.synthesis.multi` whatever u: the certificate and the envelope of eq. (15) hold along
any reference. The tracking error ``y - y_r`` has no bound stated here: it is measured (simulated),
per output, at the controller's samples.

:func:`reference_torque_multi` is plain scalar code; :func:`reference_torques_multi` does the
same operations elementwise over all samples, so the simulation kernel (which reads the
precomputed rho) and :meth:`frictobs.controller.multi.MultiDiscreteController.step` with
``reference=(x_r, u_ff)`` agree bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs.controller.reference import Reference
from frictobs.errors import InputError

__all__ = [
    "MAX_REFERENCE_SAMPLES",
    "MultiReferenceSamples",
    "multi_references",
    "reference_map",
    "reference_sample",
    "reference_torque_multi",
    "reference_torques_multi",
    "sample_multi_reference",
]

#: Most samples of a p-element reference in one run.
MAX_REFERENCE_SAMPLES = 20_000_000


def reference_torque_multi(N: Any, xr: Any, uff: Any) -> list[float]:
    """``rho_i = u_ff,i - N_i x_r`` [N m] (``N_i x_r`` summed left to right from 0.0)."""
    out = []
    for i in range(len(uff)):
        acc = 0.0
        for j in range(len(xr)):
            acc += float(N[i][j]) * float(xr[j])
        out.append(float(uff[i]) - acc)
    return out


def reference_torques_multi(N: np.ndarray, xr: np.ndarray, uff: np.ndarray) -> np.ndarray:
    """:func:`reference_torque_multi` of every row of ``xr`` (K, n) with ``uff`` (K, p): the same
    operations elementwise, so the same numbers bit for bit."""
    rho = np.zeros_like(uff)
    for i in range(uff.shape[1]):
        acc = np.zeros(xr.shape[0])
        for j in range(xr.shape[1]):
            acc = acc + float(N[i, j]) * xr[:, j]
        rho[:, i] = uff[:, i] - acc
    return rho


def reference_map(plant: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(P, V)``, n x m each, with ``x_r = P y_r + V y_r'`` (module docstring); refuses a plant
    whose outputs do not determine its state as positions and their velocities.

    Raises
    ------
    InputError
        The construction is not defined for the plant (the message says which condition failed).
    """
    A, B, C = plant.A, plant.B, plant.C
    n, m = plant.n, plant.m
    name = getattr(plant, "name", "")
    P = np.zeros((n, m))
    V = np.zeros((n, m))
    used: list[int] = []
    for i in range(m):
        nz = np.flatnonzero(C[i])
        if nz.size != 1:
            raise InputError(
                f"tracking for {name!r}: output {i + 1} must measure one position state (one non-zero "
                f"entry in C's row), received C[{i + 1}] = {C[i].tolist()}; the reference state is not "
                "defined for this plant"
            )
        j = int(nz[0])
        ks = np.flatnonzero(A[j])
        if ks.size != 1 or A[j, ks[0]] != 1.0 or np.any(B[j] != 0.0) or int(ks[0]) == j:
            raise InputError(
                f"tracking for {name!r}: the state {j + 1} measured by output {i + 1} must be a position, "
                f"x{j + 1}' = another state (A's row a unit row, B's row zero), received A[{j + 1}] = "
                f"{A[j].tolist()}, B[{j + 1}] = {B[j].tolist()}; the reference state is not defined"
            )
        k = int(ks[0])
        c = float(C[i, j])
        P[j, i] = 1.0 / c
        V[k, i] = 1.0 / c
        used += [j, k]
    if sorted(used) != list(range(n)):
        raise InputError(
            f"tracking for {name!r}: the {m} output(s) and their velocities determine {len(set(used))} of "
            f"the {n} states (positions and velocities of the measured axes must be the whole state); "
            "the reference state is not defined for this plant (measure every axis)"
        )
    return P, V


def multi_references(spec: Any, m: int) -> tuple[Reference, ...]:
    """``spec`` as m references: one Reference (or spec text) for all outputs, or a list of m."""
    items = list(spec) if isinstance(spec, (list, tuple)) else [spec]
    if len(items) == 1:
        items = items * m
    if len(items) != m:
        raise InputError(
            f"`reference` needs one reference for all {m} outputs or one per output ({m}), received "
            f"{len(items)}"
        )
    return tuple(r if isinstance(r, Reference) else Reference.parse(r) for r in items)


def reference_sample(reference: Any, n: int, p: int) -> tuple[list[float], list[float]]:
    """One sample ``(x_r, u_ff)`` as n and p finite floats; anything else is an InputError."""
    try:
        xr, uff = reference
        xs = [float(v) for v in np.ravel(np.asarray(xr, dtype=float))]
        us = [float(v) for v in np.ravel(np.asarray(uff, dtype=float))]
    except (TypeError, ValueError):
        raise InputError(
            f"step(reference=...) needs (x_r, u_ff): {n} reference states and {p} feedforward torques, "
            f"received {reference!r:.80}"
        ) from None
    if len(xs) != n or len(us) != p or not all(math.isfinite(v) for v in xs + us):
        raise InputError(
            f"step(reference=...) needs {n} finite x_r values and {p} finite u_ff values, received "
            f"{reference!r:.80}"
        )
    return xs, us


@dataclass(frozen=True, eq=False)
class MultiReferenceSamples:
    """p-element references at the controller's samples ``t_k`` (K rows).

    Attributes
    ----------
    t : (K,) array
        Sample times [s].
    yr : (K, m) array
        Output references [rad or m].
    xr : (K, n) array
        Reference state (module docstring).
    uff : (K, p) array
        Feedforward ``B_a^+ (x_r' - A x_r)`` [N m or N] (0 on unactuated elements).
    rho : (K, p) array
        Reference torques ``u_ff - N x_r`` (:func:`reference_torques_multi`).
    moving : (K, p) bool array
        ``(E x_r)_i != 0``: element i is asked to move.
    after_reversal : (K, m) bool array
        Within the output's ``reversal_window`` after a sign change of y_r,i'.
    reversals : tuple of m int
        Sign changes of each y_r,i' among the samples.
    residual : float
        ``max_k |x_r' - A x_r - B u_ff|`` (max-norm): 0 when the plant can follow the reference
        exactly (module docstring).
    references : tuple of m Reference
    """

    t: np.ndarray
    yr: np.ndarray
    xr: np.ndarray
    uff: np.ndarray
    rho: np.ndarray
    moving: np.ndarray
    after_reversal: np.ndarray
    reversals: tuple[int, ...]
    residual: float
    references: tuple[Reference, ...]


def sample_multi_reference(references: Any, plant: Any, N: Any, t: Any) -> MultiReferenceSamples:
    """The references (:func:`multi_references`) at the times ``t`` for ``plant`` with feedback
    ``N`` (p x n)."""
    from frictobs.controller.tracking import _reversals

    refs = multi_references(references, plant.m)
    P, V = reference_map(plant)
    t = np.asarray(t, dtype=float)
    if t.size > MAX_REFERENCE_SAMPLES:
        raise InputError(
            f"the reference would be sampled {t.size:.3g} times, beyond {MAX_REFERENCE_SAMPLES:.3g}; "
            "shorten `t_end` or lower the `rate`"
        )
    pva = [r.evaluate(t) for r in refs]
    yr = np.column_stack([a[0] for a in pva])
    vr = np.column_stack([a[1] for a in pva])
    ar = np.column_stack([a[2] for a in pva])
    xr = yr @ P.T + vr @ V.T
    xr_dot = vr @ P.T + ar @ V.T
    need = xr_dot - xr @ plant.A.T
    act = np.array(plant.actuated, dtype=bool)
    uff = np.zeros((t.size, plant.p))
    if act.any():
        Ba = plant.B[:, act]
        uff[:, act] = np.linalg.lstsq(Ba, need.T, rcond=None)[0].T
    residual = float(np.max(np.abs(need - uff @ plant.B.T))) if t.size else 0.0
    rho = reference_torques_multi(np.asarray(N, dtype=float), xr, uff)
    after = np.zeros((t.size, plant.m), dtype=bool)
    revs = []
    idx = np.arange(t.size)
    for i, r in enumerate(refs):
        rev = _reversals(np.sign(vr[:, i]))
        revs.append(int(rev.sum()))
        last = np.maximum.accumulate(np.where(rev, idx, -1)) if t.size else idx
        seen = last >= 0
        after[:, i] = seen & (t - t[np.where(seen, last, 0)] <= r.reversal_window)
    moving = (xr @ plant.E.T) != 0.0
    return MultiReferenceSamples(
        t=t, yr=yr, xr=xr, uff=uff, rho=rho, moving=moving, after_reversal=after, reversals=tuple(revs),
        residual=residual, references=refs,
    )  # fmt: skip
