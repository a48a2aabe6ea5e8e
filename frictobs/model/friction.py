"""Friction models of the paper's class F(v) = g(v) Sign(v) (eq. 1-4, 28-30).

A model has one :class:`StribeckBranch` per sign of velocity. Each branch is

    g(|v|) = Fc + (Fs - Fc) s(|v| / vs) + Fv |v|,

with ``s(u) = exp(-u**delta)`` (eq. 3, ``form="exp"``) or ``s(u) = 1 / (1 + u**delta)``
(eq. 4, ``form="rational"``); Coulomb friction is ``Fs == Fc``. The force is
``F(v) = g+(v)`` for v > 0, ``F(v) = -g-(-v)`` for v < 0 and the whole interval
``[-Fs-, Fs+]`` at v = 0 (eq. 28). Units: forces in N m (or N), velocities in rad/s (m/s),
``Fv`` in N m s/rad.

``Fv`` here is the viscous term that belongs to the *nonlinear* element, that is, whatever
the plant's matrix A does not already hold (the paper puts Fv- in A and (Fv+ - Fv-) v into g+).

The shape s(u) and its derivatives are written once here (:func:`stribeck_shape`,
:func:`stribeck_shape_derivatives`, :func:`stribeck_magnitude`); identification
(:mod:`frictobs.identification`) fits the same functions. The incremental sector constant
lambda of eq. (5) is available in closed form (eq. 6, 7) and as a model-agnostic numerical
minimum of difference quotients of F, across v = 0 included (:mod:`frictobs.model.sector`).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from frictobs._validate import as_finite, as_positive
from frictobs.errors import AssumptionError, InputError

if TYPE_CHECKING:  # pragma: no cover
    from frictobs.model.sector import SectorConstantCheck

__all__ = [
    "FrictionModel",
    "StribeckBranch",
    "rho_exponential",
    "shape_factor",
    "sigma_rational",
    "stribeck_magnitude",
    "stribeck_shape",
    "stribeck_shape_derivatives",
]

Form = Literal["exp", "rational"]
_FORMS = ("exp", "rational")
#: Keys of one branch table of a plant file, and the values of ``model``.
_BRANCH_KEYS = ("Fs", "Fc", "vs", "delta", "Fv", "form")
_MODELS = ("coulomb", "stribeck")


def rho_exponential(delta: float) -> float:
    """Factor rho of eq. (6): max of -d/du exp(-u**delta), for delta >= 1.

    The root in eq. (6) is the delta-th root of (delta - 1) / delta.
    """
    if delta < 1:
        raise AssumptionError(f"eq. (6) needs delta >= 1, received delta = {delta}")
    if delta == 1:
        return 1.0
    w = (delta - 1.0) / delta
    return (delta - 1.0) * math.exp(-w) / w ** (1.0 / delta)


def sigma_rational(delta: float) -> float:
    """Factor sigma of eq. (7): max of -d/du 1/(1 + u**delta), for delta >= 1."""
    if delta < 1:
        raise AssumptionError(f"eq. (7) needs delta >= 1, received delta = {delta}")
    if delta == 1:
        return 1.0
    w = (delta - 1.0) / (delta + 1.0)
    return delta * w / ((1.0 + w) ** 2 * w ** (1.0 / delta))


def shape_factor(delta: float, form: Form = "exp") -> float:
    """Largest slope of the Stribeck shape, rho of eq. (6) or sigma of eq. (7), delta >= 1.

    The branch slope bound is ``-factor (Fs - Fc) / vs + Fv``.
    """
    return rho_exponential(delta) if form == "exp" else sigma_rational(delta)


# -- the Stribeck shape, written once ----------------------------------------------------------
def stribeck_shape(u: Any, delta: float, form: str) -> np.ndarray:
    """s(u) of eq. (3) (``form="exp"``) or eq. (4) (``"rational"``) for u = |v| / vs >= 0.

    ``u**delta`` may overflow to inf for large u and delta; s is then 0, as in the limit.
    """
    with np.errstate(over="ignore"):
        ud = np.power(u, delta)
    return np.exp(-ud) if form == "exp" else 1.0 / (1.0 + ud)


def stribeck_shape_derivatives(u: Any, delta: float, form: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s(u), ds/du and ds/d(delta) of eq. (3) or (4) for u > 0 (the Jacobian of eq. 31).

    With ``w = u**delta``: exp form ``ds/du = -delta u**(delta-1) s``, ``ds/ddelta = -w ln(u) s``;
    rational form the same with ``s**2`` in place of ``s``. Where s underflows to 0 (far
    beyond vs) both derivatives are 0.
    """
    u = np.asarray(u, dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):
        ud = np.power(u, delta)
        lnu = np.log(u)
        s = np.exp(-ud) if form == "exp" else 1.0 / (1.0 + ud)
        weight = s if form == "exp" else s**2
        ds_du = -delta * np.power(u, delta - 1.0) * weight
        ds_dd = -ud * lnu * weight
    gone = s == 0.0
    if np.any(gone):
        ds_du = np.where(gone, 0.0, ds_du)
        ds_dd = np.where(gone, 0.0, ds_dd)
    return s, ds_du, ds_dd


