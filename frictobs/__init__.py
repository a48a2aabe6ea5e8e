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
from .friction import TABLE_I, FrictionModel, StribeckBranch
from .plant import Plant, load_plant, rotating_arm

__version__ = "0.1.0"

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
    "load_design",
    "load_plant",
    "rotating_arm",
]
