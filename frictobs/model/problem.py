"""The values a design is made of: the limits, the synthesis problem, and the gains.

* :class:`Limits`: the explicit limits of a synthesis (the decay rate is unbounded without
  them).
* :class:`Problem`: a plant of eq. (9), the sector constant lambda of eq. (5) and the limits;
  validated once, then passed whole to every check, the LMI builder, the search, the
  diagnosis and the benchmarks.
* :class:`Gains`: the observer gain L, the weighting k and the state-feedback gain N of
  eq. (10)-(12), validated against each other (and against a plant by :meth:`Gains.for_plant`).

Shapes and signs, stated once: u = N x (N is 1 x n; N = -K for the K of ``control.place``),
k is a row over the m outputs (shape (m,)), L is n x m.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np

from frictobs._validate import as_finite, as_matrix, as_positive, as_vector, check_magnitude
from frictobs.errors import InputError, ShapeError
from frictobs.model.plant import Plant, as_plant

__all__ = [
    "DEFAULT_MAX_K", "DEFAULT_MAX_POLE_RADIUS", "Binding", "Gains", "Limits", "Problem", "ProblemAndGains",
    "as_problem",
]  # fmt: skip


class _Default(float):
    """A limit's default for an entry point called with a plant: the number itself, told apart by
    identity from the same number given (a :class:`Problem` carries its own limits, and a limit
    given beside one is refused by :func:`as_problem`)."""

    __slots__ = ()


#: Default observer bandwidth limit of a synthesis from a plant: poles of M inside |s| < 100 rad/s.
DEFAULT_MAX_POLE_RADIUS: float = _Default(100.0)
#: Default bound on the weighting of a synthesis from a plant: |k_i| <= 1000.
DEFAULT_MAX_K: float = _Default(1000.0)


class Binding(StrEnum):
    """Which limit is active at the optimum; each value reads as an actionable message."""

    POLE_RADIUS = "max_pole_radius"
    K = "max_k"
    BOTH = "both"
    PLANT = "plant zero"
    NONE = "none"
    NOT_COMPUTED = "not computed"
    UNKNOWN = "unknown"

    @property
    def advice(self) -> str:
        """What to relax for a faster observer (parameters in backticks, as in every library
        message; the command line shows its flags instead)."""
        return {
            Binding.POLE_RADIUS: "the pole disk limits the decay rate: a larger `max_pole_radius` is faster",
            Binding.K: "the bound on |k| limits the decay rate: a larger `max_k` is faster",
            Binding.BOTH: "both limits are active: relax `max_pole_radius` and `max_k` together",
            Binding.PLANT: "an invariant zero of the plant limits the decay rate for every L and k: "
            "no limit helps (the zero is the plant's, for instance a lightly damped mode the sensor sees)",
            Binding.NONE: "neither limit is needed by the proof of the upper bound: relaxing one alone "
            "gains nothing",
            Binding.NOT_COMPUTED: "which limit binds was not determined (binding=False)",
            Binding.UNKNOWN: "which limit binds is not known: no upper bound on the decay rate was proven",
        }[self]


@dataclass(frozen=True)
class Limits:
    """Explicit limits of a synthesis.

    Attributes
    ----------
    max_pole_radius : float or None
        Observer poles (eigenvalues of M) inside the disk |s| < r [rad/s].
    max_k : float or None
        |k_i| <= k_max for every entry of the weighting k [velocity units per output unit;
        1/s for the arm].
    """

    max_pole_radius: float | None = None
    max_k: float | None = None

    def __post_init__(self) -> None:
        for name in ("max_pole_radius", "max_k"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, as_positive(name, value))

    @property
    def bounded(self) -> bool:
        """At least one limit is set (without one the decay rate is unbounded)."""
        return self.max_pole_radius is not None or self.max_k is not None

    def require_designable(self) -> None:
        """Raise InputError for a limit outside [1e-150, 1e150], which double precision cannot
        design with (the gains and P of such a design overflow or underflow)."""
        for name, value in self.to_dict().items():
            if value is not None and value > 1e150:
                raise InputError(
                    f"`{name}` = {value:g} is beyond what double precision can design with; "
                    "give at most 1e150"
                )
            if value is not None and value < 1e-150:
                raise InputError(
                    f"`{name}` = {value:g} is below what double precision can design with; "
                    "give at least 1e-150"
                )

    def relaxed(self, which: str, factor: float) -> Limits:
        """These limits with ``which`` ("max_pole_radius" or "max_k") multiplied by ``factor``."""
        value = getattr(self, which)
        return Limits(**{**self.to_dict(), which: None if value is None else value * factor})

    def to_dict(self) -> dict[str, Any]:
        return {"max_pole_radius": self.max_pole_radius, "max_k": self.max_k}

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "limits") -> Limits:
        """Inverse of :meth:`to_dict` (``None`` or missing keys mean no limit)."""
        if data is None:
            return cls()
        if not isinstance(data, dict):
            raise InputError(f"{source} must be an object with max_pole_radius and max_k, received {data!r}")
        unknown = set(data) - {"max_pole_radius", "max_k"}
        if unknown:
            raise InputError(f"{source}: unknown key(s) {sorted(unknown)}; known: max_pole_radius, max_k")
        return cls(max_pole_radius=data.get("max_pole_radius"), max_k=data.get("max_k"))


@dataclass(frozen=True, eq=False)
class Gains:
    """Observer gain L (n x m), weighting k (m,) and state-feedback gain N (1 x n) or None.

    The arrays are private read-only copies; shapes are checked against each other, and an
    entry beyond ``MAX_ENTRY`` (1e100, as for the plant's matrices) is refused: the products of
    the checks (M, H M B, the polynomials of the SPR test) would overflow double precision.
    """

    L: np.ndarray
    k: np.ndarray
    N: np.ndarray | None = None

    def __post_init__(self) -> None:
        L = as_matrix("L", self.L, (None, None))
        n, m = L.shape
        k = as_vector("k", self.k, m)
        N = None if self.N is None else as_matrix("N", self.N, (1, n))
        for name, value in (("L", L), ("k", k), ("N", N)):
            if value is not None:
                value = np.array(value, dtype=float)
                value.setflags(write=False)
                check_magnitude(name, value, action="check", remedy="give smaller gains or change the units")
            object.__setattr__(self, name, value)

    @property
    def n(self) -> int:
        return self.L.shape[0]

    @property
    def m(self) -> int:
        return self.L.shape[1]

    @classmethod
    def for_plant(cls, plant: Plant, *, L: Any, k: Any, N: Any = None) -> Gains:
        """Gains checked against ``plant``: L (n, m) (a flat list of n*m numbers is read row by
        row), k (m,), N (1, n) or None."""
        n, m = plant.n, plant.m
        try:
            L_arr = np.asarray(L, dtype=float)
        except (TypeError, ValueError):
            raise InputError(f"L must be a numeric matrix, received {L!r}") from None
        if L_arr.ndim <= 1 and L_arr.size == n * m:
            L_arr = L_arr.reshape(n, m)
        L_arr = as_matrix("L", L_arr, (n, m))
        if np.size(k) != m:
            raise ShapeError(
                f"k must have {m} entries (one per output of {plant.name!r}), received {np.size(k)}"
            )
        return cls(L=L_arr, k=k, N=None if N is None else as_matrix("N", N, (1, n)))

    def with_N(self, N: Any) -> Gains:
        """The same observer gains with another feedback gain."""
        return Gains(L=self.L, k=self.k, N=N)

    def to_dict(self) -> dict[str, Any]:
        """JSON in the API's shapes: L as rows of m, k as a list of m, N as one row of n."""
        return {
            "L": self.L.tolist(),
            "k": self.k.tolist(),
            "N": None if self.N is None else self.N.tolist(),
        }


@dataclass(frozen=True, eq=False)
class Problem:
    """A synthesis or verification problem: plant, sector constant and limits.

    Attributes
    ----------
    plant : Plant
        The plant of eq. (9).
    lam : float
        Sector constant lambda of eq. (5) that the certificate assumes [N m s/rad] (None when
        built: the plant's friction model's; :meth:`of` says so in ``lambda_source``).
    limits : Limits
        Limits of a synthesis (empty for a verification).
    lambda_source : {"given", "friction model"}
        Where lambda came from (:meth:`of` without ``lam``: the plant's friction model's sector
        constant); a design for the friction model's own lambda claims to cover the plant's
        friction (:attr:`frictobs.synthesis.design.Design.lambda_source`).
    """

    plant: Plant
    lam: float
    limits: Limits = Limits()
    lambda_source: str = "given"

    def __post_init__(self) -> None:
        as_plant("plant", self.plant)  # the one check of the plant's type (also for Problem.of)
        if self.lam is None:  # Problem.of without lam: the friction model's sector constant
            object.__setattr__(self, "lam", self.plant.sector_constant)
        object.__setattr__(self, "lam", as_finite("lam", self.lam))
        if abs(self.lam) > 1e150:
            raise InputError(f"lambda = {self.lam:g} is beyond what double precision can design with")
        _check_limits(self.limits)
        if self.lambda_source not in ("friction model", "given"):
            raise InputError(
                f"lambda_source must be 'friction model' or 'given', received {self.lambda_source!r}"
            )

    @classmethod
    def of(
        cls,
        plant: Plant,
        *,
        lam: float | None = None,
        max_pole_radius: float | None = None,
        max_k: float | None = None,
    ) -> Problem:
        """The problem of ``plant`` with ``lam`` (default: its friction model's sector constant)."""
        return cls(plant, lam, Limits(max_pole_radius, max_k), "friction model" if lam is None else "given")

    def with_limits(self, limits: Limits) -> Problem:
        """The same plant and lambda (not checked again) under other limits."""
        _check_limits(limits)
        out = copy.copy(self)
        object.__setattr__(out, "limits", limits)
        return out

    @property
    def Abar(self) -> np.ndarray:
        """A - lambda B E, the loop-transformed plant matrix (M = Abar - L2 C)."""
        p = self.plant
        return p.A - self.lam * p.B @ p.E

    def check(self, gains: Gains) -> Gains:
        """``gains`` if their shapes fit the plant, else a ShapeError naming both."""
        if not isinstance(gains, Gains):
            raise InputError(f"gains must be a frictobs Gains, received {type(gains).__name__}")
        p = self.plant
        if gains.L.shape != (p.n, p.m) or (gains.N is not None and gains.N.shape != (1, p.n)):
            raise ShapeError(
                f"gains of shape L {gains.L.shape}, N {None if gains.N is None else gains.N.shape} do not "
                f"fit {p.name!r} (n = {p.n}, m = {p.m}: L ({p.n}, {p.m}), N (1, {p.n}))"
            )
        return gains

    def error_matrices(self, gains: Gains) -> tuple[np.ndarray, np.ndarray]:
        """(M, H) of Theorem 1: H = E - k C, M = A - L C - lambda B H (eq. 14, 16)."""
        p = self.plant
        self.check(gains)
        H = p.E - gains.k[None, :] @ p.C
        M = p.A - gains.L @ p.C - self.lam * p.B @ H
        return M, H

    def to_dict(self) -> dict[str, Any]:
        return {"plant": self.plant.to_dict(), "lambda": self.lam, "limits": self.limits.to_dict()}


def _check_limits(limits: Any) -> None:
    if not isinstance(limits, Limits):
        raise InputError(f"limits must be a frictobs Limits, received {type(limits).__name__}")


def as_problem(
    problem: Any,
    *,
    lam: Any = None,
    max_pole_radius: Any = None,
    max_k: Any = None,
) -> Problem:
    """The boundary of the entry points that take a :class:`Problem` (the value) or a plant with
    loose keywords (the convenience), built here once and passed on whole.

    Parameters
    ----------
    problem : Problem or Plant
        A Problem is returned as it is: it carries lambda and the limits, so ``lam``,
        ``max_pole_radius`` or ``max_k`` given beside it are refused. A :class:`Plant` is made
        the Problem of ``lam`` (default: its friction model's sector constant) and the limits
        (a default of :data:`DEFAULT_MAX_POLE_RADIUS` or :data:`DEFAULT_MAX_K` is the number
        itself).
    lam, max_pole_radius, max_k : float or None
        With a plant only.
    """
    if isinstance(problem, Problem):
        given = [
            name
            for name, value in (("lam", lam), ("max_pole_radius", max_pole_radius), ("max_k", max_k))
            if value is not None and not isinstance(value, _Default)
        ]
        if given:
            raise InputError(
                f"{', '.join(given)} cannot be given beside a Problem, which carries lambda and the "
                "limits: build the Problem with them (Problem.of(plant, lam=..., max_pole_radius=..., "
                "max_k=...), problem.with_limits(Limits(...))) or pass the plant"
            )
        return problem
    try:  # Problem checks the plant's type, once
        return Problem.of(problem, lam=lam, max_pole_radius=max_pole_radius, max_k=max_k)
    except InputError:
        as_plant("problem", problem, accepted="a frictobs Problem or Plant")  # say what this takes
        raise


class ProblemAndGains:
    """Read-only views for a result made of a ``problem`` (:class:`Problem`) and ``gains``
    (:class:`Gains`): ``plant``, ``lam`` [N m s/rad], ``L``, ``k`` and ``N``."""

    problem: Problem
    gains: Gains

    @property
    def plant(self) -> Plant:
        return self.problem.plant

    @property
    def lam(self) -> float:
        return self.problem.lam

    @property
    def L(self) -> np.ndarray:
        return self.gains.L

    @property
    def k(self) -> np.ndarray:
        return self.gains.k

    @property
    def N(self) -> np.ndarray | None:
        return self.gains.N
