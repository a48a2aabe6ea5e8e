"""The units a plant's numbers are printed in: a rotary axis or a linear one.

The maths of eq. (1)-(27) does not care: a linear axis (a ballscrew or linear-motor stage of
mass M [kg], force u [N], position [m]) is the same plant class as the paper's arm (inertia
J [kg m^2], torque u [N m], angle [rad]). Only the words change. :class:`Units` maps each
printed quantity to its unit string for one system; :func:`units_of` looks it up by name
(the plant file's ``units = "rotary" | "linear"``).

The rotary strings are those every output used before a plant had units, so a rotary plant's
text is unchanged.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from frictobs.errors import InputError

__all__ = ["LINEAR", "ROTARY", "SYSTEMS", "Units", "as_units_name", "units_of"]


@dataclass(frozen=True)
class Units:
    """Unit strings of one system of units.

    Attributes
    ----------
    system : str
        ``"rotary"`` or ``"linear"``.
    position, velocity, acceleration : str
        The measured coordinate y = C x and its derivatives (rad, rad/s, rad/s^2 or m, m/s, m/s^2).
    force : str
        The input u, friction F(v) and load d (N m or N).
    viscous : str
        A viscous coefficient Fv and the sector constant lambda of eq. (5) (N m s/rad or N s/m).
    inertia : str
        The moving inertia J or mass M (kg m^2 or kg).
    frequency : str
        Angular frequencies such as pole radii (rad/s or 1/s).
    force_noun : str
        What u is called: ``"torque"`` or ``"force"``.
    inertia_noun : str
        ``"inertia"`` or ``"mass"``.
    """

    system: str
    position: str
    velocity: str
    acceleration: str
    force: str
    viscous: str
    inertia: str
    frequency: str
    force_noun: str
    inertia_noun: str

    @property
    def force_per_velocity(self) -> str:
        """The unit of a friction slope dF/dv (= ``viscous``)."""
        return self.viscous

    @property
    def position_gain(self) -> str:
        """The unit of a position gain u / y (N m/rad or N/m)."""
        return f"{self.force}/{self.position}"

    def friction_parameters(self) -> dict[str, str]:
        """Units of the Stribeck parameters Fs, Fc, vs, Fv, delta of eq. (28)-(30) and lambda."""
        f, v, c = self.force, self.velocity, self.viscous
        return {"Fs": f, "Fc": f, "vs": v, "Fv": c, "delta": "-", "lambda": c}

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


ROTARY = Units(
    system="rotary", position="rad", velocity="rad/s", acceleration="rad/s^2", force="N m",
    viscous="N m s/rad", inertia="kg m^2", frequency="rad/s", force_noun="torque", inertia_noun="inertia",
)  # fmt: skip
LINEAR = Units(
    system="linear", position="m", velocity="m/s", acceleration="m/s^2", force="N",
    viscous="N s/m", inertia="kg", frequency="1/s", force_noun="force", inertia_noun="mass",
)  # fmt: skip

#: The systems of units by name.
SYSTEMS: dict[str, Units] = {"rotary": ROTARY, "linear": LINEAR}


def as_units_name(value: Any, *, what: str = "units") -> str:
    """``value`` if it names a system of units ("rotary" or "linear"), else an
    :class:`~frictobs.errors.InputError` naming what was received."""
    if not isinstance(value, str) or value not in SYSTEMS:
        raise InputError(
            f"{what} must be one of {', '.join(repr(k) for k in SYSTEMS)} (a rotary axis: rad, N m, "
            f"kg m^2; a linear one: m, N, kg), received {value!r}"
        )
    return value


def units_of(value: Any = None) -> Units:
    """The :class:`Units` of ``value``: a system's name, a :class:`Units`, or anything with a
    ``units`` attribute (a plant, a design); None is the rotary system."""
    if value is None:
        return ROTARY
    if isinstance(value, Units):
        return value
    if isinstance(value, str):
        return SYSTEMS[as_units_name(value)]
    inner = getattr(value, "units", None)
    if inner is None and hasattr(value, "plant"):
        inner = getattr(value.plant, "units", None)
    return ROTARY if inner is None else units_of(inner)
