"""The compensation of eq. (11) and the friction rows it evaluates, written once.

A friction model reaches the compiled simulation kernel and the sampled controller as its
*friction rows* (:func:`friction_rows`): a ``(2, NFR)`` array, row 0 the positive and row 1
the negative branch, columns ``FR_*`` = ``[Fs, Fc, 1/vs, delta, Fv, rational]`` (rational = 1
for eq. (4), 0 for eq. (3)). On those rows

* :func:`magnitude` is the branch g_b(s) = Fc + (Fs - Fc) shape((s / vs)**delta) + Fv s, and
  :func:`magnitude_slope` the same g with its slope (the Newton step of the simulator);
* :func:`compensation` is eq. (11): g+(v_hat) for v_hat > 0, -g-(-v_hat) for v_hat < 0, and at
  v_hat = 0 (or ``|v_hat| < deadzone``) ``min(max(N xh, -Fs-), Fs+)`` (Remark 1), times the
  compensation gain c. A NaN v_hat (a NaN measurement) gives NaN.

These are plain scalar functions (``math`` and indexing only): numba compiles them unchanged
into the simulator's kernel (:mod:`frictobs.simulation`, ``kernels``), and
:class:`~frictobs.controller.discrete.DiscreteController` and the python-control bridge call
them as they are, so that the simulator, the exported controller and ``controller_system``
apply the same torque. :func:`remedies` checks the lab remedies (c and the dead-zone) for all.
"""

from __future__ import annotations

import math

import numpy as np

from frictobs._validate import as_finite, as_positive
from frictobs.errors import InputError
from frictobs.model.friction import FrictionModel, StribeckBranch

__all__ = [
    "FR_DELTA",
    "FR_FC",
    "FR_FS",
    "FR_FV",
    "FR_IVS",
    "FR_RATIONAL",
    "NFR",
    "compensation",
    "friction_rows",
    "magnitude",
    "magnitude_slope",
    "remedies",
    "stribeck_shape",
]

#: Columns of a friction row (module globals, so that numba compiles them as constants).
FR_FS, FR_FC, FR_IVS, FR_DELTA, FR_FV, FR_RATIONAL = range(6)
NFR = 6

_SIXTH = 1.0 / 6.0


def friction_rows(model: FrictionModel) -> np.ndarray:
    """The (2, NFR) rows of ``model``: positive branch first."""

    def row(br: StribeckBranch) -> list[float]:
        out = [0.0] * NFR
        out[FR_FS], out[FR_FC], out[FR_IVS] = br.Fs, br.Fc, 1.0 / br.vs
        out[FR_DELTA], out[FR_FV] = br.delta, br.Fv
        out[FR_RATIONAL] = 0.0 if br.form == "exp" else 1.0
        return out

    return np.array([row(model.positive), row(model.negative)], dtype=float)


def remedies(gain: float, deadzone: float) -> tuple[float, float]:
    """(c, deadzone) checked: ``0 < gain <= 1`` and ``deadzone >= 0`` [rad/s], as floats."""
    c = as_finite("compensation gain", gain)
    if not 0.0 < c <= 1.0:
        raise InputError(f"the compensation gain must satisfy 0 < c <= 1, received {c}")
    return c, as_positive("deadzone", deadzone, allow_zero=True)


# -- the friction of one branch, g_b(s) for a speed s = |v| >= 0 -----------------------------------
def stribeck_shape(ud: float, rational: bool) -> float:
    """``1 / (1 + ud)`` (eq. 4) or ``exp(-ud)`` (eq. 3; Taylor below 1e-4, error < 5e-18)."""
    if rational:
        return 1.0 / (1.0 + ud)
    if ud < 1e-4:
        return 1.0 - ud * (1.0 - ud * (0.5 - ud * _SIXTH))
    return math.exp(-ud)


def magnitude(fr: np.ndarray, b: int, s: float) -> float:
    """g_b(s) = Fc + (Fs - Fc) shape((s / vs)**delta) + Fv s of the friction rows ``fr``."""
    Fs = fr[b, FR_FS]
    Fc = fr[b, FR_FC]
    g = Fc + fr[b, FR_FV] * s
    if Fs != Fc:
        uu = s * fr[b, FR_IVS]
        delta = fr[b, FR_DELTA]
        ud = uu if delta == 1.0 else uu**delta
        g += (Fs - Fc) * stribeck_shape(ud, fr[b, FR_RATIONAL] != 0.0)
    return g


def magnitude_slope(fr: np.ndarray, b: int, s: float) -> tuple[float, float]:
    """(g_b(s), dg_b/ds): the same g as :func:`magnitude`, and its slope for Newton's method."""
    Fs = fr[b, FR_FS]
    Fc = fr[b, FR_FC]
    Fv = fr[b, FR_FV]
    g = Fc + Fv * s
    dg = Fv
    if Fs != Fc:
        ivs = fr[b, FR_IVS]
        uu = s * ivs
        delta = fr[b, FR_DELTA]
        ud = uu
        dud = 1.0
        if delta != 1.0:
            ud = uu**delta
            dud = delta * uu ** (delta - 1.0)
        rational = fr[b, FR_RATIONAL] != 0.0
        sh = stribeck_shape(ud, rational)
        dsh = -dud * sh * sh if rational else -dud * sh
        g += (Fs - Fc) * sh
        dg += (Fs - Fc) * dsh * ivs
    return g, dg


def compensation(fc: np.ndarray, vh: float, ulin: float, deadzone: float, gain: float) -> float:
    """The compensation of eq. (11) for the friction rows ``fc`` (module docstring).

    Parameters
    ----------
    fc : (2, NFR) array
        The compensator's friction rows (:func:`friction_rows`).
    vh : float
        The friction argument v_hat = E xh + k (y - C xh) of eq. (10) [rad/s].
    ulin : float
        The linear control N xh [N m] (the value at v_hat = 0 is it, clipped to [-Fs-, Fs+]).
    deadzone : float
        ``|vh| < deadzone`` takes the v_hat = 0 value [rad/s] (0: none, the paper's).
    gain : float
        The compensation gain c (1: the paper's).

    Returns
    -------
    float
        ``c F(vh)`` [N m]; NaN for a NaN ``vh``.
    """
    if vh == 0.0 or abs(vh) < deadzone:
        w = min(max(ulin, -fc[1, FR_FS]), fc[0, FR_FS])  # eq. (11) at v_hat = 0
    elif vh > 0.0:
        w = magnitude(fc, 0, vh)
    else:
        w = -magnitude(fc, 1, -vh)
    return w * gain
