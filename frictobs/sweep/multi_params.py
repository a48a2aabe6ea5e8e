"""The parameters a sweep of a plant with p friction elements varies, ``NAME[i]``, and how a set
of values makes the plant of one run (:func:`vary_elements`).

NAME[i], i the element (1-based, the order of B's columns and of the plant file's
``[[friction]]`` tables), is a friction parameter of element i, ``Fs``, ``Fc``, ``vs``, ``Fv`` or
``delta`` (both branches), ``Fs+`` ... (one branch), or ``scale`` (Fs and Fc together, 1
nominal), as in the p = 1 sweep (:mod:`frictobs.sweep.params`), in the element's units;
``lambda``, the element's sector constant lambda_i itself (at most its model's, eq. 5); or ``J``,
the inertia element i sees, ``J_i = 1 / (E_i B_i)`` (:mod:`frictobs.sweep.multi`). A grid axis
is ``NAME[i]=LO:HI:N`` (:class:`ElementAxis`); :func:`nominal_element_value` is a name's value
in the nominal plant.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from frictobs._validate import as_count, as_finite
from frictobs.errors import FrictobsError, InputError
from frictobs.model.multi import MultiPlant
from frictobs.sweep.params import BRANCH_PARAMETERS, _friction

__all__ = [
    "ELEMENT_NAMES",
    "NAMES_TEXT",
    "ElementAxis",
    "check_axes",
    "nominal_element_value",
    "parse_element_axis",
    "split_label",
    "vary_elements",
]

#: The names a p-element sweep varies, each with an element index: NAME[i].
ELEMENT_NAMES = (
    *BRANCH_PARAMETERS,
    *(p + s for p in BRANCH_PARAMETERS for s in ("+", "-")),
    "scale",
    "lambda",
    "J",
)
_AXIS = re.compile(r"^\s*([^=\[\s]+)\s*\[\s*([^\]]*)\]\s*=\s*([^:]+):([^:]+):([^:]+)\s*$")
NAMES_TEXT = (
    "Fs, Fc, vs, Fv, delta (both branches), Fs+, Fs- ... (one branch), scale (Fs and Fc together), "
    "lambda (the element's lambda_i) or J (the inertia it sees)"
)


@dataclass(frozen=True)
class ElementAxis:
    """One grid axis: ``count`` values of parameter ``name`` of element ``element`` (1-based) from
    ``low`` to ``high``, in the element's units (module docstring)."""

    name: str
    element: int
    low: float
    high: float
    count: int

    def __post_init__(self) -> None:
        if self.name not in ELEMENT_NAMES:
            raise InputError(
                f"unknown sweep parameter {self.name!r} of a friction element; use one of {NAMES_TEXT}, "
                "with the element's index in brackets, e.g. Fs[2]=0.5:0.7:3"
            )
        element = as_count(f"{self.name}: the element index", self.element, what="1-based")
        object.__setattr__(self, "element", element)
        for what in ("low", "high"):
            object.__setattr__(self, what, as_finite(f"{self.label}: {what}", getattr(self, what)))
        object.__setattr__(self, "count", as_count(f"{self.label}: the number of values N", self.count))
        if self.low > self.high:
            raise InputError(
                f"{self.label}: LO = {self.low:g} is above HI = {self.high:g}; write "
                f"{self.label}=LO:HI:N with LO <= HI"
            )
        if self.count == 1 and self.low != self.high:
            raise InputError(
                f"{self.label}: one value (N = 1) needs LO = HI, received {self.low:g}:{self.high:g}"
            )

    @property
    def label(self) -> str:
        """``NAME[i]``, the column of the results table."""
        return f"{self.name}[{self.element}]"

    @property
    def values(self) -> np.ndarray:
        """The axis values (``numpy.linspace``)."""
        return np.linspace(self.low, self.high, self.count)

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "element": self.element, "low": self.low, "high": self.high,
                "count": self.count}  # fmt: skip


def parse_element_axis(text: str) -> ElementAxis:
    """An :class:`ElementAxis` from ``NAME[i]=LO:HI:N`` (``Fs[2]=0.5:0.7:3``)."""
    m = _AXIS.match(text) if isinstance(text, str) else None
    if m is None:
        raise InputError(
            f"`axes`: a plant with several friction elements takes axes NAME[i]=LO:HI:N, i the element "
            f"(1-based, e.g. Fs[2]=0.5:0.7:3), received {text!r}"
        )
    name, index, lo, hi, n = m.groups()
    if name not in ELEMENT_NAMES:
        raise InputError(f"`axes`: {text!r}: unknown parameter {name!r}; use one of {NAMES_TEXT}")
    if not re.fullmatch(r"\s*\d+\s*", index) or int(index) < 1:
        raise InputError(
            f"`axes`: {text!r}: the element index must be a whole number >= 1 (1-based, in the order of "
            f"B's columns), received {index.strip()!r}"
        )
    try:
        low, high, count = float(lo), float(hi), float(n)
    except ValueError:
        raise InputError(f"`axes`: {text!r}: LO, HI and N must be numbers (e.g. Fs[2]=0.5:0.7:3)") from None
    if not count.is_integer():
        raise InputError(f"`axes`: {text!r}: N must be a whole number >= 1, received {n.strip()}")
    return ElementAxis(name, int(index), low, high, int(count))


