"""The torque-limit options shared by the commands that design, simulate, sweep or export."""

from __future__ import annotations

import argparse
from typing import Any

from frictobs.cli._common import finite_float

__all__ = ["add_max_torque", "add_start", "design_with_limit", "max_torque_of", "plant_with_limit",
           "torque_report_of"]  # fmt: skip


def add_max_torque(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--max-torque", type=finite_float, nargs="+", metavar="U", default=None,
        help="the drive's torque limit [N m]: U (the range [-U, U]) or LO HI; every controller saturates "
        "the applied torque and feeds the observer with it (default: the plant file's max_torque, or none)",
    )  # fmt: skip


def add_start(parser: argparse.ArgumentParser, *, band: bool = False) -> None:
    """--x0, --xhat0 and --x0-box: the start of the no-saturation region (with --max-torque);
    ``band``: also the start of the runs of --band-sweep and --band-plot."""
    add = parser.add_argument
    also = "; with --from-fit also the start of --band-sweep and --band-plot" if band else ""
    add(
        "--x0",
        type=finite_float,
        nargs="+",
        metavar="X",
        default=None,
        help=f"with a torque limit: the plant's start, n numbers (default Fig. 4: -1.57 0){also}",
    )
    add(
        "--xhat0",
        type=finite_float,
        nargs="+",
        metavar="X",
        default=None,
        help=f"with a torque limit: the observer's start, n numbers (default Fig. 4: -1.5 0){also}",
    )
    add("--x0-box", type=finite_float, nargs="+", metavar="W", default=None,
        help="with a torque limit: half widths of a box of plant starts around --x0")  # fmt: skip


def max_torque_of(args: argparse.Namespace) -> Any:
    """``U``, ``(lo, hi)`` or None from --max-torque."""
    from frictobs.errors import InputError

    v = getattr(args, "max_torque", None)
    if v is None:
        return None
    if len(v) == 1:
        return v[0]
    if len(v) == 2:
        return (v[0], v[1])
    raise InputError(f"--max-torque takes U or LO HI, received {len(v)} numbers")


def plant_with_limit(plant: Any, args: argparse.Namespace) -> Any:
    limit = max_torque_of(args)
    return plant if limit is None else plant.with_max_torque(limit)


def design_with_limit(design: Any, args: argparse.Namespace) -> Any:
    from frictobs.analysis.torque import limited_design

    return limited_design(design, max_torque_of(args))


def torque_report_of(design: Any, args: argparse.Namespace, *, choose: bool) -> tuple[Any, Any]:
    """(design, report or None): with a torque limit, N chosen for it (``choose``) or the region of
    the design's N, which must contain the start (else InfeasibleError, exit 1)."""
    from frictobs.analysis.torque import design_for_limit, torque_report
    from frictobs.errors import InfeasibleError

    if design.plant.max_torque is None:
        return design, None
    start = {"x0": getattr(args, "x0", None), "xhat0": getattr(args, "xhat0", None),
             "x0_box": getattr(args, "x0_box", None)}  # fmt: skip
    if choose:
        return design_for_limit(design, **start)
    report = torque_report(design, **start)
    if not report.inside:
        lo, hi = report.limit
        u = design.plant.unit
        raise InfeasibleError(
            f"the start lies outside the certified no-saturation region of this N: the region is "
            f"{report.check.scale:.4g} x the start, the proven peak-{u.force_noun} bound from it "
            f"{report.check.peak_bound:.4g} {u.force} is beyond the limit [{lo:g}, {hi:g}] {u.force}; give "
            "no --poles (synthesize then chooses N for the limit), slower poles, a start closer to rest or a "
            "larger --max-torque"
        )
    return design, report
