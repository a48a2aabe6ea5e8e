"""The incremental sector constant lambda of eq. (5), computed from the force function alone.

lambda is the infimum of the difference quotients (F(v1) - F(v2)) / (v1 - v2) over all
v1 != v2 (Assumption 1). Within a branch it equals the infimum of the slope dg/d|v|; across
v = 0 the set-valued jump [-Fs-, Fs+] only adds non-negative quotients, but pairs of a
negative and a positive velocity are tried all the same.

The branch minimum is found by *zooming*: difference quotients on a geometric grid of
speeds locate the steepest interval, which is subdivided again and again (65 points, the
steepest sub-interval and its neighbours kept) until the quotient stops changing. Every
number compared is a real difference quotient of F, so the result can only be *above* the
true infimum (up to rounding): a value below the closed form of eq. (6)/(7) means the closed
form does not bound the model, a value above it means the steep part was not resolved. For
a large shape parameter the slope is extremely steep in a band of width about vs / delta
around |v| = vs (rho of eq. 6 grows like delta / e); a fixed grid misses it (with
delta = 1e6 a 4000-point grid gave -407 for a closed form of -9.46e5), the zoom does not,
down to the floating-point resolution of the velocity (about vs / delta > 1e-12 vs).
:func:`check_sector_constant` says when the numeric value cannot be trusted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from frictobs.errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    from frictobs.model.friction import FrictionModel, StribeckBranch

__all__ = [
    "SectorConstantCheck",
    "SteepestSlope",
    "check_sector_constant",
    "numeric_sector_constant",
]

_GRID_POINTS = 4000
_ZOOM_POINTS = 65
_MAX_ZOOM = 80
_CANDIDATES = 3
_EPS = float(np.finfo(float).eps)
#: Relative change of the steepest quotient between zoom levels that counts as converged.
_CONVERGED = 1e-9
#: Largest rounding error of a quotient, relative to it, that a zoom level may accept.
_NOISE = 1e-6
#: Estimated relative error of the last zoom level that still makes a value stopped by
#: rounding "resolved".
_SETTLED = 1e-5


@dataclass(frozen=True)
class SteepestSlope:
    """Smallest difference quotient of one branch found by zooming.

    Attributes
    ----------
    slope : float
        The quotient [N m s/rad] (an upper bound of the branch's infimum slope, up to rounding).
    speed : float
        Speed |v| at the middle of its interval [rad/s].
    width : float
        Width of that interval [rad/s].
    resolved : bool
        True if the quotient converged before the interval reached the rounding limit of the
        velocity (or of the torque difference); False means the value is not reliable.
    """

    slope: float
    speed: float
    width: float
    resolved: bool


def _grid(branch: StribeckBranch) -> np.ndarray:
    """Speeds on which branch slopes are probed: 0, then geometric from 1e-4 vs to 1e4 vs.

    The geometric spacing (0.46 %) keeps the rounding error of every grid quotient below
    about 1e-8 of the Stribeck slope; the first interval [0, 1e-4 vs] covers the slope at
    v = 0+ (delta = 1) and is refined by the zoom like any other.
    """
    return np.concatenate(([0.0], np.geomspace(1e-4 * branch.vs, 1e4 * branch.vs, _GRID_POINTS)))


def _values(branch: StribeckBranch, speed: np.ndarray) -> np.ndarray:
    g = branch.magnitude(speed)
    g[speed == 0] = branch.Fs  # the limit of g at 0+ (F at 0 itself is set-valued)
    return g


def _zoom(branch: StribeckBranch, a: float, b: float, q0: float) -> SteepestSlope:
    """Subdivide [a, b] (coarse quotient ``q0``) around its steepest quotient until it converges.

    A quotient over an interval of width w carries a rounding error of about
    ``4 eps (|g| + |q| |v|) / w``: the torque itself and the velocity (whose relative
    rounding, amplified by the slope, dominates when the slope is steep) are both rounded.
    With the branch's slope scale ``S = Fs/vs + |Fv|``, the zoom stops when the quotient
    changes between levels by less than ``1e-9`` of itself plus ``1e-10 S`` (plus that
    rounding error), or when the next level's rounding error would exceed ``1e-6`` of the
    quotient plus ``1e-7 S`` (the best absolute accuracy where the quotient converges at
    first order, at v = 0+, is about ``sqrt(eps) S``). In the second case the value counts as
    resolved if the error of the last level, estimated from the change between the last two
    (the width shrinks about 21 times per level; the quotient converges at second order
    inside an interval, at first order at v = 0+), is below ``1e-5`` of it plus ``1e-7 S``.
    """
    best = SteepestSlope(math.inf, 0.5 * (a + b), b - a, False)
    floor = branch.Fs / branch.vs + abs(branch.Fv)  # the branch's natural slope scale
    prev = q0
    for _ in range(_MAX_ZOOM):
        x = np.linspace(a, b, _ZOOM_POINTS)
        g = _values(branch, x)
        q = np.diff(g) / np.diff(x)
        j = int(np.argmin(q))
        qj = float(q[j])
        width = float(x[j + 1] - x[j])
        gmax, xmax = float(np.abs(g).max()), max(abs(a), abs(b))
        size = 4.0 * _EPS * (gmax + abs(qj) * xmax)
        if qj < best.slope:
            best = SteepestSlope(qj, float(0.5 * (x[j] + x[j + 1])), width, False)
        change = abs(qj - prev)
        if change <= _CONVERGED * abs(qj) + 1e-10 * floor + 2.0 * size / width:
            return SteepestSlope(best.slope, best.speed, best.width, True)
        prev = qj
        lo, hi = float(x[max(j - 1, 0)]), float(x[min(j + 2, x.size - 1)])
        next_width = (hi - lo) / (_ZOOM_POINTS - 1)
        at_resolution = next_width <= 16.0 * _EPS * max(abs(lo), abs(hi))
        if size / next_width > _NOISE * abs(qj) + 1e-7 * floor or at_resolution:
            # one more level would drown the quotient in rounding: accept it if it has settled
            ratio = (_ZOOM_POINTS - 1) / 3.0
            order = 1 if lo == 0.0 else 2
            settled = change / (ratio**order - 1.0) <= _SETTLED * abs(qj) + 1e-7 * floor
            return SteepestSlope(best.slope, best.speed, best.width, settled)
        a, b = lo, hi
    return best


def _steepest_slope(branch: StribeckBranch) -> SteepestSlope:
    """The smallest slope dg/d|v| of one branch, from difference quotients of g alone."""
    s = _grid(branch)
    q = np.diff(_values(branch, s)) / np.diff(s)
    # local minima of the grid quotients (the steepest few), each refined by zooming
    interior = np.flatnonzero((q[1:-1] <= q[:-2]) & (q[1:-1] <= q[2:])) + 1
    cand = np.unique(np.concatenate(([int(np.argmin(q)), 0, q.size - 1], interior)))
    cand = cand[np.argsort(q[cand], kind="stable")][:_CANDIDATES]
    best = SteepestSlope(float(q.min()), float(s[int(np.argmin(q))]), float(np.diff(s).max()), False)
    for i in cand:
        z = _zoom(branch, float(s[max(i - 1, 0)]), float(s[min(i + 2, s.size - 1)]), float(q[i]))
        if z.slope < best.slope or (z.slope == best.slope and z.resolved):
            best = z
    return best


def numeric_sector_constant(model: FrictionModel) -> float:
    """Infimum of (F(v1) - F(v2)) / (v1 - v2) over v1 != v2, by direct minimisation.

    Within each branch the infimum of difference quotients equals the infimum of the
    derivative of F, found by :func:`_steepest_slope` (zooming into the steepest interval of
    a dense grid). Across v = 0 every pair of a negative and a positive grid speed is tried
    (the set-valued point v = 0 itself only adds non-negative jumps).
    """
    return _numeric(model)[0]


def _numeric(model: FrictionModel) -> tuple[float, float, bool]:
    """(lambda, signed velocity of the steepest slope, resolved) of the numeric minimum.

    Torques near the float range (Fs ~ 1e308) overflow in the differences; that is not
    printed, and a non-finite result counts as not resolved.
    """
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        best, where, resolved = _numeric_minimum(model)
    if not math.isfinite(best):
        resolved = False
    return best, where, resolved


def _numeric_minimum(model: FrictionModel) -> tuple[float, float, bool]:
    best, where, resolved = math.inf, 0.0, True
    for sign, branch in ((1.0, model.positive), (-1.0, model.negative)):
        z = _steepest_slope(branch)
        if z.slope < best:
            best, where, resolved = z.slope, sign * z.speed, z.resolved
    vp = _grid(model.positive)[1::8]
    vn = -_grid(model.negative)[1::8]
    cross = (model.force(vp)[None, :] - model.force(vn)[:, None]) / (vp[None, :] - vn[:, None])
    c = float(cross.min())
    if c < best:
        best, where, resolved = c, 0.0, True
    return best, where, resolved


@dataclass(frozen=True)
class SectorConstantCheck:
    """lambda of eq. (5) by the closed forms (6)/(7) and numerically, side by side.

    Attributes
    ----------
    closed_form : float
        Closed-form lambda [N m s/rad].
    numeric : float
        Numerical minimum of difference quotients [N m s/rad].
    velocity : float
        Velocity where the numeric minimum was found [rad/s] (0: a pair across v = 0).
    resolved : bool
        False when the steep part is narrower than the numeric method can resolve.
    rtol : float
        Relative tolerance of the comparison [-].
    warnings : tuple of str
        One line per finding: unresolved numeric slope, disagreement beyond ``rtol``.
    """

    closed_form: float
    numeric: float
    velocity: float
    resolved: bool
    rtol: float
    warnings: tuple[str, ...]

    @property
    def agree(self) -> bool:
        """Whether the two values agree within ``rtol`` (and the numeric one was resolved)."""
        return self.resolved and not self.warnings


def _scale(model: FrictionModel) -> float:
    """A slope scale of the model, max (Fs / vs, |Fv|) over both branches [N m s/rad]."""
    return max(max(b.Fs / b.vs, abs(b.Fv)) for b in (model.positive, model.negative)) or 1.0


def check_sector_constant(model: FrictionModel, *, rtol: float = 1e-4) -> SectorConstantCheck:
    """Compare the closed form of lambda with its numeric minimum; warn where they disagree.

    The values agree when ``|numeric - closed| <= max(rtol |closed|, 1e-7 scale)``, with
    scale = max(Fs/vs, |Fv|) over both branches (the numeric value is good to about 1e-8 of
    the scale where the slope is extreme at v = 0+ and the quotient converges at first order).
    A numeric value *above* the closed form means the numeric method did not resolve the
    steepest part (a very large delta); *below* it, that the closed form does not bound this
    model (which eq. (6)/(7) exclude for delta >= 1).
    """
    if not (isinstance(rtol, float | int) and 0 < rtol < 1):
        raise InputError(f"rtol must lie in (0, 1), received {rtol!r}")
    closed = model.sector_constant()
    numeric, where, resolved = _numeric(model)
    warnings = []
    side = "positive" if where > 0 else "negative" if where < 0 else "either"
    if not resolved:
        b = model.positive if where >= 0 else model.negative
        warnings.append(
            f"the numeric minimum slope ({numeric:.6g} N m s/rad, {side} branch) cannot be computed "
            f"reliably: the Stribeck drop (delta = {b.delta:.6g}) happens within about vs/delta = "
            f"{b.vs / b.delta:.3g} rad/s of |v| = {b.vs:.6g} rad/s, at the floating-point resolution "
            f"of the velocity; the closed form (eq. 6/7) {closed:.6g} N m s/rad is exact"
        )
    tol = max(rtol * abs(closed), 1e-7 * _scale(model))
    diff = numeric - closed
    if abs(diff) > tol:
        rel = abs(diff) / max(abs(closed), 1e-300)
        if diff > 0:
            what = "the numeric method missed the steepest part of the curve; trust the closed form"
        else:
            what = "the closed form does not bound this model's slope (eq. 5 fails for it)"
        warnings.append(
            f"numeric minimum slope {numeric:.6g} and closed form {closed:.6g} N m s/rad disagree by "
            f"{100 * rel:.3g} % (tolerance {100 * rtol:g} %, at v = {where:.6g} rad/s): {what}"
        )
    return SectorConstantCheck(
        closed_form=closed,
        numeric=numeric,
        velocity=where,
        resolved=resolved,
        rtol=float(rtol),
        warnings=tuple(warnings),
    )
