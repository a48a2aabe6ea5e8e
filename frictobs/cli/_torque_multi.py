"""``frictobs synthesize --plant FILE --max-torque U [U2 ...]`` for a plant file with p friction
elements: N chosen for per-element torque limits (no ``--poles``), or the certified
no-saturation region of the N placed at ``--poles`` (exit 1 when the start lies outside it), by
:func:`frictobs.analysis.torque_multi.feedback_for_limit_multi`, each number re-derived in numpy."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["START_FLAGS", "TORQUE_FLAGS", "limits_of", "outside_message", "torque_lines", "torque_multi"]

#: The start options, taken only with ``--max-torque`` for a p-element plant.
START_FLAGS: tuple[tuple[str, str], ...] = (("--x0", "x0"), ("--xhat0", "xhat0"), ("--x0-box", "x0_box"))
#: The torque-limit options a p-element plant takes (not refused as p = 1-only).
TORQUE_FLAGS: tuple[str, ...] = ("--max-torque", *(flag for flag, _ in START_FLAGS))


def limits_of(values: Any, p: int) -> Any:
    """The limits of ``--max-torque``: 1 number (every element), p numbers (one per element) or
    2p numbers (LO HI per element, in order); else an InputError."""
    from frictobs.errors import InputError

    k = len(values)
    if k == 1:
        return float(values[0])
    if k == p:
        return [float(v) for v in values]
    if k == 2 * p:
        return [[float(values[2 * i]), float(values[2 * i + 1])] for i in range(p)]
    raise InputError(
        f"--max-torque takes U (every element), {p} numbers U_1 .. U_{p} (one per element) or {2 * p} "
        f"numbers LO_1 HI_1 .. LO_{p} HI_{p} for this plant (p = {p}), received {k}"
    )


def _vec(values: Any, plant: Any) -> str:
    units = [u.force for u in plant.element_units]
    if len(set(units)) == 1:
        return "[" + ", ".join(f"{v:.4g}" for v in values) + f"] {units[0]}"
    return "[" + ", ".join(f"{v:.4g} {u}" for v, u in zip(values, units, strict=True)) + "]"


def _limits(report: Any, plant: Any) -> str:
    """The limits [lo_i, hi_i] with their units (rotary: as before, unitless)."""
    units = [u.force for u in plant.element_units]
    lims = [f"[{lo:g}, {hi:g}]" for lo, hi in report.limits]
    if all(u == "N m" for u in units):
        return ", ".join(lims)
    if len(set(units)) == 1:
        return ", ".join(lims) + f" {units[0]}"
    return ", ".join(f"{v} {u}" for v, u in zip(lims, units, strict=True))


def _label(plant: Any) -> str:
    """The summary's label of the limits: "torque limit", or "force limit " on a linear plant."""
    from frictobs.model.multi_units import force_noun

    return "force limit " if force_noun(plant) == "force" else "torque limit"


def torque_multi(design: Any, args: argparse.Namespace, poles: Any) -> Any:
    """The :class:`~frictobs.analysis.torque_multi.MultiTorqueReport` of the options, or None
    without ``--max-torque`` (then the start options are refused). ``poles``: the given
    ``--poles`` (the region of their N) or None (N chosen for the limits)."""
    from frictobs.analysis.torque_multi import feedback_for_limit_multi
    from frictobs.errors import InputError

    if args.max_torque is None:
        given = [flag for flag, dest in START_FLAGS if getattr(args, dest, None) is not None]
        if given:
            raise InputError(
                f"{', '.join(given)}: the start of the no-saturation region, taken with --max-torque only "
                f"for {design.plant.name!r}"
            )
        return None
    limits = limits_of(args.max_torque, design.plant.p)
    return feedback_for_limit_multi(design, max_torque=limits, x0=args.x0, x0_box=args.x0_box,
                                    xhat0=args.xhat0, poles=poles)  # fmt: skip


def outside_message(report: Any, plant: Any) -> str:
    """The one line of a start outside the region of the given poles' N (exit 1)."""
    from frictobs.model.multi_units import force_noun

    c = report.check
    lims = _limits(report, plant)
    return (
        f"the start lies outside the certified no-saturation region of this N: the region is {c.scale:.4g} x "
        f"the start, the proven peak-{force_noun(plant)} bounds from it {_vec(c.peak_bound, plant)} exceed "
        "the limits "
        f"{lims}; give no --poles (synthesize then chooses N for the limits), slower poles, a start closer "
        "to rest or a larger --max-torque"
    )


def torque_lines(report: Any, plant: Any) -> list[str]:
    """The summary's lines of the torque limits: the limits and start, the region, the proven peak
    per element, the feedback's decay against the unlimited default, and the numpy re-check."""
    import math

    from frictobs.model.multi_units import force_noun

    c = report.check
    lims = _limits(report, plant)
    start = (
        "x0 = " + str(list(report.x0_vertices[0]))
        if len(report.x0_vertices) == 1
        else f"x0 in a box of {len(report.x0_vertices)} corners"
    )
    ns = f"{report.solves} SDP solve{'' if report.solves == 1 else 's'}"
    unl = (
        "" if report.unlimited_decay is None else f" (unlimited default N: {report.unlimited_decay:.4g} 1/s)"
    )
    ok = "PASSED" if c.passed else ("FAILED" if not c.valid else "valid, the start OUTSIDE the region")
    inside = "inside the limits" if report.inside else "BEYOND a limit: the start is outside the region"
    return [
        f"  {_label(plant)} {lims} per element; start {start}, xhat0 = {list(report.xhat0)}",
        f"    region     certified no-saturation region: {c.scale:.4g} x the start (per element "
        f"{', '.join(f'{s:.4g}' for s in c.element_scale)}; V = xh'Q^-1 xh + e'S e <= "
        f"{c.start_level * c.scale**2:.4g}, decay {c.decay:.4g} 1/s)"
        if c.valid and math.isfinite(c.scale)
        else (
            "    region     the start is the rest point: every multiple of it is certified (the "
            f"{force_noun(plant)} is the compensation's alone)"
            if c.valid
            else "    region     no certified region (the ellipsoid failed its numpy re-check)"
        ),
        f"    peak       proven peak {force_noun(plant)} per element from the start <= "
        f"{_vec(c.peak_bound, plant)} "
        f"(proven bound, {inside})",
        f"    feedback   N ({report.feedback}, {ns}); decay of A + B N {report.feedback_decay:.4g} 1/s{unl}",
        f"    re-check   (numpy, independent of the solver): {ok}: Q > 0 ({c.q_min_eig:.3g}), S > 0 "
        f"({c.s_min_eig:.3g}), S B = H'T with t = [{', '.join(f'{v:.4g}' for v in c.t)}] (residual "
        f"{c.equality_residual:.1e}), decay {c.decay:.4g} 1/s by Weyl, start level {c.start_level:.4g}",
    ]
