"""The band of friction models a fit supports, and its worst slope (the lambda of eq. 5 that
holds for every model in it).

A :class:`FrictionBand` is a box: an interval ``[lo, hi]`` for each of ``Fs``, ``Fc``, ``vs``,
``Fv`` and ``delta`` of each branch (eq. 28-30), the branch's full viscous coefficient included;
every friction model whose parameters lie in the box (with ``Fs >= Fc``) is a member. It is read
from the JSON of ``frictobs fit --json`` by one of two rules (:func:`band_from_fit`):

* ``coverage=c``: each parameter's interval at level c of the fit's normal law,
  ``estimate +- z sigma`` with ``z = Phi^-1((1 + c) / 2)`` (per parameter: the box holds all
  its k free parameters jointly with probability >= 1 - k (1 - c), Bonferroni; not more is
  claimed);
* ``spread=p``: ``estimate (1 +- p)`` for each parameter (a stated tolerance, no probability).

Parameters without a standard error (fixed, or on a bound) keep their estimate. Intervals are
clipped to the region of Assumption 1 and of a Stribeck curve: ``Fc >= 0`` and ``delta >= 1``;
a band that reaches ``vs <= 0`` or ``Fs < Fc`` at an end is refused.

**The worst slope** (:meth:`FrictionBand.worst_slope`) is exact, by monotonicity in the
parameters. A branch's minimal slope is ``Fv - f(delta) max(Fs - Fc, 0) / vs`` (eq. 6, 7:
``f = rho`` or ``sigma``), decreasing in ``Fs``, increasing in ``Fc``, ``vs`` and ``Fv``, so its
minimum over the box is at the corner ``(Fs hi, Fc lo, vs lo, Fv lo)`` with the largest
``f(delta)`` over the delta interval. ``rho`` of eq. (6) is quasi-convex in delta
(``d ln rho / d delta = (delta + ln((delta - 1) / delta)) / delta^2``, whose numerator increases
from -inf), so its maximum over an interval is at an end; for the rational form only a fixed
delta is supported. Across v = 0 the jump ``Fs+ + Fs- >= 0`` is upward, so the model's lambda
is the smaller branch minimum, and the friction element of the plant (``viscous_in_A`` in A)
has that minus ``viscous_in_A``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from statistics import NormalDist
from typing import Any

import numpy as np

from frictobs._validate import as_finite, as_positive
from frictobs.errors import DataError, InputError
from frictobs.identification.draw import fit_laws
from frictobs.identification.model import PARAMETERS, UNITS
from frictobs.model.friction import FrictionModel, StribeckBranch, rho_exponential, sigma_rational
from frictobs.model.paper import ARM_INERTIA
from frictobs.model.plant import Plant, rotating_arm
from frictobs.model.units import as_units_name, units_of

__all__ = ["BranchBand", "FrictionBand", "band_from_fit"]

SIDES = ("positive", "negative")


def _shape_factor_max(lo: float, hi: float, form: str) -> float:
    """max of rho (eq. 6) or sigma (eq. 7) over delta in [lo, hi] (exact: see the module)."""
    if form == "exp":
        return max(rho_exponential(lo), rho_exponential(hi))
    if hi != lo:
        raise InputError(
            f"a band over delta ([{lo:g}, {hi:g}]) is supported for the exponential form (eq. 3) only; "
            "the rational form (eq. 4) needs a fixed delta (a fit with delta held fixed)"
        )
    return sigma_rational(lo)


@dataclass(frozen=True)
class BranchBand:
    """The intervals of one branch (eq. 29 for v < 0, eq. 30 for v > 0).

    Attributes
    ----------
    side : {"positive", "negative"}
        Sign of velocity.
    form : {"exp", "rational"}
        Stribeck shape, eq. (3) or eq. (4).
    nominal : StribeckBranch
        The fit's estimate (full viscous coefficient).
    intervals : Mapping[str, tuple[float, float]]
        ``(lo, hi)`` of ``Fs`` [N m], ``Fc`` [N m], ``vs`` [rad/s], ``Fv`` [N m s/rad] and
        ``delta`` [-].
    """

    side: str
    form: str
    nominal: StribeckBranch
    intervals: Mapping[str, tuple[float, float]]

    def lo(self, name: str) -> float:
        return self.intervals[name][0]

    def hi(self, name: str) -> float:
        return self.intervals[name][1]

    @property
    def free(self) -> tuple[str, ...]:
        """Parameters with an interval of positive width."""
        return tuple(p for p in PARAMETERS if self.hi(p) > self.lo(p))

    def branch(self, **values: float) -> StribeckBranch:
        """The member with ``values`` (the others at the nominal)."""
        p = {name: float(getattr(self.nominal, name)) for name in PARAMETERS}
        p.update(values)
        return StribeckBranch(
            Fs=p["Fs"], Fc=p["Fc"], vs=p["vs"], delta=p["delta"], Fv=p["Fv"], form=self.form
        )

    @property
    def centre(self) -> StribeckBranch:
        """The member at the middle of every interval."""
        return self.branch(**{p: 0.5 * (self.lo(p) + self.hi(p)) for p in PARAMETERS})

    def worst_slope(self) -> tuple[float, StribeckBranch]:
        """(the minimum over the band of the branch's minimal slope [N m s/rad], the corner
        member that attains it); exact (monotonicity, see the module)."""
        f = _shape_factor_max(self.lo("delta"), self.hi("delta"), self.form)
        drop = max(self.hi("Fs") - self.lo("Fc"), 0.0)
        value = self.lo("Fv") - f * drop / self.lo("vs")
        d_lo, d_hi = self.intervals["delta"]
        if self.form == "exp" and d_hi > d_lo:
            delta = d_lo if rho_exponential(d_lo) >= rho_exponential(d_hi) else d_hi
        else:
            delta = d_lo
        corner = self.branch(
            Fs=self.hi("Fs"), Fc=self.lo("Fc"), vs=self.lo("vs"), Fv=self.lo("Fv"), delta=delta
        )
        return value, corner

    def contains(self, b: StribeckBranch, *, rtol: float = 1e-12) -> bool:
        """Whether ``b`` lies in the box (to ``rtol`` of each interval's scale) with Fs >= Fc."""
        for p in PARAMETERS:
            lo, hi = self.intervals[p]
            tol = rtol * max(abs(lo), abs(hi), 1e-300)
            if not lo - tol <= float(getattr(b, p)) <= hi + tol:
                return False
        return b.form == self.form and b.Fs >= b.Fc

    def to_dict(self) -> dict[str, Any]:
        return {
            "form": self.form,
            "nominal": {p: float(getattr(self.nominal, p)) for p in PARAMETERS},
            "intervals": {p: list(self.intervals[p]) for p in PARAMETERS},
        }


@dataclass(frozen=True)
class FrictionBand:
    """A box of asymmetric friction models (eq. 28-30) around a fit, and the arm plant it acts on.

    Attributes
    ----------
    positive, negative : BranchBand
        The branches' intervals (full viscous coefficients).
    rule : str
        How the intervals were made (coverage or spread), in words.
    coverage : float or None
        The per-parameter level of the ``coverage`` rule [-].
    spread : float or None
        The relative half-width of the ``spread`` rule [-].
    inertia : float
        J of the arm (eq. 27) [kg m^2/rad] (the fit file's ``inertia``, else the paper's 0.026).
    viscous_in_A : float
        The viscous coefficient the plant keeps in A, min(Fv+, Fv-) of the nominal [N m s/rad].
    source : str
        The fit's data label.
    units : {"rotary", "linear"}
        The fit's system of units (its JSON's ``unit_system``, rotary without one): the plant
        and every number of the band are in them (linear: m/s, N, N s/m, M [kg]).
    """

    positive: BranchBand
    negative: BranchBand
    rule: str
    coverage: float | None
    spread: float | None
    inertia: float
    viscous_in_A: float
    source: str = "fit"
    units: str = "rotary"

    @property
    def branches(self) -> tuple[BranchBand, BranchBand]:
        return self.positive, self.negative

    @property
    def nominal(self) -> FrictionModel:
        """The fit's estimate (full viscous coefficients)."""
        return FrictionModel.asymmetric(self.positive.nominal, self.negative.nominal)

    @property
    def centre(self) -> FrictionModel:
        """The member at the middle of every interval (full viscous coefficients)."""
        return FrictionModel.asymmetric(self.positive.centre, self.negative.centre)

    @property
    def free_count(self) -> int:
        return sum(len(b.free) for b in self.branches)

    def plant(self) -> Plant:
        """The arm of eq. (27) with the nominal friction (``viscous_in_A`` in A, the rest in the
        element), as :meth:`FrictionFit.plant` builds it."""
        p = rotating_arm(inertia=self.inertia, friction=self.nominal, viscous_in_A=self.viscous_in_A)
        what = "1-DOF rotating arm (eq. 27)" if self.units == "rotary" else "linear axis (eq. 27 with a mass)"
        return Plant(A=p.A, B=p.B, C=p.C, E=p.E, friction=p.friction,
                     name=f"{what}, friction band of the fit of {self.source}", units=self.units,
                     )  # fmt: skip

    def element(self, model: FrictionModel) -> FrictionModel:
        """``model`` (full viscous coefficients) as the plant's friction element (``viscous_in_A``
        moved into A), as the simulator takes it."""

        def rest(b: StribeckBranch) -> StribeckBranch:
            return StribeckBranch(Fs=b.Fs, Fc=b.Fc, vs=b.vs, delta=b.delta, Fv=b.Fv - self.viscous_in_A,
                                  form=b.form)  # fmt: skip

        return FrictionModel(rest(model.positive), rest(model.negative))

    def worst_slope(self) -> tuple[float, FrictionModel]:
        """(lambda of the plant's friction element for every model of the band [N m s/rad], the
        corner model that attains it, full viscous coefficients). Exact: see the module."""
        (lp, cp), (ln, cn) = self.positive.worst_slope(), self.negative.worst_slope()
        return min(lp, ln) - self.viscous_in_A, FrictionModel.asymmetric(cp, cn)

    def contains(self, model: FrictionModel) -> bool:
        """Whether both branches of ``model`` (full viscous coefficients) lie in the band."""
        return self.positive.contains(model.positive) and self.negative.contains(model.negative)

    def corners(self) -> tuple[FrictionModel, ...]:
        """The models at the corners of the box over its free parameters (2^k of them; members
        with Fs < Fc skipped)."""
        import itertools

        per_side = []
        for b in self.branches:
            free = b.free
            out = []
            for ends in itertools.product((0, 1), repeat=len(free)):
                vals = {p: b.intervals[p][e] for p, e in zip(free, ends, strict=True)}
                if vals.get("Fs", b.nominal.Fs) >= vals.get("Fc", b.nominal.Fc):
                    out.append(b.branch(**vals))
            per_side.append(out)
        return tuple(FrictionModel.asymmetric(p, n) for p in per_side[0] for n in per_side[1])

    def sample(self, count: int, *, seed: int = 0) -> tuple[FrictionModel, ...]:
        """``count`` models uniform in the box (rejecting Fs < Fc); draw ``i`` uses
        ``numpy.random.default_rng([seed, i])``."""
        out = []
        for i in range(count):
            rng = np.random.default_rng([seed, i])
            branches = []
            for b in self.branches:
                while True:
                    vals = {p: float(rng.uniform(*b.intervals[p])) for p in b.free}
                    if vals.get("Fs", b.nominal.Fs) >= vals.get("Fc", b.nominal.Fc):
                        break
                branches.append(b.branch(**vals))
            out.append(FrictionModel.asymmetric(*branches))
        return tuple(out)

    def lines(self) -> list[str]:
        """The band in the synthesis summary."""
        head = [f"  band         {self.rule}"]
        for b, label in ((self.positive, "v > 0"), (self.negative, "v < 0")):
            cells = []
            for p in PARAMETERS:
                lo, hi = b.intervals[p]
                cells.append(f"{p} {lo:.4g}" if lo == hi else f"{p} [{lo:.4g}, {hi:.4g}]")
            head.append(f"    {label}      " + "  ".join(cells))
        return head

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON: the rule, the intervals per branch, the plant's J and viscous_in_A."""
        return {
            "rule": self.rule,
            "coverage": self.coverage,
            "spread": self.spread,
            "free_parameters": self.free_count,
            "inertia": self.inertia,
            "viscous_in_A": self.viscous_in_A,
            "source": self.source,
            "positive": self.positive.to_dict(),
            "negative": self.negative.to_dict(),
            "units": dict(UNITS) if self.units == "rotary" else units_of(self.units).friction_parameters(),
            **({} if self.units == "rotary" else {"unit_system": self.units}),
        }


def _stderr(d: Mapping[str, Any], side: str, p: str) -> float:
    """The standard error of ``p`` (0: fixed or on a bound, no interval)."""
    se = d.get("stderr", {}).get(p) if isinstance(d.get("stderr"), Mapping) else None
    if se is None or (isinstance(se, float) and math.isnan(se)):
        return 0.0
    if se == "inf" or (isinstance(se, (int, float)) and math.isinf(se)):
        raise DataError(
            f"the fit does not determine {p} of the {side} branch (infinite standard error): it has no "
            "band; identify it with more data, or give the band by a relative spread instead"
        )
    return as_positive(f"{side}.stderr.{p}", se, allow_zero=True)


def _interval(p: str, value: float, half: float) -> tuple[float, float]:
    lo, hi = value - half, value + half
    if p == "Fc":
        lo = max(lo, 0.0)
    if p == "delta":
        lo = max(lo, 1.0)
    return lo, max(hi, lo)


def band_from_fit(
    fit: Any, *, coverage: float | None = None, spread: float | None = None, inertia: float | None = None
) -> FrictionBand:
    """The band of friction models a fit supports.

    Parameters
    ----------
    fit : Mapping or FrictionFit
        The JSON object of ``frictobs fit --json`` (or a :class:`FrictionFit`).
    coverage : float, optional
        Per-parameter level in (0, 1): ``estimate +- z(coverage) stderr`` (default 0.95 when
        ``spread`` is not given).
    spread : float, optional
        Relative half-width in (0, 1): ``estimate (1 +- spread)``; delta only when the fit
        estimated it (``"delta": "free"``).
    inertia : float, optional
        J of the arm [kg m^2/rad]; default the fit file's ``inertia`` (0.026 of section V.A for a
        file without the key; a fit made without ``--inertia`` is refused).

    Raises
    ------
    InputError
        Not a fit JSON object; both or a bad ``coverage`` / ``spread``.
    DataError
        A parameter without a finite standard error, or a band reaching vs <= 0 or Fs < Fc.
    """
    if hasattr(fit, "to_dict") and not isinstance(fit, Mapping):
        fit = fit.to_dict()
    fit_laws(fit, what="fit")  # the structure, with its clear messages
    if coverage is not None and spread is not None:
        raise InputError("give a band by coverage or by spread, not both")
    if spread is None:
        coverage = 0.95 if coverage is None else coverage
        coverage = as_finite("coverage", coverage)
        if not 0 < coverage < 1:
            raise InputError(f"coverage must be a level in (0, 1), e.g. 0.95; received {coverage!r}")
        z = NormalDist().inv_cdf(0.5 + 0.5 * float(coverage))
    elif not 0 < as_finite("spread", spread) < 1:
        raise InputError(f"spread must be a relative half-width in (0, 1), e.g. 0.05; received {spread!r}")
    delta_free = fit.get("delta") == "free"
    system = as_units_name(fit.get("unit_system", "rotary"), what="the fit's unit_system")
    unit = units_of(system)
    branches = []
    for side in SIDES:
        d = fit[side]
        form = d.get("form", "exp")
        values = {p: float(d[p]) for p in PARAMETERS}
        intervals = {}
        for p in PARAMETERS:
            if spread is not None:
                half = 0.0 if (p == "delta" and not delta_free) else abs(values[p]) * spread
            else:
                half = z * _stderr(d, side, p)
            intervals[p] = _interval(p, values[p], half)
        if intervals["vs"][0] <= 0:
            raise DataError(
                f"the band of the {side} branch reaches vs = {intervals['vs'][0]:.3g} <= 0 {unit.velocity}: "
                "the fit "
                "does not bound the Stribeck velocity away from 0; lower the coverage or the spread"
            )
        for end in (0, 1):
            if intervals["Fs"][end] < intervals["Fc"][end]:
                which = ("lo", "hi")[end]
                raise DataError(
                    f"the band of the {side} branch has Fs {which} = {intervals['Fs'][end]:.4g} below "
                    f"Fc {which} = {intervals['Fc'][end]:.4g} {unit.force}: the Stribeck drop is not "
                    "resolved at this coverage or spread; lower it"
                )
        nominal = StribeckBranch(Fs=values["Fs"], Fc=values["Fc"], vs=values["vs"], delta=values["delta"],
                                 Fv=values["Fv"], form=form)  # fmt: skip
        branches.append(BranchBand(side=side, form=form, nominal=nominal, intervals=intervals))
    paper = ARM_INERTIA if system == "rotary" else None  # a linear axis has no default mass
    J = inertia if inertia is not None else fit.get("inertia", paper)
    if J is None and system != "rotary":
        raise InputError(
            "the fit of a linear axis has no mass M (it was fitted without one, and none is assumed): fit "
            "again with the axis's moving mass given (`inertia` = M [kg])"
        )
    if J is None:  # a fit made without --inertia: the band's plant has no J (none is assumed)
        raise InputError(
            "the fit has no inertia J (it was fitted without one, and none is assumed): fit again with "
            "the axis's inertia given (J of the arm of eq. 27 [kg m^2/rad])"
        )
    J = as_positive("inertia J [kg m^2/rad]" if system == "rotary" else f"mass M [{unit.inertia}]", J)
    if spread is not None:
        rule = f"+-{100 * spread:g} % on each parameter of the fit (a stated tolerance, no probability)"
    else:
        k = sum(1 for b in branches for p in PARAMETERS if b.intervals[p][1] > b.intervals[p][0])
        joint = max(0.0, 1.0 - k * (1.0 - coverage))
        rule = (
            f"{100 * coverage:g} % interval of each parameter (estimate +- {z:.3g} standard errors); "
            f"jointly >= {100 * joint:.3g} % for the {k} free parameters (Bonferroni)"
        )
    fv_A = min(branches[0].nominal.Fv, branches[1].nominal.Fv)
    return FrictionBand(positive=branches[0], negative=branches[1], rule=rule,
                        coverage=None if spread is not None else float(coverage),
                        spread=None if spread is None else float(spread), inertia=float(J),
                        viscous_in_A=fv_A, source=str(fit.get("source", "fit")), units=system)  # fmt: skip
