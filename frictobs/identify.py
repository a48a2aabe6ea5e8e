"""Friction identification from constant-velocity experiments (eq. 31).

Section V.A of the paper holds the arm at a series of constant velocities v_k, takes the
average input torque u(v_k) as the friction torque, and fits the asymmetric Stribeck model
of eq. (28)-(30) with viscous friction by least squares,

    min_theta  sum_k [u(v_k) - (g(v_k, theta_s) + Fv v_k)]**2,        (eq. 31)

with theta_s = [delta, Fs, Fc, vs] and one parameter set per sign of velocity. The two signs
share no parameter, so eq. (31) splits into one independent problem per branch; each is
solved here by :func:`scipy.optimize.least_squares` with an analytic Jacobian and bounds.

Parametrisation and bounds (per branch)
---------------------------------------
The magnitude ``g(|v|) = Fc + dF s(|v| / vs) + Fv |v|`` is fitted in the parameters
``(Fc, dF, vs, Fv, delta)`` with ``Fs = Fc + dF``, so ``Fs >= Fc >= 0`` is the box
``Fc >= 0, dF >= 0``; ``vs`` lies in ``[1e-2 min|v|, 1e2 max|v|]``; ``Fv`` is free;
``delta`` is fixed (default 1, as in Table I) or free in ``[1, max_delta]``, because
Assumption 1 (eq. 5) fails for ``delta < 1`` whenever ``Fs > Fc`` (eq. 6-8). ``s`` is the
exponential shape of eq. (3) (``form="exp"``) or the rational one of eq. (4).

Uncertainty
-----------
Standard errors come from the Jacobian J of the residuals at the solution,
``cov = sigma2 (J'J)^-1``, mapped to ``(Fs, Fc, vs, Fv, delta)`` by the linear map
``Fs = Fc + dF``. For the linear loss ``sigma2 = RSS / (n - p)``. For the robust losses
(``soft_l1``, ``huber``) the M-estimator covariance of Huber (1981, section 7.6) is used,

    cov = K**2 [sum psi(r)**2 / (n - p)] / [mean psi'(r)]**2 (J'J)^-1,
    K = 1 + (p / n) var(psi') / mean(psi')**2,

with psi the derivative of the loss in torque units; it reduces to the linear formula for
the linear loss. Confidence intervals are ``estimate +/- t(n - p) se``. A parameter that is
fixed, that ends on a bound (least_squares' active set), or that is not identifiable
(``vs`` and ``delta`` of a branch without Stribeck drop) has no standard error (NaN); the
covariance of the others is conditional on it. The sector constant lambda (eq. 5) is the
closed form of eq. (6)/(7) plus the viscous term, per branch; its standard error follows by
the delta method, ``var = g' cov g`` with the analytic gradient g of the closed form.

References
----------
P. J. Huber, *Robust Statistics*, Wiley, 1981, section 7.6 (covariance of M-estimators).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ._validate import as_finite, as_positive
from .errors import AssumptionError, DataError, InputError
from .friction import FrictionModel, StribeckBranch, rho_exponential, sigma_rational
from .frictiondata import FrictionData, read_friction_csv, synthetic_experiment, write_friction_csv
from .plant import ARM_INERTIA, Plant, rotating_arm

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = [
    "PARAMETERS",
    "UNITS",
    "BranchFit",
    "FrictionData",
    "FrictionFit",
    "fit_friction",
    "read_friction_csv",
    "shape_factor",
    "shape_factor_derivative",
    "synthetic_experiment",
    "write_friction_csv",
]

Form = Literal["exp", "rational"]
Loss = Literal["linear", "soft_l1", "huber"]
_FORMS = ("exp", "rational")
_LOSSES = ("linear", "soft_l1", "huber")

#: Reported parameters of a branch, in this order, with their units.
PARAMETERS: tuple[str, ...] = ("Fs", "Fc", "vs", "Fv", "delta")
UNITS: Mapping[str, str] = MappingProxyType(
    {"Fs": "N m", "Fc": "N m", "vs": "rad/s", "Fv": "N m s/rad", "delta": "-", "lambda": "N m s/rad"}
)
# Internal parameters of a branch: Fs = Fc + dF.
_INTERNAL = ("Fc", "dF", "vs", "Fv", "delta")
# Fs = Fc + dF: rows = reported (Fs, Fc, vs, Fv, delta), columns = internal.
_TO_REPORTED = np.array(
    [
        [1.0, 1.0, 0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0],
    ]
)
# Huber's tuning constant (95 % efficiency at the normal); f_scale = this times sigma.
_HUBER_C = 1.345
# 1.4826 MAD estimates the standard deviation of normal noise.
_MAD_TO_SIGMA = 1.4826


# -- model pieces ----------------------------------------------------------------------------
def _shape(u: np.ndarray, delta: float, form: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """s(u), ds/du and ds/ddelta of eq. (3) or (4) for u > 0."""
    ud = np.power(u, delta)
    lnu = np.log(u)
    if form == "exp":
        s = np.exp(-ud)
        ds_du = -delta * np.power(u, delta - 1.0) * s
        ds_dd = -ud * lnu * s
    else:
        s = 1.0 / (1.0 + ud)
        ds_du = -delta * np.power(u, delta - 1.0) * s**2
        ds_dd = -ud * lnu * s**2
    return s, ds_du, ds_dd


def _magnitude(theta: np.ndarray, speed: np.ndarray, form: str) -> np.ndarray:
    Fc, dF, vs, Fv, delta = theta
    return Fc + dF * _shape(speed / vs, delta, form)[0] + Fv * speed


def _jacobian(theta: np.ndarray, speed: np.ndarray, form: str) -> np.ndarray:
    """d g(|v|) / d(Fc, dF, vs, Fv, delta), shape (n, 5)."""
    _, dF, vs, _, delta = theta
    u = speed / vs
    s, ds_du, ds_dd = _shape(u, delta, form)
    return np.column_stack([np.ones_like(speed), s, -dF * ds_du * u / vs, speed, dF * ds_dd])


def shape_factor(delta: float, form: Form = "exp") -> float:
    """Largest slope of the Stribeck shape, rho of eq. (6) or sigma of eq. (7), delta >= 1.

    The branch slope bound is ``-factor (Fs - Fc) / vs + Fv``.
    """
    return rho_exponential(delta) if form == "exp" else sigma_rational(delta)


def shape_factor_derivative(delta: float, form: Form = "exp") -> float:
    """d(shape factor)/d(delta) for delta > 1 (unbounded as delta -> 1+).

    Both closed forms satisfy ``d ln(factor) / d delta = 1/delta + ln(w) / delta**2`` with
    ``w = (delta - 1)/delta`` for eq. (6) and ``w = (delta - 1)/(delta + 1)`` for eq. (7).
    """
    if delta <= 1:
        return -math.inf
    w = (delta - 1.0) / delta if form == "exp" else (delta - 1.0) / (delta + 1.0)
    return shape_factor(delta, form) * (1.0 / delta + math.log(w) / delta**2)


def _lambda_gradient(theta: np.ndarray, form: str, with_delta: bool) -> np.ndarray:
    """Gradient of -factor(delta) dF / vs + Fv with respect to (Fc, dF, vs, Fv, delta)."""
    _, dF, vs, _, delta = theta
    c = shape_factor(delta, form)
    dc = shape_factor_derivative(delta, form) if with_delta else 0.0
    return np.array([0.0, -c / vs, c * dF / vs**2, 1.0, -dc * dF / vs if with_delta else 0.0])


def _loss_derivatives(loss: str, r: np.ndarray, c: float) -> tuple[np.ndarray, np.ndarray]:
    """psi(r) and psi'(r) of the loss 0.5 c**2 rho((r/c)**2) used by least_squares."""
    if loss == "linear":
        return r.copy(), np.ones_like(r)
    z = (r / c) ** 2
    if loss == "soft_l1":
        d1 = 1.0 / np.sqrt(1.0 + z)
        d2 = -0.5 * (1.0 + z) ** -1.5
    else:  # huber
        inside = z <= 1.0
        zs = np.where(inside, 1.0, z)
        d1 = np.where(inside, 1.0, zs**-0.5)
        d2 = np.where(inside, 0.0, -0.5 * zs**-1.5)
    return r * d1, d1 + 2.0 * z * d2


