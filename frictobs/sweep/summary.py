"""What a sweep's table says: the fraction within tolerance, the worst runs, the margin.

A run is *within* the tolerance when it did not diverge, does not hunt (the ``hunting``
column: the stick-slip cycle of the compensated loop around its target is no settled state,
however small its amplitude) and ``final_window_error`` (the largest ``|y|`` over the final
window of the run, [rad]) is at most the tolerance. The hunting runs whose error is inside the
tolerance are counted separately (``hunting_inside``) and said in the summary.

With Monte Carlo draws from a fit, the summary also gives the fraction within over the fit's
band (the draws inside the fit's joint confidence region, the ``in_band`` column;
:meth:`frictobs.sweep.spec.SweepSpec.in_band`).

The robustness margin of a grid is said only of the grid points run: for one axis, the
contiguous range of grid values around the nominal value in which every run is within, with
the first failing values beyond it; for several axes, the largest relative mismatch ``r``
(``max_d |v_d / v0_d - 1|``) such that every grid run with a smaller mismatch is within, with
the closest failing run. Between grid points the sweep says nothing.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs.sweep.task import VERDICTS

__all__ = ["Margin", "SweepSummary", "margin", "summarize", "within"]


def _error_inside(columns: Mapping[str, np.ndarray], tolerance: float) -> np.ndarray:
    err = np.asarray(columns["final_window_error"], dtype=float)
    return ~np.asarray(columns["diverged"], dtype=bool) & (err <= tolerance)


def _hunting(columns: Mapping[str, np.ndarray]) -> np.ndarray:
    h = columns.get("hunting")
    n = len(columns["final_window_error"])
    return np.zeros(n, dtype=bool) if h is None else np.asarray(h, dtype=bool)


def within(columns: Mapping[str, np.ndarray], tolerance: float) -> np.ndarray:
    """Runs that did not diverge, do not hunt and stay within ``tolerance`` [rad] over the
    final window."""
    return _error_inside(columns, tolerance) & ~_hunting(columns)


@dataclass(frozen=True)
class Margin:
    """The robustness margin of a grid (see the module docstring).

    Attributes
    ----------
    defined : bool
        False when there is no nominal point to centre on (``reason`` says why).
    reason : str
    nominal : dict
        The nominal value of each axis (units of the parameter).
    low, high : dict
        Per axis, the smallest and largest value of the margin (None: no grid run is within).
    failure_below, failure_above : dict
        Per axis (one axis only), the grid value of the first failing run beyond the range
        (None: the grid ends before a failure).
    radius : float or None
        Several axes: the largest relative mismatch with every run within [-].
    closest_failure : dict or None
        The failing run of smallest mismatch (its parameters), or None.
    """

    defined: bool
    reason: str
    nominal: dict
    low: dict
    high: dict
    failure_below: dict
    failure_above: dict
    radius: float | None
    closest_failure: dict | None

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)

    def describe(self) -> str:
        """One line."""
        if not self.defined:
            return f"not defined: {self.reason}"
        if self.low and all(v is None for v in self.low.values()):
            return "none: the runs next to the nominal point are not within the tolerance"
        if len(self.nominal) == 1:
            (name,) = self.nominal
            lo, hi = self.low[name], self.high[name]
            below, above = self.failure_below[name], self.failure_above[name]
            b = "grid ends" if below is None else f"fails at {below:.6g}"
            a = "grid ends" if above is None else f"fails at {above:.6g}"
            return f"{name} in [{lo:.6g}, {hi:.6g}] (below: {b}; above: {a})"
        box = ", ".join(f"{n} in [{self.low[n]:.6g}, {self.high[n]:.6g}]" for n in self.nominal)
        close = (
            "no failing run"
            if self.closest_failure is None
            else "closest failure at " + ", ".join(f"{k} = {v:.6g}" for k, v in self.closest_failure.items())
        )
        return f"every run with relative mismatch <= {self.radius:.4g} ({box}); {close}"


def _undefined(reason: str, nominal: dict) -> Margin:
    return Margin(False, reason, nominal, {}, {}, {}, {}, None, None)


def margin(axes: Sequence[Any], ok: np.ndarray, nominal: Mapping[str, float | None]) -> Margin:
    """The margin of a grid with axes ``axes`` (:class:`~frictobs.sweep.spec.Axis`), ``ok``
    the within-tolerance flag of every run in C order, ``nominal`` the nominal values."""
    names = [a.name for a in axes]
    nom = {n: nominal[n] for n in names}
    missing = [n for n in names if nom[n] is None]
    if missing:
        return _undefined(
            f"{missing} have no nominal value (the two branches differ; vary the branches or scale)", nom
        )
    outside = [a.name for a in axes if not a.low <= nom[a.name] <= a.high]
    if outside:
        return _undefined(f"the grid does not contain the nominal value of {outside}", nom)
    if len(axes) == 1:
        return _margin_1d(axes[0], ok, nom)
    zero = [n for n in names if nom[n] == 0]
    if zero:
        return _undefined(f"{zero} have nominal value 0 (a relative mismatch needs a nonzero nominal)", nom)
    grids = np.meshgrid(*[a.values for a in axes], indexing="ij")
    mismatch = np.max([np.abs(g / nom[n] - 1.0) for g, n in zip(grids, names, strict=True)], axis=0).ravel()
    flat = [g.ravel() for g in grids]
    bad = ~ok
    if bad.any():
        j = int(np.argmin(np.where(bad, mismatch, np.inf)))
        r_fail = float(mismatch[j])
        closest = {n: float(f[j]) for n, f in zip(names, flat, strict=True)}
        inside = mismatch < r_fail * (1.0 - 1e-9)  # grid values carry rounding (0.9 vs 1.1 around 1)
    else:
        r_fail, closest = float("inf"), None
        inside = np.ones_like(ok)
    if not inside.any():
        low = dict.fromkeys(names)
        return Margin(True, "", nom, low, dict(low), {}, {}, 0.0, closest)
    radius = float(mismatch[inside].max())
    low = {n: float(f[inside].min()) for n, f in zip(names, flat, strict=True)}
    high = {n: float(f[inside].max()) for n, f in zip(names, flat, strict=True)}
    return Margin(True, "", nom, low, high, {}, {}, radius, closest)


def _margin_1d(axis: Any, ok: np.ndarray, nom: dict) -> Margin:
    name, v = axis.name, axis.values
    v0 = nom[name]
    # the grid points next to the nominal value: the point itself, or the two that bracket it
    left = int(np.searchsorted(v, v0, side="right")) - 1
    right = left if v[left] == v0 else left + 1
    none = {name: None}
    if not (ok[left] and ok[min(right, len(v) - 1)]):
        return Margin(True, "", nom, dict(none), dict(none), dict(none), dict(none), None, None)
    lo = left
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    hi = min(right, len(v) - 1)
    while hi < len(v) - 1 and ok[hi + 1]:
        hi += 1
    below = None if lo == 0 else float(v[lo - 1])
    above = None if hi == len(v) - 1 else float(v[hi + 1])
    return Margin(
        True, "", nom, {name: float(v[lo])}, {name: float(v[hi])}, {name: below}, {name: above}, None, None
    )


@dataclass(frozen=True)
class SweepSummary:
    """The summary of a sweep's table.

    Attributes
    ----------
    runs : int
    tolerance : float
        [rad] on ``final_window_error``.
    within : int
        Runs within the tolerance.
    verdicts : dict
        Count of each verdict (diverged, limit cycle, hunting, at rest, sliding).
    worst : list of dict
        The runs of largest final-window error (diverged first), with parameters and verdict.
    margin : Margin or None
        The robustness margin (grids only).
    hunting_inside : int
        Hunting runs whose final-window error is inside the tolerance (not counted within).
    band : dict or None
        Monte Carlo from a fit: ``level`` (the band's confidence level), ``runs`` (draws in
        the band) and ``within`` (of those, within the tolerance).
    """

    runs: int
    tolerance: float
    within: int
    verdicts: dict
    worst: list
    margin: Margin | None
    hunting_inside: int = 0
    band: dict | None = None

    @property
    def fraction(self) -> float:
        """Fraction of runs within the tolerance [-]."""
        return self.within / self.runs

    def to_dict(self) -> dict[str, Any]:
        out = dict(self.__dict__)
        out["fraction_within"] = self.fraction
        out["margin"] = None if self.margin is None else self.margin.to_dict()
        if self.band is not None:
            n = self.band["runs"]
            out["band"] = dict(self.band, fraction_within=self.band["within"] / n if n else None)
        return out


def summarize(
    columns: Mapping[str, np.ndarray], names: Sequence[str], tolerance: float, *, axes: Sequence[Any] = (),
    nominal: Mapping[str, float | None] | None = None, worst: int = 5, band_level: float | None = None,
) -> SweepSummary:  # fmt: skip
    """The summary of a results table (``names``: its parameter columns; ``band_level``: the
    level of the fit's band when the table has an ``in_band`` column)."""
    ok = within(columns, tolerance)
    hunting_inside = int((_error_inside(columns, tolerance) & _hunting(columns)).sum())
    band = None
    if "in_band" in columns:
        inb = np.asarray(columns["in_band"], dtype=bool)
        band = {"level": band_level, "runs": int(inb.sum()), "within": int((inb & ok).sum())}
    err = np.asarray(columns["final_window_error"], dtype=float)
    key = np.where(np.asarray(columns["diverged"], dtype=bool) | ~np.isfinite(err), np.inf, err)
    order = np.argsort(-key, kind="stable")[:worst]
    rows = []
    for j in order:
        row = {"run": int(columns["run"][j])}
        row.update({n: float(columns[n][j]) for n in names})
        row.update(
            verdict=str(columns["verdict"][j]), final_window_error=float(err[j]),
            steady_state_error=float(columns["steady_state_error"][j]),
        )  # fmt: skip
        rows.append(row)
    verdicts = {v: int(np.sum(columns["verdict"] == v)) for v in VERDICTS}
    m = margin(axes, ok, nominal or {}) if axes else None
    return SweepSummary(len(ok), float(tolerance), int(ok.sum()), verdicts, rows, m, hunting_inside, band)
