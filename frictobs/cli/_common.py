"""Helpers shared by the sub-commands: plant loading, numbers, JSON output and files."""

from __future__ import annotations

import argparse
import math
import sys
from typing import Any

__all__ = [
    "DEFAULT_K", "DEFAULT_RADIUS", "add_plant_argument", "finite_float", "fmt_poles", "load_plant_arg",
    "positive_float", "positive_int", "print_json", "write_output",
]  # fmt: skip

#: The command line's default observer limits: --max-pole-radius [rad/s] and --max-k.
DEFAULT_RADIUS = 100.0
DEFAULT_K = 1000.0


def fmt_poles(z) -> str:
    """Poles as text, sorted, a conjugate pair once as ``re ± im j`` (5 and 4 significant digits)."""
    import numpy as np

    out = []
    for v in np.sort_complex(np.asarray(z)):
        if abs(v.imag) < 1e-9 * max(abs(v), 1.0):
            out.append(f"{v.real:.5g}")
        elif v.imag > 0:
            out.append(f"{v.real:.5g} ± {v.imag:.4g}j")
    return ", ".join(out)


def finite_float(text: str) -> float:
    """argparse type: a finite float ('nan' and 'inf' are refused with a clear message)."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, received {text!r}") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"expected a finite number, received {text!r}")
    return x


def positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    x = finite_float(text)
    if not x > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, received {text!r}")
    return x


def positive_int(text: str) -> int:
    """argparse type: a positive whole number (``1e8`` is accepted)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value >= 1 and value.is_integer()):
        raise argparse.ArgumentTypeError(
            f"expected a positive integer (a whole number >= 1), received {text!r}"
        )
    return int(value)


def add_plant_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--plant",
        metavar="FILE",
        default=None,
        help="plant file (TOML with A, B, C, E and [friction]); default: the paper's 1-DOF arm",
    )


def load_plant_arg(path: str | None):
    """The plant of ``--plant FILE``, or the arm preset."""
    from frictobs.model.plant import load_plant, rotating_arm

    return rotating_arm() if path is None else load_plant(path)


def print_json(obj: dict) -> None:
    """One JSON object on stdout (NaN becomes null, inf a string: strict JSON)."""
    from frictobs.io.jsonio import dumps

    sys.stdout.write(dumps(obj) + "\n")


def write_output(path: str, obj: Any, *, what: str = "file") -> None:
    """Write ``obj`` as strict JSON to ``path`` atomically (a failed write leaves the old file)."""
    from frictobs.io.atomic import write_text
    from frictobs.io.jsonio import dumps

    write_text(path, dumps(obj) + "\n", what=what)
