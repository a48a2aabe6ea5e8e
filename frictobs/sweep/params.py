"""The parameters a sweep varies and how a value changes a plant or a compensator.

A parameter name is one of

* a friction parameter of the plant, ``Fs``, ``Fc``, ``vs``, ``Fv`` or ``delta`` (both
  branches set to the value), or of one branch, ``Fs+`` (v > 0, eq. 30) or ``Fs-`` (v < 0,
  eq. 29), in the units of :class:`frictobs.model.friction.StribeckBranch` (N m, rad/s,
  N m s/rad, -); ``Fv`` is the viscous part of the friction element, not the one in A;
* ``scale`` [-]: a factor multiplying Fs and Fc of both branches (1 is nominal);
* ``J`` [kg m^2/rad]: the inertia seen by the friction, ``J = 1 / (E B)``; the rows of A and B
  that B drives are scaled by ``J0 / J`` (for the arm of eq. 27 this is exactly the arm with
  inertia J and the same viscous coefficient);
* any of the friction names with the prefix ``comp.`` (``comp.scale``, ``comp.Fs+``): the
  same change applied to the compensator's friction model (eq. 11) instead of the plant's.

Values are absolute except ``scale``; with both, ``scale`` acts first and an absolute value
then replaces its parameter (``scale`` with ``Fs+`` scales Fc and the other branch's Fs). The
nominal value of a name (where the robustness margin is centred) is the plant's or
compensator's own value, 1 for ``scale``; an unsigned name has none when the two branches
differ (vary ``Fs+`` and ``Fs-``, or ``scale``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from frictobs.errors import InputError
from frictobs.model.friction import FrictionModel, StribeckBranch
from frictobs.model.plant import Plant

__all__ = ["BRANCH_PARAMETERS", "COMPENSATOR_PREFIX", "NAMES", "apply", "check_name", "nominal_value"]

#: Friction parameters of one branch.
BRANCH_PARAMETERS = ("Fs", "Fc", "vs", "Fv", "delta")
#: Prefix of a compensator parameter.
COMPENSATOR_PREFIX = "comp."

_FRICTION_NAMES = (
    *BRANCH_PARAMETERS,
    *(p + s for p in BRANCH_PARAMETERS for s in ("+", "-")),
    "scale",
)
#: Every accepted parameter name.
NAMES = (*_FRICTION_NAMES, "J", *(COMPENSATOR_PREFIX + n for n in _FRICTION_NAMES))


def check_name(name: str) -> str:
    """``name`` if it is a parameter a sweep can vary, else an :class:`InputError`."""
    if not isinstance(name, str) or name not in NAMES:
        raise InputError(
            f"unknown sweep parameter {name!r}; use one of Fs, Fc, vs, Fv, delta (both branches), "
            "Fs+, Fs- ... (one branch), scale (Fs and Fc together), J, or comp.NAME for the "
            "compensator's friction"
        )
    return name


def _split(name: str) -> tuple[bool, str]:
    comp = name.startswith(COMPENSATOR_PREFIX)
    return comp, name[len(COMPENSATOR_PREFIX) :] if comp else name


def _sides(base: str) -> tuple[str, tuple[str, ...]]:
    if base[-1] in "+-":
        return base[:-1], ("positive" if base[-1] == "+" else "negative",)
    return base, ("positive", "negative")


def inertia(plant: Plant) -> float:
    """``J = 1 / (E B)`` [kg m^2/rad], the inertia the friction sees."""
    eb = float((plant.E @ plant.B).item())
    if not eb > 0:
        raise InputError(f"J needs E B > 0 (J = 1 / (E B)); {plant.name!r} has E B = {eb:.6g}")
    return 1.0 / eb


def nominal_value(name: str, plant: Plant, compensator: FrictionModel) -> float | None:
    """The nominal value of ``name`` (None for an unsigned name whose branches differ)."""
    comp, base = _split(check_name(name))
    if base == "J":
        return inertia(plant)
    if base == "scale":
        return 1.0
    friction = compensator if comp else plant.friction
    par, sides = _sides(base)
    values = {getattr(getattr(friction, s), par) for s in sides}
    return values.pop() if len(values) == 1 else None


def _friction(model: FrictionModel, changes: Mapping[str, float], what: str) -> FrictionModel:
    branches = {"positive": model.positive, "negative": model.negative}
    fields = {s: {p: getattr(b, p) for p in BRANCH_PARAMETERS} for s, b in branches.items()}
    scale = changes.get("scale")
    if scale is not None:
        if not scale >= 0:
            raise InputError(f"{what} scale must be >= 0, received {scale}")
        for f in fields.values():
            f["Fs"] *= scale
            f["Fc"] *= scale
    for base, value in changes.items():
        if base == "scale":
            continue
        par, sides = _sides(base)
        for s in sides:
            fields[s][par] = value
    out = {}
    for s, b in branches.items():
        try:
            out[s] = StribeckBranch(**fields[s], form=b.form)
        except InputError as exc:
            raise InputError(f"{what} {s} branch {fields[s]}: {exc}") from None
    return FrictionModel(out["positive"], out["negative"])


def apply(
    plant: Plant, compensator: FrictionModel, values: Mapping[str, float]
) -> tuple[Plant, FrictionModel, FrictionModel]:
    """The simulated plant, its friction and the compensator's friction for one run.

    ``values`` maps parameter names to values; names not given keep their nominal value.
    """
    plant_changes, comp_changes = {}, {}
    J = None
    for name, value in values.items():
        comp, base = _split(check_name(name))
        value = float(value)
        if not np.isfinite(value):
            raise InputError(f"sweep parameter {name} must be finite, received {value}")
        if base == "J":
            J = value
        else:
            (comp_changes if comp else plant_changes)[base] = value
    sim = plant
    if J is not None:
        if not J > 0:
            raise InputError(f"J must be positive, received J = {J}")
        ratio = inertia(plant) / J
        rows = np.abs(plant.B[:, 0]) > 0
        A, B = plant.A.copy(), plant.B.copy()
        A[rows] *= ratio
        B[rows] *= ratio
        sim = replace(plant, A=A, B=B)
    friction = plant.friction
    if friction is None and plant_changes:
        raise InputError(f"{plant.name!r} has no friction model to vary")
    if plant_changes:
        friction = _friction(friction, plant_changes, "plant friction")
    if comp_changes:
        compensator = _friction(compensator, comp_changes, "compensator friction")
    return sim, friction, compensator