# -- results ---------------------------------------------------------------------------------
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
        ``delta`` [-]; NaN for a fixed, bound-active or unidentifiable parameter.
    ci : Mapping[str, tuple[float, float]]
        Confidence interval of each parameter (level ``FrictionFit.confidence``); NaN where
        ``stderr`` is NaN.
    covariance : ndarray
        (5, 5) covariance of ``(Fs, Fc, vs, Fv, delta)`` (zero rows for parameters without
        standard error), read-only.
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
    # Covariance of the internal parameters (Fc, dF, vs, Fv, delta) and the delta-method
    # gradient of sector_constant with respect to them (zero for parameters without se).
    _internal_cov: np.ndarray = field(default=None, repr=False)  # type: ignore[assignment]
    _lambda_grad: np.ndarray = field(default=None, repr=False)  # type: ignore[assignment]

    def value(self, name: str) -> float:
        """Fitted value of ``Fs``, ``Fc``, ``vs``, ``Fv`` or ``delta``."""
        if name not in PARAMETERS:
            raise InputError(f"unknown parameter {name!r}; known: {list(PARAMETERS)}")
        return float(getattr(self.branch, name))

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description: values, ``stderr``, ``ci`` and quality figures."""
        out: dict[str, Any] = {p: self.value(p) for p in PARAMETERS}
        out["form"] = self.branch.form
        out["stderr"] = dict(self.stderr)
        out["ci"] = {p: list(v) for p, v in self.ci.items()}
        out.update(
            fixed=list(self.fixed),
            at_bound=list(self.at_bound),
            n=self.n,
            dof=self.dof,
            rms=self.rms,
            sigma=self.sigma,
            f_scale=self.f_scale,
            **{"lambda": self.sector_constant, "lambda_stderr": self.sector_constant_se},
        )
        return out


@dataclass(frozen=True, eq=False)
class FrictionFit:
    """Result of :func:`fit_friction`: the asymmetric model of eq. (28)-(30) and its quality.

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
        Findings a user should act on (parameters on bounds, unidentifiable parameters).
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

    @property
    def _source_name(self) -> str:
        return " ".join(Path(self.source).name.split())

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
        sides = {"positive": self.positive, "negative": self.negative}
        fv_side = "positive" if self.positive.branch.Fv <= self.negative.branch.Fv else "negative"
        var = 0.0
        for name, b in sides.items():
            g = np.zeros(5)
            if name == self.active_side:
                g += b._lambda_grad
            if name == fv_side:
                g[3] -= 1.0
            var += _quad(g, b._internal_cov)
        return self.sector_constant - self.viscous_in_A, math.sqrt(var)

    def sector_constant_ci(self) -> tuple[float, float]:
        """Confidence interval of lambda (normal approximation, level ``confidence``)."""
        from scipy.stats import norm

        h = float(norm.ppf(0.5 + 0.5 * self.confidence)) * self.sector_constant_se
        return self.sector_constant - h, self.sector_constant + h

    def plant(self, *, inertia: float = ARM_INERTIA) -> Plant:
        """The arm of eq. (27) with this friction (min(Fv+, Fv-) in A, the rest in g+/g-).

        Parameters
        ----------
        inertia : float
            J [kg m^2/rad]; default the paper's 0.026.
        """
        p = rotating_arm(inertia=inertia, friction=self.model)
        return Plant(
            A=p.A,
            B=p.B,
            C=p.C,
            E=p.E,
            friction=p.friction,
            name=f"1-DOF rotating arm (eq. 27), friction fitted by eq. 31 from {self._source_name}",
        )

    def plant_toml(self, *, inertia: float = ARM_INERTIA) -> str:
        """:meth:`plant` as a plant file (``frictobs synthesize --plant``), with a comment header."""
        lam, se = self.sector_constant, self.sector_constant_se
        lam_p, se_p = self.plant_sector_constant
        head = (
            f"# Friction fitted by frictobs fit (eq. 31) from {self._source_name}: "
            f"form {self.form}, loss {self.loss}, J = {inertia} kg m^2/rad.\n"
            f"# lambda of the full friction = {lam:.6g} +/- {se:.2g} N m s/rad; "
            f"of the friction element below (min Fv in A) = {lam_p:.6g} +/- {se_p:.2g}.\n"
        )
        return head + self.plant(inertia=inertia).to_toml()

    def predict(self, velocity: Any) -> np.ndarray:
        """Fitted friction torque F(v) at velocities v != 0 [N m] (0 where v == 0)."""
        return self.model.force(np.asarray(velocity, dtype=float))

    def to_dict(self) -> dict[str, Any]:
        """Plain-JSON description (``frictobs fit --json``)."""
        lo, hi = self.sector_constant_ci()
        lam_p, se_p = self.plant_sector_constant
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
            "units": dict(UNITS),
            "warnings": list(self.warnings),
        }

    def plot(self, path: str | Path | None = None) -> Figure:
        """Data and fitted curve like the paper's Fig. 3, with residuals; saved if ``path``."""
        from ._fitplot import plot_fit

        return plot_fit(self, path=path)


