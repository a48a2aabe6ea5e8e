"""Helpers shared by the sub-commands: plant loading, number lists, JSON output."""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

__all__ = ["add_plant_argument", "finite_float", "load_plant_arg", "print_json"]


def finite_float(text: str) -> float:
    """argparse type: a finite float ('nan' and 'inf' are refused with a clear message)."""
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, received {text!r}") from None
    if not math.isfinite(x):
        raise argparse.ArgumentTypeError(f"expected a finite number, received {text!r}")
    return x


def add_plant_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--plant",
        metavar="FILE",
        default=None,
        help="plant file (TOML with A, B, C, E and [friction]); default: the paper's 1-DOF arm",
    )


def load_plant_arg(path: str | None):
    """The plant of ``--plant FILE``, or the arm preset."""
    from ..plant import load_plant, rotating_arm

    return rotating_arm() if path is None else load_plant(path)


def _jsonable(x: Any) -> Any:
    if isinstance(x, float) and not math.isfinite(x):
        return None if math.isnan(x) else ("inf" if x > 0 else "-inf")
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if hasattr(x, "tolist"):
        return _jsonable(x.tolist())
    return x


def print_json(obj: dict) -> None:
    """One JSON object on stdout (NaN becomes null, inf a string: strict JSON)."""
    sys.stdout.write(json.dumps(_jsonable(obj), indent=2, allow_nan=False) + "\n")
