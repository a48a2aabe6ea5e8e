"""The result of a synthesis: problem, gains, certificate, what bounds it, and its self-check.

A :class:`Design` holds the problem it solves (plant, lambda, limits), the gains L, k, N, the
KYP certificate (P, beta, alpha), which limit binds, the proven upper bound on the decay rate
(when one is proven) and typed statistics of the search. ``design.recheck()`` re-derives every
claim from the problem, the gains and P with numpy alone (:mod:`frictobs.checks.certificate`), plus
Theorem 2, the limits and the friction model's own lambda; ``design.verify()`` decides
Theorems 1 and 2 for its gains exactly (:func:`frictobs.checks.verification.verify`).
``design.to_dict()`` is the JSON of ``frictobs synthesize --json``; :func:`load_design` reads
it back and, by default, refuses a design that fails its re-check (a hand-edited file).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from frictobs._validate import as_finite, as_matrix, as_vector
from frictobs.checks.certificate import (
    Certificate,
    CertificateReport,
)
from frictobs.checks.recheck import recheck_design
from frictobs.errors import CertificateError, InputError
from frictobs.model.plant import Plant
from frictobs.model.problem import Binding, Gains, Limits, Problem, ProblemAndGains

if TYPE_CHECKING:  # pragma: no cover
    from frictobs.checks.verification import Verification

__all__ = ["Design", "Limits", "SynthesisStats", "UpperBound", "load_design"]


@dataclass(frozen=True)
class UpperBound:
    """A proven upper bound on the decay rate the LMI admits under the limits.

    Attributes
    ----------
    value : float
        No certificate exists at a decay rate >= value [1/s].
    source : str
        "closed form: ..." or "dual certificate" (re-checked in numpy, :mod:`frictobs.synthesis.bounds`).
    check : dict or None
        The re-checked dual certificate's figures (``DualBound.to_dict()``).
    """

    value: float
    source: str
    check: dict | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"value": self.value, "source": self.source, "check": self.check}

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "upper_bound") -> UpperBound | None:
        if data is None:
            return None
        if not isinstance(data, dict) or "value" not in data:
            raise InputError(f"{source} must be null or an object with a value, received {data!r}")
        check = data.get("check")
        if check is not None and not isinstance(check, dict):
            raise InputError(f"{source}.check must be null or an object, received {check!r}")
        return cls(as_finite(f"{source}.value", data["value"]), str(data.get("source", "")), check)


@dataclass(frozen=True)
class SynthesisStats:
    """How a design was found (informative; nothing here is part of the certificate).

    Attributes
    ----------
    path, solver : str
        Solve path and cvxpy solver.
    solves : int
        SDP solves in all (search, conditioning, fallbacks).
    search_solves : int
        SDP solves of the search for the supremum.
    evaluations : int
        Decay rates the search tried.
    solver_failures : int
        Solves that raised or returned no solution.
    compile_seconds, solve_seconds, total_seconds : float
        Time compiling, in the solver, and in all [s].
    bracket : (float, float)
        Final bracket of the search [1/s]: certified lower end, upper end it stopped at.
    rtol : float
        Relative width the bracket was shrunk to.
    decay_fraction : float
        The design's beta as a fraction of the supremum found.
    exact_rate : float
        Supremal decay rate the returned gains certify (frequency domain) [1/s].
    certificate_route : str
        "conditioning LMI" (gains and P from one solve) or "fixed gains" (P for the search's
        best gains).
    feedback : str
        How N was obtained ("given", "place", "ackermann", "lqr").
    poles_requested : list of [re, im] or None
        Closed-loop poles asked for [rad/s].
    """

    path: str = ""
    solver: str = ""
    solves: int = 0
    search_solves: int = 0
    evaluations: int = 0
    solver_failures: int = 0
    compile_seconds: float = 0.0
    solve_seconds: float = 0.0
    total_seconds: float = 0.0
    bracket: tuple[float, float] = (math.nan, math.nan)
    rtol: float = math.nan
    decay_fraction: float = 1.0
    exact_rate: float = math.nan
    certificate_route: str = ""
    feedback: str = ""
    poles_requested: tuple[tuple[float, float], ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["bracket"] = list(self.bracket)
        out["poles_requested"] = (
            None if self.poles_requested is None else [list(p) for p in self.poles_requested]
        )
        return out

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "stats") -> SynthesisStats:
        if data is None:
            return cls()
        if not isinstance(data, dict):
            raise InputError(f"{source} must be an object, received {type(data).__name__}")
        known = {f for f in cls.__dataclass_fields__}
        kwargs: dict[str, Any] = {}
        for key, value in data.items():
            if key not in known:
                continue  # informative only: unknown keys of other versions are ignored
            try:
                if key == "bracket":
                    kwargs[key] = tuple(math.nan if v is None else float(v) for v in value)
                elif key == "poles_requested":
                    kwargs[key] = None if value is None else tuple((float(a), float(b)) for a, b in value)
                elif isinstance(cls.__dataclass_fields__[key].default, str):
                    kwargs[key] = str(value)
                elif isinstance(cls.__dataclass_fields__[key].default, int):
                    kwargs[key] = int(value)
                else:
                    kwargs[key] = math.nan if value is None else float(value)
            except (TypeError, ValueError):
                raise InputError(f"{source}.{key} has the wrong type: {value!r}") from None
        return cls(**kwargs)


def _cplx(z: np.ndarray | None) -> list | None:
    return None if z is None else [[float(v.real), float(v.imag)] for v in np.sort_complex(z)]


@dataclass(frozen=True, eq=False)
class Design(ProblemAndGains):
    """A certified observer-based friction compensator (eq. 10-12, Theorems 1 and 2).

    Attributes
    ----------
    problem : Problem
        Plant, sector constant lambda [N m s/rad] and the limits the synthesis respected.
    gains : Gains
        L (n x m) [1/s, 1/s^2 for the arm], k (m,) [1/s for the arm], N (1 x n)
        [N m/rad, N m s/rad for the arm]; u = N x.
    certificate : Certificate
        P, beta [1/s], alpha [-] of eq. (15).
    binding : Binding
        Which limit is active at the optimum.
    upper_bound : UpperBound or None
        Proven upper bound on the decay rate under the limits (None: none proven).
    stats : SynthesisStats
        How the design was found (informative).
    lambda_source : {"friction model", "given"}
        Where lambda came from. A design for the friction model's own lambda claims to cover
        the plant's friction, and :meth:`recheck` checks that it does; a given lambda (above the
        model's, say) certifies any friction whose slope never drops below it, which need not
        be the plant's model (:attr:`covers_friction` says).
    """

    problem: Problem
    gains: Gains
    certificate: Certificate
    lambda_source: str = "friction model"
    binding: Binding = Binding.NOT_COMPUTED
    upper_bound: UpperBound | None = None
    stats: SynthesisStats = field(default_factory=SynthesisStats)
    #: The reports of :meth:`recheck`, by whether they cover the plant's friction (computed once).
    _rechecks: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not isinstance(self.problem, Problem):
            raise InputError(f"problem must be a frictobs Problem, received {type(self.problem).__name__}")
        self.problem.check(self.gains)
        object.__setattr__(self, "binding", Binding(self.binding))
        if self.lambda_source not in ("friction model", "given"):
            raise InputError(
                f"lambda_source must be 'friction model' or 'given', received {self.lambda_source!r}"
            )

    # -- views ---------------------------------------------------------------------------
    @property
    def limits(self) -> Limits:
        return self.problem.limits

    @property
    def beta(self) -> float:
        return self.certificate.beta

    @property
    def alpha(self) -> float:
        return self.certificate.alpha

    @property
    def beta_sup(self) -> float | None:
        """The proven upper bound on the decay rate [1/s], or None when none is proven."""
        return None if self.upper_bound is None else self.upper_bound.value

    @property
    def gap(self) -> float | None:
        """1 - beta / beta_sup: how far below the proven bound the design is (None: unknown)."""
        return None if self.upper_bound is None else 1.0 - self.beta / self.upper_bound.value

    @property
    def covers_friction(self) -> bool | None:
        """The plant's friction model has a sector constant no lower than the certified lambda
        (None without a friction model)."""
        if self.plant.friction is None:
            return None
        own = self.plant.friction.sector_constant()
        return bool(own >= self.lam - 1e-9 * max(abs(self.lam), 1.0))

    @property
    def observer_poles(self) -> np.ndarray:
        """Eigenvalues of M = A - L C - lambda B H [1/s]."""
        return np.linalg.eigvals(self.problem.error_matrices(self.gains)[0])

    @property
    def controller_poles(self) -> np.ndarray | None:
        """Eigenvalues of A + B N [1/s]."""
        return None if self.N is None else np.linalg.eigvals(self.plant.A + self.plant.B @ self.N)

    # -- checks --------------------------------------------------------------------------
    def recheck(self, *, plant_friction: bool = False) -> CertificateReport:
        """Re-derive every claim with numpy alone (:func:`recheck_design`), once: the report is
        carried with the design (it is frozen, so the answer cannot change), and later calls,
        by the synthesis, its JSON, the command line or a plot, return it.

        Parameters
        ----------
        plant_friction : bool, keyword-only
            Check that the plant's friction model is covered by the certified lambda whatever
            the lambda's source (also for a given lambda). A design file carries its plant, so
            :func:`load_design` and :func:`frictobs.simulation.simulate_design` ask for it: an
            edited friction (or ``lambda_source``) cannot make the certificate claim a friction
            it does not cover.
        """
        covers = self.plant.friction is not None and (
            bool(plant_friction) or self.lambda_source == "friction model"
        )
        report = self._rechecks.get(covers)
        if report is None:
            report = recheck_design(self, plant_friction=covers)
            self._rechecks[covers] = report
        return report

    # -- python-control (frictobs.interop.control) ----------------------------------------------------
    def observer_system(self, rate: float | None = None) -> Any:
        """The observer as a ``control.StateSpace`` from y to [N xh; z] (continuous, or ZOH at
        ``rate`` [Hz]); :func:`frictobs.interop.control.observer_system`."""
        from frictobs.interop.control import observer_system

        return observer_system(self, rate=rate)

    def controller_system(
        self, rate: float | None = None, *, scheme: str | None = None, tracking: bool = False
    ) -> Any:
        """The controller y -> u with the compensation of eq. (11) as a ``control.nlsys``
        (continuous, or sampled at ``rate`` [Hz] with ``scheme``, default the implicit one; with
        ``tracking`` the further inputs x_r and u_ff);
        :func:`frictobs.interop.control.controller_system`."""
        from frictobs.interop.control import controller_system

        return controller_system(self, rate=rate, scheme=scheme, tracking=tracking)

    def verify(self) -> Verification:
        """The exact decision of Theorems 1 and 2 for this design's gains (no solver)."""
        from frictobs.checks.verification import verify

        return verify(self.problem, self.gains, certificate=False)

    # -- JSON ----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``frictobs synthesize --json`` (API shapes: L n x m, k m, N 1 x n)."""
        p = self.plant
        return {
            "plant": p.to_dict(),
            "A": p.A.tolist(),
            "B": p.B.tolist(),
            "C": p.C.tolist(),
            "E": p.E.tolist(),
            "lambda": self.lam,
            "lambda_source": self.lambda_source,
            **self.gains.to_dict(),
            "P": self.certificate.P.tolist(),
            "beta": self.beta,
            "alpha": self.alpha,
            "beta_sup": self.beta_sup,
            "upper_bound": None if self.upper_bound is None else self.upper_bound.to_dict(),
            "limits": self.limits.to_dict(),
            "binding": self.binding.value,
            "observer_poles": _cplx(self.observer_poles),
            "controller_poles": _cplx(self.controller_poles),
            "verification": self.recheck().to_dict(),
            "stats": self.stats.to_dict(),
        }

    def to_json(self, **kwargs: Any) -> str:
        from frictobs.io.jsonio import dumps

        return dumps(self.to_dict(), **kwargs)

    @classmethod
    def from_dict(cls, data: Any, *, source: str = "design") -> Design:
        """Read the JSON of ``frictobs synthesize --json`` back (no re-check; see load_design)."""
        if not isinstance(data, dict):
            raise InputError(f"{source} must be a JSON object, received {type(data).__name__}")
        missing = [k for k in ("plant", "lambda", "L", "k", "P", "beta") if k not in data]
        if missing:
            raise InputError(f"{source} lacks {missing}; give a design's JSON (Design.to_dict, `json`)")
        plant = Plant.from_dict(data["plant"], source=f"{source}: plant")
        n, m = plant.n, plant.m
        N = data.get("N")
        lambda_source = data.get("lambda_source", "friction model")
        if lambda_source == "argument":  # the name of earlier versions
            lambda_source = "given"
        problem = Problem(
            plant,
            as_finite(f"{source}: lambda", data["lambda"]),
            Limits.from_dict(data.get("limits"), source=f"{source}: limits"),
            lambda_source if lambda_source in ("friction model", "given") else "given",
        )
        gains = Gains(
            L=as_matrix(f"{source}: L", data["L"], (n, m)),
            k=as_vector(f"{source}: k", data["k"], m),
            N=None if N is None else as_matrix(f"{source}: N", N, (1, n)),
        )
        binding = data.get("binding", Binding.NOT_COMPUTED.value)
        try:
            binding = Binding(binding)
        except ValueError:
            known = ", ".join(b.value for b in Binding)
            raise InputError(f"{source}: binding must be one of {known}; received {binding!r}") from None
        stats = data.get("stats", data.get("info"))
        beta = as_finite(f"{source}: beta", data["beta"])
        upper = UpperBound.from_dict(data.get("upper_bound"), source=f"{source}: upper_bound")
        return cls(
            problem=problem,
            gains=gains,
            lambda_source=lambda_source,
            certificate=Certificate(P=as_matrix(f"{source}: P", data["P"], (n, n)), beta=beta),
            binding=binding,
            upper_bound=upper,
            stats=SynthesisStats.from_dict(stats, source=f"{source}: stats"),
        )