def _quad(g: np.ndarray, cov: np.ndarray) -> float:
    """g' cov g, with 0 * inf treated as 0 (a zero gradient entry ignores that parameter)."""
    idx = np.flatnonzero(g)
    if idx.size == 0:
        return 0.0
    sub = cov[np.ix_(idx, idx)]
    return float(g[idx] @ sub @ g[idx])


# -- fitting ---------------------------------------------------------------------------------
def _check_options(
    form: str, delta: float | str, loss: str, f_scale: float | None, confidence: float, max_delta: float
) -> tuple[bool, float]:
    if form not in _FORMS:
        raise InputError(f"form must be one of {list(_FORMS)}, received {form!r}")
    if loss not in _LOSSES:
        raise InputError(f"loss must be one of {list(_LOSSES)}, received {loss!r}")
    if f_scale is not None:
        as_positive("f_scale", f_scale)
    c = as_finite("confidence", confidence)
    if not 0 < c < 1:
        raise InputError(f"confidence must lie in (0, 1), received {confidence}")
    as_finite("max_delta", max_delta)
    if max_delta <= 1:
        raise InputError(f"max_delta must exceed 1, received {max_delta}")
    if delta == "free":
        return True, 1.0
    if isinstance(delta, str):
        raise InputError(f"delta must be a number >= 1 or 'free', received {delta!r}")
    d = as_positive("delta", delta)
    if d < 1:
        raise AssumptionError(
            f"delta = {d} < 1 gives an unbounded negative slope at v = 0, which violates "
            "Assumption 1 (eq. 5, cf. eq. 8); fix delta >= 1 or let it be fitted ('free')"
        )
    return False, d


