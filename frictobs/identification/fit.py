"""Least-squares fit of eq. (31), one independent problem per sign of velocity.

Section V.A of the paper holds the arm at a series of constant velocities v_k, takes the
average input torque u(v_k) as the friction torque, and fits the asymmetric Stribeck model
of eq. (28)-(30) with viscous friction by least squares,

    min_theta  sum_k [u(v_k) - (g(v_k, theta_s) + Fv v_k)]**2,        (eq. 31)

with theta_s = [delta, Fs, Fc, vs] and one parameter set per sign of velocity. The two signs
share no parameter, so eq. (31) splits into one problem per branch; each is solved by
:func:`scipy.optimize.least_squares` with the analytic Jacobian of :mod:`.model` and bounds.

Parametrisation and bounds (per branch)
---------------------------------------
``(Fc, dF, vs, Fv, delta)`` with ``Fs = Fc + dF``, so ``Fs >= Fc >= 0`` is the box
``Fc >= 0, dF >= 0``; ``vs`` lies in ``[1e-2 min|v|, 1e2 max|v|]``; ``Fv`` is free;
``delta`` is fixed (default 1, as in Table I) or free in ``[1, max_delta]``, because
Assumption 1 (eq. 5) fails for ``delta < 1`` whenever ``Fs > Fc`` (eq. 6-8). A parameter
that ends on a bound (least_squares' active set, or within 1e-9 of the bound) is snapped to
it and has no standard error; the covariance of the others is conditional on it
(:mod:`.uncertainty`). :mod:`.quality` judges whether the data identify the result.

Accuracy
--------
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
+0.15 to +0.19 N m s/rad, 95 % intervals covering 76-87 %), and such fits are often
reported as not identified (the interval of delta, or of lambda, is wider than the value).
Fix delta when the shape is known.
"""

from __future__ import annotations

import math
from dataclasses import replace
from types import MappingProxyType
from typing import Any, Literal

import numpy as np

from frictobs.errors import DataError
from frictobs.identification.inputs import branch_data, check_options, split
from frictobs.identification.model import INTERNAL, branch_from_internal, jacobian, lambda_gradient, magnitude
from frictobs.identification.modelchoice import choose
from frictobs.identification.outliers import OUTLIER_Z, find_outliers
from frictobs.identification.quality import NOISE_RATIO, assess, bound_warnings
from frictobs.identification.results import BranchFit, FrictionFit
from frictobs.identification.uncertainty import HUBER_C, branch_uncertainty, robust_sigma
from frictobs.model.friction import stribeck_shape
from frictobs.model.units import as_units_name, units_of

__all__ = ["fit_friction"]

Form = Literal["exp", "rational"]
Loss = Literal["linear", "soft_l1", "huber"]
#: How the internal parameters are named in messages and in ``at_bound``.
_REPORTED_NAME = {"Fc": "Fc", "dF": "Fs", "vs": "vs", "Fv": "Fv", "delta": "delta"}
SIGNS = (("positive", "+"), ("negative", "-"))
_MESSAGE_NAME = {"Fc": "Fc", "dF": "Fs - Fc", "vs": "vs", "Fv": "Fv", "delta": "delta"}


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
            X = np.column_stack([np.ones_like(speed), stribeck_shape(speed / vs, d, form), speed])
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


