"""Results of the fit of eq. (31): one :class:`BranchFit` per sign of velocity, and the whole
:class:`FrictionFit` with lambda, the plant of eq. (27), serialisation and Monte Carlo draws.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from frictobs.errors import InputError
from frictobs.identification.model import PARAMETERS, UNITS
from frictobs.identification.uncertainty import quad
from frictobs.model.friction import FrictionModel, StribeckBranch
from frictobs.model.paper import ARM_INERTIA
from frictobs.model.plant import Plant, rotating_arm
from frictobs.model.units import Units, units_of

if TYPE_CHECKING:  # pragma: no cover
    pass

__all__ = ["BranchFit", "FrictionFit"]


@dataclass(frozen=True, eq=False)
class BranchFit:
    """Fit of eq. (31) for one sign of velocity (eq. 29 for v < 0, eq. 30 for v > 0).

    Attributes
    ----------
    side : {"positive", "negative"}
        Sign of velocity of this branch.
    branch : StribeckBranch
        Fitted magnitude g(|v|) with the *full* viscous coefficient Fv.
    stderr : Mapping[str, float]
        Standard error of ``Fs`` [N m], ``Fc`` [N m], ``vs`` [rad/s], ``Fv`` [N m s/rad] and
        ``delta`` [-]; NaN for a fixed or bound-active parameter, inf for one the data do
        not determine.
    ci : Mapping[str, tuple[float, float]]
        Confidence interval of each parameter (level ``FrictionFit.confidence``); NaN where
        ``stderr`` is not finite.
    covariance : ndarray
        (5, 5) covariance of ``(Fs, Fc, vs, Fv, delta)`` in that order (:data:`PARAMETERS`;
        zero rows for parameters without standard error, inf for undetermined ones),
        read-only.
    fixed : tuple of str
        Parameters held fixed (``delta`` unless free).
    at_bound : tuple of str
        Parameters that ended on a bound (``Fc`` at 0, ``Fs`` at ``Fc``, ``vs``, ``delta``).
    n : int
        Number of data points of this sign.
    dof : int
        Residual degrees of freedom, n minus the number of estimated parameters.
    rms : float
        Root-mean-square residual over all points of this sign [N m].
    sigma : float
        Residual scale used for the standard errors [N m] (sqrt(RSS/dof) for the linear
        loss, Huber's M-estimator scale for the robust ones).
    f_scale : float or None
        Soft margin between inliers and outliers of the robust loss [N m]; None if linear.
    sector_constant : float
        Closed-form slope bound of this branch (eq. 6/7 plus Fv) [N m s/rad].
    sector_constant_se : float
        Its delta-method standard error [N m s/rad].
    residuals : ndarray
        Measured minus fitted torque at each point of this sign [N m], read-only.
    nfev : int
        Residual evaluations of the solver.
    signal : float
        RMS of the measured magnitudes sign(v) torque of this sign [N m] (the scale that
        ``sigma`` is judged against).
    """

    side: str
    branch: StribeckBranch
    stderr: Mapping[str, float]
    ci: Mapping[str, tuple[float, float]]
    covariance: np.ndarray
    fixed: tuple[str, ...]
    at_bound: tuple[str, ...]
    n: int
    dof: int
    rms: float
    sigma: float
    f_scale: float | None
    sector_constant: float
    sector_constant_se: float
    residuals: np.ndarray = field(repr=False)
    nfev: int = 0
    signal: float = math.nan
    # Covariance of the internal parameters (Fc, dF, vs, Fv, delta) and the delta-method
    # gradient of sector_constant with respect to them (zero for parameters without se).
    _internal_cov: np.ndarray = field(default=None, repr=False)  # type: ignore[assignment]
    _lambda_grad: np.ndarray = field(default=None, repr=False)  # type: ignore[assignment]

    def value(self, name: str) -> float:
        """Fitted value of ``Fs``, ``Fc``, ``vs``, ``Fv`` or ``delta``."""
        if name not in PARAMETERS:
            raise InputError(f"unknown parameter {name!r}; known: {list(PARAMETERS)}")
        return float(getattr(self.branch, name))

    @property
    def drop(self) -> tuple[float, float]:
        """The Stribeck drop Fs - Fc and its standard error [N m] (NaN if not estimated)."""
        var = float(self._internal_cov[1, 1])
        se = math.sqrt(var) if var > 0 else (math.inf if math.isinf(var) else math.nan)
        return self.branch.Fs - self.branch.Fc, se

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description: values, ``stderr``, ``ci``, ``covariance`` and quality figures."""
        out: dict[str, Any] = {p: self.value(p) for p in PARAMETERS}
        out["form"] = self.branch.form
        out["stderr"] = dict(self.stderr)
        out["ci"] = {p: list(v) for p, v in self.ci.items()}
        out["covariance"] = {"parameters": list(PARAMETERS), "matrix": self.covariance.tolist()}
        out.update(
            fixed=list(self.fixed),
            at_bound=list(self.at_bound),
            n=self.n,
            dof=self.dof,
            rms=self.rms,
            sigma=self.sigma,
            signal=self.signal,
            f_scale=self.f_scale,
            **{"lambda": self.sector_constant, "lambda_stderr": self.sector_constant_se},
        )
        return out


@dataclass(frozen=True, eq=False)
class FrictionFit:
    """Result of :func:`~frictobs.identification.fit_friction`: eq. (28)-(30) and its quality.

    Attributes
    ----------
    positive, negative : BranchFit
        Fits for v > 0 (eq. 30) and v < 0 (eq. 29).
    form : {"exp", "rational"}
        Stribeck shape, eq. (3) or eq. (4).
    loss : {"linear", "soft_l1", "huber"}
        Loss of the least-squares problem (linear = eq. 31 as printed).
    free_delta : bool
        Whether delta was estimated (in [1, max_delta]) or held fixed.
    confidence : float
        Level of the confidence intervals [-].
    sector_constant : float
        lambda of eq. (5) of :attr:`model` (full viscous terms), min over both branches
        (the jump at v = 0 is non-negative) [N m s/rad].
    sector_constant_se : float
        Delta-method standard error of ``sector_constant`` (of the active branch) [N m s/rad].
    velocity, torque : ndarray
        The data used, rows with v = 0 removed [rad/s], [N m] (read-only).
    n_zero_dropped : int
        Rows with velocity exactly 0 that were dropped (they carry no sign information).
    source : str
        Label of the data (file name).
    warnings : tuple of str
        Findings a user should act on (parameters on bounds, parameters or lambda not
        identified by the data, residuals comparable to the signal).
    identifiable : bool
        False when the data do not determine the model well enough to design with it
        (see :func:`~frictobs.identification.quality.assess`); the warnings say why.
    model_choice : ModelChoice or None
        The lack-of-fit test of a fixed delta (``delta="auto"``, :mod:`.modelchoice`): its
        F statistics, p-values, the chosen model and lambda's interval with the model choice.
    outliers : tuple of Outlier
        Points whose residual lies beyond 5 robust SD (:mod:`.outliers`; linear loss only).
    robust_refit : dict or None
        When there are outliers: lambda [N m s/rad], its standard error and Fs, Fc per branch
        [N m] of the same model refitted with ``loss="soft_l1"``.
    units : {"rotary", "linear"}
        The system of units of the data (:mod:`frictobs.model.units`); the bracketed units
        above are the rotary ones (linear: m/s, N, N s/m).
    """

    positive: BranchFit
    negative: BranchFit
    form: str
    loss: str
    free_delta: bool
    confidence: float
    sector_constant: float
    sector_constant_se: float
    velocity: np.ndarray = field(repr=False)
    torque: np.ndarray = field(repr=False)
    n_zero_dropped: int = 0
    source: str = "data"
    warnings: tuple[str, ...] = ()
    identifiable: bool = True
    model_choice: Any = None
    outliers: tuple = ()
    robust_refit: Mapping[str, Any] | None = None
    units: str = "rotary"

    @property
    def unit(self) -> Units:
        """The unit strings of the fit's quantities."""
        return units_of(self.units)

    @property
    def _source_name(self) -> str:
        return " ".join(Path(self.source).name.split())

    @property
    def branches(self) -> tuple[BranchFit, BranchFit]:
        """(positive, negative)."""
        return self.positive, self.negative

    @property
    def model(self) -> FrictionModel:
        """Fitted friction with each branch's full viscous coefficient (like ``TABLE_I``)."""
        return FrictionModel.asymmetric(self.positive.branch, self.negative.branch)

    @property
    def active_side(self) -> str:
        """The branch whose slope bound is lambda: ``"positive"`` or ``"negative"``."""
        return "positive" if self.positive.sector_constant <= self.negative.sector_constant else "negative"

    @property
    def viscous_in_A(self) -> float:
        """min(Fv+, Fv-), the viscous coefficient :meth:`plant` puts into A [N m s/rad]."""
        return min(self.positive.branch.Fv, self.negative.branch.Fv)

    @property
    def plant_sector_constant(self) -> tuple[float, float]:
        """(lambda, standard error) of the friction element of :meth:`plant` [N m s/rad].

        The plant keeps min(Fv+, Fv-) in A, so its friction element has
        lambda_plant = lambda - min(Fv+, Fv-); this is the lambda that synthesis uses.
        """
        fv_side = "positive" if self.positive.branch.Fv <= self.negative.branch.Fv else "negative"
        var = 0.0
        for b in self.branches:
            g = np.zeros(5)
            if b.side == self.active_side:
                g += b._lambda_grad
            if b.side == fv_side:
                g[3] -= 1.0
            var += quad(g, b._internal_cov)
        return self.sector_constant - self.viscous_in_A, math.sqrt(var)

    def sector_constant_ci(self, *, model_choice: bool = True) -> tuple[float, float]:
        """Confidence interval of lambda (normal approximation, level ``confidence``).

        With a :attr:`model_choice` (``delta="auto"``) and ``model_choice`` True, the interval
        with the model choice (:mod:`.modelchoice`: the hull of both models' intervals when
        the fixed delta is kept, the free model's when it is rejected).
        """
        from scipy.stats import norm

        if model_choice and self.model_choice is not None:
            lo, hi = self.model_choice.lambda_ci
            return float(lo), float(hi)
        h = float(norm.ppf(0.5 + 0.5 * self.confidence)) * self.sector_constant_se
        return self.sector_constant - h, self.sector_constant + h

    def _inertia(self, inertia: float | None) -> float:
        """``inertia``, or the paper's J for a rotary fit; a linear axis has no default mass."""
        if inertia is not None:
            return inertia
        if self.units != "rotary":
            raise InputError(
                "a plant of a linear axis needs its moving mass: give `inertia` = M [kg] (the paper's "
                "J = 0.026 kg m^2 is the arm's, not a mass)"
            )
        return ARM_INERTIA

    def plant(self, *, inertia: float | None = None, name: str | None = None) -> Plant:
        """The arm of eq. (27) with this friction (min(Fv+, Fv-) in A, the rest in g+/g-), in
        the fit's units (a linear axis: the same equations with a mass M [kg]).

        Parameters
        ----------
        inertia : float, optional
            J [kg m^2/rad] (linear: M [kg]); default the paper's 0.026 for a rotary fit (a linear
            one has no default: an :class:`~frictobs.errors.InputError`).
        name : str, optional
            Name of the plant; default "1-DOF rotating arm (eq. 27), friction fitted ...".
        """
        p = rotating_arm(inertia=self._inertia(inertia), friction=self.model)
        what = "1-DOF rotating arm (eq. 27)" if self.units == "rotary" else "linear axis (eq. 27 with a mass)"
        return Plant(
            A=p.A,
            B=p.B,
            C=p.C,
            E=p.E,
            friction=p.friction,
            name=name if name is not None else f"{what}, friction fitted by eq. 31 from {self._source_name}",
            units=self.units,
        )

    def plant_toml(self, *, inertia: float | None = None, name: str | None = None) -> str:
        """:meth:`plant` as a plant file (``frictobs synthesize --plant``), with a comment header."""
        inertia = self._inertia(inertia)
        lam, se = self.sector_constant, self.sector_constant_se
        lam_p, se_p = self.plant_sector_constant
        u = self.unit
        mass = f"J = {inertia} kg m^2/rad" if self.units == "rotary" else f"M = {inertia} {u.inertia}"
        head = (
            f"# Friction fitted by frictobs fit (eq. 31) from {self._source_name}: "
            f"form {self.form}, loss {self.loss}, {mass}.\n"
            f"# lambda of the full friction = {lam:.6g} +/- {se:.2g} {u.viscous}; "
            f"of the friction element below (min Fv in A) = {lam_p:.6g} +/- {se_p:.2g}.\n"
        )
        if not self.identifiable:
            head += "# WARNING: the data do not identify this model (see frictobs fit's warnings).\n"
        if self.model_choice is not None:
            lo, hi = self.sector_constant_ci()
            head += f"# lambda with the model choice of delta: [{lo:.6g}, {hi:.6g}] {u.viscous}.\n"
        return head + self.plant(inertia=inertia, name=name).to_toml()

    def predict(self, velocity: Any) -> np.ndarray:
        """Fitted friction torque F(v) at velocities v != 0 [N m] (0 where v == 0)."""
        return self.model.force(np.asarray(velocity, dtype=float))

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description (``frictobs fit --json``).

        Each branch holds its estimates, standard errors, intervals and its covariance
        ``{"parameters": ["Fs", "Fc", "vs", "Fv", "delta"], "matrix": [[...]]}``;
        :func:`~frictobs.identification.draw_frictions` draws models from this dict.
        """
        lo, hi = self.sector_constant_ci()
        lam_p, se_p = self.plant_sector_constant
        mc = self.model_choice
        return {
            "source": self.source,
            "form": self.form,
            "loss": self.loss,
            "delta": "free" if self.free_delta else "fixed",
            "confidence": self.confidence,
            "n_points": int(self.velocity.size),
            "n_zero_dropped": self.n_zero_dropped,
            "positive": self.positive.to_dict(),
            "negative": self.negative.to_dict(),
            "lambda": self.sector_constant,
            "lambda_stderr": self.sector_constant_se,
            "lambda_ci": [lo, hi],
            "lambda_side": self.active_side,
            "viscous_in_A": self.viscous_in_A,
            "lambda_plant": lam_p,
            "lambda_plant_stderr": se_p,
            "units": dict(UNITS) if self.units == "rotary" else self.unit.friction_parameters(),
            **({} if self.units == "rotary" else {"unit_system": self.units}),
            "identifiable": self.identifiable,
            "warnings": list(self.warnings),
            "lambda_ci_model": list(self.sector_constant_ci(model_choice=False)),
            "model_choice": None if mc is None else mc.to_dict(),
            "outliers": [o.to_dict() for o in self.outliers],
            "robust_refit": None if self.robust_refit is None else dict(self.robust_refit),
        }

    def draw(self, count: int, *, seed: int = 0) -> tuple[FrictionModel, ...]:
        """``count`` friction models drawn from the estimates and their covariance.

        See :func:`~frictobs.identification.draw_frictions` (the same draws as from
        ``fit.to_dict()``, the JSON of ``frictobs fit --json``).
        """
        from frictobs.identification.draw import draw_frictions

        return draw_frictions(self.to_dict(), count, seed=seed)