def load_design(path: str | Path, *, recheck: bool = True) -> Design:
    """Read a design JSON file written by ``frictobs synthesize --json``.

    With ``recheck`` (default) the design is re-verified on load (:meth:`Design.recheck` with
    ``plant_friction=True``: the certificate, Theorem 2, the limits, and that the friction
    model of the file's plant has a sector constant no lower than the certified lambda) and a
    design that fails, a hand-edited file for instance, raises :class:`CertificateError` with
    the failed checks; ``recheck=False`` returns it unchecked (for a study of an uncertified
    design: then say so in every output).
    """
    from frictobs.io.jsonio import read_json

    data = read_json(path, what="design file")
    design = Design.from_dict(data, source=str(path))
    if recheck:
        report = design.recheck(plant_friction=True)
        if not report.passed:
            again = "Synthesise it again"
            if design.covers_friction is False:
                own = design.plant.friction.sector_constant()
                again = (
                    f"The plant's friction has lambda = {own:.6g} below the certified {design.lam:.6g}: "
                    "synthesise it again for that friction (without `lam`: the friction model's own)"
                )
            raise CertificateError(
                f"design file {str(path)!r} fails its re-check: {'; '.join(report.failures)}. "
                f"{again}, or run it knowingly uncertified "
                "(`uncertified`; load_design(..., recheck=False))."
            )
    return design
