"""The results table of a sweep written to CSV or parquet, atomically.

One row per run: ``run``, the parameter columns, ``verdict``, ``within`` and the metrics
(:data:`frictobs.sweep.task.METRIC_COLUMNS`). Floats are written with 17 significant digits,
so a CSV read back gives the same numbers bit for bit; a missing value (no settling time, no
limit cycle) is ``nan``. The file is written to a temporary file in the same folder and
renamed over the target (:func:`frictobs.io.atomic.atomic_path`): an interrupted or failed write
leaves no partial file.
"""

from __future__ import annotations

import csv
import io
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from frictobs.errors import InputError
from frictobs.io.atomic import atomic_path

__all__ = ["check_output_path", "table_csv", "write_table"]


def check_output_path(path: str) -> str:
    """``path`` if it ends in ``.csv`` or ``.parquet`` (and pyarrow is there for parquet), is
    not a folder, and a file can be created in its folder (tried, as the atomic write will:
    a temporary file made and removed), so that a sweep does not run for nothing."""
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"path must be a file name, received {type(path).__name__}")
    suffix = Path(path).suffix.lower()
    if suffix not in (".csv", ".parquet"):
        raise InputError(f"`out` must end in .csv or .parquet, received {path!r}")
    if suffix == ".parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise InputError(
                f"`out` {path!r}: parquet needs pyarrow (pip install pyarrow); write .csv instead"
            ) from None
    target = Path(path)
    if target.is_dir():
        raise InputError(f"cannot write the sweep table {str(path)!r}: it is a folder")
    folder = target.parent if str(target.parent) else Path(".")
    try:
        fd, probe = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".probe", dir=folder)
    except OSError as exc:
        raise InputError(
            f"cannot write the sweep table {str(path)!r}: {exc.strerror or exc} (checked before the sweep)"
        ) from None
    os.close(fd)
    os.unlink(probe)
    return path


def _cell(v: object) -> str:
    if isinstance(v, (bool, np.bool_)):
        return "True" if v else "False"
    if isinstance(v, (float, np.floating)):
        return format(float(v), ".17g")
    return str(v)


def table_csv(columns: Mapping[str, np.ndarray]) -> str:
    """The table as CSV text (header, one row per run)."""
    names = list(columns)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(names)
    cols = [columns[n] for n in names]
    for j in range(len(cols[0])):
        w.writerow([_cell(c[j]) for c in cols])
    return buf.getvalue()


def write_table(path: str, columns: Mapping[str, np.ndarray]) -> Path:
    """Write the table to ``path`` (.csv or .parquet) atomically."""
    check_output_path(path)
    with atomic_path(path, what="sweep table") as tmp:
        if Path(path).suffix.lower() == ".parquet":
            import pyarrow as pa
            import pyarrow.parquet as pq

            table = pa.table({n: (c.astype(str) if c.dtype == object else c) for n, c in columns.items()})
            pq.write_table(table, tmp)
        else:
            tmp.write_text(table_csv(columns), encoding="utf-8")
    return Path(path)
