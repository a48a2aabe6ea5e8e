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

from frictobs.errors import (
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


def _version() -> str:
    """The installed distribution's version (pyproject.toml is the one source)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("frictobs")
    except PackageNotFoundError:  # run from a source tree that is not installed
        return "0+unknown"


__version__ = _version()

#: Public names imported on first use (PEP 562): ``frictobs.synthesize`` etc. The simulator is
#: the package ``frictobs.simulation`` (``frictobs.simulation`` re-exports its public names).
_LAZY = {
    "TABLE_I": "frictobs.model.paper",
    "Binding": "frictobs.model.problem",
    "Gains": "frictobs.model.problem",
    "Limits": "frictobs.model.problem",
    "Problem": "frictobs.model.problem",
    "FrictionModel": "frictobs.model.friction",
    "StribeckBranch": "frictobs.model.friction",
    "Plant": "frictobs.model.plant",
    "load_plant": "frictobs.model.plant",
    "rotating_arm": "frictobs.model.plant",
    "Certificate": "frictobs.checks.certificate",
    "check_certificate": "frictobs.checks.certificate",
    "Design": "frictobs.synthesis.design",
    "load_design": "frictobs.synthesis.design",
    "synthesize": "frictobs.synthesis.observer",
    "max_decay_rate": "frictobs.synthesis.observer",
    "verify": "frictobs.checks.verification",
    "place": "frictobs.synthesis.feedback",
    "fit_friction": "frictobs.identification",
    "read_friction_csv": "frictobs.identification",
    "simulate_design": "frictobs.simulation",
    "simulate_batch": "frictobs.simulation",
    "fig4": "frictobs.simulation",
    "noise_gain": "frictobs.analysis.noise",
    "lab_report": "frictobs.analysis.lab",
    "sampled_check": "frictobs.analysis.sampled",
    "synthesize_noise_limited": "frictobs.analysis.noise_limit",
    "tradeoff": "frictobs.analysis.tradeoff",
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
