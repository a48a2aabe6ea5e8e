"""The units of a p-element plant's printed numbers: per element and per measured output.

A :class:`~frictobs.model.multi.MultiPlant` carries a system of units per friction element
(``units``, :mod:`frictobs.model.units`): element i's velocity v_i = (E x)_i, its torque or force
u_i and its lambda_i are in that element's units. A measured output y_j = (C x)_j has the units
of the positions it measures: element i's position states are those whose derivative is its
velocity (``A[k] = c E[i]``, c != 0: x_k' = c v_i), so y_j is in element i's position unit when
row j of C reads only such states of elements of one system. When every element is of one
system, so is every output (the plant-wide units, as a p = 1 plant's). Otherwise an output whose
units cannot be read this way is said to be in "units of y" (as :mod:`frictobs.sweep.multi`
says).

The noise gain gamma = ||T_w||_inf of :mod:`frictobs.analysis.noise_multi` maps y to the
velocities s = E x - z: "m/s per m" on a linear plant ("rad/s per rad" on a rotary one, the
p = 1 strings), row i in element i's velocity per unit of y.

An encoder of ``quantize`` counts reads one count of an output as 2 pi / quantize rad per
revolution (rotary) or 1 / quantize m per metre (linear), :func:`frictobs.model.encoder.encoder_quantum`;
one quantum for every output needs the outputs to share a system.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from frictobs.errors import InputError
from frictobs.model.units import Units, units_of

__all__ = [
    "MIXED_POSITION",
    "counts_unit",
    "element_nouns",
    "force_noun",
    "force_unit",
    "frequency_unit",
    "noise_gain_unit",
    "output_quantum",
    "output_units",
    "position_unit",
    "units_dict",
    "velocity_unit",
]

#: What the unit of y is called when the outputs are not of one system.
MIXED_POSITION = "units of y"


def _systems(plant: Any) -> tuple[str, ...]:
    return tuple(units_of(u).system for u in plant.units)


def _common(plant: Any) -> Units | None:
    """The Units every element shares, else None."""
    systems = set(_systems(plant))
    return units_of(systems.pop()) if len(systems) == 1 else None


def _position_states(plant: Any, i: int) -> set[int]:
    """The states x_k with x_k' = c v_i (c != 0): row k of A a nonzero multiple of row i of E."""
    A, e = np.asarray(plant.A, dtype=float), np.asarray(plant.E, dtype=float)[i]
    j = int(np.argmax(np.abs(e)))  # the largest entry of E_i: row k must be (A_kj / E_ij) E_i
    out = set()
    for k, row in enumerate(A):
        if e[j] == 0.0 or row[j] == 0.0:
            continue
        if np.allclose(row, (row[j] / e[j]) * e, rtol=1e-12, atol=1e-12 * float(np.max(np.abs(row)))):
            out.add(k)
    return out


def output_units(plant: Any) -> tuple[Units | None, ...]:
    """The :class:`~frictobs.model.units.Units` of each measured output y_j (None: not of one
    system, "units of y"), module docstring."""
    common = _common(plant)
    C = np.asarray(plant.C, dtype=float)
    if common is not None:
        return (common,) * C.shape[0]
    states = [_position_states(plant, i) for i in range(len(plant.units))]
    out: list[Units | None] = []
    for row in C:
        read = {k for k in range(C.shape[1]) if row[k] != 0.0}
        systems = {units_of(plant.units[i]).system for i, s in enumerate(states) if read & s}
        owned = set().union(*states) if states else set()
        out.append(units_of(systems.pop()) if len(systems) == 1 and read <= owned else None)
    return tuple(out)


def position_unit(plant: Any) -> str:
    """The unit of every measured output when they share one (m, rad), else "units of y"."""
    units = {None if u is None else u.position for u in output_units(plant)}
    unit = units.pop() if len(units) == 1 else None
    return MIXED_POSITION if unit is None else unit


def velocity_unit(plant: Any) -> str:
    """The unit of every element's velocity when they share one, else "units of v"."""
    common = _common(plant)
    return "units of v" if common is None else common.velocity


def force_unit(plant: Any) -> str:
    """The unit of every element's torque or force when they share one, else "N m or N"."""
    common = _common(plant)
    return "N m or N" if common is None else common.force


def force_noun(plant: Any) -> str:
    """``"torque"`` or ``"force"`` when every element's input is one of them, else ``"torque/force"``."""
    common = _common(plant)
    return "torque/force" if common is None else common.force_noun


def element_nouns(plant: Any) -> tuple[str, ...]:
    """``"torque"`` or ``"force"`` of each element."""
    return tuple(units_of(u).force_noun for u in plant.units)


def frequency_unit(plant: Any) -> str:
    """The unit of an angular frequency or a pole radius: 1/s when every element is linear (as
    for a linear p = 1 axis), else rad/s."""
    return "1/s" if all(s == "linear" for s in _systems(plant)) else "rad/s"


def noise_gain_unit(plant: Any, element: int | None = None) -> str:
    """The unit of gamma (``element`` None: every element's velocity per unit of y) or of row
    ``element`` (0-based) of T_w: "m/s per m", "rad/s per rad", else "units of v per unit of y"."""
    y = position_unit(plant)
    per = "unit of y" if y == MIXED_POSITION else y
    if element is None:
        v = velocity_unit(plant)
        return f"{'units of v' if v == 'units of v' else v} per {per}"
    return f"{units_of(plant.units[element]).velocity} per {per}"


def counts_unit(plant: Any) -> str:
    """What ``quantize`` counts: "counts per metre" (every output linear), "counts per
    revolution" (every output rotary), else an InputError (one quantum cannot serve both)."""
    systems = {None if u is None else u.system for u in output_units(plant)}
    if systems == {"linear"}:
        return "counts per metre"
    if systems == {"rotary"}:
        return "counts per revolution"
    raise InputError(
        f"`quantize`: the outputs of {plant.name!r} are not all of one system of units (linear outputs count "
        "per metre, rotary ones per revolution), so one encoder resolution cannot describe them; give "
        "the plant one system of units, or run it without `quantize`"
    )


def output_quantum(plant: Any, quantize: float) -> float:
    """One encoder count of every output [m or rad]: ``quantize`` counts per metre (linear
    outputs) or per revolution (rotary), :func:`frictobs.model.encoder.encoder_quantum`; an
    InputError when the outputs are of both systems or the count is not valid."""
    from frictobs.model.encoder import encoder_quantum

    linear = counts_unit(plant) == "counts per metre"
    return encoder_quantum(quantize, units="linear" if linear else "rotary")


def units_dict(plant: Any) -> dict[str, Any]:
    """The ``units`` block of a p-element JSON: the plant-wide strings (position of y, velocity,
    force, viscous/lambda, frequency, noise gain) and, per element and per output, their own."""
    common = _common(plant)
    outputs = output_units(plant)
    return {
        "system": "mixed" if common is None else common.system,
        "position": position_unit(plant),
        "velocity": velocity_unit(plant),
        "force": force_unit(plant),
        "viscous": "units of lambda" if common is None else common.viscous,
        "lambda": "units of lambda" if common is None else common.viscous,
        "frequency": frequency_unit(plant),
        "beta": "1/s",
        "gamma": noise_gain_unit(plant),
        "elements": [
            {"system": u.system, "velocity": u.velocity, "force": u.force, "viscous": u.viscous}
            for u in (units_of(s) for s in plant.units)
        ],
        "outputs": [MIXED_POSITION if u is None else u.position for u in outputs],
    }
