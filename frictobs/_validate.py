"""Input checks shared by the public functions: shapes, finiteness, numbers, counts, sizes.

Every public function checks its inputs at its boundary with these helpers, once; values built
from them (:class:`~frictobs.model.plant.Plant`, :class:`~frictobs.model.problem.Problem`,
:class:`~frictobs.model.problem.Gains`) are passed on whole and not checked again. The plant's
own check, ``as_plant``, lives beside the class (:func:`frictobs.model.plant.as_plant`): this
module sits below the model in the import graph. Messages name the Python parameter.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from frictobs.errors import InputError, NonFiniteError, ShapeError

__all__ = [
    "MAX_ENTRY",
    "as_count",
    "as_finite",
    "as_matrix",
    "as_measurements",
    "as_positive",
    "as_vector",
    "check_magnitude",
]

#: Largest magnitude of an entry frictobs designs with or checks (plant matrices, gains, P,
#: poles): beyond it, products of entries (the LMI data, eigenvalue problems, the polynomials
#: of the SPR test) leave the range where double precision is meaningful.
MAX_ENTRY = 1e100


def _shown(value: Any, limit: int = 120) -> str:
    """``repr(value)`` on one line (numpy prints arrays over several), cut to ``limit`` characters."""
    text = " ".join(repr(value).split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _describe(value: Any) -> str:
    arr = np.asarray(value, dtype=object)
    return f"shape {arr.shape}" if arr.ndim else f"scalar {value!r}"


def _holds_bool(value: Any) -> bool:
    """Whether nested lists or tuples hold a boolean anywhere (numpy turns ``[[True], [1]]``
    into the integers ``[[1], [1]]``, so the dtype alone does not show it)."""
    stack, seen = [value], 0
    while stack:
        v = stack.pop()
        if isinstance(v, (bool, np.bool_)):
            return True
        if isinstance(v, (list, tuple)):
            seen += len(v)
            if seen > 10_000_000:  # far beyond any matrix frictobs takes: numpy decides the rest
                return False
            stack.extend(v)
    return False


def _real_array(name: str, value: Any, what: str) -> np.ndarray:
    """``value`` as a float array; booleans, strings and complex numbers are refused (numpy
    would silently turn them into numbers or drop the imaginary part)."""
    if isinstance(value, (str, bytes, bool, dict)) or _holds_bool(value):
        raise InputError(f"{name} must be {what}, received {_shown(value)}")
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputError(f"{name} must be {what}, received {_shown(value)} ({exc})") from None
    if raw.dtype.kind in "bUSV":
        raise InputError(f"{name} must be {what}, received {_shown(value)}")
    if raw.dtype.kind == "O" and any(isinstance(v, (str, bytes, bool)) for v in raw.ravel()):
        raise InputError(f"{name} must be {what}, received {_shown(value)}")
    if raw.dtype.kind == "c" or (raw.dtype.kind == "O" and any(isinstance(v, complex) for v in raw.ravel())):
        raise InputError(f"{name} must be real, received complex entries {_shown(value)}")
    try:
        return np.array(raw, dtype=float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise InputError(f"{name} must be {what}, received {_shown(value)} ({exc})") from None


def as_matrix(name: str, value: Any, shape: tuple[int | None, int | None]) -> np.ndarray:
    """Return ``value`` as a finite float matrix of the given shape (None: any size).

    A 1-D input is accepted where one of the dimensions is 1 (a row or a column).
    """
    arr = _real_array(name, value, "a numeric matrix")
    rows, cols = shape
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    if arr.ndim == 1:
        arr = arr.reshape(-1, 1) if cols == 1 and rows != 1 else arr.reshape(1, -1)
    if arr.ndim != 2:
        raise ShapeError(f"{name} must be a matrix, received an array of {_describe(value)}")
    want = f"({'n' if rows is None else rows}, {'any' if cols is None else cols})"
    if (rows is not None and arr.shape[0] != rows) or (cols is not None and arr.shape[1] != cols):
        raise ShapeError(f"{name} must have shape {want}, received shape {arr.shape}")
    if arr.size == 0:
        raise ShapeError(f"{name} is empty (shape {arr.shape})")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{name} has non-finite entries (NaN or inf): {arr.tolist()}")
    return arr


def as_vector(name: str, value: Any, length: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite 1-D float array (of the given length)."""
    arr = _real_array(name, value, "a list of numbers").ravel()
    if length is not None and arr.size != length:
        raise ShapeError(f"{name} must have {length} entries, received {arr.size}: {arr.tolist()}")
    if not np.all(np.isfinite(arr)):
        raise NonFiniteError(f"{name} has non-finite entries (NaN or inf): {arr.tolist()}")
    return arr


