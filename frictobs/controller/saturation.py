"""The drive's torque limit, written once: the saturation of the applied torque.

A drive gives at most ``hi`` and at least ``lo`` [N m] (``lo < 0 < hi``; a plant file's
``max_torque = U`` is ``[-U, U]``). Every controller step of frictobs (the ZOH step of
:mod:`~frictobs.controller.discrete`, the implicit step, the continuous-time loop of the
simulator, the C header and the python-control bridge) computes the demanded torque
``u = N xh + c F(v_hat)`` (eq. 11), applies ``sat(u) = min(max(u, lo), hi)`` (:func:`saturate`)
and feeds the observer (12) the *applied* torque:

    xh' = A xh - B F(v_hat) + B sat(u) + L (y - C xh).

The plant receives the same ``sat(u)``, so the observer error ``e = x - xh`` obeys
``e' = (A - L C) e - B (F(E x) - F(v_hat))``, in which no torque appears: Theorem 1 and its
envelope (eq. 15) hold whether or not the drive saturates. With ``u = N xh + F`` this observer
is ``xh' = (A + B N - L C) xh + L y + B (sat(u) - u)``: the unsaturated observer plus the
saturation deficit ``sat(u) - u`` through B, which is how the sampled steps apply it.

:func:`saturate` is plain scalar code: numba compiles it unchanged into the simulation kernel
and the C header writes the same two comparisons. Without a limit the bounds are infinite and
``saturate`` returns ``u`` itself, bit for bit.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from frictobs.errors import InputError

__all__ = ["NO_LIMIT", "saturate", "torque_limits"]

#: The bounds of a drive without a limit.
NO_LIMIT: tuple[float, float] = (-math.inf, math.inf)


def saturate(u: float, lo: float, hi: float) -> float:
    """``min(max(u, lo), hi)``: the torque the drive applies for the demand ``u`` [N m].

    A NaN demand gives NaN (both comparisons are false), as the unsaturated controller does.
    """
    if u > hi:
        return hi
    if u < lo:
        return lo
    return u


def torque_limits(value: Any, *, name: str = "max_torque") -> tuple[float, float] | None:
    """``(lo, hi)`` of a torque limit: a number ``U > 0`` (``[-U, U]``) or a pair ``[lo, hi]``
    with ``lo < 0 < hi``, finite; None for None.

    Raises
    ------
    InputError
        Anything else, naming ``name``.
    """
    if value is None:
        return None
    if isinstance(value, (bool, np.bool_, str, bytes, dict)):
        raise InputError(f"`{name}` must be a number U > 0 or a pair [lo, hi], received {value!r}")
    try:
        arr = np.asarray(value, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError(f"`{name}` must be a number U > 0 or a pair [lo, hi], received {value!r}") from None
    if arr.size == 1 and np.ndim(value) == 0:
        lo, hi = -float(arr[0]), float(arr[0])
    elif arr.size == 2:
        lo, hi = float(arr[0]), float(arr[1])
    else:
        raise InputError(f"`{name}` must be a number U > 0 or a pair [lo, hi], received {value!r}")
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise InputError(f"`{name}` must be finite, received [{lo}, {hi}] N m")
    if not lo < 0.0 < hi:
        raise InputError(
            f"`{name}` must satisfy lo < 0 < hi (the drive gives torque both ways), "
            f"received [{lo:g}, {hi:g}] N m"
        )
    return lo, hi
