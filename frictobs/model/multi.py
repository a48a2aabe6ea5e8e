"""Plants with p friction elements (the several-frictions extension of eq. 9) and a two-mass drive.

    x' = A x - B F(E x) + B u,    y = C x,    F(v) = (F_1(v_1), ..., F_p(v_p)),

with x in R^n, B n x p (column i: where friction i acts), E p x n (row i: the velocity v_i of
friction element i), C m x n, and each F_i set-valued with slope >= lambda_i (Assumption 1 per
element, eq. 5): Lambda = diag(lambda_1, ..., lambda_p). For p = 1 this is the paper's plant.

**Elements without an actuator.** ``actuated`` (one boolean per element, default all True) says
which elements have their own input. The input u stays a p-vector through B, with u_i = 0
exactly for an unactuated element i (a two-mass drive with one motor: the load's friction acts
along B_2, no torque does). The observer is unchanged: its error dynamics (eq. 13,
e' = M e - B phi) do not contain u, so the certificate of
:func:`frictobs.synthesis.multi.synthesize_multi` holds as it is; the state feedback N acts
through the actuated columns only (:func:`frictobs.synthesis.multi_feedback.place_multi`).
At least one element must be actuated.

A :class:`MultiPlant` is validated when built: shapes, finite entries, (A, B) controllable,
(C, A) observable and E_i B_i > 0 for every element (the paper's p = 1 sign condition, per
element). With ``frictions`` (one :class:`~frictobs.model.friction.FrictionModel` per element,
each with sector constant >= its lambda_i) it can be simulated
(:func:`frictobs.simulation.multi.simulate_multi`). It is the input of
:func:`frictobs.synthesis.multi.synthesize_multi`.

Plant files (:func:`load_multi_plant`, :meth:`MultiPlant.from_dict`): the p = 1 layout with B
n x p, E p x n and one ``[[friction]]`` table per element (an array of tables, each a p = 1
``[friction]`` table, optionally with its ``lambda``; without it lambda_i is the model's closed
form, eq. 5; ``actuated = false`` marks an element without an input). A p = 1 file (one
``[friction]`` table, B n x 1) gives :meth:`MultiPlant.from_plant` of its
:class:`~frictobs.model.plant.Plant`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from frictobs._validate import as_finite, as_matrix, as_positive, as_vector, check_magnitude
from frictobs.checks.linsys import is_controllable
from frictobs.errors import FrictobsError, InputError, PlantFileError, ShapeError, StructureError
from frictobs.model.friction import FrictionModel
from frictobs.model.plant import check_observable, check_outputs, is_multi_table
from frictobs.model.units import Units, as_units_name, units_of

__all__ = ["MultiPlant", "is_multi_table", "load_multi_plant", "two_mass_drive"]


@dataclass(frozen=True, eq=False)
class MultiPlant:
    """A plant with p friction elements (module docstring).

    Parameters
    ----------
    A : (n, n) array
        Linear dynamics (viscous friction A holds is not repeated in the elements).
    B : (n, p) array
        Friction (and input) directions, column i for element i.
    C : (m, n) array
        Measured outputs, y = C x.
    E : (p, n) array
        Friction velocities, v = E x [rad/s]; row i for element i.
    lambdas : (p,) array
        Sector constants lambda_i of eq. (5), one per element [N m s/rad] (negative for
        Stribeck friction with stiction).
    name : str
        Label used in reports.
    frictions : tuple of p FrictionModel, optional
        The friction elements F_i (needed for simulation, not for synthesis); each model's sector
        constant (eq. 5) must be >= its lambda_i, so that the certificate for the lambdas covers it.
    units : str or tuple of p str
        The system of units of each element (:mod:`frictobs.model.units`): ``"rotary"`` (default:
        v_i [rad/s], F_i [N m], lambda_i [N m s/rad]) or ``"linear"`` (v_i [m/s], F_i [N],
        lambda_i [N s/m]); one name for all elements or one per element (a robot with a linear
        axis and a rotary one). It names the printed quantities; the maths is the same. Kept as a
        tuple of p names. The bracketed units of this class are the rotary ones.
    actuated : bool or tuple of p bool
        Which elements have an input (module docstring): True (default) for all, or one boolean
        per element; at least one True. Kept as a tuple of p booleans.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    E: np.ndarray
    lambdas: np.ndarray
    name: str = "multi-friction plant"
    frictions: tuple[FrictionModel, ...] | None = None
    units: str | tuple[str, ...] = "rotary"
    actuated: bool | tuple[bool, ...] = True

    def __post_init__(self) -> None:
        A = as_matrix("A", self.A, (None, None))
        n = A.shape[0]
        if A.shape != (n, n):
            raise ShapeError(f"A must be square, received shape {A.shape}")
        B = as_matrix("B", self.B, (n, None))
        p = B.shape[1]
        C = as_matrix("C", self.C, (None, n))
        E = as_matrix("E", self.E, (p, n))
        lam = as_vector("lambdas", self.lambdas, p)
        if not isinstance(self.name, str):
            raise InputError(f"the plant's name must be a string, received {self.name!r}")
        for key, value in (("A", A), ("B", B), ("C", C), ("E", E), ("lambdas", lam)):
            check_magnitude(key, value, action="design with", remedy="change the units")
            value.setflags(write=False)
            object.__setattr__(self, key, value)
        object.__setattr__(self, "units", _element_units(self.units, p, self.name))
        object.__setattr__(self, "actuated", _element_actuated(self.actuated, p, self.name))
        if self.frictions is not None:
            checked = _check_frictions(self.frictions, lam, self.name, self.units)
            object.__setattr__(self, "frictions", checked)
        if np.linalg.matrix_rank(B) < p:
            raise StructureError(
                f"the columns of B of {self.name!r} are linearly dependent (B = {B.tolist()}); "
                "two friction elements acting in the same direction are one element: merge them"
            )
        check_outputs(C, self.name)
        eb = np.einsum("ij,ji->i", E, B)
        bad = [i for i in range(p) if not eb[i] > 0]
        if bad:
            raise StructureError(
                f"E_i B_i must be > 0 for every friction element of {self.name!r} (the paper's sign "
                f"condition, per element); element(s) {[i + 1 for i in bad]} have E_i B_i = "
                f"{[float(eb[i]) for i in bad]}: check the signs of B's columns and E's rows"
            )
        if not is_controllable(A, B):
            raise StructureError(
                f"(A, B) of {self.name!r} is not controllable; the class needs a controllable pair. "
                "Check A and B."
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
    def p(self) -> int:
        """Number of friction elements."""
        return self.B.shape[1]

    @property
    def actuated_indices(self) -> tuple[int, ...]:
        """The (0-based) indices of the elements with an input."""
        return tuple(i for i, a in enumerate(self.actuated) if a)

    @property
    def unactuated_indices(self) -> tuple[int, ...]:
        """The (0-based) indices of the elements without an input (empty: all actuated)."""
        return tuple(i for i, a in enumerate(self.actuated) if not a)

    @property
    def fully_actuated(self) -> bool:
        """Whether every element has an input (the paper's matched structure)."""
        return all(self.actuated)

    @property
    def Lambda(self) -> np.ndarray:
        """diag(lambda_1, ..., lambda_p) [N m s/rad]."""
        return np.diag(self.lambdas)

    @property
    def Abar(self) -> np.ndarray:
        """A - B Lambda E: the plant with the friction's linear lower slope moved into A."""
        return self.A - self.B @ self.Lambda @ self.E

    @property
    def element_units(self) -> tuple[Units, ...]:
        """The :class:`~frictobs.model.units.Units` of each element (its velocity, force, lambda)."""
        return tuple(units_of(u) for u in self.units)

    @property
    def has_frictions(self) -> bool:
        """Whether the friction models are known (simulation needs them)."""
        return self.frictions is not None

    @classmethod
    def from_plant(cls, plant: Any, lam: float | None = None) -> MultiPlant:
        """The p = 1 plant of a :class:`~frictobs.model.plant.Plant` with sector constant ``lam``
        (default: its friction model's, eq. 5); its friction model is kept when it has one whose
        sector constant is >= ``lam``, and so are its units."""
        from frictobs.model.plant import as_plant

        plant = as_plant("plant", plant)
        value = plant.sector_constant if lam is None else lam
        fr = plant.friction
        keep = fr is not None and fr.sector_constant() >= float(value)
        return cls(A=plant.A, B=plant.B, C=plant.C, E=plant.E, lambdas=[value], name=plant.name,
                   frictions=(fr,) if keep else None, units=plant.units)  # fmt: skip

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "plant description") -> MultiPlant:
        """Build a plant from a plant file's table (module docs) or from :meth:`to_dict`'s output.

        Keys: ``A``, ``B`` (n x p), ``C``, ``E`` (p x n), optional ``name``, and either
        ``friction``, an array of p friction tables (each as the p = 1 ``[friction]`` table, with an
        optional ``lambda`` [N m s/rad]), or ``frictions`` (:meth:`to_dict`'s list, or null) with
        ``lambdas`` (p numbers; optional next to friction tables that give none). A p = 1 table
        (``[friction]`` one table, B n x 1) is read as a :class:`~frictobs.model.plant.Plant` and
        converted by :meth:`from_plant` (its units are kept; its torque limit and load are not
        part of a MultiPlant and are dropped). ``units``: one name for the plant (top level), or
        per element in its friction table (the top-level name is then the default of the
        elements that give none), or :meth:`to_dict`'s list. ``actuated``: a boolean per element
        in its friction table (default true), or :meth:`to_dict`'s list of p booleans.

        Raises
        ------
        PlantFileError
            A key that is missing, unknown, or of the wrong kind; the message names it and what
            was received. Errors of the matrices or models (ShapeError, StructureError, ...) are
            prefixed with ``source``.
        """
        if not isinstance(data, dict):
            raise PlantFileError(f"{source} must be a table, received {type(data).__name__}")
        if not is_multi_table(data):
            from frictobs.model.plant import Plant

            return cls.from_plant(Plant.from_dict(data, source=source))
        return _from_table(data, source)

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description (A, B, C, E, lambdas, name, frictions; ``units``, one name per
        element, only when an element is not rotary, as a p = 1 plant writes its units)."""
        out = {
            "name": self.name,
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "C": self.C.tolist(),
            "E": self.E.tolist(),
            "lambdas": self.lambdas.tolist(),
            "frictions": None if self.frictions is None else [f.to_dict() for f in self.frictions],
        }
        if any(u != "rotary" for u in self.units):
            out["units"] = list(self.units)
        if not self.fully_actuated:
            out["actuated"] = list(self.actuated)
        return out


#: The keys of a p-element plant file's top level, and those only a p = 1 file has.
_MULTI_KEYS = frozenset({"A", "B", "C", "E", "name", "friction", "frictions", "lambdas", "units", "actuated"})
_SINGLE_ONLY_KEYS = frozenset({"max_torque", "load_torque", "load_state"})


def _file_number(value: Any, where: str) -> float:
    """A TOML number (not a boolean or a string) as a finite float, else PlantFileError."""
    if isinstance(value, (list, dict)):
        raise PlantFileError(f"{where} must be a number, received {value!r}")
    try:
        return as_finite(where, value)  # refuses booleans and strings
    except InputError as exc:
        raise PlantFileError(str(exc)) from None


def _element_tables(
    data: dict[str, Any], source: str, p: int
) -> tuple[list | None, list | None, list[str] | None, list[bool] | None]:
    """(the p friction models or None, the p lambdas given in the file or None, the p units names
    given in the tables or None, the p ``actuated`` flags given in the tables or None)."""
    if "friction" in data and "frictions" in data:
        raise PlantFileError(f"{source}: give the friction tables as 'friction' or 'frictions', not both")
    key = "friction" if "friction" in data else "frictions"
    tables = data.get(key)
    given = data.get("lambdas")
    if given is not None:
        if not isinstance(given, list) or len(given) != p:
            raise PlantFileError(
                f"{source}: lambdas must be a list of {p} numbers (one per column of B), received {given!r}"
            )
        given = [_file_number(v, f"{source}: lambdas[{i}]") for i, v in enumerate(given)]
    if tables is None:
        if given is None:
            raise PlantFileError(
                f"{source}: no friction elements: give one [[friction]] table per column of B ({p}), "
                "or 'lambdas' (then the plant can be designed for, not simulated)"
            )
        return None, given, None, None
    if isinstance(tables, dict):
        raise PlantFileError(
            f"{source}: '{key}' is one table, but B has {p} columns (friction elements): write one "
            "[[friction]] table per element (an array of tables)"
        )
    if not isinstance(tables, list):
        raise PlantFileError(f"{source}: `{key}` must be an array of tables, received {tables!r}")
    if len(tables) != p:
        raise PlantFileError(
            f"{source}: B has {p} columns (friction elements) but the file has {len(tables)} "
            f"[[{key}]] table(s); give one per column of B, in the order of B's columns"
        )
    models, own, units, act = [], [], [], []
    for i, table in enumerate(tables):
        where = f"{source}: {key}[{i}] (element {i + 1})"
        if not isinstance(table, dict):
            raise PlantFileError(f"{where} must be a table, received {table!r}")
        table = dict(table)
        lam = table.pop("lambda", None)
        own.append(None if lam is None else _file_number(lam, f"{where}: lambda"))
        unit = table.pop("units", None)
        units.append(None if unit is None else _file_units(unit, f"{where}: units"))
        flag = table.pop("actuated", None)
        if flag is not None and not isinstance(flag, bool):
            raise PlantFileError(
                f"{where}: actuated must be true or false (whether the element has an input), "
                f"received {flag!r}"
            )
        act.append(flag)
        try:
            models.append(FrictionModel.from_dict(table))
        except FrictobsError as exc:
            raise type(exc)(f"{where}: {exc}") from None
    if any(v is not None for v in own):
        if given is not None:
            raise PlantFileError(
                f"{source}: lambda is given both in 'lambdas' and in a friction table; give it in one place"
            )
        given = [m.sector_constant() if v is None else v for m, v in zip(models, own, strict=True)]
    flags = [True if a is None else a for a in act] if any(a is not None for a in act) else None
    return models, given, units if any(u is not None for u in units) else None, flags


def _file_units(value: Any, where: str) -> str:
    """A plant file's units name, else PlantFileError naming ``where``."""
    try:
        return as_units_name(value, what=where)
    except InputError as exc:
        raise PlantFileError(str(exc)) from None


