"""A reference trajectory for the controller to follow: position, velocity and acceleration.

A :class:`Reference` is a trajectory ``p_r(t)`` of the controlled position with its velocity
``v_r = p_r'`` and acceleration ``a_r = v_r'``; for a plant whose state is (position,
velocity), the arm of eq. (27), the reference state is ``x_r = [p_r, v_r]`` and
``x_r' = [v_r, a_r]`` (:mod:`frictobs.controller.tracking` builds the control law from it).
The kinds, all starting at t = 0:

* ``step:A``: ``p_r = A`` for t >= 0 (from rest at 0: its start is the origin);
* ``ramp:V``: ``p_r = V t``;
* ``scurve:A,V,ACC``: a move of A [rad] from rest to rest with the velocity trapezoidal
  (acceleration ``+-ACC`` [rad/s^2], cruise at ``V`` [rad/s]; a triangle when ``V^2 / ACC > |A|``),
  so that the position is an S; after the move it holds ``A``;
* ``triangle:A,V``: the position a triangle wave between ``-A`` and ``A`` at speed ``V``
  (starting at 0 upwards, period ``4 A / V``): the velocity reverses from ``+V`` to ``-V`` and
  back at every peak (the quadrant glitch of friction), ``a_r = 0`` (the reversal is a jump of
  v_r, whose impulse of acceleration no feedforward can give);
* a CSV table ``t, p_r [, v_r [, a_r]]`` (:meth:`Reference.from_csv`), linear between its rows;
  a missing v_r or a_r is the numerical derivative (``numpy.gradient``); before its first and
  after its last time the table holds its end position at rest.

``reversal_window`` [s] is the window after each sign change of ``v_r`` in which the tracking
metrics look for the quadrant glitch (:mod:`frictobs.simulation.metrics`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from frictobs._validate import as_finite, as_positive
from frictobs.errors import DataError, InputError

__all__ = ["DEFAULT_REVERSAL_WINDOW", "KINDS", "Reference"]

#: The kinds of :class:`Reference` (``"table"``: a CSV or arrays).
KINDS = ("step", "ramp", "scurve", "triangle", "table")

#: Default window after a velocity reversal in which the glitch is measured [s].
DEFAULT_REVERSAL_WINDOW = 0.1

_ARITY = {"step": ("A",), "ramp": ("V",), "scurve": ("A", "V", "ACC"), "triangle": ("A", "V")}
_SPEC_HELP = "step:A, ramp:V, scurve:A,V,ACC, triangle:A,V or a CSV file (t, x_r [, v_r, a_r])"


@dataclass(frozen=True, eq=False)
class Reference:
    """A reference trajectory (module docstring); build it with the class methods.

    Attributes
    ----------
    kind : str
        One of :data:`KINDS`.
    params : tuple of float
        The kind's numbers (``A`` [rad], ``V`` [rad/s], ``ACC`` [rad/s^2]); empty for a table.
    table : (R, 4) array or None
        A table's rows ``t [s], p_r [rad], v_r [rad/s], a_r [rad/s^2]`` (read-only).
    reversal_window : float
        Window after each velocity reversal for the glitch metric [s] (> 0).
    source : str
        The text it was parsed from (a spec or a file name), for reports.
    """

    kind: str
    params: tuple[float, ...] = ()
    table: np.ndarray | None = field(default=None, repr=False)
    reversal_window: float = DEFAULT_REVERSAL_WINDOW
    source: str = ""

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.kind not in KINDS:
            raise InputError(f"reference kind must be one of {list(KINDS)}, received {self.kind!r}")
        set_(self, "reversal_window", as_positive("`reversal_window` [s]", self.reversal_window))
        if self.kind == "table":
            if self.table is None:
                raise InputError("a table reference needs its rows (Reference.from_table or from_csv)")
            return
        names = _ARITY[self.kind]
        if len(self.params) != len(names):
            raise InputError(
                f"reference {self.kind} takes {len(names)} number(s) ({','.join(names)}), "
                f"received {len(self.params)}: {list(self.params)}"
            )
        vals = tuple(
            as_finite(f"reference {self.kind} {nm}", v) for nm, v in zip(names, self.params, strict=True)
        )
        if self.kind == "scurve":
            if vals[0] == 0.0:
                raise InputError("reference scurve A (the move) must not be 0, received 0")
            for nm, v in zip(("V", "ACC"), vals[1:], strict=True):
                if not v > 0.0:
                    raise InputError(f"reference scurve {nm} must be > 0, received {v:g}")
        if self.kind == "triangle":
            for nm, v in zip(("A", "V"), vals, strict=True):
                if not v > 0.0:
                    raise InputError(f"reference triangle {nm} must be > 0, received {v:g}")
        set_(self, "params", vals)

    # -- constructors --------------------------------------------------------------------
    @classmethod
    def step(cls, A: float, *, reversal_window: float = DEFAULT_REVERSAL_WINDOW) -> Reference:
        return cls("step", (A,), reversal_window=reversal_window, source=f"step:{A:g}")

    @classmethod
    def ramp(cls, V: float, *, reversal_window: float = DEFAULT_REVERSAL_WINDOW) -> Reference:
        return cls("ramp", (V,), reversal_window=reversal_window, source=f"ramp:{V:g}")

    @classmethod
    def scurve(
        cls, A: float, V: float, ACC: float, *, reversal_window: float = DEFAULT_REVERSAL_WINDOW
    ) -> Reference:
        return cls(
            "scurve", (A, V, ACC), reversal_window=reversal_window, source=f"scurve:{A:g},{V:g},{ACC:g}"
        )

    @classmethod
    def triangle(cls, A: float, V: float, *, reversal_window: float = DEFAULT_REVERSAL_WINDOW) -> Reference:
        return cls("triangle", (A, V), reversal_window=reversal_window, source=f"triangle:{A:g},{V:g}")

    @classmethod
    def from_table(
        cls, t: Any, p: Any, v: Any = None, a: Any = None, *,
        reversal_window: float = DEFAULT_REVERSAL_WINDOW, source: str = "table",
    ) -> Reference:  # fmt: skip
        """A table reference: times ``t`` (strictly increasing, at least 2), positions ``p`` and
        optionally velocities ``v`` and accelerations ``a`` (numerical derivatives otherwise)."""
        cols = []
        for name, value in (("t", t), ("x_r", p), ("v_r", v), ("a_r", a)):
            if value is None:
                cols.append(None)
                continue
            try:
                arr = np.asarray(value, dtype=float).ravel()
            except (TypeError, ValueError):
                raise InputError(f"reference {source}: column {name} must be numbers") from None
            if not np.all(np.isfinite(arr)):
                raise InputError(f"reference {source}: column {name} has a non-finite value")
            cols.append(arr)
        tt = cols[0]
        if tt.size < 2:
            raise InputError(f"reference {source}: a table needs at least 2 rows, received {tt.size}")
        for name, arr in zip(("x_r", "v_r", "a_r"), cols[1:], strict=True):
            if arr is not None and arr.size != tt.size:
                raise InputError(f"reference {source}: column {name} has {arr.size} rows, t has {tt.size}")
        if not np.all(np.diff(tt) > 0.0):
            raise InputError(f"reference {source}: the times t must be strictly increasing")
        pp = cols[1]
        vv = np.gradient(pp, tt) if cols[2] is None else cols[2]
        aa = np.gradient(vv, tt) if cols[3] is None else cols[3]
        table = np.column_stack([tt, pp, vv, aa])
        table.setflags(write=False)
        return cls("table", (), table=table, reversal_window=reversal_window, source=source)

    @classmethod
    def from_csv(cls, path: str | Path, *, reversal_window: float = DEFAULT_REVERSAL_WINDOW) -> Reference:
        """A table from a CSV file: columns ``t, x_r [, v_r [, a_r]]``, comma separated; lines
        starting with ``#`` and a first line of column names are skipped."""
        path = Path(path)
        try:
            text = path.read_text(encoding="utf-8")
        except OSError as exc:
            raise DataError(f"cannot read the reference file {str(path)!r}: {exc.strerror or exc}") from None
        except UnicodeDecodeError:
            raise DataError(
                f"the reference file {str(path)!r} is not UTF-8 text (a CSV of numbers)"
            ) from None
        rows: list[list[float]] = []
        for no, line in enumerate(text.splitlines(), start=1):
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            cells = [c.strip() for c in line.split(",")]
            try:
                vals = [float(c) for c in cells]
            except ValueError:
                if not rows and not any(_is_number(c) for c in cells):
                    continue  # the header line
                raise DataError(f"{path.name} line {no}: not a row of numbers: {line[:80]!r}") from None
            if len(vals) not in (2, 3, 4):
                raise DataError(
                    f"{path.name} line {no}: {len(vals)} columns; a reference has t, x_r [, v_r [, a_r]]"
                )
            if rows and len(vals) != len(rows[0]):
                raise DataError(
                    f"{path.name} line {no}: {len(vals)} columns, the first row has {len(rows[0])}"
                )
            rows.append(vals)
        if not rows:
            raise DataError(f"the reference file {path.name} has no rows (t, x_r [, v_r, a_r])")
        arr = np.array(rows)
        cols = [arr[:, j] if j < arr.shape[1] else None for j in range(4)]
        try:
            return cls.from_table(*cols, reversal_window=reversal_window, source=path.name)
        except InputError as exc:
            raise DataError(str(exc)) from None

    @classmethod
    def parse(cls, spec: Any, *, reversal_window: float = DEFAULT_REVERSAL_WINDOW) -> Reference:
        """A reference from its text (``step:A``, ``ramp:V``, ``scurve:A,V,ACC``, ``triangle:A,V``)
        or a CSV file name; a :class:`Reference` is returned as it is."""
        if isinstance(spec, Reference):
            return spec
        if not isinstance(spec, str):
            raise InputError(f"reference must be a Reference or a text ({_SPEC_HELP}), received {spec!r}")
        text = spec.strip()
        kind, sep, rest = text.partition(":")
        if sep and kind in _ARITY:
            try:
                nums = [float(c) for c in rest.split(",")]
            except ValueError:
                raise InputError(
                    f"reference {text!r}: the numbers after {kind}: must be numbers ({_SPEC_HELP})"
                ) from None
            ref = cls(kind, tuple(nums), reversal_window=reversal_window, source=text)
            return ref
        if text.lower().endswith(".csv") or Path(text).is_file():
            return cls.from_csv(text, reversal_window=reversal_window)
        raise InputError(f"reference {text!r} is not understood; give {_SPEC_HELP}")

    # -- evaluation ----------------------------------------------------------------------
    def start(self) -> tuple[float, float]:
        """(p_r, v_r) from which the reference starts: the origin for a step, else its value at 0."""
        if self.kind == "step":
            return 0.0, 0.0
        p, v, _ = self.evaluate(np.zeros(1))
        return float(p[0]), float(v[0])

    def evaluate(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(p_r, v_r, a_r) at the times ``t`` [s] (arrays of t's shape)."""
        t = np.asarray(t, dtype=float)
        zero = np.zeros_like(t)
        if self.kind == "step":
            return np.full_like(t, self.params[0]), zero, zero.copy()
        if self.kind == "ramp":
            V = self.params[0]
            return V * t, np.full_like(t, V), zero
        if self.kind == "scurve":
            return _scurve(t, *self.params)
        if self.kind == "triangle":
            return _triangle(t, *self.params)
        tab = self.table
        tt = tab[:, 0]
        inside = (t >= tt[0]) & (t <= tt[-1])
        p = np.interp(t, tt, tab[:, 1])
        v = np.where(inside, np.interp(t, tt, tab[:, 2]), 0.0)
        a = np.where(inside, np.interp(t, tt, tab[:, 3]), 0.0)
        return p, v, a

    def to_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {
            "kind": self.kind,
            "source": self.source,
            "reversal_window": self.reversal_window,
        }
        if self.kind == "table":
            out["rows"] = int(self.table.shape[0])
        else:
            out["params"] = dict(zip(_ARITY[self.kind], self.params, strict=True))
        return out


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _scurve(t: np.ndarray, A: float, V: float, ACC: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rest-to-rest move of A with trapezoidal velocity (module docstring)."""
    s = math.copysign(1.0, A)
    d = abs(A)
    if d <= V * V / ACC:  # no cruise: a triangular velocity
        ta = math.sqrt(d / ACC)
        vp = ACC * ta
        tc = 0.0
    else:
        ta = V / ACC
        vp = V
        tc = (d - V * V / ACC) / V
    Tm = 2.0 * ta + tc
    p = np.empty_like(t)
    v = np.empty_like(t)
    a = np.empty_like(t)
    acc = t < ta
    cru = (t >= ta) & (t < ta + tc)
    dec = (t >= ta + tc) & (t < Tm)
    end = t >= Tm
    p[acc], v[acc], a[acc] = 0.5 * ACC * t[acc] ** 2, ACC * t[acc], ACC
    p[cru], v[cru], a[cru] = 0.5 * ACC * ta * ta + vp * (t[cru] - ta), vp, 0.0
    tau = Tm - t[dec]
    p[dec], v[dec], a[dec] = d - 0.5 * ACC * tau**2, ACC * tau, -ACC
    p[end], v[end], a[end] = d, 0.0, 0.0
    return s * p, s * v, s * a


def _triangle(t: np.ndarray, A: float, V: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The triangle wave between -A and A at speed V, from 0 upwards (module docstring)."""
    q = A / V  # a quarter period
    tau = np.mod(t, 4.0 * q)
    up1 = tau < q
    down = (tau >= q) & (tau < 3.0 * q)
    up2 = tau >= 3.0 * q
    p = np.empty_like(t)
    v = np.empty_like(t)
    p[up1], v[up1] = V * tau[up1], V
    p[down], v[down] = A - V * (tau[down] - q), -V
    p[up2], v[up2] = -A + V * (tau[up2] - 3.0 * q), V
    return p, v, np.zeros_like(t)
