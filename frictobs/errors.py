"""The one exception hierarchy of frictobs.

Every error the library raises on purpose derives from :class:`FrictobsError`. The CLI
turns any of them into a one-line message and an exit code: 2 for bad input
(:class:`InputError` and its subclasses), 1 for a request that no design can satisfy
(:class:`InfeasibleError`), a design that fails its independent re-check
(:class:`CertificateError`), or a computation that double precision could not complete for
valid input (:class:`NumericalError`).
"""

from __future__ import annotations

__all__ = [
    "AssumptionError",
    "CertificateError",
    "DataError",
    "FrictobsError",
    "InfeasibleError",
    "InputError",
    "NonFiniteError",
    "NumericalError",
    "PlantFileError",
    "SamplingError",
    "ShapeError",
    "StructureError",
]


class FrictobsError(Exception):
    """Base class of every error frictobs raises on purpose."""

    exit_code = 2


class InputError(FrictobsError, ValueError):
    """Input that frictobs cannot use; the message says what was received and what to do."""


class ShapeError(InputError):
    """A matrix or vector of the wrong shape."""


class NonFiniteError(InputError):
    """A NaN or infinite entry where a finite number is needed."""


class StructureError(InputError):
    """(A, B) not controllable, (C, A) not observable, or another structural defect."""


class AssumptionError(InputError):
    """A friction model that violates Assumption 1 (incremental sector condition, eq. 5)."""


class PlantFileError(InputError):
    """A plant file (TOML) that cannot be read or does not describe a plant."""


class DataError(InputError):
    """Measured data (CSV) that cannot be used for identification."""


class InfeasibleError(FrictobsError):
    """No design satisfies the request; the message says which limit prevents it."""

    exit_code = 1


class CertificateError(FrictobsError):
    """A design whose certificate failed the solver-independent re-check."""

    exit_code = 1


class NumericalError(FrictobsError):
    """Valid input for which a computation did not complete in double precision (an iteration
    that did not converge); the message says which. Not bad input: exit code 1."""

    exit_code = 1


class SamplingError(FrictobsError):
    """The design is unstable, or its simulated runs diverge, when sampled at the requested rate."""

    exit_code = 1