def _plant_units(data: dict[str, Any], source: str, p: int, own: list[str] | None) -> Any:
    """The units of the plant: the top-level ``units`` (a name, or :meth:`MultiPlant.to_dict`'s
    list of p names) as the default, each element's own where its table gives one."""
    top = data.get("units", "rotary")
    if isinstance(top, list):
        if own is not None:
            raise PlantFileError(
                f"{source}: units is given both as a list and in a friction table; give it in one place"
            )
        if len(top) != p:
            raise PlantFileError(
                f"{source}: units must be one name or a list of {p} names (one per column of B), "
                f"received {top!r}"
            )
        return tuple(_file_units(u, f"{source}: units[{i}]") for i, u in enumerate(top))
    top = _file_units(top, f"{source}: units")
    return top if own is None else tuple(top if u is None else u for u in own)


def _plant_actuated(data: dict[str, Any], source: str, p: int, own: list[bool] | None) -> Any:
    """The ``actuated`` flags: :meth:`MultiPlant.to_dict`'s top-level list of p booleans, or each
    element's own in its friction table (default true)."""
    top = data.get("actuated")
    if top is None:
        return True if own is None else tuple(own)
    if own is not None:
        raise PlantFileError(
            f"{source}: actuated is given both as a list and in a friction table; give it in one place"
        )
    if not isinstance(top, list) or len(top) != p or not all(isinstance(a, bool) for a in top):
        raise PlantFileError(
            f"{source}: actuated must be a list of {p} booleans (one per column of B), received {top!r}; "
            "or give `actuated = false` in the friction table of an element without an input"
        )
    return tuple(top)


