"""The model fitted by eq. (31), per branch, in the parameters the fit uses.

A branch magnitude (eq. 29, 30 with viscous friction) is

    g(|v|) = Fc + dF s(|v| / vs) + Fv |v|,    Fs = Fc + dF,

with the Stribeck shape s of eq. (3) or (4) from :mod:`frictobs.model.friction` (one definition,
:func:`~frictobs.model.friction.stribeck_magnitude`, and its derivatives next to it). The fit works
in the *internal* parameters ``theta = (Fc, dF, vs, Fv, delta)``, in which ``Fs >= Fc >= 0``
is the box ``Fc >= 0, dF >= 0``; results are reported in ``(Fs, Fc, vs, Fv, delta)``
(:data:`PARAMETERS`), a linear map (:data:`TO_REPORTED`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from types import MappingProxyType
from typing import Literal

import numpy as np

from frictobs.model.friction import (
    StribeckBranch,
    shape_factor,
    stribeck_magnitude,
    stribeck_shape_derivatives,
)

__all__ = [
    "INTERNAL",
    "PARAMETERS",
    "TO_REPORTED",
    "UNITS",
    "branch_from_internal",
    "jacobian",
    "lambda_gradient",
    "magnitude",
    "shape_factor",
    "shape_factor_derivative",
]

Form = Literal["exp", "rational"]

#: Reported parameters of a branch, in this order (also the order of covariance matrices).
PARAMETERS: tuple[str, ...] = ("Fs", "Fc", "vs", "Fv", "delta")
#: Units of the reported parameters and of lambda.
UNITS: Mapping[str, str] = MappingProxyType(
    {"Fs": "N m", "Fc": "N m", "vs": "rad/s", "Fv": "N m s/rad", "delta": "-", "lambda": "N m s/rad"}
)
#: Internal parameters of a branch, in the order of ``theta``: Fs = Fc + dF.
INTERNAL: tuple[str, ...] = ("Fc", "dF", "vs", "Fv", "delta")
#: Fs = Fc + dF: rows = reported (Fs, Fc, vs, Fv, delta), columns = internal.
TO_REPORTED = np.array(
    [
        [1.0, 1.0, 0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0],
    ]
)
TO_REPORTED.setflags(write=False)


def magnitude(theta: np.ndarray, speed: np.ndarray, form: str) -> np.ndarray:
    """g(|v|) [N m] at speeds ``|v| > 0`` [rad/s] for ``theta = (Fc, dF, vs, Fv, delta)``."""
    Fc, dF, vs, Fv, delta = theta
    return stribeck_magnitude(speed, Fc, dF, vs, Fv, delta, form)


def jacobian(theta: np.ndarray, speed: np.ndarray, form: str) -> np.ndarray:
    """d g(|v|) / d(Fc, dF, vs, Fv, delta), shape (n, 5).

    With u = |v| / vs: ``dg/dvs = -dF s'(u) u / vs`` and ``dg/ddelta = dF ds/ddelta``
    (:func:`~frictobs.model.friction.stribeck_shape_derivatives`).
    """
    _, dF, vs, _, delta = theta
    u = speed / vs
    s, ds_du, ds_dd = stribeck_shape_derivatives(u, delta, form)
    return np.column_stack([np.ones_like(speed), s, -dF * ds_du * u / vs, speed, dF * ds_dd])


def shape_factor_derivative(delta: float, form: Form = "exp") -> float:
    """d(shape factor)/d(delta) for delta > 1 (unbounded as delta -> 1+).

    Both closed forms satisfy ``d ln(factor) / d delta = 1/delta + ln(w) / delta**2`` with
    ``w = (delta - 1)/delta`` for eq. (6) and ``w = (delta - 1)/(delta + 1)`` for eq. (7).
    """
    if delta <= 1:
        return -math.inf
    w = (delta - 1.0) / delta if form == "exp" else (delta - 1.0) / (delta + 1.0)
    return shape_factor(delta, form) * (1.0 / delta + math.log(w) / delta**2)


def lambda_gradient(theta: np.ndarray, form: str, with_delta: bool) -> np.ndarray:
    """Gradient of the branch's lambda, ``-factor(delta) dF / vs + Fv`` (eq. 6/7), in theta.

    The delta entry is 0 unless ``with_delta`` (delta estimated). A branch without Stribeck
    drop (dF = 0) has lambda = Fv, whose gradient is (0, 0, 0, 1, 0).
    """
    _, dF, vs, _, delta = theta
    if dF == 0.0:
        return np.array([0.0, 0.0, 0.0, 1.0, 0.0])
    c = shape_factor(delta, form)
    dc = shape_factor_derivative(delta, form) if with_delta else 0.0
    return np.array([0.0, -c / vs, c * dF / vs**2, 1.0, -dc * dF / vs if with_delta else 0.0])


def branch_from_internal(theta: np.ndarray, form: str) -> StribeckBranch:
    """The :class:`~frictobs.model.friction.StribeckBranch` of ``theta = (Fc, dF, vs, Fv, delta)``."""
    Fc, dF, vs, Fv, delta = (float(x) for x in theta)
    return StribeckBranch(Fs=Fc + dF, Fc=Fc, vs=vs, delta=delta, Fv=Fv, form=form)  # type: ignore[arg-type]
