"""The result of a synthesis: gains, limits, certificate, and its self-check.

A :class:`Design` holds the observer gain L, the weighting k, the state-feedback gain N, the
KYP certificate (P, beta, alpha) and the limits it was designed under. ``design.verify()``
re-derives every claim from L, k, N and P with numpy alone (see :mod:`frictobs.certificate`);
``design.to_dict()`` is the JSON of ``frictobs synthesize --json`` and
:meth:`Design.from_dict` reads it back (``frictobs simulate --design``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ._validate import as_finite, as_matrix, as_vector
from .certificate import Certificate, CertificateReport, Check, check_certificate
from .errors import InputError, PlantFileError
from .plant import Plant

__all__ = ["Design", "Limits", "gains_dict", "hurwitz_check", "load_design"]


@dataclass(frozen=True)
class Limits:
    """Explicit limits of a synthesis (the decay rate is unbounded without them).

    Attributes
    ----------
    max_pole_radius : float or None
        Observer poles (eigenvalues of M) inside the disk |s| < r [rad/s].
    max_k : float or None
        |k_i| <= k_max for every entry of the weighting k [-].
    """

    max_pole_radius: float | None = None
    max_k: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {"max_pole_radius": self.max_pole_radius, "max_k": self.max_k}


def gains_dict(
    plant: Plant, lam: float, L: np.ndarray, k: np.ndarray, N: np.ndarray | None
) -> dict[str, Any]:
    """The JSON keys shared by designs and verifications: plant, its matrices, lambda, gains."""
    return {
        "plant": plant.to_dict(),
        "A": plant.A.tolist(),
        "B": plant.B.tolist(),
        "C": plant.C.tolist(),
        "E": plant.E.tolist(),
        "lambda": lam,
        "L": L.tolist(),
        "k": k.tolist(),
        "N": None if N is None else N.ravel().tolist(),
    }


def hurwitz_check(A: np.ndarray, B: np.ndarray, N: np.ndarray) -> Check:
    """Theorem 2: A + B N Hurwitz (max Re eig < 0)."""
    abscissa = float(np.max(np.linalg.eigvals(A + B @ N).real))
    return Check("A + B N Hurwitz (max Re eig) [1/s]", abscissa < 0, abscissa, "< 0")


@dataclass(frozen=True, eq=False)
class Design:
    """A certified observer-based friction compensator (eq. 10-12, Theorems 1 and 2).

    Attributes
    ----------
    plant : Plant
    lam : float
        Sector constant lambda used [N m s/rad].
    L : (n, m) array
        Observer gain [1/s and 1/s^2 for the arm].
    k : (m,) array
        Weighting of the output error in the compensator's velocity (eq. 10) [1/s for the arm].
    N : (1, n) array or None
        State-feedback gain [N m/rad, N m s/rad for the arm].
    certificate : Certificate
        P, beta [1/s], alpha [-] of eq. (15).
    limits : Limits
        Limits the synthesis respected.
    binding : str
        Which limit is active at the optimum ("max_pole_radius", "max_k", "both", "none").
    beta_sup : float
        Supremum of the decay rate the LMI admits under the limits [1/s] (bisection bracket).
    info : dict
        Solver statistics (iterations, solves, timings); informative only.
    """

    plant: Plant
    lam: float
    L: np.ndarray
    k: np.ndarray
    N: np.ndarray | None
    certificate: Certificate
    limits: Limits = field(default_factory=Limits)
    binding: str = "none"
    beta_sup: float = float("nan")
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("L", "k", "N"):
            value = getattr(self, name)
            if value is not None:
                value = np.array(value, dtype=float)  # a private, read-only copy
                value.setflags(write=False)
                object.__setattr__(self, name, value)

    @property
    def beta(self) -> float:
        return self.certificate.beta

    @property
    def alpha(self) -> float:
        return self.certificate.alpha

    @property
    def observer_poles(self) -> np.ndarray:
        """Eigenvalues of M = A - L C - lambda B H [1/s]."""
        from .certificate import observer_matrices

        p = self.plant
        M, _ = observer_matrices(p.A, p.B, p.C, p.E, self.lam, self.L, self.k)
        return np.linalg.eigvals(M)

    @property
    def controller_poles(self) -> np.ndarray | None:
        """Eigenvalues of A + B N [1/s]."""
        return None if self.N is None else np.linalg.eigvals(self.plant.A + self.plant.B @ self.N)

    def verify(self) -> CertificateReport:
        """Re-check the certificate (and Theorem 2 when N is set) from L, k, N, P alone (numpy)."""
        p = self.plant
        report = check_certificate(p.A, p.B, p.C, p.E, self.lam, self.L, self.k, self.certificate)
        if self.N is None:
            return report
        return CertificateReport((*report.checks, hurwitz_check(p.A, p.B, self.N)))

    def to_dict(self) -> dict[str, Any]:
        """The JSON object of ``frictobs synthesize --json``."""
        report = self.verify()

        def cplx(z: np.ndarray | None) -> list | None:
            return None if z is None else [[float(v.real), float(v.imag)] for v in np.sort_complex(z)]

        return {
            **gains_dict(self.plant, self.lam, self.L, self.k, self.N),
            "P": self.certificate.P.tolist(),
            "beta": self.beta,
            "beta_sup": self.beta_sup,
            "alpha": self.alpha,
            "limits": self.limits.to_dict(),
            "binding": self.binding,
            "observer_poles": cplx(self.observer_poles),
            "controller_poles": cplx(self.controller_poles),
            "verification": report.to_dict(),
            "info": self.info,
        }

    def to_json(self, **kwargs: Any) -> str:
        return json.dumps(self.to_dict(), **kwargs)

    @classmethod
    def from_dict(cls, data: dict[str, Any], *, source: str = "design") -> Design:
        """Read the JSON of ``frictobs synthesize --json`` back (P is re-checked by verify())."""
        if not isinstance(data, dict):
            raise InputError(f"{source} must be a JSON object, received {type(data).__name__}")
        missing = [k for k in ("plant", "lambda", "L", "k", "P", "beta") if k not in data]
        if missing:
            raise InputError(f"{source} lacks {missing}; give the output of `frictobs synthesize --json`")
        plant = Plant.from_dict(data["plant"], source=f"{source}: plant")
        n, m = plant.n, plant.m
        N = data.get("N")
        lim = data.get("limits") or {}
        return cls(
            plant=plant,
            lam=as_finite("lambda", data["lambda"]),
            L=as_matrix("L", data["L"], (n, m)),
            k=as_vector("k", data["k"], m),
            N=None if N is None else as_matrix("N", N, (1, n)),
            certificate=Certificate(
                P=as_matrix("P", data["P"], (n, n)), beta=as_finite("beta", data["beta"])
            ),
            limits=Limits(max_pole_radius=lim.get("max_pole_radius"), max_k=lim.get("max_k")),
            binding=str(data.get("binding", "none")),
            beta_sup=float("nan") if data.get("beta_sup") is None else float(data["beta_sup"]),
            info=dict(data.get("info") or {}),
        )


def load_design(path: str | Path) -> Design:
    """Read a design JSON file written by ``frictobs synthesize --json``."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise PlantFileError(f"cannot read design file {str(path)!r}: {exc.strerror}") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"design file {str(path)!r} is not valid JSON: {exc}") from None
    return Design.from_dict(data, source=str(path))