def _from_table(data: dict[str, Any], source: str) -> MultiPlant:
    """The p-element layout of :meth:`MultiPlant.from_dict`."""
    from frictobs.model.plant import _check_numeric

    missing = [k for k in ("A", "B", "C", "E") if k not in data]
    if missing:
        raise PlantFileError(f"{source} lacks {', '.join(missing)} (needs A, B, C and E)")
    unknown = set(data) - _MULTI_KEYS
    if unknown:
        single = sorted(unknown & _SINGLE_ONLY_KEYS)
        why = f"; {single} exist for p = 1 plants only" if single else ""
        raise PlantFileError(f"{source}: unknown key(s) {sorted(unknown)} in a p-element plant file{why}")
    for key in ("A", "B", "C", "E"):
        _check_numeric(data[key], f"{source}: {key}")
    name = data.get("name", Path(source).stem)
    if not isinstance(name, str):
        raise PlantFileError(f"{source}: name must be a string, received {name!r}")
    try:
        p = as_matrix("B", data["B"], (None, None)).shape[1]
        models, lambdas, own_units, own_act = _element_tables(data, source, p)
        units = _plant_units(data, source, p, own_units)
        actuated = _plant_actuated(data, source, p, own_act)
        if lambdas is None:
            lambdas = [m.sector_constant() for m in models]
        return MultiPlant(A=data["A"], B=data["B"], C=data["C"], E=data["E"], lambdas=lambdas, name=name,
                          frictions=None if models is None else tuple(models), units=units,
                          actuated=actuated)  # fmt: skip
    except PlantFileError:
        raise
    except FrictobsError as exc:
        if str(exc).startswith(f"{source}: "):  # a table's message names the file already
            raise
        raise type(exc)(f"{source}: {exc}") from None