def stribeck_magnitude(
    speed: Any, Fc: float, drop: float, vs: float, Fv: float, delta: float, form: str
) -> np.ndarray:
    """g(|v|) = Fc + drop s(|v| / vs) + Fv |v| [N m] at speeds ``|v| >= 0`` [rad/s] (eq. 29, 30).

    ``drop = Fs - Fc`` is the Stribeck drop [N m]; :meth:`StribeckBranch.magnitude` and the
    fit of eq. (31) both evaluate this function.
    """
    return Fc + drop * stribeck_shape(speed / vs, delta, form) + Fv * speed


def _number(name: str, value: Any) -> float:
    """A finite real number; booleans and strings are refused (``true`` is not 1)."""
    if isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name} must be a number, received the boolean {str(value).lower()}")
    if isinstance(value, str):
        raise InputError(f"{name} must be a number, received the string {value!r} (write it without quotes)")
    if not isinstance(value, numbers.Real) and not (isinstance(value, np.ndarray) and value.ndim == 0):
        raise InputError(f"{name} must be a number, received {value!r}")
    return as_finite(name, value)


@dataclass(frozen=True)
class StribeckBranch:
    """Friction magnitude for one sign of velocity (eq. 3, 4, 29, 30).

    Parameters
    ----------
    Fs : float
        Static friction level [N m], ``Fs >= Fc``.
    Fc : float
        Coulomb friction level [N m], ``Fc >= 0``.
    vs : float
        Stribeck velocity [rad/s], ``vs > 0`` (irrelevant when ``Fs == Fc``).
    delta : float
        Shape parameter [-]; Assumption 1 needs ``delta >= 1`` whenever ``Fs > Fc``.
    Fv : float
        Viscous coefficient of the nonlinear element [N m s/rad] (may be negative).
    form : {"exp", "rational"}
        Stribeck curve of eq. (3) or eq. (4).
    """

    Fs: float
    Fc: float
    vs: float = 1.0
    delta: float = 1.0
    Fv: float = 0.0
    form: Form = "exp"

    def __post_init__(self) -> None:
        for name in ("Fs", "Fc", "vs", "delta", "Fv"):
            object.__setattr__(self, name, _number(name, getattr(self, name)))
        object.__setattr__(self, "vs", as_positive("vs", self.vs))
        object.__setattr__(self, "delta", as_positive("delta", self.delta))
        if not isinstance(self.form, str) or self.form not in _FORMS:
            raise InputError(f"form must be one of {_FORMS}, received {self.form!r}")
        if self.Fc < 0:
            raise InputError(f"Fc must be non-negative, received Fc = {self.Fc}")
        if self.Fs < self.Fc:
            raise InputError(
                f"Fs must be at least Fc, received Fs = {self.Fs} < Fc = {self.Fc}; "
                "a static level below the Coulomb level is not a Stribeck curve"
            )
        if self.delta < 1 and self.Fs > self.Fc:
            raise AssumptionError(
                f"delta = {self.delta} < 1 with Fs > Fc gives an unbounded negative slope at "
                "v = 0, which violates Assumption 1 (eq. 5, cf. eq. 8); use delta >= 1"
            )

    @property
    def is_coulomb(self) -> bool:
        """True when the branch has no Stribeck drop (``Fs == Fc``)."""
        return self.Fs == self.Fc

    def shape(self, u: Any) -> np.ndarray:
        """Stribeck shape s(u) of eq. (3) or (4), u = |v| / vs >= 0."""
        return stribeck_shape(u, self.delta, self.form)

    def magnitude(self, speed: Any) -> np.ndarray:
        """g(|v|) in N m for speeds ``|v| >= 0`` in rad/s."""
        s = np.abs(np.asarray(speed, dtype=float))
        return stribeck_magnitude(s, self.Fc, self.Fs - self.Fc, self.vs, self.Fv, self.delta, self.form)

    def sector_constant(self) -> float:
        """Closed-form infimum of dg/d|v| (eq. 6, 7 plus the viscous term) [N m s/rad]."""
        if self.is_coulomb:
            return self.Fv
        lam = -shape_factor(self.delta, self.form) * (self.Fs - self.Fc) / self.vs + self.Fv
        if not math.isfinite(lam):
            raise InputError(
                f"lambda of this branch overflows (Fs - Fc = {self.Fs - self.Fc:.3g}, vs = {self.vs:.3g}, "
                f"delta = {self.delta:.3g}): the parameters are outside the range of floating-point numbers"
            )
        return lam

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description (the plant-file ``[friction.positive]`` table)."""
        return asdict(self)


@dataclass(frozen=True)
class FrictionModel:
    """Set-valued friction F(v) = g(v) Sign(v) with one branch per sign (eq. 1, 28).

    Build one with :meth:`coulomb`, :meth:`stribeck` (symmetric) or :meth:`asymmetric`.
    """

    positive: StribeckBranch
    negative: StribeckBranch = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if self.negative is None:
            object.__setattr__(self, "negative", self.positive)
        for side in ("positive", "negative"):
            if not isinstance(getattr(self, side), StribeckBranch):
                raise InputError(f"{side} must be a StribeckBranch, received {getattr(self, side)!r}")

    # -- constructors -------------------------------------------------------------------
    @classmethod
    def coulomb(cls, Fc: float, *, Fv: float = 0.0) -> FrictionModel:
        """Coulomb friction ``Fc Sign(v)`` plus an optional viscous term (Fig. 1a)."""
        Fc = _number("Fc", Fc)
        return cls(StribeckBranch(Fs=Fc, Fc=Fc, Fv=Fv))

    @classmethod
    def stribeck(
        cls, *, Fs: float, Fc: float, vs: float, delta: float = 1.0, Fv: float = 0.0, form: Form = "exp"
    ) -> FrictionModel:
        """Symmetric Stribeck friction, eq. (3) (``form="exp"``) or eq. (4) (``"rational"``)."""
        return cls(StribeckBranch(Fs=Fs, Fc=Fc, vs=vs, delta=delta, Fv=Fv, form=form))

    @classmethod
    def asymmetric(cls, positive: StribeckBranch, negative: StribeckBranch) -> FrictionModel:
        """Asymmetric Stribeck friction of eq. (28)-(30)."""
        return cls(positive, negative)

    @property
    def is_symmetric(self) -> bool:
        return self.positive == self.negative

    @property
    def static_limits(self) -> tuple[float, float]:
        """(Fs-, Fs+): the friction at v = 0 lies in ``[-Fs-, Fs+]`` [N m]."""
        return self.negative.Fs, self.positive.Fs

    # -- evaluation ---------------------------------------------------------------------
    def force(self, v: Any, *, at_zero: float = 0.0) -> np.ndarray:
        """F(v) in N m for v != 0; ``at_zero`` (clipped to [-Fs-, Fs+]) where v == 0."""
        v = np.asarray(v, dtype=float)
        lo, hi = -self.negative.Fs, self.positive.Fs
        out = np.where(
            v > 0,
            self.positive.magnitude(v),
            np.where(v < 0, -self.negative.magnitude(v), min(max(at_zero, lo), hi)),
        )
        return out

    def force_set(self, v: float) -> tuple[float, float]:
        """The set F(v) as an interval (lo, hi); a point unless v == 0 (eq. 2, 28)."""
        if v == 0:
            return -self.negative.Fs, self.positive.Fs
        f = float(self.force(v))
        return f, f

    # -- incremental sector constant (eq. 5) ---------------------------------------------
    def sector_constant(self, *, method: Literal["closed-form", "numeric"] = "closed-form") -> float:
        """The largest lambda with (F(v1) - F(v2))(v1 - v2) >= lambda (v1 - v2)**2 (eq. 5).

        ``"closed-form"`` uses eq. (6)/(7) per branch plus the viscous term; across v = 0 the
        jump of F is non-negative, so the slope there never goes below the branch minimum.
        ``"numeric"`` minimises difference quotients of :meth:`force` directly, over each
        branch and across v = 0, and needs nothing but the force function
        (:func:`frictobs.model.sector.numeric_sector_constant`).
        """
        if method == "closed-form":
            return min(self.positive.sector_constant(), self.negative.sector_constant())
        if method == "numeric":
            from frictobs.model.sector import numeric_sector_constant

            return numeric_sector_constant(self)
        raise InputError(f"method must be 'closed-form' or 'numeric', received {method!r}")

    def check_sector_constant(self, *, rtol: float = 1e-4) -> SectorConstantCheck:
        """Closed form and numeric minimum side by side, with warnings where they disagree.

        See :func:`frictobs.model.sector.check_sector_constant`.
        """
        from frictobs.model.sector import check_sector_constant

        return check_sector_constant(self, rtol=rtol)

    # -- serialisation ------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description, the ``[friction]`` table of a plant file."""
        return {"positive": self.positive.to_dict(), "negative": self.negative.to_dict()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FrictionModel:
        """Inverse of :meth:`to_dict`; also one symmetric table or ``model = "coulomb"``.

        The table is checked strictly, and every error names the key (``friction.positive.Fs``):
        numbers must be TOML numbers (not booleans, not strings), ``form`` is ``"exp"`` or
        ``"rational"``, ``model`` is ``"coulomb"`` (takes ``Fc`` and ``Fv`` only) or
        ``"stribeck"``, and unknown keys are refused.
        """
        if not isinstance(data, dict):
            raise InputError(f"[friction] must be a table, received {data!r}")
        data = dict(data)
        model = data.pop("model", "stribeck")
        if not isinstance(model, str) or model not in _MODELS:
            raise InputError(f"friction.model must be one of {list(_MODELS)}, received {model!r}")
        form = data.pop("form", None)
        if "positive" in data or "negative" in data:
            unknown = sorted(set(data) - {"positive", "negative"})
            if unknown:
                raise InputError(
                    f"unknown key(s) {unknown} in [friction] next to [friction.positive] and "
                    "[friction.negative]; an asymmetric table holds only those two (and model, form)"
                )
            for side in ("positive", "negative"):
                if side not in data:
                    raise InputError(f"an asymmetric [friction] table needs [friction.{side}] as well")
            return cls(
                _branch_from_dict(data["positive"], "friction.positive", model, form),
                _branch_from_dict(data["negative"], "friction.negative", model, form),
            )
        return cls(_branch_from_dict(data, "friction", model, form))


def _branch_from_dict(d: Any, where: str, model: str, form: Any) -> StribeckBranch:
    """One branch table of a plant file, checked key by key (errors name ``where.key``)."""
    if not isinstance(d, dict):
        raise InputError(f"{where} must be a table, received {d!r}")
    d = dict(d)
    unknown = sorted(set(d) - set(_BRANCH_KEYS))
    if unknown:
        raise InputError(f"unknown key(s) {unknown} in {where}; known keys: {list(_BRANCH_KEYS)}")
    if form is not None:
        d.setdefault("form", form)
    if "form" in d and (not isinstance(d["form"], str) or d["form"] not in _FORMS):
        raise InputError(f"{where}.form must be one of {list(_FORMS)}, received {d['form']!r}")
    for key in ("Fs", "Fc", "vs", "delta", "Fv"):
        if key in d:
            d[key] = _number(f"{where}.{key}", d[key])
    if model == "coulomb":
        extra = sorted(set(d) & {"Fs", "vs", "delta"})
        if extra:
            raise InputError(
                f"{where}: model = 'coulomb' takes Fc (and Fv) only, received {extra}; "
                "drop them or describe a Stribeck curve without model"
            )
        d["Fs"] = d.get("Fc")
    elif "Fs" not in d and "Fc" in d:
        d["Fs"] = d["Fc"]  # no static level given: no Stribeck drop (Coulomb)
    missing = [k for k in ("Fc",) if d.get(k) is None]
    if missing:
        raise InputError(f"{where} lacks {missing}")
    try:
        return StribeckBranch(**d)
    except InputError as exc:
        raise type(exc)(f"{where}: {exc}") from None
