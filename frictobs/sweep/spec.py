"""What a sweep runs: a grid of parameter values or Monte Carlo draws (:class:`SweepSpec`).

A grid is the product of axes ``NAME=LO:HI:N`` (N values from LO to HI, evenly spaced), run i
being the i-th point in C order (the last axis fastest). Monte Carlo run i draws its values
from its own generator, ``numpy.random.default_rng(SeedSequence([seed, i]))``: run i has the
same parameters whatever the number of runs, the chunks or the scheduler, so a sweep's results
are identical bit for bit however it is cut and where it runs.

Monte Carlo laws: ``spread`` scales Fs, Fc and vs of each branch of the plant's friction by
``1 + U(-spread, spread)`` (independently; Fc capped at the drawn Fs); ``fit`` (the JSON of
``frictobs fit --json``) shifts the plant's parameters by a draw from the fit's normal law
minus its estimate (:func:`frictobs.identification.draw_frictions`'s law, a normal law
truncated by rejection to ``Fs >= Fc > 0``, ``vs > 0``, ``Fv >= 0``, ``delta >= 1``), so the
plant a fit wrote is drawn exactly from the fit's law (its ``Fv`` columns are the friction
element's part, the fit's total minus the min(Fv+, Fv-) the plant keeps in A: the total
viscous coefficient of every draw is >= 0 while the element's part may be below 0).

The fit's band (:meth:`SweepSpec.in_band`): a draw lies in it when its parameters lie in the
fit's joint confidence region at the fit's level ``confidence`` (default 0.95), the ellipsoid
``d2+ + d2- <= chi2_k(confidence)`` of the squared Mahalanobis distances of both branches
from the estimates (k: the number of parameters with a variance).
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from frictobs._validate import as_count, as_finite
from frictobs.errors import InputError
from frictobs.model.friction import FrictionModel, StribeckBranch
from frictobs.sweep.params import BRANCH_PARAMETERS, check_name

__all__ = ["Axis", "SweepSpec", "parse_axis"]

_AXIS = re.compile(r"^\s*([^=\s]+)\s*=\s*([^:]+):([^:]+):([^:]+)\s*$")
#: Monte Carlo parameters drawn with a spread, per branch.
SPREAD_PARAMETERS = ("Fs", "Fc", "vs")


@dataclass(frozen=True)
class Axis:
    """One grid axis: ``count`` values of parameter ``name`` from ``low`` to ``high``.

    Units are those of the parameter (:mod:`frictobs.sweep.params`).
    """

    name: str
    low: float
    high: float
    count: int

    def __post_init__(self) -> None:
        check_name(self.name)
        for what in ("low", "high"):
            v = getattr(self, what)
            object.__setattr__(self, what, as_finite(f"{self.name}: {what}", v))
        object.__setattr__(self, "count", as_count(f"{self.name}: the number of values N", self.count))
        if self.low > self.high:
            raise InputError(
                f"{self.name}: LO = {self.low:g} is above HI = {self.high:g}; "
                f"write {self.name}=LO:HI:N with LO <= HI"
            )
        if self.count == 1 and self.low != self.high:
            raise InputError(
                f"{self.name}: one value (N = 1) needs LO = HI, received {self.low:g}:{self.high:g}"
            )

    @property
    def values(self) -> np.ndarray:
        """The axis values (``numpy.linspace``)."""
        return np.linspace(self.low, self.high, self.count)

    def value(self, i: int) -> float:
        """``values[i]`` without building the axis: the same floating-point operations as
        ``numpy.linspace`` (``i * step + low``, the last value ``high``), so a run's value is
        the same bit for bit and costs O(1) however long the axis is."""
        i = int(i)
        if not 0 <= i < self.count:
            raise InputError(f"{self.name}: index {i} outside 0..{self.count - 1}")
        if self.count == 1:
            return self.low
        if i == self.count - 1:
            return self.high
        div = self.count - 1
        delta = self.high - self.low
        step = delta / div
        return float(i / div * delta + self.low) if step == 0 else float(i * step + self.low)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "low": self.low, "high": self.high, "count": self.count}


def parse_axis(text: str) -> Axis:
    """An :class:`Axis` from ``NAME=LO:HI:N`` (``scale=0.5:1.5:11``)."""
    m = _AXIS.match(text) if isinstance(text, str) else None
    if m is None:
        raise InputError(f"`axes`: an axis expects NAME=LO:HI:N (e.g. scale=0.5:1.5:11), received {text!r}")
    name, lo, hi, n = m.groups()
    check_name(name)
    try:
        low, high, count = float(lo), float(hi), float(n)
    except ValueError:
        raise InputError(f"`axes`: {text!r}: LO, HI and N must be numbers (e.g. scale=0.5:1.5:11)") from None
    if not count.is_integer():
        raise InputError(f"`axes`: {text!r}: N must be a whole number >= 1, received {n.strip()}")
    return Axis(name, low, high, int(count))


@dataclass(frozen=True, eq=False)
class SweepSpec:
    """The runs of a sweep: a grid (``axes``) or ``monte_carlo`` draws.

    Attributes
    ----------
    axes : tuple of Axis
        Grid axes, combined as a product (empty for Monte Carlo).
    monte_carlo : int
        Number of Monte Carlo runs (0 for a grid).
    spread : float
        Relative half-width of the uniform Monte Carlo law of Fs, Fc, vs [-] (0.2 = +-20 %).
    fit : Mapping or None
        The ``frictobs fit --json`` object whose covariance is the Monte Carlo law instead.
    seed : int
        Seed of the draws and of the measurement noise; run i uses ``[seed, i]``.
    """

    axes: tuple[Axis, ...] = ()
    monte_carlo: int = 0
    spread: float = 0.0
    fit: Mapping[str, Any] | None = field(default=None, repr=False)
    seed: int = 0

    def __post_init__(self) -> None:
        object.__setattr__(self, "axes", tuple(self.axes))
        for a in self.axes:
            if not isinstance(a, Axis):
                raise InputError(f"axes must be Axis objects, received {a!r}")
        names = [a.name for a in self.axes]
        if len(set(names)) != len(names):
            raise InputError(f"a parameter is varied twice: {names}; give each NAME once")
        mc = self.monte_carlo
        mc = as_count("monte_carlo", mc, minimum=0, what="the number of Monte Carlo runs; 0: a grid")
        if bool(self.axes) == bool(mc):
            raise InputError(
                "a sweep is either a grid (`axes`: NAME=LO:HI:N ...) or `monte_carlo` = N, exactly one"
            )
        as_count("seed", self.seed, minimum=0)
        if not (
            isinstance(self.spread, (int, float)) and math.isfinite(self.spread) and 0 <= self.spread < 1
        ):
            raise InputError(f"spread must be in [0, 1) (0.2 = +-20 %), received {self.spread!r}")
        if mc:
            if (self.spread > 0) == (self.fit is not None):
                raise InputError("`monte_carlo` = N needs exactly one law: `spread` or `fit`")
            if self.fit is not None:
                from frictobs.identification.draw import fit_laws

                object.__setattr__(self, "_laws", fit_laws(self.fit, what="fit"))
        elif self.spread or self.fit is not None:
            raise InputError("`spread` and `fit` apply to `monte_carlo` = N, not to a grid")

    @property
    def is_grid(self) -> bool:
        return bool(self.axes)

    @property
    def shape(self) -> tuple[int, ...]:
        """Grid shape (one entry per axis), or ``(monte_carlo,)``."""
        return tuple(a.count for a in self.axes) if self.axes else (self.monte_carlo,)

    @property
    def size(self) -> int:
        """Number of runs."""
        return math.prod(self.shape)

    @property
    def names(self) -> tuple[str, ...]:
        """The parameter columns of the results table."""
        if self.axes:
            return tuple(a.name for a in self.axes)
        pars = SPREAD_PARAMETERS if self.fit is None else BRANCH_PARAMETERS
        return tuple(p + s for s in ("+", "-") for p in pars)

    def rng(self, index: int) -> np.random.Generator:
        """The generator of run ``index``: ``SeedSequence([seed, index])``."""
        return np.random.default_rng(np.random.SeedSequence([int(self.seed), int(index)]))

    def values(self, index: int, friction: FrictionModel | None) -> dict[str, float]:
        """The parameter values of run ``index`` (``friction``: the plant's, for Monte Carlo)."""
        if not 0 <= index < self.size:
            raise InputError(f"run index {index} outside 0..{self.size - 1}")
        if self.axes:
            idx = np.unravel_index(index, self.shape)
            return {a.name: a.value(i) for a, i in zip(self.axes, idx, strict=True)}
        if friction is None:
            raise InputError("Monte Carlo friction needs a plant with a friction model")
        rng = self.rng(index)
        out = {}
        draws = self._fit_draws(rng) if self.fit is not None else (None, None)
        for sign, side, law, d in zip(
            ("+", "-"), ("positive", "negative"), self._draw_laws(), draws, strict=True
        ):
            b: StribeckBranch = getattr(friction, side)
            if law is None:
                f = 1.0 + self.spread * rng.uniform(-1.0, 1.0, size=3)
                Fs = b.Fs * f[0]
                new = {"Fs": Fs, "Fc": min(b.Fc * f[1], Fs), "vs": b.vs * f[2]}
            else:
                est = dict(zip(("Fc", "dF", "vs", "Fv", "delta"), law.mean, strict=True))
                new = {
                    "Fs": b.Fs + (d.Fs - (est["Fc"] + est["dF"])), "Fc": b.Fc + (d.Fc - est["Fc"]),
                    "vs": b.vs + (d.vs - est["vs"]), "Fv": b.Fv + (d.Fv - est["Fv"]),
                    "delta": b.delta + (d.delta - est["delta"]),
                }  # fmt: skip
            out.update({k + sign: float(v) for k, v in new.items()})
        return out

    def _draw_laws(self) -> tuple:
        return getattr(self, "_laws", (None, None))

    def _fit_draws(self, rng: np.random.Generator) -> tuple[StribeckBranch, StribeckBranch]:
        laws = self._draw_laws()
        return laws[0].draw(rng), laws[1].draw(rng)

    @property
    def band_level(self) -> float | None:
        """The level of the fit's band (its ``confidence``, default 0.95); None without a fit."""
        if self.fit is None:
            return None
        c = self.fit.get("confidence", 0.95) if isinstance(self.fit, Mapping) else 0.95
        ok = isinstance(c, int | float) and not isinstance(c, bool) and 0 < c < 1
        return float(c) if ok else 0.95

    def in_band(self, index: int) -> bool:
        """Whether Monte Carlo run ``index``'s draw lies in the fit's band (module docstring)."""
        from scipy.stats import chi2

        if self.fit is None:
            raise InputError("the band of a sweep is defined for Monte Carlo draws from a fit only")
        if not 0 <= index < self.size:
            raise InputError(f"run index {index} outside 0..{self.size - 1}")
        laws = self._draw_laws()
        d2, k = 0.0, 0
        for law, b in zip(laws, self._fit_draws(self.rng(index)), strict=True):
            theta = np.array([b.Fc, b.Fs - b.Fc, b.vs, b.Fv, b.delta])
            d2 += law.distance2(theta)
            k += law.dimension
        return bool(k == 0 or d2 <= float(chi2.ppf(self.band_level, k)))

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON (the fit is named by its presence only)."""
        return {
            "kind": "grid" if self.axes else "monte-carlo",
            "axes": [a.to_dict() for a in self.axes],
            "monte_carlo": self.monte_carlo,
            "spread": self.spread,
            "from_fit": self.fit is not None,
            "seed": int(self.seed),
            "runs": self.size,
            "parameters": list(self.names),
        }