def load_multi_plant(path: str | Path) -> MultiPlant:
    """Read a plant file with p friction elements (module docs); a p = 1 file gives
    :meth:`MultiPlant.from_plant` of its plant.

    Raises
    ------
    PlantFileError
        The file cannot be read, is not TOML, or a key is missing, unknown or wrong (named).
    InputError
        The matrices or friction models are not a valid plant (the message says why).
    """
    from frictobs.model.plant import read_plant_table

    return MultiPlant.from_dict(read_plant_table(path), source=str(path))


def _element_units(units: Any, p: int, name: str) -> tuple[str, ...]:
    """``units`` (one name, or p names) as a tuple of p names, else an InputError."""
    if isinstance(units, str):
        return (as_units_name(units, what=f"units of {name!r}"),) * p
    if not isinstance(units, (tuple, list)) or len(units) != p:
        raise InputError(
            f"units of {name!r} must be 'rotary' or 'linear', or one of them per element ({p}), "
            f"received {units!r}"
        )
    return tuple(as_units_name(u, what=f"units of element {i + 1} of {name!r}") for i, u in enumerate(units))


def _element_actuated(actuated: Any, p: int, name: str) -> tuple[bool, ...]:
    """``actuated`` (one boolean, or p booleans) as a tuple of p booleans with at least one True,
    else an InputError."""
    if isinstance(actuated, (bool, np.bool_)):
        flags = (bool(actuated),) * p
    elif (
        isinstance(actuated, (tuple, list, np.ndarray))
        and len(actuated) == p
        and all(isinstance(a, (bool, np.bool_)) for a in actuated)
    ):
        flags = tuple(bool(a) for a in actuated)
    else:
        raise InputError(
            f"actuated of {name!r} must be True/False or one boolean per element ({p}), "
            f"received {repr(actuated)[:80]}"
        )
    if not any(flags):
        raise StructureError(
            f"actuated of {name!r} marks no element as actuated (received {list(flags)}): the plant "
            "has no input; mark at least one element with an actuator as actuated"
        )
    return flags