def as_finite(name: str, value: Any) -> float:
    """Return ``value`` as a finite float (booleans, strings and complex numbers are refused)."""
    if isinstance(value, (str, bytes, bool, complex, np.bool_)):
        raise InputError(f"{name} must be a real number, received {_shown(value)}")
    if isinstance(value, (list, tuple, dict, set)):  # numpy cannot even look at a ragged list
        raise InputError(f"{name} must be a number, received {_shown(value)}")
    if np.iscomplexobj(value):
        raise InputError(f"{name} must be a real number, received {_shown(value)}")
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{name} must be a number, received {_shown(value)}") from None
    if not math.isfinite(x):
        raise NonFiniteError(f"{name} must be finite, received {x}")
    return x


def as_positive(name: str, value: Any, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a finite positive (or non-negative) float."""
    x = as_finite(name, value)
    if x < 0 or (x == 0 and not allow_zero):
        need = "non-negative" if allow_zero else "positive"
        raise InputError(f"{name} must be {need}, received {x}")
    return x


def as_count(name: str, value: Any, *, minimum: int = 1, maximum: int | None = None, what: str = "") -> int:
    """Return ``value`` as an ``int`` in ``[minimum, maximum]``: ``"{name} must be an integer >=
    {minimum} ({what}), received ..."`` otherwise (booleans and non-integral numbers such as
    ``2.0`` are refused; ``what`` is an optional meaning, e.g. ``"runs per chunk"``)."""
    need = f"an integer >= {minimum}" if maximum is None else f"an integer in [{minimum}, {maximum}]"
    note = f" ({what})" if what else ""
    if (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, numbers.Integral)
        or value < minimum
        or (maximum is not None and value > maximum)
    ):
        raise InputError(f"{name} must be {need}{note}, received {_shown(value)}")
    return int(value)


def check_magnitude(name: str, value: Any, *, action: str, remedy: str) -> None:
    """Refuse an array with an entry of magnitude beyond :data:`MAX_ENTRY` (or infinite; NaN is
    left to the caller's own check): ``"{name} has an entry of magnitude ..., beyond what double
    precision can {action} (at most 1e+100); {remedy}"``."""
    arr = np.abs(np.asarray(value))
    big = float(np.max(arr)) if arr.size else 0.0
    if big > MAX_ENTRY:
        raise InputError(
            f"{name} has an entry of magnitude {big:.3g}, beyond what double precision can {action} "
            f"(at most {MAX_ENTRY:g}); {remedy}"
        )


def as_measurements(y: Any, m: int) -> list[float]:
    """``y`` (a number, or m numbers) as m finite floats, the measurements of one controller step;
    anything else is an InputError."""
    items = [y] if np.ndim(y) == 0 else list(np.ravel(np.asarray(y, dtype=object)))
    if len(items) != m:
        raise InputError(f"step needs {m} measured value(s), received {len(items)}")
    out = []
    for v in items:
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
            raise InputError(f"step needs real numbers (the measured positions), received {repr(v)[:80]}")
        try:
            x = float(v)
        except OverflowError:
            bits = int(v).bit_length()
            raise InputError(
                f"step needs measurements within double precision, received {bits}-bit integer"
            ) from None
        if not math.isfinite(x):
            raise InputError(f"step needs finite measurements, received {x}; check the encoder reading")
        out.append(x)
    return out