def _split(velocity: Any, torque: Any) -> tuple[np.ndarray, np.ndarray, int]:
    try:
        v = np.asarray(velocity, dtype=float).ravel()
        t = np.asarray(torque, dtype=float).ravel()
    except (TypeError, ValueError) as exc:
        raise DataError(f"velocity and torque must be numbers ({exc})") from None
    if v.size != t.size:
        raise DataError(
            f"velocity has {v.size} entries but torque has {t.size}; need one torque per velocity"
        )
    for name, a in (("velocity", v), ("torque", t)):
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise DataError(
                f"{name} has {bad.size} non-finite value(s) (NaN or inf), first at row {bad[0] + 1} "
                f"({a[bad[0]]}); remove or re-measure those points"
            )
    zero = v == 0
    return v[~zero], t[~zero], int(zero.sum())


def _start(
    speed: np.ndarray,
    y: np.ndarray,
    form: str,
    deltas: tuple[float, ...],
    robust: bool,
    vs_bounds: tuple[float, float],
) -> np.ndarray:
    """Starting point: grid over (vs, delta), the linear parameters (Fc, dF, Fv) by regression.

    For fixed vs and delta, g is linear in (Fc, dF, Fv). With the linear loss they come from
    least squares and each grid point is scored by the residual sum of squares; with a
    robust loss from iteratively reweighted least squares with L1 weights (so that gross
    outliers do not steer the start), scored by the sum of absolute residuals.
    """
    from scipy.optimize import lsq_linear

    lo, hi = vs_bounds
    grid = np.geomspace(max(lo, speed.min() / 2), min(hi, speed.max() / 2), 41)
    box = ([0.0, 0.0, -np.inf], [np.inf, np.inf, np.inf])
    tiny = 1e-9 * max(float(np.abs(y).max()), 1e-12)

    def regress(X: np.ndarray, w: np.ndarray) -> np.ndarray:
        sw = np.sqrt(w)
        coef = np.linalg.lstsq(X * sw[:, None], y * sw, rcond=None)[0]
        if coef[0] < 0 or coef[1] < 0:
            coef = lsq_linear(X * sw[:, None], y * sw, bounds=box).x
        return coef

    best, best_score = None, math.inf
    for d in deltas:
        for vs in grid:
            X = np.column_stack([np.ones_like(speed), _shape(speed / vs, d, form)[0], speed])
            w = np.ones_like(y)
            coef = regress(X, w)
            for _ in range(8 if robust else 0):
                w = 1.0 / np.maximum(np.abs(X @ coef - y), tiny)
                coef = regress(X, w)
            r = X @ coef - y
            score = float(np.abs(r).sum()) if robust else float(r @ r)
            if score < best_score:
                best_score = score
                best = np.array([coef[0], coef[1], vs, coef[2], d])
    if best is None:
        raise DataError("no starting point for eq. (31): every grid point gave a non-finite residual")
    # Keep the start strictly inside the box: least_squares needs a feasible interior-ish x0.
    best[0] = max(best[0], 1e-6 * max(float(np.abs(y).max()), 1e-12))
    best[1] = max(best[1], 1e-3 * max(float(np.abs(y).max()), 1e-12))
    return best