def _check_frictions(
    frictions: Any, lambdas: np.ndarray, name: str, units: tuple[str, ...]
) -> tuple[FrictionModel, ...]:
    """``frictions`` as a tuple of p FrictionModel, each with sector constant >= its lambda_i."""
    p = len(lambdas)
    if isinstance(frictions, FrictionModel) or not isinstance(frictions, (tuple, list)):
        raise InputError(
            f"frictions of {name!r} must be a tuple of {p} FrictionModel (one per element), "
            f"received {type(frictions).__name__}"
        )
    if len(frictions) != p:
        raise ShapeError(
            f"frictions of {name!r} must hold one FrictionModel per element ({p}), received {len(frictions)}"
        )
    for i, f in enumerate(frictions):
        if not isinstance(f, FrictionModel):
            raise InputError(
                f"frictions[{i}] of {name!r} must be a FrictionModel, received {type(f).__name__}"
            )
        lam = f.sector_constant()
        if not lam >= lambdas[i]:
            raise StructureError(
                f"the friction model of element {i + 1} of {name!r} has sector constant {lam:.6g} "
                f"{units_of(units[i]).viscous}, below its lambda_{i + 1} = {lambdas[i]:.6g}: a design for "
                f"that lambda does not cover this friction; set lambda_{i + 1} <= {lam:.6g}"
            )
    return tuple(frictions)


