"""frictobs: certified observer-based friction compensation without velocity measurement.

Implements the design of "Observer-based friction compensation" (passivity / SPR / KYP):
friction models and their sector constant (eq. 1-8), KYP-LMI synthesis of the observer
gain L and weighting k with maximal certified decay rate (Theorem 1, eq. 18), pole placement
of N (Theorem 2), a solver-independent re-check of every certificate, and set-valued
closed-loop simulation of the paper's experiment.
"""

from __future__ import annotations

from .certificate import Certificate, check_certificate
from .design import Design, Limits, load_design
from .errors import (
    AssumptionError,
    CertificateError,
    DataError,
    FrictobsError,
    InfeasibleError,
    InputError,
    NonFiniteError,
    PlantFileError,
    ShapeError,
    StructureError,
)
from .friction import FrictionModel, StribeckBranch
from .paper import TABLE_I
from .plant import Plant, load_plant, rotating_arm

__version__ = "0.1.0"

#: Lazily imported public functions (PEP 562): ``frictobs.synthesize`` etc. without paying for
#: cvxpy, numba or matplotlib at ``import frictobs``. The simulator is the package
#: ``frictobs.simulation`` (``frictobs.simulate`` re-exports its public names).
_LAZY = {
    "synthesize": "frictobs.synthesis",
    "max_decay_rate": "frictobs.synthesis",
    "verify": "frictobs.verification",
    "place": "frictobs.feedback",
    "fit_friction": "frictobs.identify",
    "read_friction_csv": "frictobs.identify",
    "simulate_design": "frictobs.simulation",
    "simulate_batch": "frictobs.simulation",
    "fig4": "frictobs.simulation",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'frictobs' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*__all__, *_LAZY])


__all__ = [
    "TABLE_I",
    "AssumptionError",
    "Certificate",
    "CertificateError",
    "DataError",
    "Design",
    "FrictionModel",
    "FrictobsError",
    "InfeasibleError",
    "InputError",
    "Limits",
    "NonFiniteError",
    "Plant",
    "PlantFileError",
    "ShapeError",
    "StribeckBranch",
    "StructureError",
    "__version__",
    "check_certificate",
    "fig4",
    "fit_friction",
    "load_design",
    "load_plant",
    "max_decay_rate",
    "place",
    "read_friction_csv",
    "rotating_arm",
    "simulate_batch",
    "simulate_design",
    "synthesize",
    "verify",
]
