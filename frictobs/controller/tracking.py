"""Reference tracking with feedforward: the control law, written once.

With a reference state ``x_r`` (a :class:`~frictobs.controller.reference.Reference` sampled
into ``x_r = [p_r, v_r]``, ``x_r' = [v_r, a_r]``) the controller of eq. (10)-(12) demands

    u = N (xh - x_r) + u_ff + c F(v_hat),   u_ff = B^+ (x_r' - A x_r)   (B^+ = (B'B)^-1 B'),

the feedback of the estimate's deviation from the reference, the feedforward that makes
``x_r`` a trajectory of ``x' = A x + B u`` (for the arm of eq. 27, ``u_ff = J a_r + Fv v_r``:
inertia and the viscous part in A) and the compensation of eq. (11) at the estimated velocity
as without a reference (at ``v_hat = 0`` Remark 1's value is taken of the whole linear demand).
The reference enters as one number per sample, the *reference torque*

    rho = u_ff - N x_r          (:func:`reference_torque`, summed left to right from 0),

so that ``u = (N xh + rho) + c F(v_hat)``. The observer (12) is fed the applied torque,
``xh' = A xh - B F(v_hat) + B u + L (y - C xh) = (A + B N - L C) xh + L y + B (rho + sat(u) - u)``:
rho enters it through B like the saturation deficit (:mod:`~frictobs.controller.saturation`),
and the sampled steps add ``GamB (rho + d)``.

**The observer error is unchanged by a reference.** The plant receives the same torque,
``x' = A x - B F(E x) + B u``, so ``e = x - xh`` obeys
``e' = (A - L C) e - B (F(E x) - F(v_hat))`` (eq. 13), in which u, and with it x_r, u_ff and rho,
does not appear: Theorem 1 and its envelope (eq. 15) hold along any reference. What the
reference changes is the tracking error ``x - x_r``, whose dynamics,
``(x - x_r)' = (A + B N)(x - x_r) - B N e - B (F(E x) - c F(v_hat))``, are those of the
regulation problem driven by the observer error (Theorem 2's ``A + B N``); no bound on it is
stated here (it is measured: :mod:`frictobs.simulation.metrics`).

:func:`reference_torque` is plain scalar code: the simulator computes the same sums per sample
(:func:`reference_torques`, the same operations elementwise),
:class:`~frictobs.controller.discrete.DiscreteController` calls it at each step, and the C
header writes them in the same order, so that the three agree bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs.controller.reference import Reference
from frictobs.errors import InputError
from frictobs.model.plant import Plant

__all__ = [
    "MAX_REFERENCE_SAMPLES",
    "ReferenceSamples",
    "check_tracking_plant",
    "feedforward",
    "reference_torque",
    "reference_torques",
    "sample_reference",
]

#: Most samples of a reference in one run (the arrays the simulator reads: ~32 bytes each).
MAX_REFERENCE_SAMPLES = 20_000_000


def reference_torque(N: Any, xr: Any, uff: float) -> float:
    """``rho = u_ff - N x_r`` [N m] (``N x_r`` summed left to right from 0.0, module docstring)."""
    acc = 0.0
    for j in range(len(xr)):
        acc += N[j] * xr[j]
    return uff - acc


def reference_torques(N: Any, xr: np.ndarray, uff: np.ndarray) -> np.ndarray:
    """:func:`reference_torque` of every row of ``xr`` (K, n) with ``uff`` (K,): the same
    operations elementwise, so the same numbers bit for bit."""
    acc = np.zeros(xr.shape[0])
    for j in range(xr.shape[1]):
        acc = acc + float(N[j]) * xr[:, j]
    return uff - acc


def check_tracking_plant(model: Plant) -> None:
    """Refuse a plant whose state is not (position, velocity): tracking needs ``n = 2``,
    ``x1' = x2`` (first row of A ``[0, 1]``, first row of B 0), ``E = [0, 1]`` and one output
    measuring the position (``C = [c, 0]``, c != 0)."""
    A, B, C, E = model.A, model.B, model.C, model.E
    ok = (
        model.n == 2 and model.m == 1 and np.array_equal(A[0], [0.0, 1.0]) and B[0, 0] == 0.0
        and np.array_equal(E.ravel(), [0.0, 1.0]) and C[0, 1] == 0.0 and C[0, 0] != 0.0
    )  # fmt: skip
    if not ok:
        raise InputError(
            f"reference tracking needs a plant whose state is (position, velocity): n = 2, A = [[0, 1], "
            f"[a21, a22]], B = [0, b], E = [0, 1], C = [c, 0]; {model.name!r} has n = {model.n}, "
            f"A = {A.tolist()}, B = {B.ravel().tolist()}, C = {C.tolist()}, E = {E.ravel().tolist()}"
        )


def feedforward(model: Plant, xr: np.ndarray, xr_dot: np.ndarray) -> np.ndarray:
    """``u_ff = B^+ (x_r' - A x_r)`` [N m] of every row of ``xr``, ``xr_dot`` (K, n) with the
    model's A and B (for the arm ``J a_r + Fv v_r``)."""
    A, B = model.A, model.B
    Bp = B.ravel() / float(B.ravel() @ B.ravel())
    return (xr_dot - xr @ A.T) @ Bp


@dataclass(frozen=True, eq=False)
class ReferenceSamples:
    """A reference at the controller's samples ``t_k`` (arrays of K + 1 rows).

    Attributes
    ----------
    t : (K,) array
        Sample times [s].
    xr : (K, n) array
        Reference state ``[p_r, v_r]`` [rad, rad/s].
    uff : (K,) array
        Feedforward torque ``B^+ (x_r' - A x_r)`` [N m].
    rho : (K,) array
        Reference torque ``u_ff - N x_r`` [N m] (:func:`reference_torque`).
    moving : (K,) bool array
        ``v_r != 0``.
    after_reversal : (K,) bool array
        Within ``reversal_window`` after a sign change of ``v_r``.
    reversals : int
        Sign changes of v_r among the samples.
    """

    t: np.ndarray
    xr: np.ndarray
    uff: np.ndarray
    rho: np.ndarray
    moving: np.ndarray
    after_reversal: np.ndarray
    reversals: int


def sample_reference(reference: Reference, model: Plant, N: Any, t: np.ndarray) -> ReferenceSamples:
    """The reference at the times ``t`` for the controller of ``model`` with feedback ``N``."""
    if not isinstance(reference, Reference):
        raise InputError(f"reference must be a frictobs Reference, received {type(reference).__name__}")
    check_tracking_plant(model)
    t = np.asarray(t, dtype=float)
    if t.size > MAX_REFERENCE_SAMPLES:
        raise InputError(
            f"the reference would be sampled {t.size:.3g} times, beyond {MAX_REFERENCE_SAMPLES:.3g}; "
            "shorten T or lower the rate"
        )
    p, v, a = reference.evaluate(t)
    xr = np.column_stack([p, v])
    uff = feedforward(model, xr, np.column_stack([v, a]))
    Nv = np.asarray(N, dtype=float).ravel()
    rho = reference_torques(Nv, xr, uff)
    rev = _reversals(np.sign(v))
    idx = np.arange(t.size)
    last_rev = np.maximum.accumulate(np.where(rev, idx, -1)) if t.size else idx
    seen = last_rev >= 0
    after = seen & (t - t[np.where(seen, last_rev, 0)] <= reference.reversal_window)
    return ReferenceSamples(
        t=t, xr=xr, uff=uff, rho=rho, moving=v != 0.0, after_reversal=after, reversals=int(rev.sum())
    )


def _reversals(sign: np.ndarray) -> np.ndarray:
    """Samples at which the sign of v_r differs from its last non-zero sign before (a reversal;
    a pass through zero counts once, at the first sample of the new sign)."""
    idx = np.arange(sign.size)
    nz = sign != 0.0
    last = np.maximum.accumulate(np.where(nz, idx, -1)) if sign.size else idx
    before = np.concatenate([[-1], last[:-1]]) if sign.size else idx
    prev = np.where(before >= 0, sign[np.maximum(before, 0)], 0.0)
    return nz & (prev != 0.0) & (prev != sign)