def _robust_sigma(r: np.ndarray, floor: float) -> float:
    return max(_MAD_TO_SIGMA * float(np.median(np.abs(r - np.median(r)))), floor)


def _fit_branch(
    side: str,
    speed: np.ndarray,
    y: np.ndarray,
    *,
    form: str,
    free_delta: bool,
    delta: float,
    loss: str,
    f_scale: float | None,
    confidence: float,
    max_delta: float,
    warnings: list[str],
) -> BranchFit:
    """Solve eq. (31) for one branch: magnitudes ``y = sign(v) torque`` at speeds ``|v|``."""
    from scipy.optimize import least_squares
    from scipy.stats import t as student_t

    order = np.argsort(speed)
    speed, y = speed[order], y[order]
    n = speed.size
    vs_bounds = (1e-2 * float(speed.min()), 1e2 * float(speed.max()))
    lower = np.array([0.0, 0.0, vs_bounds[0], -np.inf, 1.0])
    upper = np.array([np.inf, np.inf, vs_bounds[1], np.inf, max_delta])
    free = np.array([True, True, True, True, free_delta])
    deltas = (1.0, 1.5, 2.0, 3.0, 5.0) if free_delta else (delta,)
    deltas = tuple(d for d in deltas if d <= max_delta)
    theta = _start(speed, y, form, deltas, loss != "linear", vs_bounds)
    fixed_delta = theta[4]

    def full(x: np.ndarray) -> np.ndarray:
        th = np.empty(5)
        th[free] = x
        th[~free] = fixed_delta
        return th

    def fun(x: np.ndarray) -> np.ndarray:
        return _magnitude(full(x), speed, form) - y

    def jac(x: np.ndarray) -> np.ndarray:
        return _jacobian(full(x), speed, form)[:, free]

    floor = 1e-9 * max(float(np.abs(y).max()), 1e-12)
    x = np.clip(theta[free], lower[free], upper[free])

    def solve(x0: np.ndarray, scale: float | None) -> Any:
        return least_squares(
            fun,
            x0,
            jac=jac,
            bounds=(lower[free], upper[free]),
            method="trf",
            loss=loss,
            f_scale=1.0 if scale is None else scale,
            x_scale="jac",
            ftol=1e-12,
            xtol=1e-12,
            gtol=1e-12,
            max_nfev=5000,
        )

    scale = f_scale
    if loss != "linear" and f_scale is None:
        # Auto scale: Huber's constant times a MAD estimate of the noise, from the start and
        # then refreshed once from the first robust fit.
        scale = _HUBER_C * _robust_sigma(fun(x), floor)
        first = solve(x, scale)
        x = first.x
        scale = _HUBER_C * _robust_sigma(fun(x), floor)
        nfev = int(first.nfev)
    else:
        nfev = 0
    res = solve(x, scale)
    x = res.x
    nfev += int(res.nfev)
    if res.status <= 0:
        raise DataError(
            f"{side} velocities: the least-squares fit of eq. (31) did not converge ({res.message}); "
            "check the data (sign convention, units) or try --loss soft_l1"
        )
    th = full(x)
    names_free = [p for p, f in zip(_INTERNAL, free, strict=True) if f]
    active = {p for p, a in zip(names_free, res.active_mask, strict=True) if a != 0}
    # Tolerance-based bound detection as well (trf may stop a hair inside a bound).
    for i, p in enumerate(_INTERNAL):
        if free[i] and np.isfinite(lower[i]) and th[i] - lower[i] <= 1e-9 * max(1.0, abs(lower[i])):
            active.add(p)
        if free[i] and np.isfinite(upper[i]) and upper[i] - th[i] <= 1e-9 * max(1.0, abs(upper[i])):
            active.add(p)
    for i, p in enumerate(_INTERNAL):
        if p in active:  # snap to the bound it sits on
            th[i] = lower[i] if abs(th[i] - lower[i]) <= abs(upper[i] - th[i]) else upper[i]
    r = _magnitude(th, speed, form) - y

    estimable = free.copy()
    for i, p in enumerate(_INTERNAL):
        if p in active:
            estimable[i] = False
    if th[1] == 0.0:  # no Stribeck drop: vs and delta do not enter the model
        estimable[2] = estimable[4] = False
        warnings.append(
            f"{side} velocities: no Stribeck drop found (Fs = Fc), so vs and delta are not identifiable; "
            "measure at lower speeds if a drop is expected"
        )
    for p in sorted(active - {"dF"}):
        if th[1] == 0.0 and p in ("vs", "delta"):
            continue  # irrelevant without a Stribeck drop (warned above)
        if p == "delta" and th[4] == 1.0:
            continue  # delta = 1 is the paper's value and the Assumption 1 limit; not a defect
        warnings.append(f"{side} velocities: {p} ended on its bound ({th[_INTERNAL.index(p)]:.6g})")
    p_est = int(estimable.sum())
    dof = n - p_est
    J = _jacobian(th, speed, form)[:, estimable]
    psi, dpsi = _loss_derivatives(loss, r, 1.0 if scale is None else scale)
    mean_dpsi = float(dpsi.mean())
    if loss == "linear":
        sigma2 = float(r @ r) / dof
    elif mean_dpsi <= 0:
        sigma2 = math.inf
    else:
        K = 1.0 + (p_est / n) * float(dpsi.var()) / mean_dpsi**2
        sigma2 = K**2 * float(psi @ psi) / dof / mean_dpsi**2
    cov_int = np.zeros((5, 5))
    _, sv, Vt = np.linalg.svd(J, full_matrices=False)
    tol = sv.max() * max(J.shape) * np.finfo(float).eps * 1e3 if sv.size else 0.0
    good = sv > tol
    sub = (Vt[good].T / sv[good] ** 2) @ Vt[good] * sigma2
    if not good.all():
        # Parameters that load on a null direction are not identifiable: infinite variance.
        null = np.abs(Vt[~good]).max(axis=0) > 1e-8
        sub[null, :] = np.inf
        sub[:, null] = np.inf
        bad = [p for p, b in zip(np.array(_INTERNAL)[estimable], null, strict=True) if b]
        warnings.append(f"{side} velocities: parameter(s) {bad} not identifiable from these speeds")
    cov_int[np.ix_(estimable, estimable)] = sub
    finite_cov = np.where(np.isfinite(cov_int), cov_int, 0.0)
    cov_rep = _TO_REPORTED @ finite_cov @ _TO_REPORTED.T
    # A reported parameter has a standard error when it depends on an estimable internal one;
    # it is infinite when it depends on an unidentifiable one.
    reported_ok = (np.abs(_TO_REPORTED) @ estimable.astype(float)) > 0
    var_inf = (np.abs(_TO_REPORTED) @ (~np.isfinite(cov_int)).any(axis=1).astype(float)) > 0
    branch = StribeckBranch(
        Fs=float(th[0] + th[1]),
        Fc=float(th[0]),
        vs=float(th[2]),
        delta=float(th[4]),
        Fv=float(th[3]),
        form=form,  # type: ignore[arg-type]
    )
    tq = float(student_t.ppf(0.5 + 0.5 * confidence, dof))
    values = {"Fs": branch.Fs, "Fc": branch.Fc, "vs": branch.vs, "Fv": branch.Fv, "delta": branch.delta}
    stderr: dict[str, float] = {}
    ci: dict[str, tuple[float, float]] = {}
    for i, p in enumerate(PARAMETERS):
        if not reported_ok[i]:
            se = math.nan
        elif var_inf[i]:
            se = math.inf
        else:
            se = math.sqrt(max(float(cov_rep[i, i]), 0.0))
        stderr[p] = se
        ci[p] = (values[p] - tq * se, values[p] + tq * se) if math.isfinite(se) else (math.nan, math.nan)
    cov_rep[~reported_ok, :] = 0.0
    cov_rep[:, ~reported_ok] = 0.0
    cov_rep[var_inf, :] = math.inf
    cov_rep[:, var_inf] = math.inf
    cov_rep.setflags(write=False)
    cov_int.setflags(write=False)
    lam = branch.sector_constant()
    if th[1] == 0.0:
        g = np.array([0.0, 0.0, 0.0, 1.0, 0.0])
    else:
        g = _lambda_gradient(th, form, with_delta=bool(estimable[4]))
    g = g * estimable
    g.setflags(write=False)
    lam_se = math.sqrt(max(_quad(g, cov_int), 0.0))
    fixed = () if free_delta else ("delta",)
    at_bound = tuple(
        {"Fc": "Fc", "dF": "Fs", "vs": "vs", "delta": "delta"}[p]
        for p in _INTERNAL
        if p in active and p != "Fv"
    )
    resid = -r  # measured minus fitted
    resid.setflags(write=False)
    return BranchFit(
        side=side,
        branch=branch,
        stderr=MappingProxyType(stderr),
        ci=MappingProxyType(ci),
        covariance=cov_rep,
        fixed=fixed,
        at_bound=at_bound,
        n=n,
        dof=dof,
        rms=float(np.sqrt(np.mean(r**2))),
        sigma=math.sqrt(sigma2),
        f_scale=None if loss == "linear" else float(scale),  # type: ignore[arg-type]
        sector_constant=lam,
        sector_constant_se=lam_se,
        residuals=resid,
        nfev=nfev,
        _internal_cov=cov_int,
        _lambda_grad=g,
    )


