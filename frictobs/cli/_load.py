"""The constant-load option shared by the commands that simulate or sweep (``--load-torque D``)."""

from __future__ import annotations

import argparse
from typing import Any

from frictobs.cli._common import finite_float

__all__ = ["add_load_torque", "plant_with_load"]


def add_load_torque(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--load-torque", type=finite_float, metavar="D", default=None,
        help="a constant load torque D [N m] on the simulated plant, acting like u through B "
        "(x' = A x + B (u + D) - B F(E x); gravity, a preload, an offset); the controller does not "
        "know it (default: the plant file's load_torque, or 0)",
    )  # fmt: skip


def plant_with_load(plant: Any, args: argparse.Namespace) -> Any:
    """``plant`` with the load of --load-torque (unchanged without the option)."""
    d = getattr(args, "load_torque", None)
    return plant if d is None else plant.with_load_torque(d)