class _Problem:
    """One branch of eq. (31): magnitudes ``y`` at speeds, bounds, free parameters."""

    def __init__(self, speed: np.ndarray, y: np.ndarray, form: str, free_delta: bool, max_delta: float):
        self.speed, self.y, self.form = speed, y, form
        self.vs_bounds = (1e-2 * float(speed.min()), 1e2 * float(speed.max()))
        self.lower = np.array([0.0, 0.0, self.vs_bounds[0], -np.inf, 1.0])
        self.upper = np.array([np.inf, np.inf, self.vs_bounds[1], np.inf, max_delta])
        self.free = np.array([True, True, True, True, free_delta])
        self.fixed_delta = 1.0

    def full(self, x: np.ndarray) -> np.ndarray:
        th = np.empty(5)
        th[self.free] = x
        th[~self.free] = self.fixed_delta
        return th

    def fun(self, x: np.ndarray) -> np.ndarray:
        return magnitude(self.full(x), self.speed, self.form) - self.y

    def jac(self, x: np.ndarray) -> np.ndarray:
        return jacobian(self.full(x), self.speed, self.form)[:, self.free]

    def solve(self, x0: np.ndarray, loss: str, scale: float | None) -> Any:
        from scipy.optimize import least_squares

        return least_squares(
            self.fun,
            x0,
            jac=self.jac,
            bounds=(self.lower[self.free], self.upper[self.free]),
            method="trf",
            loss=loss,
            f_scale=1.0 if scale is None else scale,
            x_scale="jac",
            ftol=1e-12,
            xtol=1e-12,
            gtol=1e-12,
            max_nfev=5000,
        )

    def active(self, th: np.ndarray, active_mask: np.ndarray) -> set[str]:
        """Parameters on a bound: least_squares' active set, or within 1e-9 of a bound."""
        names_free = [p for p, f in zip(INTERNAL, self.free, strict=True) if f]
        active = {p for p, a in zip(names_free, active_mask, strict=True) if a != 0}
        lo, hi = self.lower, self.upper
        for i, p in enumerate(INTERNAL):
            if self.free[i] and np.isfinite(lo[i]) and th[i] - lo[i] <= 1e-9 * max(1.0, abs(lo[i])):
                active.add(p)
            if self.free[i] and np.isfinite(hi[i]) and hi[i] - th[i] <= 1e-9 * max(1.0, abs(hi[i])):
                active.add(p)
        return active

    def snap(self, th: np.ndarray, active: set[str]) -> np.ndarray:
        """``th`` with every active parameter put exactly on the bound it sits on."""
        th = th.copy()
        for i, p in enumerate(INTERNAL):
            if p in active:
                lo, hi = self.lower[i], self.upper[i]
                th[i] = lo if abs(th[i] - lo) <= abs(hi - th[i]) else hi
        return th


def _solve_branch(
    prob: _Problem, side: str, theta0: np.ndarray, loss: str, f_scale: float | None, force: str = "N m"
) -> tuple[np.ndarray, set[str], float | None, int]:
    """Run least squares (twice with an automatic robust scale); snapped theta, active set."""
    prob.fixed_delta = float(theta0[4])
    floor = 1e-9 * max(float(np.abs(prob.y).max()), 1e-12)
    x = np.clip(theta0[prob.free], prob.lower[prob.free], prob.upper[prob.free])
    scale, nfev = f_scale, 0
    if loss != "linear" and f_scale is None:
        # Auto scale: Huber's constant times a MAD estimate of the noise, from the start and
        # then refreshed once from the first robust fit.
        scale = HUBER_C * robust_sigma(prob.fun(x), floor)
        first = prob.solve(x, loss, scale)
        x = first.x
        scale = HUBER_C * robust_sigma(prob.fun(x), floor)
        nfev = int(first.nfev)
    res = prob.solve(x, loss, scale)
    nfev += int(res.nfev)
    if res.status <= 0:
        r = prob.fun(res.x)
        rms, signal = float(np.sqrt(np.mean(r**2))), float(np.sqrt(np.mean(prob.y**2)))
        why = f"the least-squares fit of eq. (31) did not converge ({res.message})"
        if rms > NOISE_RATIO * signal:
            raise DataError(
                f"{side} velocities: {why}; its residuals ({rms:.3g} {force} RMS) are "
                f"{100 * rms / signal:.0f} % of the RMS torque {signal:.3g} {force}: the data are too noisy "
                "to fit eq. (31); average more samples per velocity or reduce the noise"
            )
        raise DataError(
            f"{side} velocities: {why}; check the data (sign convention, units) or try `loss` = soft_l1"
        )
    th = prob.full(res.x)
    active = prob.active(th, res.active_mask)
    return prob.snap(th, active), active, scale, nfev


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
    force: str = "N m",
) -> BranchFit:
    """Solve eq. (31) for one branch: magnitudes ``y = sign(v) torque`` at speeds ``|v|``."""
    from scipy.stats import t as student_t

    order = np.argsort(speed)
    speed, y = speed[order], y[order]
    prob = _Problem(speed, y, form, free_delta, max_delta)
    deltas = (1.0, 1.5, 2.0, 3.0, 5.0) if free_delta else (delta,)
    deltas = tuple(d for d in deltas if d <= max_delta)
    theta0 = _start(speed, y, form, deltas, loss != "linear", prob.vs_bounds)
    th, active, scale, nfev = _solve_branch(prob, side, theta0, loss, f_scale, force)
    r = magnitude(th, speed, form) - y
    warnings += bound_warnings(side, th, active)
    estimable = prob.free & np.array([p not in active for p in INTERNAL])
    if th[1] == 0.0:
        estimable[2] = estimable[4] = False
    branch = branch_from_internal(th, form)
    values = {"Fs": branch.Fs, "Fc": branch.Fc, "vs": branch.vs, "Fv": branch.Fv, "delta": branch.delta}
    dof = speed.size - int(estimable.sum())
    unc = branch_uncertainty(
        jacobian(th, speed, form),
        r,
        estimable,
        values,
        loss=loss,
        scale=scale,
        t_quantile=float(student_t.ppf(0.5 + 0.5 * confidence, dof)),
        gradient=lambda_gradient(th, form, with_delta=bool(estimable[4])),
    )
    if unc.undetermined:
        names = [_MESSAGE_NAME[p] for p in unc.undetermined]
        warnings.append(f"{side} velocities: parameter(s) {names} not identifiable from these speeds")
    resid = -r  # measured minus fitted
    resid.setflags(write=False)
    return BranchFit(
        side=side,
        branch=branch,
        stderr=MappingProxyType(unc.stderr),
        ci=MappingProxyType(unc.ci),
        covariance=unc.reported,
        fixed=() if free_delta else ("delta",),
        at_bound=tuple(_REPORTED_NAME[p] for p in INTERNAL if p in active and p != "Fv"),
        n=speed.size,
        dof=dof,
        rms=float(np.sqrt(np.mean(r**2))),
        sigma=math.sqrt(unc.sigma2),
        f_scale=None if loss == "linear" else float(scale),  # type: ignore[arg-type]
        sector_constant=branch.sector_constant(),
        sector_constant_se=unc.lambda_se,
        residuals=resid,
        nfev=nfev,
        signal=float(np.sqrt(np.mean(y**2))),
        _internal_cov=unc.internal,
        _lambda_grad=unc.lambda_gradient,
    )