def fit_friction(
    velocity: Any,
    torque: Any,
    *,
    form: Form = "exp",
    delta: float | Literal["free"] = 1.0,
    loss: Loss = "linear",
    f_scale: float | None = None,
    confidence: float = 0.95,
    max_delta: float = 10.0,
    source: str = "data",
) -> FrictionFit:
    """Fit the asymmetric Stribeck model of eq. (28)-(30) with viscous friction (eq. 31).

    Parameters
    ----------
    velocity : array_like
        Constant velocities v_k [rad/s]; rows with v == 0 are dropped and counted.
    torque : array_like
        Average input torque u(v_k) at each velocity [N m], with the sign of the motion.
    form : {"exp", "rational"}
        Stribeck shape of eq. (3) or eq. (4).
    delta : float or "free"
        Shape parameter held fixed (default 1, Table I) or ``"free"``: estimated per branch in
        ``[1, max_delta]`` (delta >= 1 is needed by Assumption 1, eq. 5-8).
    loss : {"linear", "soft_l1", "huber"}
        ``"linear"`` is eq. (31) as printed; the robust losses of ``least_squares`` limit the
        pull of gross outliers.
    f_scale : float, optional
        Inlier scale of a robust loss [N m]. Default: 1.345 (Huber's 95 %-efficiency
        constant) times 1.4826 MAD of the residuals, estimated from a first robust pass and
        refreshed once.
    confidence : float
        Level of the confidence intervals (t distribution with n - p degrees of freedom).
    max_delta : float
        Upper bound of a free delta.
    source : str
        Label of the data in reports and plant files.

    Returns
    -------
    FrictionFit
        Fitted branches with standard errors, residual RMS and lambda with its uncertainty.

    Raises
    ------
    DataError
        Fewer than p + 1 points (p = 4 fitted parameters, 5 with a free delta) or fewer than
        p distinct speeds on a side, only one sign of velocity, only zero velocities,
        NaN/inf values, mismatched lengths, or torques whose sign opposes the velocity.
    AssumptionError
        A fixed ``delta < 1``.

    Notes
    -----
    Accuracy on data generated from Table I (40 log-spaced speeds per side in
    [0.005, 2] rad/s, Gaussian torque noise of 0.005 N m, delta fixed at 1; see the tests):
    the estimators' standard deviations are about 0.0025 N m for Fs and Fc, 0.003-0.005
    rad/s for vs, 0.0025 N m s/rad for Fv and 0.1-0.12 N m s/rad for lambda, matched by the
    reported standard errors within 20 %. The tested tolerances, about four standard
    deviations, are |error| <= 0.012 N m (Fs, Fc), 0.02 rad/s (vs), 0.015 N m s/rad (Fv)
    and 0.5 N m s/rad (lambda) on both branches, for every loss; with four gross outliers of
    0.3 N m the ``soft_l1`` and ``huber`` losses stay within them (worst 0.63 of a
    tolerance over seeds 0-9) while the linear loss misses them by 2.6 to 37 times.
    The rational form spreads Fc and vs about twice as much.

    A free delta on data with delta = 1 (Table I) ends on its bound 1 in about half of the
    fits (then it has no standard error and the rest is conditional on it); just above 1
    the factor rho(delta) of eq. (6) falls with unbounded slope, so the delta-method
    uncertainty of lambda is wide and less reliable there (measured: lambda biased by
    +0.15 to +0.19 N m s/rad, 95 % intervals covering 76-87 %). Fix delta when the shape
    is known.
    """
    free_delta, d = _check_options(form, delta, loss, f_scale, confidence, max_delta)
    v, t, n_zero = _split(velocity, torque)
    if v.size == 0:
        if n_zero:
            raise DataError(
                f"{source}: all {n_zero} rows have velocity 0, which carries no sign information; "
                "eq. (31) needs constant-velocity points with v > 0 and v < 0"
            )
        raise DataError(f"{source}: no data points; need constant-velocity points with v > 0 and v < 0")
    p = 5 if free_delta else 4
    params = "Fs, Fc, vs, Fv" + (", delta" if free_delta else "")
    pos, neg = v > 0, v < 0
    if not pos.any() or not neg.any():
        have, lack = ("positive", "negative") if pos.any() else ("negative", "positive")
        raise DataError(
            f"{source}: only {have} velocities ({int(v.size)} points, {n_zero} zero rows dropped); "
            f"the asymmetric model (eq. 28) needs {lack} velocities too; measure both directions"
        )
    warnings: list[str] = []
    fits = {}
    for side, mask, sign in (("positive", pos, 1.0), ("negative", neg, -1.0)):
        speed, y = np.abs(v[mask]), sign * t[mask]
        distinct = np.unique(speed).size
        if speed.size < p + 1 or distinct < p:
            raise DataError(
                f"{source}: {speed.size} {side}-velocity point(s) at {distinct} distinct speed(s); fitting "
                f"{p} parameters ({params}) needs at least {p + 1} points at {p} or more distinct speeds "
                "(typically 20-40 per side on a log-spaced grid)"
            )
        med = float(np.median(y))
        if med <= 0:
            raise DataError(
                f"{source}: on the {side} side the median of sign(v)*torque is {med:.4g} N m <= 0; "
                "the torque must be the input that sustains the motion (same sign as the velocity); "
                "flip its sign"
            )
        fits[side] = _fit_branch(
            side,
            speed,
            y,
            form=form,
            free_delta=free_delta,
            delta=d,
            loss=loss,
            f_scale=f_scale,
            confidence=confidence,
            max_delta=max_delta,
            warnings=warnings,
        )
    fp, fn = fits["positive"], fits["negative"]
    act = fp if fp.sector_constant <= fn.sector_constant else fn
    v.setflags(write=False)
    t.setflags(write=False)
    return FrictionFit(
        positive=fp,
        negative=fn,
        form=form,
        loss=loss,
        free_delta=free_delta,
        confidence=float(confidence),
        sector_constant=min(fp.sector_constant, fn.sector_constant),
        sector_constant_se=act.sector_constant_se,
        velocity=v,
        torque=t,
        n_zero_dropped=n_zero,
        source=source,
        warnings=tuple(warnings),
    )
