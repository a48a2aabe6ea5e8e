"""Per-sample friction logs: constant-velocity runs, their means and standard errors.

Section V.A takes *the average input torque* at each constant velocity as the friction
torque. A drive's log holds the samples, not the averages: ``velocity`` and ``torque`` at
every sample of several constant-velocity runs (a worm drive's EPOS logs: velocity in rpm,
quantised to whole rpm, torque in % of the nominal torque, 500 samples a run). Fitting
eq. (31) to the samples as if they were independent points understates every standard
error, because samples within a run are correlated (the torque ripple and the controller's
wander last many samples). This module turns a log into one point per run:

* **Runs.** Given a run-id column (``run_column``), a run is the set of rows with one id.
  Otherwise runs are found (:func:`segment_runs`): a new run starts where a time column
  goes backwards or jumps by more than ten median steps, where the velocity changes sign,
  where a stretch of zero velocity separates motion, or where the median-filtered velocity
  leaves the run's running mean by more than ``max(rel_tol |mean|, abs_tol)``. Runs shorter
  than ``min_samples`` are transients and are not used (counted and said).
* **Zero-velocity rows.** A stretch of at least :data:`STANDSTILL_SAMPLES` consecutive rows
  at velocity 0 is a standstill (before, between or after the runs): its rows carry no sign
  of motion and are excluded, counted and said. A shorter stretch of zeros inside a moving
  run (the quantiser rounding a slow speed to 0) is kept in that run's mean, counted and said.
* **Per-run estimator.** Each run gives the mean velocity and the mean torque of its rows.
  The standard error of the mean torque is the **batch-means** estimate: the run's ``n`` rows
  are cut into ``b`` = :data:`BATCHES` contiguous batches of ``floor(n / b)`` rows (the last
  ``n mod b`` rows go to the last batch) and ``se = sd(batch means) / sqrt(b)``. Batches much
  longer than the correlation time of the torque noise make the batch means nearly
  independent, so the estimate accounts for the within-run correlation (the naive
  ``sd / sqrt(n)`` is too small by ``sqrt((1 + phi)/(1 - phi))`` for AR(1) noise of
  coefficient phi: 4.4 for phi = 0.9). The fit (:func:`~.fit.fit_friction`) then treats each
  run's mean as one observation; its parameter standard errors come from the scatter of the
  run means about the fitted curve, which also holds any run-to-run variation.
* **Outlying samples.** A row whose torque lies more than :data:`SAMPLE_OUTLIER_Z` robust
  standard deviations (1.4826 MAD) from its run's median is flagged (counted, first lines
  named); it stays in the mean, and the fit's residual check (:mod:`.outliers`) says whether
  the run mean it spoils is an outlier of the fit.

Units: ``velocity_unit`` is one of :data:`VELOCITY_UNITS` (converted to rad/s, or to m/s for
the linear units m/s and mm/s of :data:`LINEAR_VELOCITY_UNITS`);
``torque_scale`` multiplies the torque column to give N m (``9.84e-3 / 100`` for % of a
9.84 mN m nominal torque).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from frictobs.errors import DataError, InputError
from frictobs.identification.data import _RANGE, _csv_rows, _in_range
from frictobs.identification.uncertainty import MAD_TO_SIGMA

__all__ = [
    "BATCHES",
    "LINEAR_VELOCITY_UNITS",
    "SAMPLE_OUTLIER_Z",
    "STANDSTILL_SAMPLES",
    "VELOCITY_UNITS",
    "RawLog",
    "RunTable",
    "batch_means_se",
    "read_log",
    "run_means",
    "segment_runs",
    "velocity_quantum",
]

#: Velocity units a log may use, with their factor to rad/s (rotary) or m/s (linear).
VELOCITY_UNITS = {
    "rad/s": 1.0, "rpm": 2.0 * math.pi / 60.0, "deg/s": math.pi / 180.0, "m/s": 1.0, "mm/s": 1e-3,
}  # fmt: skip
#: The velocity units of a linear axis (the others are rotary).
LINEAR_VELOCITY_UNITS = frozenset({"m/s", "mm/s"})
#: Batches of the batch-means standard error of a run's mean torque.
BATCHES = 10
#: Consecutive zero-velocity rows that make a standstill (excluded) rather than a slow sample.
STANDSTILL_SAMPLES = 3
#: Robust z-score of a sample's torque about its run's median above which it is flagged.
SAMPLE_OUTLIER_Z = 10.0
#: Half-width of the median filter of the velocity used to find runs [samples].
_FILTER = 5


@dataclass(frozen=True, eq=False)
class RawLog:
    """Per-sample rows of a friction log, in SI units.

    Attributes
    ----------
    velocity : ndarray
        Velocity of each row [rad/s].
    torque : ndarray
        Input torque of each row [N m].
    time : ndarray or None
        Time of each row [s, or the log's unit] when the log has a time column.
    run : ndarray or None
        Run id of each row (strings) when a run column was given.
    lines : ndarray
        Line number of each row in the file (for messages).
    source : str
        File the rows came from.
    """

    velocity: np.ndarray
    torque: np.ndarray
    time: np.ndarray | None = None
    run: np.ndarray | None = None
    lines: np.ndarray | None = None
    source: str = "log"

    @property
    def n(self) -> int:
        """Number of rows."""
        return int(self.velocity.size)


def _column_index(header: list[str], name: str, role: str, source: str) -> int:
    low = [c.strip().lower() for c in header]
    key = name.strip().lower()
    if key in low:
        return low.index(key)
    fix = (
        "give the run-id column's header name as `run_column`"
        if role == "run id"
        else "name the columns in `columns` (TIME,VELOCITY,TORQUE; TIME may be '-') or rename them"
    )
    raise DataError(
        f"{source}: no column {name!r} for the {role} in the header {[c.strip() for c in header]}; {fix}"
    )


def read_log(
    path: str | Path,
    *,
    columns: Sequence[str] | None = None,
    run_column: str | None = None,
    velocity_unit: str = "rad/s",
    torque_scale: float = 1.0,
) -> RawLog:
    """Read a CSV of per-sample (or per-run) rows, converting to rad/s and N m.

    Parameters
    ----------
    path : str or Path
        CSV file with a header row.
    columns : (time, velocity, torque), optional
        Header names of the three columns (time may be ``"-"``: none). Default: ``time`` if
        present, ``velocity``, ``torque``. Names are matched ignoring case and blanks.
    run_column : str, optional
        Header name of a run-id column (any text); rows with one id form one run.
    velocity_unit : {"rad/s", "rpm", "deg/s", "m/s", "mm/s"}
        Unit of the velocity column.
    torque_scale : float
        Factor from the torque column to N m (e.g. ``9.84e-3 / 100`` for % of 9.84 mN m).

    Raises
    ------
    InputError
        An unknown unit, a non-positive or non-finite scale, or a malformed ``columns``.
    DataError
        The file cannot be read, lacks a column, or holds a cell that is not a finite number
        (the message names the line and the cell).
    """
    if velocity_unit not in VELOCITY_UNITS:
        raise InputError(f"velocity unit must be one of {list(VELOCITY_UNITS)}, received {velocity_unit!r}")
    if isinstance(torque_scale, bool) or not isinstance(torque_scale, int | float):
        raise InputError(f"torque scale must be a number, received {torque_scale!r}")
    if not (math.isfinite(torque_scale) and torque_scale > 0):
        raise InputError(
            f"torque scale must be a finite number > 0 (the factor to N m), received {torque_scale!r}"
        )
    if columns is not None:
        columns = [str(c) for c in columns]
        if len(columns) != 3 or not all(c.strip() for c in columns):
            raise InputError(
                f"columns must name three columns TIME,VELOCITY,TORQUE (TIME may be '-'), received {columns}"
            )
    name = str(path)
    rows = _csv_rows(path)
    if len(rows) < 2:
        raise DataError(f"{name}: need a header row and data rows")
    header = rows[0][1]
    low = [c.strip().lower() for c in header]
    if columns is None:
        t_name = "time" if "time" in low else "-"
        v_name, f_name = "velocity", "torque"
    else:
        t_name, v_name, f_name = columns
    iv = _column_index(header, v_name, "velocity", name)
    it = _column_index(header, f_name, "torque", name)
    ii = None if t_name.strip() == "-" else _column_index(header, t_name, "time", name)
    ir = None if run_column is None else _column_index(header, run_column, "run id", name)
    wanted = [(iv, "velocity"), (it, "torque")] + ([] if ii is None else [(ii, "time")])
    need = max([i for i, _ in wanted] + ([] if ir is None else [ir])) + 1
    values = np.empty((len(rows) - 1, 3))
    runs, lines = [], np.empty(len(rows) - 1, dtype=int)
    for j, (line, row) in enumerate(rows[1:]):
        if len(row) < need:
            raise DataError(f"{name}, line {line}: {len(row)} cell(s), need at least {need}")
        lines[j] = line
        for col, (idx, label) in enumerate(wanted):
            cell = row[idx].strip()
            try:
                x = float(cell)
            except ValueError:
                raise DataError(
                    f"{name}, line {line}: {label} cell {cell!r} is not a number; "
                    "use plain decimal numbers (dot as decimal separator)"
                ) from None
            if not math.isfinite(x):
                raise DataError(f"{name}, line {line}: {label} is {cell!r}; need a finite number")
            scaled = x * (VELOCITY_UNITS[velocity_unit] if col == 0 else torque_scale if col == 1 else 1.0)
            if col < 2 and not _in_range(scaled):
                raise DataError(
                    f"{name}, line {line}: {label} is {cell!r}, {_RANGE}; check the units of that row"
                )
            values[j, col] = x
        if ir is not None:
            runs.append(row[ir].strip())
    return RawLog(
        velocity=values[:, 0] * VELOCITY_UNITS[velocity_unit],
        torque=values[:, 1] * float(torque_scale),
        time=None if ii is None else values[:, 2].copy(),
        run=None if ir is None else np.array(runs, dtype=object),
        lines=lines,
        source=name,
    )


def _median_filter(v: np.ndarray, half: int) -> np.ndarray:
    from scipy.ndimage import median_filter

    return median_filter(v, size=2 * half + 1, mode="nearest")


def _standstill(v: np.ndarray) -> np.ndarray:
    """Rows in stretches of at least :data:`STANDSTILL_SAMPLES` consecutive zero velocities."""
    zero = v == 0
    out = np.zeros_like(zero)
    i, n = 0, v.size
    while i < n:
        if zero[i]:
            j = i
            while j < n and zero[j]:
                j += 1
            if j - i >= STANDSTILL_SAMPLES:
                out[i:j] = True
            i = j
        else:
            i += 1
    return out


def velocity_quantum(v: np.ndarray) -> float:
    """The smallest positive step between distinct velocities [rad/s] (0 if fewer than two)."""
    u = np.unique(v)
    d = np.diff(u)
    d = d[d > 1e-12 * max(float(np.abs(u).max()), 1e-300)] if d.size else d
    return float(d.min()) if d.size else 0.0


def segment_runs(
    velocity: Any,
    *,
    time: Any = None,
    rel_tol: float = 0.1,
    abs_tol: float | None = None,
    min_samples: int = 20,
) -> np.ndarray:
    """Run label of each row (0, 1, ...; -1 for standstill or transient rows).

    Parameters
    ----------
    velocity : array_like
        Velocity of each row [rad/s], in log order.
    time : array_like, optional
        Time of each row; a step backwards or of more than ten median steps starts a run.
    rel_tol, abs_tol : float
        A run ends where the median-filtered velocity leaves the run's running mean by more
        than ``max(rel_tol |mean|, abs_tol)``; ``abs_tol`` defaults to three velocity quanta
        (the smallest step between distinct velocities).
    min_samples : int
        Shorter runs are transients (label -1).

    Notes
    -----
    Adjacent runs whose speeds differ by less than the tolerance and that are not separated
    by a standstill or a time break are merged; give a run column then.
    """
    v = np.asarray(velocity, dtype=float).ravel()
    n = v.size
    still = _standstill(v)
    tol_abs = 3.0 * velocity_quantum(v) if abs_tol is None else float(abs_tol)
    vf = _median_filter(v, _FILTER)
    brk = np.zeros(n, dtype=bool)
    if time is not None:
        t = np.asarray(time, dtype=float).ravel()
        dt = np.diff(t)
        step = float(np.median(np.abs(dt))) if dt.size else 0.0
        brk[1:] = (dt < 0) | (dt > 10.0 * step) if step > 0 else dt < 0
    labels = np.full(n, -1, dtype=int)
    current, count, mean, sign = -1, 0, 0.0, 0.0
    nxt = 0
    for i in range(n):
        if still[i]:
            current = -1
            continue
        x = vf[i] if vf[i] != 0 else v[i]
        s = math.copysign(1.0, x) if x != 0 else sign
        new = (
            current < 0
            or brk[i]
            or (s != sign and x != 0)
            or abs(x - mean) > max(rel_tol * abs(mean), tol_abs)
        )
        if new:
            current, count, mean, sign = nxt, 0, 0.0, s
            nxt += 1
        labels[i] = current
        count += 1
        mean += (x - mean) / count
    # transients: runs shorter than min_samples
    if nxt:
        sizes = np.bincount(labels[labels >= 0], minlength=nxt)
        short = sizes < min_samples
        labels[(labels >= 0) & short[np.maximum(labels, 0)]] = -1
        keep = np.flatnonzero(~short)
        remap = np.full(nxt, -1, dtype=int)
        remap[keep] = np.arange(keep.size)
        labels = np.where(labels >= 0, remap[np.maximum(labels, 0)], -1)
    return labels


def batch_means_se(x: np.ndarray, batches: int = BATCHES) -> float:
    """Batch-means standard error of the mean of a correlated series ``x``.

    ``x`` is cut into ``batches`` contiguous batches of ``len(x) // batches`` rows (the rest
    to the last batch); the result is ``sd(batch means, ddof=1) / sqrt(batches)``.
    """
    x = np.asarray(x, dtype=float)
    m = x.size // batches
    if m < 1:
        raise DataError(
            f"a run of {x.size} rows cannot be cut into {batches} batches; need >= {batches} rows"
        )
    means = [float(x[k * m : (k + 1) * m].mean()) for k in range(batches - 1)]
    means.append(float(x[(batches - 1) * m :].mean()))
    return float(np.std(means, ddof=1)) / math.sqrt(batches)


@dataclass(frozen=True, eq=False)
class RunTable:
    """One point per constant-velocity run of a log, and what was done with every row.

    Attributes
    ----------
    velocity : ndarray
        Mean velocity of each run [rad/s].
    torque : ndarray
        Mean torque of each run [N m].
    torque_se : ndarray
        Batch-means standard error of each run's mean torque [N m] (module docstring).
    samples : ndarray
        Rows in each run.
    labels : tuple of str
        Run id (the run column's value, or ``"run k"`` for found runs).
    rows : int
        Rows in the log.
    zero_rows : int
        Rows at velocity exactly 0.
    standstill_rows : int
        Zero-velocity rows in standstill stretches (excluded from every run).
    zero_kept : int
        Zero-velocity rows inside moving runs (kept in their run's mean).
    zero_other : int
        Other zero-velocity rows (short zero stretches outside any run), excluded.
    transient_rows : int
        Non-zero rows outside any run (found runs shorter than ``min_samples``), excluded.
    outlier_lines : tuple of int
        File lines of the rows flagged as outlying samples (kept in the means).
    found : bool
        True when the runs were found from the velocity, False when a run column gave them.
    source : str
    """

    velocity: np.ndarray
    torque: np.ndarray
    torque_se: np.ndarray
    samples: np.ndarray
    labels: tuple[str, ...]
    rows: int
    zero_rows: int
    standstill_rows: int
    zero_kept: int
    transient_rows: int
    zero_other: int = 0
    outlier_lines: tuple[int, ...] = ()
    found: bool = True
    source: str = "log"
    outlier_runs: tuple[str, ...] = field(default=())

    @property
    def n(self) -> int:
        """Number of runs."""
        return int(self.velocity.size)

    def describe(self) -> list[str]:
        """Lines saying what was done with the rows (nothing is dropped silently)."""
        how = "found from the velocity" if self.found else "from the run column"
        out = [
            f"{self.rows} rows -> {self.n} constant-velocity runs ({how}), "
            f"{int(self.samples.min())}-{int(self.samples.max())} rows each; one point per run "
            f"(mean torque, batch-means standard error over {BATCHES} batches)",
            f"{self.zero_rows} rows at velocity 0: {self.standstill_rows} in standstill stretches "
            f"(>= {STANDSTILL_SAMPLES} in a row, excluded: no sign of motion), {self.zero_kept} inside "
            "moving runs (kept in their run's mean)"
            + (f", {self.zero_other} outside any run (excluded)" if self.zero_other else ""),
        ]
        if self.transient_rows:
            out.append(f"{self.transient_rows} moving rows outside any run (transients, excluded)")
        if self.outlier_lines:
            first = ", ".join(str(x) for x in self.outlier_lines[:5])
            more = "" if len(self.outlier_lines) <= 5 else ", ..."
            out.append(
                f"{len(self.outlier_lines)} sample(s) more than {SAMPLE_OUTLIER_Z:g} robust SD from their "
                f"run's median torque (lines {first}{more}; runs {', '.join(self.outlier_runs)}): "
                "edited or glitched samples? kept in the means; see the fit's outlier check"
            )
        return out

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON: the per-run points and the row counts."""
        return {
            "runs": self.n,
            "found": self.found,
            "rows": self.rows,
            "zero_rows": self.zero_rows,
            "standstill_rows": self.standstill_rows,
            "zero_kept": self.zero_kept,
            "transient_rows": self.transient_rows,
            "zero_other": self.zero_other,
            "outlier_lines": list(self.outlier_lines),
            "outlier_runs": list(self.outlier_runs),
            "batches": BATCHES,
            "points": [
                {
                    "run": lab,
                    "velocity": float(v),
                    "torque": float(t),
                    "torque_se": float(s),
                    "samples": int(k),
                }
                for lab, v, t, s, k in zip(
                    self.labels, self.velocity, self.torque, self.torque_se, self.samples, strict=True
                )
            ],
        }


def run_means(
    log: RawLog,
    *,
    rel_tol: float = 0.1,
    abs_tol: float | None = None,
    min_samples: int = 20,
) -> RunTable:
    """The per-run points of ``log`` (its run column, or runs found by :func:`segment_runs`).

    Raises
    ------
    DataError
        No run with at least ``min_samples`` moving rows.
    """
    v, t = log.velocity, log.torque
    still = _standstill(v)
    zero = v == 0
    lines = np.arange(2, v.size + 2) if log.lines is None else log.lines
    if log.run is not None:
        ids = list(dict.fromkeys(log.run.tolist()))
        index = {k: i for i, k in enumerate(ids)}
        labels = np.array([index[k] for k in log.run.tolist()], dtype=int)
        labels[still] = -1
        names = [str(k) for k in ids]
        found = False
    else:
        labels = segment_runs(v, time=log.time, rel_tol=rel_tol, abs_tol=abs_tol, min_samples=min_samples)
        names = [f"run {k + 1}" for k in range(int(labels.max()) + 1)] if labels.size else []
        found = True
    pts, kept_names, outliers, outlier_runs = [], [], [], []
    for k, lab in enumerate(names):
        rows = np.flatnonzero(labels == k)
        if rows.size < min_samples:
            labels[rows] = -1
            continue
        if np.all(v[rows] == 0):
            labels[rows] = -1  # a "run" of isolated zeros: no motion (counted below)
            continue
        tau = t[rows]
        med = float(np.median(tau))
        mad = MAD_TO_SIGMA * float(np.median(np.abs(tau - med)))
        if mad > 0:
            bad = rows[np.abs(tau - med) > SAMPLE_OUTLIER_Z * mad]
            if bad.size:
                outliers += [int(lines[i]) for i in bad]
                outlier_runs.append(lab)
        pts.append((float(v[rows].mean()), float(tau.mean()), batch_means_se(tau), rows.size))
        kept_names.append(lab)
    if not pts:
        raise DataError(
            f"{log.source}: no constant-velocity run of at least {min_samples} moving rows in {v.size} rows; "
            "check the velocity column and its unit, or give `run_column`"
        )
    arr = np.array(pts)
    in_runs = labels >= 0
    transient = int((~in_runs & ~zero).sum())
    return RunTable(
        velocity=arr[:, 0],
        torque=arr[:, 1],
        torque_se=arr[:, 2],
        samples=arr[:, 3].astype(int),
        labels=tuple(kept_names),
        rows=int(v.size),
        zero_rows=int(zero.sum()),
        standstill_rows=int(still.sum()),
        zero_kept=int((zero & in_runs).sum()),
        transient_rows=transient,
        zero_other=int((zero & ~in_runs & ~still).sum()),
        outlier_lines=tuple(outliers),
        found=found,
        source=log.source,
        outlier_runs=tuple(outlier_runs),
    )
