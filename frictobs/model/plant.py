"""Frictional plants of the paper's class (eq. 9) and the 1-DOF arm preset (eq. 27).

    x' = A x - B F(E x) + B (u + d),    y = C x,

with x in R^n, one input u, m outputs y, one friction element F acting on the velocity
v = E x and a constant load torque d (``load_torque``, 0 unless given: eq. 9 itself).
A :class:`Plant` is validated when built: shapes, finite entries, (A, B)
controllable and (C, A) observable (the standing assumptions of section III).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from frictobs._validate import as_finite, as_matrix, as_positive, check_magnitude
from frictobs.checks.linsys import is_controllable, is_observable
from frictobs.controller.saturation import NO_LIMIT, torque_limits
from frictobs.errors import FrictobsError, InputError, PlantFileError, ShapeError, StructureError
from frictobs.model.friction import FrictionModel, StribeckBranch
from frictobs.model.paper import ARM_INERTIA, TABLE_I
from frictobs.model.units import Units, as_units_name, units_of

__all__ = [
    "ARM_INERTIA",
    "Plant",
    "as_plant",
    "check_observable",
    "check_outputs",
    "is_controllable",
    "is_multi_table",
    "is_observable",
    "load_plant",
    "read_plant_table",
    "rotating_arm",
]


@dataclass(frozen=True, eq=False)
class Plant:
    """A frictional plant of eq. (9).

    Parameters
    ----------
    A : (n, n) array
        Linear dynamics (viscous friction that A holds is *not* repeated in ``friction``).
    B : (n, 1) array
        Input (and friction) direction.
    C : (m, n) array
        Measured outputs, y = C x.
    E : (1, n) array
        Friction velocity, v = E x [rad/s].
    friction : FrictionModel, optional
        The friction element F (eq. 1); needed for lambda and simulation, not for
        verification with an explicit lambda.
    name : str
        Label used in reports.
    max_torque : float or (lo, hi), optional
        The drive's torque limit [N m]: ``U`` (the range ``[-U, U]``) or ``(lo, hi)`` with
        ``lo < 0 < hi``; kept as ``(lo, hi)``. Every controller saturates the applied torque
        to it (:mod:`frictobs.controller.saturation`); with a friction model both bounds must
        exceed the compensation's largest torque at rest, ``max(Fs+, Fs-)``. None: no limit.
    load_torque : float
        A constant load d [N m] acting on the plant like the input, through B:
        ``x' = A x + B (u + d) - B F(E x)``, so d > 0 pushes towards positive velocity as a
        positive u does. Gravity on a vertical axis (a mass m on a drum of radius r, gravity
        pulling towards negative y: d = -m g r), a spring preload, a drive offset (the linear
        axis benchmark's -3.16 N). The simulator applies it; the controller of eq. (10)-(12)
        does not know it (Theorem 1 then does not apply, see ``docs/theory.md``, "A constant
        load"). Default 0.
    load_state : bool
        True for a plant augmented with its load as a state (:func:`frictobs.model.load.augment_load`):
        the last state is d [N m] with d' = 0, entering through B, ``A = [[A0, B0], [0, 0]]``,
        ``B = [B0; 0]``, ``C = [C0, 0]``, ``E = [E0, 0]``. (A, B) is then not controllable (d is
        not), so controllability is asked of (A0, B0); (C, A) must be observable. No observer of
        Theorem 1 exists for it (:func:`frictobs.model.load.load_obstruction`): synthesis refuses
        it; it can be verified and simulated.
    units : str
        The system of units its numbers are in (:mod:`frictobs.model.units`): ``"rotary"``
        (default: y [rad], v [rad/s], u [N m], viscous [N m s/rad], J [kg m^2]) or ``"linear"``
        (y [m], v [m/s], u [N], viscous [N s/m], M [kg]). Every printed number, file and figure
        names its quantities in them; the maths is the same. The bracketed units above are the
        rotary ones.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    E: np.ndarray
    friction: FrictionModel | None = None
    name: str = "plant"
    max_torque: tuple[float, float] | None = None
    load_torque: float = 0.0
    load_state: bool = False
    units: str = "rotary"

    def __post_init__(self) -> None:
        A = as_matrix("A", self.A, (None, None))
        n = A.shape[0]
        if A.shape != (n, n):
            raise ShapeError(f"A must be square, received shape {A.shape}")
        B = as_matrix("B", self.B, (n, 1))
        C = as_matrix("C", self.C, (None, n))
        E = as_matrix("E", self.E, (1, n))
        for name, value in (("A", A), ("B", B), ("C", C), ("E", E)):
            value.setflags(write=False)
            object.__setattr__(self, name, value)
        if self.friction is not None and not isinstance(self.friction, FrictionModel):
            raise InputError(f"friction must be a FrictionModel, received {self.friction!r}")
        if not isinstance(self.name, str):
            raise InputError(f"the plant's name must be a string, received {self.name!r}")
        as_units_name(self.units, what=f"units of {self.name!r}")
        u = units_of(self.units)
        for name, value in (("A", A), ("B", B), ("C", C), ("E", E)):
            check_magnitude(name, value, action="design with", remedy="change the units")
        object.__setattr__(self, "load_torque", _load_torque(self.load_torque, self.name, u))
        limits = torque_limits(self.max_torque, name="max_torque")
        object.__setattr__(self, "max_torque", limits)
        if limits is not None and self.friction is not None:
            fs = max(self.friction.static_limits)
            if min(-limits[0], limits[1]) <= fs:
                raise InputError(
                    f"`max_torque` = [{limits[0]:g}, {limits[1]:g}] {u.force} of {self.name!r} does not "
                    f"exceed the compensation's largest {u.force_noun} at rest, max(Fs+, Fs-) = {fs:g} "
                    f"{u.force}: the drive could not even cancel the static friction; give a larger limit"
                )
        if not np.any(B):
            raise StructureError(f"B of {self.name!r} is zero: the input acts on no state")
        if not np.any(E):
            raise StructureError(f"E of {self.name!r} is zero: the friction depends on no state")
        check_outputs(C, self.name)
        if not isinstance(self.load_state, bool):
            raise InputError(
                f"load_state of {self.name!r} must be true or false, received {self.load_state!r}"
            )
        if self.load_state:
            _check_load_state(A, B, C, E, self.name)
        if not is_controllable(*((A[:-1, :-1], B[:-1]) if self.load_state else (A, B))):
            raise StructureError(
                f"(A, B) of {self.name!r} is not controllable; the paper's class needs a "
                "controllable pair (section III). Check A and B."
            )
        if self.load_state and not is_observable(C, A):
            raise StructureError(
                f"the load state of {self.name!r} is not observable from y = C x: (C0, A0) is not "
                "observable or C0 (sI - A0)^-1 B0 has a zero at s = 0 ([[A0, B0], [C0, 0]] is rank "
                "deficient), so a constant load cannot be told from the outputs; measure another state"
            )
        check_observable(C, A, self.name)

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def m(self) -> int:
        """Number of measured outputs."""
        return self.C.shape[0]

    @property
    def unit(self) -> Units:
        """The unit strings of this plant's quantities (:class:`~frictobs.model.units.Units`)."""
        return units_of(self.units)

    @property
    def sector_constant(self) -> float:
        """lambda of the friction element (eq. 5, closed form) [N m s/rad]."""
        if self.friction is None:
            raise InputError(f"plant {self.name!r} has no friction model; give lambda explicitly (`lam`)")
        return self.friction.sector_constant()

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description in the plant-file layout."""
        out: dict[str, Any] = {
            "name": self.name,
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "C": self.C.tolist(),
            "E": self.E.tolist(),
        }
        if self.friction is not None:
            out["friction"] = self.friction.to_dict()
        if self.max_torque is not None:
            out["max_torque"] = list(self.max_torque)
        if self.load_torque != 0.0:
            out["load_torque"] = self.load_torque
        if self.load_state:
            out["load_state"] = True
        if self.units != "rotary":
            out["units"] = self.units
        return out

    @property
    def torque_bounds(self) -> tuple[float, float]:
        """``(lo, hi)`` of the torque limit; infinite without one [N m]."""
        return NO_LIMIT if self.max_torque is None else self.max_torque

    def with_max_torque(self, max_torque: Any) -> Plant:
        """The same plant with another torque limit (``U``, ``(lo, hi)`` or None)."""
        return replace(self, max_torque=max_torque)

    def with_units(self, units: str) -> Plant:
        """The same plant with its numbers named in another system of units (see ``units``)."""
        return replace(self, units=units)

    def with_load_torque(self, load_torque: float) -> Plant:
        """The same plant with another constant load torque d [N m] (see ``load_torque``)."""
        return replace(self, load_torque=load_torque)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "plant description") -> Plant:
        """Build a plant from the plant-file layout (see the README)."""
        if not isinstance(data, dict):
            raise PlantFileError(f"{source} must be a table, received {type(data).__name__}")
        missing = [k for k in ("A", "B", "C", "E") if k not in data]
        if missing:
            raise PlantFileError(f"{source} lacks {', '.join(missing)} (needs A, B, C and E)")
        if is_multi_table(data):
            raise PlantFileError(
                f"{source} describes a plant with several friction elements ([[friction]] tables, B with "
                "several columns, or lambdas); a Plant has one: read it with "
                "frictobs.model.multi.load_multi_plant (of the commands, synthesize, verify, "
                "tradeoff, simulate and sweep take it)"
            )
        unknown = set(data) - _PLANT_KEYS
        if unknown:
            raise PlantFileError(f"{source}: unknown key(s) {sorted(unknown)}")
        friction = None
        if "friction" in data:
            try:
                friction = FrictionModel.from_dict(data["friction"])
            except (TypeError, ValueError) as exc:
                raise type(exc)(f"{source}: {exc}") from None
        name = data.get("name", Path(source).stem)
        if not isinstance(name, str):
            raise PlantFileError(f"{source}: name must be a string, received {name!r}")
        for key in ("A", "B", "C", "E"):
            _check_numeric(data[key], f"{source}: {key}")
        try:
            units = as_units_name(data.get("units", "rotary"), what="units")
            load = _load_torque(data.get("load_torque", 0.0), name, units_of(units))
        except InputError as exc:
            raise PlantFileError(f"{source}: {exc}") from None
        if not isinstance(data.get("load_state", False), bool):
            raise PlantFileError(
                f"{source}: load_state must be true or false, received {data['load_state']!r}"
            )
        try:
            return cls(A=data["A"], B=data["B"], C=data["C"], E=data["E"], friction=friction, name=name,
                       max_torque=data.get("max_torque"), load_torque=load,
                       load_state=data.get("load_state", False), units=units)  # fmt: skip
        except FrictobsError as exc:
            raise type(exc)(f"{source}: {exc}") from None

    def to_toml(self) -> str:
        """The plant as a plant file (TOML text)."""
        return _to_toml(self.to_dict())


#: The keys of a plant file's top level.
_PLANT_KEYS = frozenset(
    {"A", "B", "C", "E", "friction", "name", "max_torque", "load_torque", "load_state", "units"}
)


def _check_load_state(A: np.ndarray, B: np.ndarray, C: np.ndarray, E: np.ndarray, name: str) -> None:
    """The structure of a plant augmented with a constant load (``load_state``), else StructureError."""
    n = A.shape[0]
    ok = (
        n >= 2 and not np.any(A[-1]) and B[-1, 0] == 0.0 and np.array_equal(A[:-1, -1], B[:-1, 0])
        and not np.any(C[:, -1]) and E[0, -1] == 0.0
    )  # fmt: skip
    if not ok:
        raise StructureError(
            f"{name!r} has load_state = true but not the structure of a load state: the last state must be "
            "d with d' = 0 entering through B (A = [[A0, B0], [0, 0]], B = [B0; 0], C = [C0, 0], "
            "E = [E0, 0]); build it with frictobs.model.load.augment_load(plant)"
        )


def _load_torque(value: Any, name: str, units: Units) -> float:
    """``load_torque`` as a finite float [N m or N]; anything else is an :class:`InputError`."""
    return as_finite(f"`load_torque` [{units.force}] of {name!r}", value)


def _check_numeric(value: Any, where: str) -> None:
    """Nested lists of real numbers only: no booleans, strings or tables (TOML would allow them)."""
    if isinstance(value, (bool, str, dict)):
        raise PlantFileError(f"{where} must be a matrix of numbers, received {value!r}")
    if isinstance(value, (list, tuple)):
        for v in value:
            _check_numeric(v, where)


def _columns(B: Any) -> int:
    """The number of columns of a nested list ``B`` as written in a file (1 for a flat list)."""
    if isinstance(B, (list, tuple)) and B and isinstance(B[0], (list, tuple)):
        return len(B[0])
    return 1


def is_multi_table(data: dict[str, Any]) -> bool:
    """Whether a plant file's table is in the p-element layout: an array of ``[[friction]]``
    tables, a ``frictions`` or ``lambdas`` key, or B with more than one column."""
    return (
        isinstance(data.get("friction"), list) or "frictions" in data or "lambdas" in data
        or _columns(data.get("B")) > 1
    )  # fmt: skip


def load_plant(path: str | Path) -> Plant:
    """Read a plant file (TOML with A, B, C, E and a ``[friction]`` table)."""
    return Plant.from_dict(read_plant_table(path), source=str(path))


def read_plant_table(path: str | Path) -> dict[str, Any]:
    """The top-level table of the plant file at ``path`` (UTF-8 TOML), not yet checked as a plant;
    a file that cannot be read or parsed is a :class:`~frictobs.errors.PlantFileError`."""
    from frictobs.io.jsonio import read_input_bytes

    raw = read_input_bytes(path, what="plant file", error=PlantFileError)
    path = Path(path)
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise PlantFileError(
            f"plant file {str(path)!r} is not UTF-8 text ({exc.reason} at byte {exc.start}); "
            "a plant file is TOML"
        ) from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise PlantFileError(f"plant file {str(path)!r} is not valid TOML: {exc}") from None
    except ValueError as exc:  # an integer of more than sys.get_int_max_str_digits() digits
        why = str(exc).split(";")[0].strip()
        raise PlantFileError(f"plant file {str(path)!r} holds a number that cannot be read: {why}") from None
    except RecursionError:
        raise PlantFileError(f"plant file {str(path)!r} is nested too deeply to be a plant file") from None
    return data


def as_plant(name: str, value: Any, *, accepted: str = "a frictobs Plant") -> Plant:
    """``value`` if it is a :class:`Plant`, else an :class:`~frictobs.errors.InputError` naming
    the parameter ``name`` and what it ``accepted`` (the one type check of a plant: every public
    boundary calls it, nothing behind one checks again)."""
    if not isinstance(value, Plant):
        raise InputError(f"{name} must be {accepted}, received {type(value).__name__}")
    return value


def rotating_arm(
    *, inertia: float = ARM_INERTIA, friction: FrictionModel = TABLE_I, viscous_in_A: float | None = None
) -> Plant:
    """The paper's 1-DOF rotating arm (eq. 27) with Table I friction.

    A = [[0, 1], [0, -Fv/J]], B = [0, 1/J]', C = [1, 0] (position), E = [0, 1] (velocity).
    As in section V.B, ``Fv = min(Fv+, Fv-)`` (= Fv-) goes into A and each branch keeps the
    rest, (Fv+ - Fv-) v for the positive one.

    Parameters
    ----------
    inertia : float
        J [kg m^2/rad].
    friction : FrictionModel
        Friction with each branch's *full* viscous coefficient (default Table I).
    viscous_in_A : float, optional
        Viscous coefficient placed in A [N m s/rad]; default ``min(Fv+, Fv-)``.
    """
    J = as_positive("inertia", inertia)
    fv = min(friction.positive.Fv, friction.negative.Fv) if viscous_in_A is None else viscous_in_A
    fv = as_finite("viscous_in_A", fv)

    def rest(b: StribeckBranch) -> StribeckBranch:
        return StribeckBranch(Fs=b.Fs, Fc=b.Fc, vs=b.vs, delta=b.delta, Fv=b.Fv - fv, form=b.form)

    return Plant(
        A=[[0.0, 1.0], [0.0, -fv / J]],
        B=[[0.0], [1.0 / J]],
        C=[[1.0, 0.0]],
        E=[[0.0, 1.0]],
        friction=FrictionModel(rest(friction.positive), rest(friction.negative)),
        name="1-DOF rotating arm (eq. 27, Table I)",
    )


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(f"cannot write {v!r} to TOML")


def _to_toml(data: dict[str, Any], prefix: str = "") -> str:
    """Minimal TOML writer for nested tables of numbers, strings and lists."""
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            name = f"{prefix}{k}"
            scalars = {kk: vv for kk, vv in v.items() if not isinstance(vv, dict)}
            lines.append("")
            lines.append(f"[{name}]")
            lines.extend(f"{kk} = {_toml_value(vv)}" for kk, vv in scalars.items())
            nested = {kk: vv for kk, vv in v.items() if isinstance(vv, dict)}
            if nested:
                lines.append(_to_toml(nested, prefix=f"{name}.").lstrip("\n"))
    return "\n".join(lines).strip("\n") + "\n"


def check_outputs(C: np.ndarray, name: str) -> None:
    """A :class:`StructureError` unless the rows of C are linearly independent."""
    if np.linalg.matrix_rank(C) < C.shape[0]:
        raise StructureError(
            f"the rows of C of {name!r} are linearly dependent (C = {C.tolist()}); "
            "remove the redundant outputs"
        )


def check_observable(C: np.ndarray, A: np.ndarray, name: str) -> None:
    """A :class:`StructureError` unless (C, A) is observable (the observer's condition)."""
    if not is_observable(C, A):
        raise StructureError(
            f"(C, A) of {name!r} is not observable from y = C x with C = {C.tolist()}; "
            "measure another state or check C and A."
        )