def check_axes(plant: MultiPlant, axes: Any) -> tuple[ElementAxis, ...]:
    """The axes of a grid, checked: ElementAxis objects, elements of the plant, each NAME[i] once."""
    axes = tuple(axes)
    if not axes:
        raise InputError("`axes`: nothing to sweep: give at least one axis NAME[i]=LO:HI:N")
    for a in axes:
        if not isinstance(a, ElementAxis):
            raise InputError(f"`axes` must be ElementAxis objects (parse_element_axis), received {a!r}")
        if a.element > plant.p:
            raise InputError(
                f"{a.label}: {plant.name!r} has no element {a.element}: it has p = {plant.p} friction "
                f"elements (indices 1..{plant.p}, in the order of B's columns)"
            )
    labels = [a.label for a in axes]
    if len(set(labels)) != len(labels):
        raise InputError(f"`axes`: a parameter is varied twice: {labels}; give each NAME[i] once")
    return axes


def _scaled_inertia(plant: MultiPlant, i: int, J: float) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) with element i's inertia J_i = 1 / (E_i B_i) set to ``J`` (module docstring)."""
    label = f"J[{i + 1}]"
    if not J > 0:
        raise InputError(f"{label} must be positive, received {J:g}")
    rows = np.abs(plant.B[:, i]) > 0
    others = [j + 1 for j in range(plant.p) if j != i and np.any(plant.B[rows, j] != 0)]
    if others:
        raise InputError(
            f"{label}: the rows of A and B that element {i + 1} drives are driven by element(s) {others} "
            f"too (a shared inertia, as in {plant.name!r}): its inertia is not one number; vary the "
            "plant file's matrices instead"
        )
    ratio = float(plant.E[i] @ plant.B[:, i]) * J  # J_i0 / J with J_i0 = 1 / (E_i B_i)
    A, B = plant.A.copy(), plant.B.copy()
    A[rows] /= ratio
    B[rows] /= ratio
    return A, B


def vary_elements(plant: MultiPlant, values: dict[str, float]) -> MultiPlant:
    """The plant of one run: ``values`` maps ``NAME[i]`` (:class:`ElementAxis` labels) to values;
    the others keep their nominal values. Raises InputError (or the plant's own error), prefixed
    with the run's values, when they make no valid plant."""
    try:
        return _varied(plant, values)
    except FrictobsError as exc:
        where = ", ".join(f"{k} = {v:g}" for k, v in values.items())
        raise type(exc)(f"the run with {where}: {exc}") from None


def _varied(plant: MultiPlant, values: dict[str, float]) -> MultiPlant:
    changes: dict[int, dict[str, float]] = {}
    for label, value in values.items():
        name, i = split_label(plant, label)
        changes.setdefault(i, {})[name] = as_finite(label, value)
    A, B = plant.A, plant.B
    frictions = None if plant.frictions is None else list(plant.frictions)
    lambdas = plant.lambdas.copy()
    for i, change in sorted(changes.items()):
        change = dict(change)
        lam = change.pop("lambda", None)
        J = change.pop("J", None)
        if J is not None:
            A, B = _scaled_inertia(replace(plant, A=A, B=B), i, J)
        if change:
            if frictions is None:
                raise InputError(
                    f"{plant.name!r} has no friction models (its lambdas are given): element {i + 1}'s "
                    f"{sorted(change)} cannot be varied"
                )
            nominal = frictions[i]
            follow = float(nominal.sector_constant()) == float(plant.lambdas[i])
            frictions[i] = _friction(nominal, change, f"element {i + 1}'s friction:")
            if follow:
                lambdas[i] = frictions[i].sector_constant()
        if lam is not None:
            lambdas[i] = lam
    models = None if frictions is None else tuple(frictions)
    return MultiPlant(A=A, B=B, C=plant.C, E=plant.E, lambdas=lambdas, name=plant.name, frictions=models,
                      units=plant.units)  # fmt: skip


def split_label(plant: MultiPlant, label: str) -> tuple[str, int]:
    """``(NAME, i)`` of a label ``NAME[i]`` of an element of ``plant`` (i 0-based), else an
    InputError."""
    m = re.fullmatch(r"([^\[]+)\[(\d+)\]", label) if isinstance(label, str) else None
    if m is None or m.group(1) not in ELEMENT_NAMES or not 1 <= int(m.group(2)) <= plant.p:
        raise InputError(f"{label!r} is not a parameter NAME[i] of an element of {plant.name!r}")
    return m.group(1), int(m.group(2)) - 1


def nominal_element_value(plant: MultiPlant, label: str) -> float:
    """The value of ``NAME[i]`` in ``plant``: element i's friction parameter (an unsigned name
    needs both branches equal), 1 for ``scale``, lambda_i for ``lambda``, J_i = 1 / (E_i B_i)
    for ``J``."""
    name, i = split_label(plant, label)
    if name == "scale":
        return 1.0
    if name == "lambda":
        return float(plant.lambdas[i])
    if name == "J":
        eb = float(plant.E[i] @ plant.B[:, i])
        if not eb > 0:
            raise InputError(f"{label}: J_{i + 1} = 1 / (E_{i + 1} B_{i + 1}) needs E_i B_i > 0, "
                             f"{plant.name!r} has {eb:.6g}")  # fmt: skip
        return 1.0 / eb
    if plant.frictions is None:
        raise InputError(f"{label}: {plant.name!r} has no friction models (its lambdas are given)")
    model = plant.frictions[i]
    par, sides = (name[:-1], (name[-1],)) if name[-1] in "+-" else (name, ("+", "-"))
    values = {float(getattr(model.positive if s == "+" else model.negative, par)) for s in sides}
    if len(values) != 1:
        pos, neg = float(getattr(model.positive, par)), float(getattr(model.negative, par))
        raise InputError(
            f"{label}: element {i + 1}'s branches differ ({par}+ = {pos:g}, {par}- = {neg:g}), so {label} "
            f"has no one nominal value; give {par}+[{i + 1}] and {par}-[{i + 1}], or scale[{i + 1}]"
        )
    return values.pop()