def _assess(
    fp: BranchFit, fn: BranchFit, lam: float, lam_se: float, confidence: float, free_delta: bool, units: Any
) -> tuple[list[str], bool]:
    """The findings of :func:`.quality.assess` for the two branch fits."""
    from scipy.stats import norm
    from scipy.stats import t as student_t

    return assess(
        fp,
        fn,
        lam=lam,
        lam_se=lam_se,
        z_quantile=float(norm.ppf(0.5 + 0.5 * confidence)),
        t_quantiles=tuple(float(student_t.ppf(0.5 + 0.5 * confidence, b.dof)) for b in (fp, fn)),
        free_delta=free_delta,
        undetermined=bool(np.isinf(fp.covariance).any() or np.isinf(fn.covariance).any()),
        units=units,
    )


def fit_friction(
    velocity: Any,
    torque: Any,
    *,
    form: Form = "exp",
    delta: float | Literal["free", "auto"] = 1.0,
    loss: Loss = "linear",
    f_scale: float | None = None,
    confidence: float = 0.95,
    max_delta: float = 10.0,
    source: str = "data",
    units: str = "rotary",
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
    delta : float, "free" or "auto"
        Shape parameter held fixed (default 1, Table I), ``"free"``: estimated per branch in
        ``[1, max_delta]`` (delta >= 1 is needed by Assumption 1, eq. 5-8), or ``"auto"`` (the
        default of ``frictobs fit``): fixed at 1 unless the lack-of-fit F-test of
        :mod:`.modelchoice` rejects it, then free; lambda's interval then includes the model
        choice (:attr:`FrictionFit.model_choice`).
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
    units : {"rotary", "linear"}
        The system of units of the data (:mod:`frictobs.model.units`): rotary (the units
        above) or linear (velocity [m/s], force [N], viscous [N s/m]); the fit's text, JSON and
        plant file name them.

    Returns
    -------
    FrictionFit
        Fitted branches with standard errors, covariance, residual RMS, lambda with its
        uncertainty, and the findings of :func:`.quality.assess` (``warnings``,
        ``identifiable``).

    Raises
    ------
    DataError
        Fewer than p + 1 points (p = 4 fitted parameters, 5 with a free delta) or fewer than
        p distinct speeds on a side, only one sign of velocity, only zero velocities,
        NaN/inf values, mismatched lengths, torques whose sign opposes the velocity, or
        torques that are noise (:func:`.inputs.check_sign`).
    AssumptionError
        A fixed ``delta < 1``.

    Notes
    -----
    Accuracy on Table I data and the behaviour of a free delta: see the module docstring.
    With the linear loss the residuals are checked for outliers (:mod:`.outliers`); when
    there are any, the same model is refitted with ``loss="soft_l1"`` and both lambdas are
    reported (:attr:`FrictionFit.outliers`, :attr:`FrictionFit.robust_refit`).
    """
    opts = dict(form=form, loss=loss, f_scale=f_scale, confidence=confidence, max_delta=max_delta)
    opts["source"] = source
    opts["units"] = as_units_name(units, what="units")
    unit = units_of(units)
    choice = None
    if delta == "auto":
        check_options(form, 1.0, loss, f_scale, confidence, max_delta)
        fit = _fit_once(velocity, torque, delta=1.0, **opts)
        try:
            free = _fit_once(velocity, torque, delta="free", **opts)
            error = ""
        except DataError as exc:
            free, error = None, str(exc)
        choice = choose(fit, free, fixed_delta=1.0, error=error)
        if choice.rejected:
            fit = free
        delta_used: float | str = "free" if choice.rejected else 1.0
    else:
        fit = _fit_once(velocity, torque, delta=delta, **opts)
        delta_used = delta
    found: tuple = ()
    refit = None
    if loss == "linear":
        found = find_outliers(fit)
        if found:
            robust = _fit_once(velocity, torque, delta=delta_used, **{**opts, "loss": "soft_l1"})
            refit = {
                "loss": "soft_l1",
                "lambda": robust.sector_constant,
                "lambda_stderr": robust.sector_constant_se,
                "identifiable": robust.identifiable,
                **{f"{p}{s}": getattr(robust, side).value(p) for side, s in SIGNS for p in ("Fs", "Fc")},
            }
            # the robust fit's residuals show every gross point (the linear fit smears them)
            found = find_outliers(robust) or found
    extra = []
    if found:
        worst = found[0]
        extra.append(
            f"{len(found)} outlier(s) in the residuals (more than {OUTLIER_Z:g} robust SD; worst at "
            f"v = {worst.velocity:.4g} {unit.velocity}, residual {worst.residual:.3g} {unit.force} = "
            f"{worst.z:.3g} SD): "
            f"with `loss` = soft_l1 lambda = {refit['lambda']:.4g} +/- {refit['lambda_stderr']:.2g} "
            f"(this fit: {fit.sector_constant:.4g} +/- {fit.sector_constant_se:.2g}) {unit.viscous}; "
            "refit with `loss` = soft_l1 (or remove the outlying points) rather than measuring more"
        )
    if choice is not None and choice.rejected:
        extra.append(f"lack of fit of delta = 1: {choice.describe()}")
    identifiable, after = fit.identifiable, []
    if choice is not None:
        lo, hi = choice.lambda_ci
        if not (hi < 0 or lo > 0):
            identifiable = False
            after.append(
                f"lambda's interval with the model choice of delta, [{lo:.4g}, {hi:.4g}] {unit.viscous}, "
                "includes 0: the data do not determine lambda unless delta is known (fix `delta` if it "
                "is, or measure more speeds around vs)"
            )
    if extra or choice is not None:
        fit = replace(
            fit, warnings=(*extra, *fit.warnings, *after), model_choice=choice, outliers=found,
            robust_refit=refit, identifiable=identifiable,
        )  # fmt: skip
    return fit


def _fit_once(
    velocity: Any,
    torque: Any,
    *,
    form: str,
    delta: float | str,
    loss: str,
    f_scale: float | None,
    confidence: float,
    max_delta: float,
    source: str,
    units: str = "rotary",
) -> FrictionFit:
    """One fit of eq. (31) with delta fixed or free (no model choice, no outlier check)."""
    free_delta, d = check_options(form, delta, loss, f_scale, confidence, max_delta)
    v, t, n_zero = split(velocity, torque)
    force = units_of(units).force
    data = branch_data(v, t, n_zero, 5 if free_delta else 4, source, force=force)
    warnings: list[str] = []
    options = dict(form=form, free_delta=free_delta, delta=d, loss=loss, f_scale=f_scale, force=force)
    options.update(confidence=confidence, max_delta=max_delta, warnings=warnings)
    fp, fn = [_fit_branch(side, *data[side], **options) for side in ("positive", "negative")]
    act = fp if fp.sector_constant <= fn.sector_constant else fn
    lam = min(fp.sector_constant, fn.sector_constant)
    findings, identifiable = _assess(
        fp, fn, lam, act.sector_constant_se, confidence, free_delta, units_of(units)
    )
    v.setflags(write=False)
    t.setflags(write=False)
    return FrictionFit(
        positive=fp,
        negative=fn,
        form=form,
        loss=loss,
        free_delta=free_delta,
        confidence=float(confidence),
        sector_constant=lam,
        sector_constant_se=act.sector_constant_se,
        velocity=v,
        torque=t,
        n_zero_dropped=n_zero,
        source=source,
        units=units,
        warnings=tuple(warnings + findings),
        identifiable=identifiable,
    )
