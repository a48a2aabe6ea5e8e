"""frictobs: certified observer-based friction compensation without velocity measurement.

Implements the design of "Observer-based friction compensation" (passivity / SPR / KYP):
friction models and their sector constant (eq. 1-8), KYP-LMI synthesis of the observer
gain L and weighting k with maximal certified decay rate (Theorem 1, eq. 18), pole placement
of N (Theorem 2), a solver-independent re-check of every certificate, and set-valued
closed-loop simulation of the paper's experiment.

``import frictobs`` loads only numpy and the small value types; everything heavy (scipy,
cvxpy, numba, matplotlib, python-control) is imported by the functions that need it, so
that ``frictobs --help`` stays fast (PEP 562 lazy names below).
"""

from __future__ import annotations

from .errors import (
    AssumptionError,
    CertificateError,
    DataError,
    FrictobsError,
    InfeasibleError,
    InputError,
    NonFiniteError,
    PlantFileError,
    SamplingError,
    ShapeError,
    StructureError,
)

__version__ = "0.2.0"

#: Public names imported on first use (PEP 562): ``frictobs.synthesize`` etc. The simulator is
#: the package ``frictobs.simulation`` (``frictobs.simulate`` re-exports its public names).
_LAZY = {
    "TABLE_I": "frictobs.paper",
    "Binding": "frictobs.problem",
    "Gains": "frictobs.problem",
    "Limits": "frictobs.problem",
    "Problem": "frictobs.problem",
    "FrictionModel": "frictobs.friction",
    "StribeckBranch": "frictobs.friction",
    "Plant": "frictobs.plant",
    "load_plant": "frictobs.plant",
    "rotating_arm": "frictobs.plant",
    "Certificate": "frictobs.certificate",
    "check_certificate": "frictobs.certificate",
    "Design": "frictobs.design",
    "load_design": "frictobs.design",
    "synthesize": "frictobs.synthesis",
    "max_decay_rate": "frictobs.synthesis",
    "verify": "frictobs.verification",
    "place": "frictobs.feedback",
    "fit_friction": "frictobs.identification",
    "read_friction_csv": "frictobs.identification",
    "simulate_design": "frictobs.simulation",
    "simulate_batch": "frictobs.simulation",
    "fig4": "frictobs.simulation",
    "noise_gain": "frictobs.noise",
    "lab_report": "frictobs.lab",
    "sampled_check": "frictobs.sampled",
    "synthesize_noise_limited": "frictobs.noise_limit",
    "tradeoff": "frictobs.tradeoff",
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'frictobs' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted({*__all__, *_LAZY})


__all__ = [
    "TABLE_I",
    "AssumptionError",
    "Binding",
    "Certificate",
    "CertificateError",
    "DataError",
    "Design",
    "FrictionModel",
    "FrictobsError",
    "Gains",
    "InfeasibleError",
    "InputError",
    "Limits",
    "NonFiniteError",
    "Plant",
    "PlantFileError",
    "Problem",
    "SamplingError",
    "ShapeError",
    "StribeckBranch",
    "StructureError",
    "__version__",
    "check_certificate",
    "fig4",
    "fit_friction",
    "lab_report",
    "load_design",
    "load_plant",
    "max_decay_rate",
    "noise_gain",
    "place",
    "read_friction_csv",
    "rotating_arm",
    "sampled_check",
    "simulate_batch",
    "simulate_design",
    "synthesize",
    "synthesize_noise_limited",
    "tradeoff",
    "verify",
]
