"""Monte Carlo friction models drawn from a fit's estimates and covariance.

A robustness study (does a design hold for the friction the data allow?) needs friction
models spread like the estimation error. :func:`draw_frictions` reads the JSON of
``frictobs fit --json`` (or :meth:`FrictionFit.to_dict`), and draws each branch from the
normal law N(estimate, covariance) of its ``(Fs, Fc, vs, Fv, delta)``, the law behind the
reported standard errors, *truncated* to the region where the model is valid, physical and
satisfies Assumption 1: ``Fs >= Fc > 0``, ``vs > 0``, ``Fv >= 0`` (no negative viscous
coefficient) and ``delta >= 1`` (eq. 5-8). The truncation is done by rejection, so the
draws follow the normal law conditioned on that region.
Parameters with zero variance (fixed, or on a bound) keep their estimate.

Draw ``i`` of seed ``s`` uses its own generator, ``numpy.random.default_rng([s, i])``: the
first k of n draws are the k draws of ``count=k``, and every (seed, index) gives the same
model on every run.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from frictobs._validate import as_count
from frictobs.errors import DataError, InputError
from frictobs.identification.model import PARAMETERS
from frictobs.model.friction import FrictionModel, StribeckBranch

__all__ = ["BranchLaw", "draw_frictions", "fit_laws"]

#: Internal coordinates (Fc, Fs - Fc, vs, Fv, delta) from reported (Fs, Fc, vs, Fv, delta).
_TO_INTERNAL = np.array(
    [
        [0.0, 1.0, 0.0, 0.0, 0.0],
        [1.0, -1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0, 0.0],
        [0.0, 0.0, 0.0, 0.0, 1.0],
    ]
)
_MAX_TRIES = 10_000


def _float(where: str, x: Any) -> float:
    if isinstance(x, str) and x in ("inf", "-inf"):
        return math.inf if x == "inf" else -math.inf
    if isinstance(x, bool) or not isinstance(x, numbers.Real):
        raise InputError(f"{where} must be a number, received {x!r}"[:300])
    try:
        return float(x)
    except OverflowError:
        digits = int(int(x).bit_length() * math.log10(2)) + 1
        raise InputError(
            f"{where} must be a double-precision number, received an integer of ~{digits} digits"
        ) from None


#: Relative tolerance on the symmetry and the smallest eigenvalue of a fit's covariance
#: (the fit computes it as a product of a factor and its transpose: rounding only).
_COVARIANCE_TOL = 1e-9


@dataclass(frozen=True, eq=False)
class BranchLaw:
    """The normal law of one branch's estimates, in internal coordinates.

    Attributes
    ----------
    side : str
        "positive" or "negative".
    form : str
        Stribeck shape ("exp" or "rational").
    mean : ndarray
        Estimates of ``(Fc, Fs - Fc, vs, Fv, delta)`` [N m, N m, rad/s, N m s/rad, -].
    free : ndarray of bool
        Coordinates with a positive variance (the others stay at their estimate).
    factor : ndarray
        Matrix F with covariance of the free coordinates = F F' (Cholesky factor).
    """

    side: str
    form: str
    mean: np.ndarray
    free: np.ndarray
    factor: np.ndarray

    @classmethod
    def from_dict(cls, d: Mapping[str, Any], side: str) -> BranchLaw:
        """From one branch of the fit JSON (``d["covariance"]`` in :data:`PARAMETERS` order)."""
        if not isinstance(d, Mapping):
            raise InputError(f"{side} must be a table of the fit JSON, received {type(d).__name__}")
        try:
            values = np.array([_float(f"{side}.{p}", d[p]) for p in PARAMETERS])
            cov_d = d["covariance"]
            order = tuple(cov_d["parameters"])
            rows = cov_d["matrix"]
        except (KeyError, TypeError) as exc:
            raise InputError(
                f"{side}: not a branch of the frictobs fit JSON (lacks {exc}); need "
                f"{list(PARAMETERS)}, form and covariance"
            ) from None
        if order != PARAMETERS:
            raise InputError(
                f"{side}.covariance.parameters must be {list(PARAMETERS)}, received {list(order)}"
            )
        if not all(math.isfinite(v) for v in values):
            raise InputError(
                f"{side}: the estimates {list(PARAMETERS)} must be finite, received {values.tolist()}"
            )
        if (
            not isinstance(rows, list)
            or not all(isinstance(r, list) and len(r) == 5 for r in rows)
            or len(rows) != 5
        ):
            raise InputError(f"{side}.covariance.matrix must be 5 x 5 (a list of 5 lists of 5 numbers)")
        cov = np.array([[_float(f"{side}.covariance", x) for x in row] for row in rows])
        if not np.all(np.isfinite(cov)):
            bad = [p for p, var in zip(PARAMETERS, np.diag(cov), strict=True) if not np.isfinite(var)]
            raise DataError(
                f"{side} velocities: {bad} have infinite variance (not identified by the data); "
                "cannot draw friction models from this fit"
            )
        var = np.diag(cov)
        if np.any(var < 0):
            bad = {p: float(v) for p, v in zip(PARAMETERS, var, strict=True) if v < 0}
            raise InputError(f"{side}.covariance: negative variances {bad}; a covariance has none")
        scale = max(float(var.max()), 1e-300)
        if np.abs(cov - cov.T).max() > _COVARIANCE_TOL * scale:
            raise InputError(f"{side}.covariance.matrix is not symmetric; a covariance is")
        low = float(np.linalg.eigvalsh(0.5 * (cov + cov.T)).min())
        if low < -_COVARIANCE_TOL * scale:
            raise InputError(
                f"{side}.covariance.matrix has the eigenvalue {low:.3g} < 0 (relative to its largest "
                f"variance {scale:.3g}): not a covariance (positive semidefinite)"
            )
        form = d.get("form", "exp")
        if form not in ("exp", "rational"):
            raise InputError(f"{side}.form must be 'exp' or 'rational', received {form!r}"[:300])
        mean = _TO_INTERNAL @ values
        cov_int = _TO_INTERNAL @ cov @ _TO_INTERNAL.T
        free = np.diag(cov_int) > 1e-12 * scale
        sub = cov_int[np.ix_(free, free)]
        sub = 0.5 * (sub + sub.T)
        try:
            factor = np.linalg.cholesky(sub)
        except np.linalg.LinAlgError:
            w, V = np.linalg.eigh(sub)
            factor = V * np.sqrt(np.clip(w, 0.0, None))  # eigenvalues >= -1e-9 scale: rounding
        return cls(side=side, form=form, mean=mean, free=free, factor=factor)

    def valid(self, theta: np.ndarray) -> bool:
        """Fs >= Fc > 0, vs > 0, Fv >= 0 and (a Stribeck drop) delta >= 1, in internal coordinates.

        A parameter the fit left at its estimate (no variance) is not judged: a fit whose
        own Fc is 0 or Fv < 0 still draws (its estimate is what the data gave).
        """
        Fc, dF, vs, Fv, delta = theta
        fc_ok = Fc > 0 or (not self.free[0] and Fc == self.mean[0])
        fv_ok = Fv >= 0 or (not self.free[3] and Fv == self.mean[3])
        return fc_ok and fv_ok and dF >= 0 and vs > 0 and (delta >= 1 or dF == 0)

    def distance2(self, theta: np.ndarray) -> float:
        """Squared Mahalanobis distance of internal ``theta`` from the estimate (free coordinates)."""
        z = np.asarray(theta, dtype=float)[self.free] - self.mean[self.free]
        if z.size == 0:
            return 0.0
        y = np.linalg.lstsq(self.factor, z, rcond=None)[0]
        return float(y @ y)

    @property
    def dimension(self) -> int:
        """Number of coordinates with a positive variance."""
        return int(self.free.sum())

    def draw(self, rng: np.random.Generator) -> StribeckBranch:
        """One branch from the truncated normal law (rejection sampling)."""
        k = int(self.free.sum())
        for _ in range(_MAX_TRIES):
            theta = self.mean.copy()
            theta[self.free] += self.factor @ rng.standard_normal(k)
            if self.valid(theta):
                Fc, dF, vs, Fv, delta = (float(x) for x in theta)
                return StribeckBranch(Fs=Fc + dF, Fc=Fc, vs=vs, delta=delta, Fv=Fv, form=self.form)
        raise DataError(
            f"{self.side} velocities: fewer than 1 in {_MAX_TRIES} draws from the covariance satisfy "
            "Fs >= Fc > 0, vs > 0, Fv >= 0, delta >= 1; the fit is too uncertain to draw friction models from"
        )


def fit_laws(fit: Any, *, what: str = "fit") -> tuple[BranchLaw, BranchLaw]:
    """The laws of the positive and negative branches of the ``frictobs fit --json`` object ``fit``.

    Raises
    ------
    InputError
        ``fit`` is not a mapping with ``positive`` and ``negative`` branch tables (a design
        file is named as such), or a branch is malformed (:meth:`BranchLaw.from_dict`).
    """
    if not isinstance(fit, Mapping):
        raise InputError(
            f"{what} must be the JSON object of a friction fit (FrictionFit.to_dict), "
            f"received {type(fit).__name__}"
        )
    missing = [s for s in ("positive", "negative") if s not in fit]
    if missing:
        looks = "; it looks like a design file (it has L and k)" if {"L", "k"} <= set(fit) else ""
        raise InputError(
            f"{what} is not the JSON of a friction fit (FrictionFit.to_dict): it lacks the branch "
            f"table(s) {missing}{looks}"
        )
    return (
        BranchLaw.from_dict(fit["positive"], "positive"),
        BranchLaw.from_dict(fit["negative"], "negative"),
    )


def _count(name: str, x: Any, low: int) -> int:
    if isinstance(x, bool) or not isinstance(x, numbers.Integral) or x < low:
        raise InputError(f"{name} must be an integer >= {low}, received {x!r}")
    return int(x)


def draw_frictions(fit: Any, count: int, *, seed: int = 0) -> tuple[FrictionModel, ...]:
    """``count`` friction models drawn from a fit's estimates and covariance.

    Parameters
    ----------
    fit : Mapping or FrictionFit
        The JSON object of ``frictobs fit --json`` (as loaded by :func:`json.load`), or a
        :class:`~frictobs.identification.FrictionFit`.
    count : int
        Number of models.
    seed : int
        Seed; draw ``i`` uses ``numpy.random.default_rng([seed, i])``.

    Returns
    -------
    tuple of FrictionModel
        Asymmetric models (eq. 28-30) with each branch's *full* viscous coefficient, like
        :attr:`FrictionFit.model`; ``frictobs.model.plant.rotating_arm(friction=m)`` puts
        min(Fv+, Fv-) into A as :meth:`FrictionFit.plant` does.

    Raises
    ------
    DataError
        A branch has infinite variance (not identified), or its law puts almost no mass in
        the valid region.
    InputError
        Not a fit JSON object, or a bad ``count`` or ``seed``.
    """
    count = as_count("count", count)
    seed = as_count("seed", seed, minimum=0)
    if hasattr(fit, "to_dict") and not isinstance(fit, Mapping):
        fit = fit.to_dict()
    laws = fit_laws(fit, what="fit")
    out = []
    for i in range(count):
        rng = np.random.default_rng([seed, i])
        out.append(FrictionModel.asymmetric(laws[0].draw(rng), laws[1].draw(rng)))
    return tuple(out)
