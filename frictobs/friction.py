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

The incremental sector constant lambda of eq. (5) is available in closed form (eq. 6, 7) and
as a model-agnostic numerical minimum of difference quotients of F, across v = 0 included.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np

from ._validate import as_finite, as_positive
from .errors import AssumptionError, InputError

__all__ = [
    "FrictionModel",
    "StribeckBranch",
    "rho_exponential",
    "sigma_rational",
]

Form = Literal["exp", "rational"]
_FORMS = ("exp", "rational")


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
        for name in ("Fs", "Fc", "Fv"):
            object.__setattr__(self, name, as_finite(name, getattr(self, name)))
        object.__setattr__(self, "vs", as_positive("vs", self.vs))
        object.__setattr__(self, "delta", as_positive("delta", self.delta))
        if self.form not in _FORMS:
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

    def shape(self, u: np.ndarray) -> np.ndarray:
        """Stribeck shape s(u) of eq. (3) or (4), u = |v| / vs >= 0."""
        ud = np.power(u, self.delta)
        return np.exp(-ud) if self.form == "exp" else 1.0 / (1.0 + ud)

    def magnitude(self, speed: Any) -> np.ndarray:
        """g(|v|) in N m for speeds ``|v| >= 0`` in rad/s."""
        s = np.abs(np.asarray(speed, dtype=float))
        return self.Fc + (self.Fs - self.Fc) * self.shape(s / self.vs) + self.Fv * s

    def sector_constant(self) -> float:
        """Closed-form infimum of dg/d|v| (eq. 6, 7 plus the viscous term) [N m s/rad]."""
        if self.is_coulomb:
            return self.Fv
        factor = rho_exponential(self.delta) if self.form == "exp" else sigma_rational(self.delta)
        return -factor * (self.Fs - self.Fc) / self.vs + self.Fv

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

    def compensation(self, v_hat: Any, u_lin: Any) -> np.ndarray:
        """Compensation term of eq. (11): g(v_hat) for v_hat != 0, else the clipped ``N xh``.

        At ``v_hat == 0`` the value is ``min(|N xh|, Fs) sign(N xh)``, with Fs+ for a positive
        and Fs- for a negative ``N xh`` (any value in [-Fs-, Fs+] is admissible, Remark 1).
        """
        v_hat = np.asarray(v_hat, dtype=float)
        u_lin = np.asarray(u_lin, dtype=float)
        at_zero = np.clip(u_lin, -self.negative.Fs, self.positive.Fs)
        return np.where(
            v_hat > 0,
            self.positive.magnitude(v_hat),
            np.where(v_hat < 0, -self.negative.magnitude(v_hat), at_zero),
        )

    # -- incremental sector constant (eq. 5) ---------------------------------------------
    def sector_constant(self, *, method: Literal["closed-form", "numeric"] = "closed-form") -> float:
        """The largest lambda with (F(v1) - F(v2))(v1 - v2) >= lambda (v1 - v2)**2 (eq. 5).

        ``"closed-form"`` uses eq. (6)/(7) per branch plus the viscous term; across v = 0 the
        jump of F is non-negative, so the slope there never goes below the branch minimum.
        ``"numeric"`` minimises difference quotients of :meth:`force` directly, over each
        branch and across v = 0, and needs nothing but the force function.
        """
        if method == "closed-form":
            return min(self.positive.sector_constant(), self.negative.sector_constant())
        if method == "numeric":
            return numeric_sector_constant(self)
        raise InputError(f"method must be 'closed-form' or 'numeric', received {method!r}")

    # -- serialisation ------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description, the ``[friction]`` table of a plant file."""
        return {"positive": self.positive.to_dict(), "negative": self.negative.to_dict()}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FrictionModel:
        """Inverse of :meth:`to_dict`; also accepts one symmetric table or ``model = "coulomb"``."""
        if not isinstance(data, dict):
            raise InputError(f"a friction description must be a table, received {data!r}")
        data = dict(data)
        model = data.pop("model", None)
        form = data.pop("form", None)

        def branch(d: Any, where: str) -> StribeckBranch:
            if not isinstance(d, dict):
                raise InputError(f"friction.{where} must be a table, received {d!r}")
            d = dict(d)
            if form is not None:
                d.setdefault("form", form)
            if model == "coulomb" or ("Fs" not in d and "Fc" in d):
                d.setdefault("Fs", d.get("Fc"))
            known = {"Fs", "Fc", "vs", "delta", "Fv", "form"}
            unknown = set(d) - known
            if unknown:
                raise InputError(
                    f"unknown key(s) {sorted(unknown)} in friction.{where}; known keys: {sorted(known)}"
                )
            missing = {"Fs", "Fc"} - set(d)
            if missing:
                raise InputError(f"friction.{where} lacks {sorted(missing)}")
            return StribeckBranch(**d)

        if "positive" in data or "negative" in data:
            if set(data) != {"positive", "negative"}:
                raise InputError(
                    "an asymmetric friction table needs exactly [friction.positive] and "
                    f"[friction.negative]; received keys {sorted(data)}"
                )
            return cls(branch(data["positive"], "positive"), branch(data["negative"], "negative"))
        return cls(branch(data, "(symmetric)"))


def _quotient_grid(branch: StribeckBranch) -> np.ndarray:
    """Speeds on which branch slopes are probed: geometric around vs, plus far out."""
    return np.concatenate(([0.0], np.geomspace(1e-7 * branch.vs, 1e4 * branch.vs, 4000)))


def numeric_sector_constant(model: FrictionModel) -> float:
    """Infimum of (F(v1) - F(v2)) / (v1 - v2) over v1 != v2, by direct minimisation.

    Within each branch the infimum of difference quotients equals the infimum of the
    derivative of F, found from neighbouring quotients on a dense grid and polished with a
    bounded scalar minimisation. Across v = 0 every pair of a negative and a positive grid
    speed is tried (the set-valued point v = 0 itself only adds non-negative jumps).
    """
    from scipy.optimize import minimize_scalar

    best = math.inf
    for branch in (model.positive, model.negative):
        s = _quotient_grid(branch)
        g = branch.magnitude(s)
        g[0] = branch.Fs  # the limit of g at 0+ (the value of F at 0 is set-valued)
        q = np.diff(g) / np.diff(s)  # slope of F along this branch: dF/dv = dg/d|v|
        i = int(np.argmin(q))
        best = min(best, float(q[i]))
        lo, hi = s[max(i - 1, 0)], s[min(i + 2, s.size - 1)]
        h = 1e-7 * max(hi, branch.vs)
        res = minimize_scalar(
            lambda x, b=branch, h=h: float((b.magnitude(x + h) - b.magnitude(x)) / h),
            bounds=(lo, hi),
            method="bounded",
            options={"xatol": 1e-12 * branch.vs},
        )
        if res.success:
            best = min(best, float(res.fun))
    vp = _quotient_grid(model.positive)[1::8]
    vn = -_quotient_grid(model.negative)[1::8]
    fp = model.force(vp)
    fn = model.force(vn)
    cross = (fp[None, :] - fn[:, None]) / (vp[None, :] - vn[:, None])
    return min(best, float(cross.min()))


def __getattr__(name: str):
    # TABLE_I lives in frictobs.paper with the paper's other numbers (kept here by name)
    if name == "TABLE_I":
        from .paper import TABLE_I

        return TABLE_I
    raise AttributeError(f"module 'frictobs.friction' has no attribute {name!r}")
