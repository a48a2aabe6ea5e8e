"""Measured friction data: the CSV format of ``frictobs fit`` and synthetic experiments.

A data file has a header row naming the columns ``velocity`` [rad/s] and ``torque`` [N m]
(the average input torque at that constant velocity, with the sign of the motion; other
columns are ignored), as in the experiment of section V.A. :func:`synthetic_experiment`
generates such data from a friction model (eq. 28 with full viscous terms) with seeded noise
and optional gross outliers.
"""

from __future__ import annotations

import csv
import io
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from frictobs.errors import DataError, InputError
from frictobs.io.atomic import write_text
from frictobs.model.friction import FrictionModel
from frictobs.model.paper import TABLE_I

__all__ = ["FrictionData", "read_friction_csv", "synthetic_experiment", "write_friction_csv"]


# -- CSV -----------------------------------------------------------------------------------
#: Magnitudes a measurement may have (or exactly 0): the fit works in double precision with
#: squares and logarithms of speeds and torques, which over- or underflow beyond these.
DATA_MAX, DATA_MIN = 1e100, 1e-100
_RANGE = f"outside what the fit can use (a finite magnitude between {DATA_MIN:g} and {DATA_MAX:g}, or 0)"


def _in_range(x: float) -> bool:
    return x == 0.0 or DATA_MIN <= abs(x) <= DATA_MAX


@dataclass(frozen=True, eq=False)
class FrictionData:
    """Constant-velocity friction measurements read from a CSV file.

    Attributes
    ----------
    velocity : ndarray
        Constant velocities v_k [rad/s] (read-only).
    torque : ndarray
        Average input torques u(v_k) at those velocities [N m] (read-only).
    source : str
        File the data came from.
    """

    velocity: np.ndarray
    torque: np.ndarray
    source: str = "data"

    def __post_init__(self) -> None:
        v = np.array(self.velocity, dtype=float).ravel()
        t = np.array(self.torque, dtype=float).ravel()
        if v.size != t.size:
            raise DataError(
                f"velocity has {v.size} entries but torque has {t.size}; need one torque per velocity"
            )
        for label, arr in (("velocity", v), ("torque", t)):
            bad = [float(x) for x in arr if not _in_range(float(x))]
            if bad:
                raise DataError(f"{label} holds {bad[0]!r}, {_RANGE}; check the units")
        v.setflags(write=False)
        t.setflags(write=False)
        object.__setattr__(self, "velocity", v)
        object.__setattr__(self, "torque", t)

    @property
    def n(self) -> int:
        """Number of rows."""
        return int(self.velocity.size)

    def points(self) -> np.ndarray:
        """The (n, 2) array of (velocity [rad/s], torque [N m]) rows."""
        return np.column_stack([self.velocity, self.torque])


def _csv_rows(path: str | Path) -> list[tuple[int, list[str]]]:
    """The non-blank rows of a UTF-8 CSV file with their line numbers (1-based), else DataError
    naming the file (unreadable, not UTF-8, not a CSV)."""
    from frictobs.io.jsonio import read_input_bytes

    name = str(path)
    raw = read_input_bytes(path, what="data file", error=DataError)
    try:
        fh = io.StringIO(raw.decode("utf-8-sig"), newline="")
        return [(i, row) for i, row in enumerate(csv.reader(fh), start=1) if any(c.strip() for c in row)]
    except UnicodeDecodeError as exc:
        raise DataError(
            f"{name}: not a UTF-8 text file ({exc.reason} at byte {exc.start}); need a CSV"
        ) from None
    except csv.Error as exc:
        raise DataError(f"{name}: not a readable CSV file ({exc})") from None