#: Two-mass drive defaults: inertias [kg m^2/rad], shaft [N m/rad, N m s/rad], viscous [N m s/rad].
MOTOR_INERTIA = 0.01
LOAD_INERTIA = 0.05
SHAFT_STIFFNESS = 20.0
SHAFT_DAMPING = 0.02
MOTOR_VISCOUS = 0.005
LOAD_VISCOUS = 0.02
#: Stribeck friction (eq. 3, delta = 1) of the motor bearing and of the load guide.
MOTOR_FRICTION = FrictionModel.stribeck(Fs=0.12, Fc=0.09, vs=0.05)
LOAD_FRICTION = FrictionModel.stribeck(Fs=0.6, Fc=0.4, vs=0.1)


def two_mass_drive(
    *,
    motor_inertia: float = MOTOR_INERTIA,
    load_inertia: float = LOAD_INERTIA,
    stiffness: float = SHAFT_STIFFNESS,
    damping: float = SHAFT_DAMPING,
    motor_viscous: float = MOTOR_VISCOUS,
    load_viscous: float = LOAD_VISCOUS,
    motor_friction: FrictionModel = MOTOR_FRICTION,
    load_friction: FrictionModel = LOAD_FRICTION,
    encoders: Literal["both", "motor"] = "both",
    actuated: Literal["both", "motor"] = "both",
) -> MultiPlant:
    """A motor and a load coupled by a compliant shaft, friction on both, encoders on both.

    State x = [motor angle, motor velocity, load angle, load velocity] [rad, rad/s]:

        Jm q1'' = -ks (q1 - q2) - ds (q1' - q2') - bm q1' - F1(q1') + u1,
        Jl q2'' =  ks (q1 - q2) + ds (q1' - q2') - bl q2' - F2(q2') + u2,

    B = [e2 / Jm, e4 / Jl] (friction i acts on mass i), E = [e2'; e4'] (the two velocities),
    C = [[1, 0, 0, 0], [0, 0, 1, 0]] (both angles; ``encoders="motor"``: [1, 0, 0, 0]). With the
    motor's encoder only the plant has a fixed zero at s = 0 (the load angle with both velocities
    zero, held by the two friction torques: [[-A, B], [C, 0], [E, 0]] loses rank), so no gains
    certify any decay rate (:func:`frictobs.checks.multi.fixed_zeros`); the load's position
    must be measured too. ``actuated="both"`` (default) puts a torque u2 on the load as well: a
    drive with a torque on both sides, not the usual machine. ``actuated="motor"`` is the usual
    drive with one motor: u2 = 0 exactly (the load element is not actuated, its friction is not
    compensated). The input enters the observer's error dynamics (eq. 13) not at all, so the
    observer design is the same for both.

    Defaults: Jm = 0.01 kg m^2, Jl = 0.05 kg m^2, ks = 20 N m/rad, ds = 0.02 N m s/rad
    (free-free resonance sqrt(ks (1/Jm + 1/Jl)) = 49 rad/s), viscous bm = 0.005 and
    bl = 0.02 N m s/rad in A; motor bearing Stribeck friction Fs = 0.12, Fc = 0.09 N m,
    vs = 0.05 rad/s (lambda_1 = -(Fs - Fc)/vs = -0.6 N m s/rad), load guide Fs = 0.6, Fc = 0.4 N m,
    vs = 0.1 rad/s (lambda_2 = -2.0 N m s/rad); each lambda is the friction model's closed form (eq. 5).

    Parameters
    ----------
    motor_inertia, load_inertia : float
        Jm, Jl [kg m^2/rad], > 0.
    stiffness, damping : float
        Shaft ks [N m/rad] > 0 and ds [N m s/rad] >= 0.
    motor_viscous, load_viscous : float
        Viscous coefficients kept in A [N m s/rad].
    motor_friction, load_friction : FrictionModel
        The two friction elements (their sector constants are the lambdas; kept as the plant's
        ``frictions`` for simulation).
    encoders : {"both", "motor"}
        Which angles are measured.
    actuated : {"both", "motor"}
        Which masses have a torque input: both (a torque on the load as well), or the motor only
        (one motor: the load element ``actuated = False``).
    """
    if encoders not in ("both", "motor"):
        raise InputError(f"encoders must be 'both' or 'motor', received {encoders!r}")
    if actuated not in ("both", "motor"):
        raise InputError(
            f"actuated must be 'both' (a torque on motor and load) or 'motor' (one motor), "
            f"received {actuated!r}"
        )
    Jm = as_positive("motor_inertia", motor_inertia)
    Jl = as_positive("load_inertia", load_inertia)
    ks = as_positive("stiffness", stiffness)
    given = (("damping", damping), ("motor_viscous", motor_viscous), ("load_viscous", load_viscous))
    ds, bm, bl = (float(as_vector(key, value, 1)[0]) for key, value in given)
    for key, f in (("motor_friction", motor_friction), ("load_friction", load_friction)):
        if not isinstance(f, FrictionModel):
            raise InputError(f"{key} must be a FrictionModel, received {type(f).__name__}")
    A = [
        [0.0, 1.0, 0.0, 0.0],
        [-ks / Jm, -(ds + bm) / Jm, ks / Jm, ds / Jm],
        [0.0, 0.0, 0.0, 1.0],
        [ks / Jl, ds / Jl, -ks / Jl, -(ds + bl) / Jl],
    ]
    B = [[0.0, 0.0], [1.0 / Jm, 0.0], [0.0, 0.0], [0.0, 1.0 / Jl]]
    E = [[0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
    lambdas = [motor_friction.sector_constant(), load_friction.sector_constant()]
    C = [[1.0, 0.0, 0.0, 0.0]] + ([[0.0, 0.0, 1.0, 0.0]] if encoders == "both" else [])
    name = "two-mass drive" + (" (motor encoder only)" if encoders == "motor" else "")
    name += " (one motor)" if actuated == "motor" else ""
    return MultiPlant(A=A, B=B, C=C, E=E, lambdas=lambdas, name=name,
                      frictions=(motor_friction, load_friction),
                      actuated=(True, actuated == "both"))  # fmt: skip
