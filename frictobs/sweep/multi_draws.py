"""Monte Carlo draws of a sweep of a plant with p friction elements: a relative spread per element.

A spread ``NAME[i]=REL`` (:func:`parse_element_spread`; NAME and i as a grid axis's,
:mod:`frictobs.sweep.multi_params`) draws parameter NAME of element i as

    nominal * (1 + REL * u),    u ~ U(-1, 1),

independently for every spread and every run, REL a fraction (0.05: +-5 %): the uniform law of
the p = 1 sweep's spread (:mod:`frictobs.sweep.spec`) for each parameter named. Run j draws from
its own generator, ``numpy.random.default_rng(SeedSequence([seed, j]))``, one call
``uniform(-1, 1, size=k)`` for its k spreads in the order given, so run j has the same values
whatever the number of runs, the chunks or the scheduler. The nominal value is the plant's
(:func:`~frictobs.sweep.multi_params.nominal_element_value`; an unsigned name needs the
element's branches equal, and a nominal value of 0, which a relative spread cannot move, is
refused).

Unlike the p = 1 law, which caps Fc at the drawn Fs, nothing is capped: a run's plant is the one
:func:`~frictobs.sweep.multi_params.vary_elements` makes of its drawn values, exactly as a grid
point with those values, and a draw that makes no valid plant (Fc above Fs, delta < 1, lambda_i
above its model's, ...) refuses the sweep before any run, naming the draw.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs._validate import as_count
from frictobs.errors import InputError
from frictobs.model.multi import MultiPlant
from frictobs.sweep.multi_params import ELEMENT_NAMES, NAMES_TEXT, nominal_element_value

__all__ = ["LAW", "ElementSpread", "MultiDraws", "monte_carlo_draws", "parse_element_spread"]

#: The law of every drawn parameter, as printed and written in the JSON.
LAW = "nominal * (1 + REL * U(-1, 1)), independent per parameter and run"
_SPREAD = re.compile(r"^\s*([^=\[\s]+)\s*\[\s*([^\]]*)\]\s*=\s*(\S+)\s*$")


@dataclass(frozen=True)
class ElementSpread:
    """The relative spread ``rel`` (a fraction in (0, 1)) of parameter ``name`` of element
    ``element`` (1-based)."""

    name: str
    element: int
    rel: float

    def __post_init__(self) -> None:
        if self.name not in ELEMENT_NAMES:
            raise InputError(f"`spreads`: unknown parameter {self.name!r}; use one of {NAMES_TEXT}")
        object.__setattr__(self, "element", as_count(f"{self.name}: the element index", self.element))
        rel = self.rel
        ok = isinstance(rel, int | float) and not isinstance(rel, bool) and math.isfinite(rel)
        if not (ok and 0 < rel < 1):
            raise InputError(
                f"`spreads`: {self.label}: the relative spread REL must be a number in (0, 1) (0.05: +-5 %), "
                f"received {rel!r}"
            )
        object.__setattr__(self, "rel", float(rel))

    @property
    def label(self) -> str:
        """``NAME[i]``, the column of the results table."""
        return f"{self.name}[{self.element}]"


def parse_element_spread(text: str) -> ElementSpread:
    """An :class:`ElementSpread` from ``NAME[i]=REL`` (``Fs[1]=0.05``: Fs of element 1 +-5 %)."""
    m = _SPREAD.match(text) if isinstance(text, str) else None
    if m is None:
        raise InputError(
            "`spreads`: a plant with several friction elements takes spreads NAME[i]=REL, i the element "
            f"(1-based) and REL a fraction (e.g. Fs[1]=0.05 for +-5 %), received {text!r}"
        )
    name, index, rel = m.groups()
    if name not in ELEMENT_NAMES:
        raise InputError(f"`spreads`: {text!r}: unknown parameter {name!r}; use one of {NAMES_TEXT}")
    if not re.fullmatch(r"\s*\d+\s*", index) or int(index) < 1:
        raise InputError(
            f"`spreads`: {text!r}: the element index must be a whole number >= 1 (1-based, in the order "
            f"of B's columns), received {index.strip()!r}"
        )
    try:
        value = float(rel)
    except ValueError:
        raise InputError(f"`spreads`: {text!r}: REL must be a number (e.g. Fs[1]=0.05)") from None
    return ElementSpread(name, int(index), value)


@dataclass(frozen=True)
class MultiDraws:
    """``runs`` seeded draws of the parameters of ``spreads`` about their ``nominal`` values
    (module docstring); :meth:`point` is run j's values."""

    spreads: tuple[ElementSpread, ...]
    nominal: tuple[float, ...]
    runs: int
    seed: int

    @property
    def labels(self) -> tuple[str, ...]:
        """The drawn parameters ``NAME[i]``, in the order of the draws."""
        return tuple(s.label for s in self.spreads)

    def rng(self, j: int) -> np.random.Generator:
        """The generator of run ``j``: ``SeedSequence([seed, j])``."""
        return np.random.default_rng(np.random.SeedSequence([int(self.seed), int(j)]))

    def point(self, j: int) -> dict[str, float]:
        """The drawn values of run ``j``."""
        u = self.rng(j).uniform(-1.0, 1.0, size=len(self.spreads))
        pairs = zip(self.spreads, self.nominal, u, strict=True)
        return {s.label: float(n * (1.0 + s.rel * x)) for s, n, x in pairs}

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON: the law, the runs, the seed and each spread with its nominal value."""
        return {
            "law": LAW, "runs": self.runs, "seed": self.seed,
            "spreads": [{"label": s.label, "name": s.name, "element": s.element, "rel": s.rel, "nominal": n}
                        for s, n in zip(self.spreads, self.nominal, strict=True)],
        }  # fmt: skip


def monte_carlo_draws(plant: MultiPlant, spreads: Any, *, runs: int, seed: int = 0) -> MultiDraws:
    """The :class:`MultiDraws` of ``runs`` runs of ``spreads`` (:class:`ElementSpread`) about
    ``plant``'s values, seeded by ``seed``. Raises InputError for an element ``plant`` has not, a
    parameter spread twice, or a nominal value a relative spread cannot move (module docstring)."""
    spreads = tuple(spreads)
    if not spreads:
        raise InputError(
            "`spreads`: `monte_carlo` draws need at least one spread NAME[i]=REL, e.g. Fs[1]=0.05"
        )
    for s in spreads:
        if not isinstance(s, ElementSpread):
            raise InputError(
                f"`spreads` must be ElementSpread objects (parse_element_spread), received {s!r}"
            )
        if s.element > plant.p:
            raise InputError(
                f"{s.label}: {plant.name!r} has no element {s.element}: it has p = {plant.p} friction "
                f"elements (indices 1..{plant.p}, in the order of B's columns)"
            )
    labels = [s.label for s in spreads]
    if len(set(labels)) != len(labels):
        raise InputError(f"`spreads`: a parameter is spread twice: {labels}; give each NAME[i] once")
    nominal = tuple(nominal_element_value(plant, label) for label in labels)
    for label, n in zip(labels, nominal, strict=True):
        if n == 0.0:
            raise InputError(
                f"`spreads`: {label} is 0 in {plant.name!r}, which a relative spread leaves at 0; vary it "
                "on a grid (`axes`) instead"
            )
    runs = as_count("monte_carlo", runs, what="the number of Monte Carlo runs")
    seed = as_count("seed", seed, minimum=0)
    return MultiDraws(spreads=spreads, nominal=nominal, runs=runs, seed=seed)
