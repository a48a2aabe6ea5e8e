"""Checks of the options and data of a fit of eq. (31), before anything is fitted.

Besides counts, finiteness and lengths, :func:`check_sign` decides what a branch whose median
magnitude ``sign(v) torque`` is not positive means: *mis-signed* data (the median lies more
than :data:`MISSIGN_Z` of its standard errors, ``1.2533 * 1.4826 MAD / sqrt(n)``, below zero:
the torques consistently oppose the motion) or *noise* (the median is within those standard
errors of zero). Each gives its own :class:`~frictobs.errors.DataError`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from frictobs._validate import as_finite, as_positive
from frictobs.errors import AssumptionError, DataError, InputError
from frictobs.identification.uncertainty import MAD_TO_SIGMA

__all__ = ["FORMS", "LOSSES", "MISSIGN_Z", "branch_data", "check_options", "check_sign", "split"]

FORMS = ("exp", "rational")
LOSSES = ("linear", "soft_l1", "huber")
#: Standard errors of the median below zero that make a branch "mis-signed" rather than noise.
MISSIGN_Z = 3.0
#: Standard error of the median of normal data, in standard deviations times sqrt(n).
_MEDIAN_SE = math.sqrt(math.pi / 2.0)


def check_options(
    form: str, delta: float | str, loss: str, f_scale: float | None, confidence: float, max_delta: float
) -> tuple[bool, float]:
    """(free_delta, delta) after checking every option of :func:`~.fit.fit_friction`."""
    if form not in FORMS:
        raise InputError(f"form must be one of {list(FORMS)}, received {form!r}")
    if loss not in LOSSES:
        raise InputError(f"loss must be one of {list(LOSSES)}, received {loss!r}")
    if f_scale is not None:
        as_positive("f_scale", f_scale)
    c = as_finite("confidence", confidence)
    if not 0 < c < 1:
        raise InputError(f"confidence must lie in (0, 1), received {confidence}")
    as_finite("max_delta", max_delta)
    if max_delta <= 1:
        raise InputError(f"max_delta must exceed 1, received {max_delta}")
    if delta == "free":
        return True, 1.0
    if isinstance(delta, str | bool):
        raise InputError(f"delta must be a number >= 1, 'free' or 'auto', received {delta!r}")
    d = as_positive("delta", delta)
    if d < 1:
        raise AssumptionError(
            f"delta = {d} < 1 gives an unbounded negative slope at v = 0, which violates "
            "Assumption 1 (eq. 5, cf. eq. 8); fix delta >= 1 or let it be fitted ('free')"
        )
    return False, d


def split(velocity: Any, torque: Any) -> tuple[np.ndarray, np.ndarray, int]:
    """(velocity, torque) as finite float arrays without the rows at v = 0, and their count."""
    try:
        v = np.asarray(velocity, dtype=float).ravel()
        t = np.asarray(torque, dtype=float).ravel()
    except (TypeError, ValueError) as exc:
        raise DataError(f"velocity and torque must be numbers ({exc})") from None
    if v.size != t.size:
        raise DataError(
            f"velocity has {v.size} entries but torque has {t.size}; need one torque per velocity"
        )
    for name, a in (("velocity", v), ("torque", t)):
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise DataError(
                f"{name} has {bad.size} non-finite value(s) (NaN or inf), first at row {bad[0] + 1} "
                f"({a[bad[0]]}); remove or re-measure those points"
            )
    zero = v == 0
    return v[~zero], t[~zero], int(zero.sum())


def branch_data(
    v: np.ndarray, t: np.ndarray, n_zero: int, p: int, source: str, *, force: str = "N m"
) -> dict:
    """Speeds and magnitudes per side, after the checks on count, sign and spread (``force``: the
    unit the refusals name, the fit's :mod:`frictobs.model.units`)."""
    if v.size == 0:
        if n_zero:
            raise DataError(
                f"{source}: all {n_zero} rows have velocity 0, which carries no sign information; "
                "eq. (31) needs constant-velocity points with v > 0 and v < 0"
            )
        raise DataError(f"{source}: no data points; need constant-velocity points with v > 0 and v < 0")
    params = "Fs, Fc, vs, Fv" + (", delta" if p == 5 else "")
    pos, neg = v > 0, v < 0
    if not pos.any() or not neg.any():
        have, lack = ("positive", "negative") if pos.any() else ("negative", "positive")
        raise DataError(
            f"{source}: only {have} velocities ({int(v.size)} points, {n_zero} zero rows dropped); "
            f"the asymmetric model (eq. 28) needs {lack} velocities too; measure both directions"
        )
    out = {}
    for side, mask, sign in (("positive", pos, 1.0), ("negative", neg, -1.0)):
        speed, y = np.abs(v[mask]), sign * t[mask]
        distinct = np.unique(speed).size
        if speed.size < p + 1 or distinct < p:
            raise DataError(
                f"{source}: {speed.size} {side}-velocity point(s) at {distinct} distinct speed(s); fitting "
                f"{p} parameters ({params}) needs at least {p + 1} points at {p} or more distinct speeds "
                "(typically 20-40 per side on a log-spaced grid)"
            )
        check_sign(side, y, source, force=force)
        out[side] = (speed, y)
    return out


def check_sign(side: str, y: np.ndarray, source: str, *, force: str = "N m") -> None:
    """Refuse a branch whose magnitudes ``y = sign(v) torque`` have a median <= 0.

    Raises
    ------
    DataError
        "flip its sign" when the torques consistently oppose the motion (the median lies
        more than :data:`MISSIGN_Z` standard errors below 0), "too noisy" otherwise.
    """
    med = float(np.median(y))
    if med > 0:
        return
    n = y.size
    below = int((y < 0).sum())
    spread = MAD_TO_SIGMA * float(np.median(np.abs(y - med)))
    se = _MEDIAN_SE * spread / math.sqrt(n)
    where = f"{source}: on the {side} side the median of sign(v)*torque is {med:.4g} {force}"
    if med < 0 and (se == 0 or -med > MISSIGN_Z * se):
        raise DataError(
            f"{where} ({below} of {n} points below 0, {(-med / se if se else math.inf):.3g} standard "
            "errors below 0): the torque must be the input that sustains the motion (same sign as the "
            "velocity); flip its sign"
        )
    raise DataError(
        f"{where}, within {MISSIGN_Z:g} standard errors ({se:.3g} {force}) of 0 ({below} of {n} points "
        f"below 0, scatter {spread:.3g} {force}): the friction is not distinguishable from noise, the data "
        "are too noisy to fit eq. (31); average more samples per velocity or reduce the noise"
    )