def read_friction_csv(path: str | Path) -> FrictionData:
    """Read constant-velocity friction data from a CSV file.

    The first row is a header that must name the columns ``velocity`` (rad/s) and ``torque``
    (N m, the average input torque at that constant velocity, with the sign of the motion);
    names are matched after stripping blanks and ignoring case, other columns are ignored,
    blank lines are skipped. Every cell of the two columns must be a finite number. Rows with
    velocity exactly 0 are kept here and dropped (and counted) by
    :func:`frictobs.identification.fit_friction`.

    Raises
    ------
    DataError
        The file cannot be read or decoded, has no header, lacks a column, or holds a cell
        that is not a finite number (the message names the line and the cell).
    """
    name = str(path)
    rows = _csv_rows(path)
    if not rows:
        raise DataError(f"{name}: the file is empty; need a header row 'velocity,torque' and data rows")
    header = [c.strip().lower() for c in rows[0][1]]
    missing = [c for c in ("velocity", "torque") if c not in header]
    if missing:
        found = [c.strip() for c in rows[0][1]]
        hint = "; separate the cells with commas" if len(found) == 1 and ";" in found[0] else ""
        raise DataError(
            f"{name}: column(s) {missing} missing from the header (line {rows[0][0]}); found columns "
            f"{found}; need 'velocity' (rad/s) and 'torque' (N m){hint}"
        )
    iv, it = header.index("velocity"), header.index("torque")
    need = max(iv, it) + 1
    values = np.empty((len(rows) - 1, 2))
    for j, (line, row) in enumerate(rows[1:]):
        if len(row) < need:
            raise DataError(
                f"{name}, line {line}: {len(row)} cell(s), the header has {len(header)}; "
                "every row needs a velocity and a torque"
            )
        for col, (idx, label) in enumerate(((iv, "velocity"), (it, "torque"))):
            cell = row[idx].strip()
            try:
                x = float(cell)
            except ValueError:
                raise DataError(
                    f"{name}, line {line}: {label} cell {cell!r} is not a number; "
                    "use plain decimal numbers (dot as decimal separator)"
                ) from None
            if not math.isfinite(x):
                raise DataError(
                    f"{name}, line {line}: {label} is {cell!r}; every velocity and torque must be "
                    "a finite number (remove or re-measure that point)"
                )
            if not _in_range(x):
                raise DataError(
                    f"{name}, line {line}: {label} is {cell!r}, {_RANGE}; check the units of that point"
                )
            values[j, col] = x
    if values.shape[0] == 0:
        raise DataError(f"{name}: the header has no data rows below it")
    return FrictionData(velocity=values[:, 0], torque=values[:, 1], source=name)


def write_friction_csv(path: str | Path, velocity: Any, torque: Any) -> Path:
    """Write (velocity [rad/s], torque [N m]) pairs in the format :func:`read_friction_csv` reads.

    Velocities are written with 6 significant digits, torques with 6 decimals (1e-6 N m).
    The file is written atomically (a temporary file, then a rename): a failed write leaves
    a previous file as it was and raises :class:`~frictobs.errors.InputError`.
    """
    v = np.asarray(velocity, dtype=float).ravel()
    t = np.asarray(torque, dtype=float).ravel()
    if v.size != t.size:
        raise DataError(
            f"velocity has {v.size} entries but torque has {t.size}; need one torque per velocity"
        )
    bad = ~(np.isfinite(v) & np.isfinite(t))
    if bad.any():
        raise DataError(
            f"row {int(np.flatnonzero(bad)[0]) + 1} has a non-finite velocity or torque; "
            "the CSV format holds finite numbers only"
        )
    for label, arr in (("velocity", v), ("torque", t)):
        out = [i for i, x in enumerate(arr) if not _in_range(float(x))]
        if out:
            raise DataError(f"row {out[0] + 1}: {label} {float(arr[out[0]])!r} is {_RANGE}")
    lines = ["velocity,torque"] + [f"{a:.6g},{b:.6f}" for a, b in zip(v, t, strict=True)]
    return write_text(path, "\n".join(lines) + "\n", what="data file")


# -- synthetic experiments -------------------------------------------------------------------
def synthetic_experiment(
    model: FrictionModel = TABLE_I,
    *,
    n_per_side: int = 40,
    speed_range: tuple[float, float] = (0.005, 2.0),
    noise: float = 0.005,
    outliers: int = 0,
    outlier_size: float = 0.3,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray]:
    """Constant-velocity experiment on ``model``: (velocity [rad/s], torque [N m]).

    Speeds are log-spaced over ``speed_range`` on each side (negative side first, ascending
    velocity); torque is F(v) (eq. 28 with full viscous terms) plus Gaussian noise of standard
    deviation ``noise`` [N m]; ``outliers`` points, drawn at random, get an extra
    ``+/- outlier_size`` [N m] with random sign. Everything is drawn from
    ``numpy.random.default_rng(seed)``.
    """
    lo, hi = speed_range
    if not 0 < lo < hi:
        raise InputError(f"speed_range must satisfy 0 < low < high, received {speed_range}")
    if n_per_side < 1 or not 0 <= outliers <= 2 * n_per_side:
        raise InputError(
            f"need n_per_side >= 1 and 0 <= outliers <= 2 n_per_side, received {n_per_side}, {outliers}"
        )
    rng = np.random.default_rng(seed)
    s = np.geomspace(lo, hi, n_per_side)
    v = np.concatenate([-s[::-1], s])
    tau = model.force(v) + rng.normal(0.0, noise, v.size)
    if outliers:
        idx = rng.choice(v.size, size=outliers, replace=False)
        tau[idx] += outlier_size * rng.choice([-1.0, 1.0], size=outliers)
    return v, tau
