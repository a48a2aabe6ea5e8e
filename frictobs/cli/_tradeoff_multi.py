"""``frictobs tradeoff --plant FILE`` for a plant file with p friction elements: the curve of
:func:`frictobs.analysis.tradeoff_multi.tradeoff_multi` (certified designs under log-spaced pole
radii, or under noise-gain limits with ``--max-noise-gain G1 G2 ...``, each with its noise gain
and per-element gains), its Pareto front and knee, as text, ``--json`` or ``--csv``; with ``--rate
R [--quantize Q]`` each design's sampled verdict (simulated runs) and the front and knee among the
designs that settle, as p = 1's ``tradeoff --rate``. The options that exist for p = 1 plants only
are refused with one line."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["format_tradeoff_multi", "run_tradeoff_multi"]

#: What ``tradeoff`` takes for a p-element plant.
ACCEPTED = (
    "--max-pole-radius, --max-k, --points, --max-noise-gain, --rate, --quantize (the sampled runs), --plot, "
    "--json and --csv"
)


def format_tradeoff_multi(curve: Any, *, plant_path: str | None = None) -> str:
    """The readable table of a p-element curve, with the skipped points, the knee and what is
    proven."""
    from frictobs.cli._flags import as_flags, option_flags
    from frictobs.cli._multi import _mat, per_element
    from frictobs.model.multi_units import force_noun, force_unit, position_unit

    plant = curve.plant
    p = plant.p
    head = f"  {'design':>12} {'beta':>9} {'alpha':>9} {'t_1%':>8} {'gamma':>8}"
    head += "".join(f" {'gamma_' + str(i + 1):>8}" for i in range(p)) + f" {'max|L|':>9} {'max|K|':>8}"
    rate = curve.rate is not None
    if rate:  # the sampled verdict of each row: its own simulated runs
        head += f" {'sampled':>8} {'hunting':>7}"
        head += "".join(f" {'final_' + str(i + 1):>7}" for i in range(plant.m))
        head += "".join(f" {'rev/s_' + str(i + 1):>7}" for i in range(p))
        head += "".join(f" {'|u|_' + str(i + 1):>7}" for i in range(p))
    lines = [
        f"frictobs tradeoff: {plant.name} (n = {plant.n} states, p = {p} friction elements, m = {plant.m} "
        f"output{'s' if plant.m > 1 else ''}), lambdas {per_element(plant.lambdas, plant, 'viscous')}, "
        f"{len(curve.points)} certified designs (* Pareto front of beta against gamma)",
        head,
    ]
    for i, pt in enumerate(curve.points):
        star = "*" if i in curve.front else " "
        mark = " <- knee" if i == curve.knee else ""
        lines.append(
            f" {star}{pt.label:>12} {pt.beta:>9.4g} {pt.alpha:>9.3g} {pt.t_1pct:>8.3g} {pt.gamma:>8.4g}"
            + "".join(f" {g:>8.4g}" for g in pt.element_gains)
            + f" {pt.max_L:>9.4g} {pt.max_K:>8.4g}"
            + (_sampled_cells(pt) if rate else "")
            + mark
        )
    for label, reason in curve.skipped:
        lines.append(f"  skipped      {label}: {as_flags(reason)}")
    if rate:
        unit = "counts" if curve.quantize is not None else position_unit(plant)
        lines.append(
            f"  front        only designs whose runs settle at {curve.rate:g} Hz (sampled ok) are on the "
            "front; the knee: the largest knee criterion, ties to the least final error (final_i: output "
            f"i's, of the sampled verdict's simulated runs, in {unit}; hunting: runs that hunt or diverge; "
            f"rev/s_i, |u|_i: element i's reversals per second and peak {force_noun(plant)} "
            f"[{force_unit(plant)}]; one N for every "
            f"design, N = {_mat(curve.N)}, poles of A + B N {', '.join(_poles_of(curve))})"
        )
        if curve.ranking_note:
            lines.append(f"  ranking      {as_flags(curve.ranking_note)}")
    knee = curve.knee_point
    if knee is None and not rate:
        lines.append(
            f"  knee         none: {len(curve.front)} point(s) on the front"
            + (" (fewer than 3)" if len(curve.front) < 3 else ", which is straight")
        )
    elif knee is not None:  # at a rate without a knee, the ranking note says why
        where = "" if plant_path is None else f" --plant {plant_path}"
        options = knee.synthesize_options()
        if rate:  # the curve's N and the rate: the sampled verdict of the row
            options = {**options, "poles": _poles_of(curve), "rate": curve.rate}
            if curve.quantize is not None:
                options["quantize"] = curve.quantize
        lines.append(
            f"  knee         {knee.label}: beta = {knee.beta:.4g} 1/s at gamma = {knee.gamma:.4g}; frictobs "
            f"synthesize{where} {option_flags(options)} gets its observer"
            + (" and this row's sampled verdict" if rate else "")
        )
    lines.append(
        "  proven       beta: each (P, Theta) re-checked in numpy; gamma = ||T_w||_inf attained, with a "
        "proven upper end; gamma_i: row i of T_w (the noise reaching friction i); "
        + (
            "the sampled columns are simulated, not proven"
            if rate
            else "nothing here is sampled or simulated"
        )
    )
    return "\n".join(lines)


def _poles_of(curve: Any) -> list[str]:
    """The poles of A + B N of the curve's N, as ``--poles`` reads them."""
    import numpy as np

    plant = curve.plant
    z = np.linalg.eigvals(plant.A + plant.B @ curve.N)
    return [f"{v.real:.6g}" if abs(v.imag) <= 1e-9 * max(abs(v), 1.0) else f"{v.real:.6g}{v.imag:+.6g}j"
            for v in sorted(z, key=lambda w: (-w.real, w.imag))]  # fmt: skip


def _sampled_cells(pt: Any) -> str:
    """The sampled columns of a row: verdict, hunting runs, final error per output, reversals/s and
    peak torque per element."""
    c = pt.check
    finals = c.final_error if c.final_counts is None else c.final_counts
    return (
        f" {pt.sampled:>8} {pt.hunting_runs:>7}"
        + "".join(f" {v:>7.3g}" for v in finals)
        + "".join(f" {v:>7.3g}" for v in c.reversals_per_second)
        + "".join(f" {v:>7.3g}" for v in c.peak_torque)
    )


def run_tradeoff_multi(plant: Any, args: argparse.Namespace) -> int:
    """The tradeoff command for a :class:`~frictobs.model.multi.MultiPlant` (module docs)."""
    import csv
    import sys

    from frictobs.analysis.tradeoff_multi import csv_columns, tradeoff_multi
    from frictobs.cli._common import print_json
    from frictobs.cli._flags import as_flags
    from frictobs.cli._multi import refuse_single_only
    from frictobs.errors import InputError
    from frictobs.io.atomic import commit_outputs

    refuse_single_only(
        args, plant, command="tradeoff", accepted=ACCEPTED, allow=("--plot", "--rate", "--quantize")
    )
    if args.quantize is not None and args.rate is None:
        raise InputError("--quantize describes the sampled measurement: give --rate too")
    if args.no_simulation:
        raise InputError(
            f"--no-simulation: for plants with one friction element only (the Fig. 4 run); "
            f"{plant.name!r} has p = {plant.p} (tradeoff takes {ACCEPTED} for it, and simulates nothing)"
        )
    radii = args.max_pole_radius
    several = radii is not None and len(radii) > 1
    if several and args.max_noise_gain is not None:
        raise InputError("give several --max-pole-radius or several --max-noise-gain, not both")
    # the curve's N (with --rate) has the poles -top/5 (1, 1.2, ...), as p = 1's
    top = (max(radii) if several else radii[0]) if radii is not None else 100.0
    curve = tradeoff_multi(plant, radii=radii if several else None, points=args.points, max_pole_radius=top,
                           max_k=args.max_k, noise_gains=args.max_noise_gain, rate=args.rate,
                           quantize=args.quantize)  # fmt: skip
    if args.plot is not None:
        from frictobs.plotting.tradeoff_multi import plot_tradeoff_multi

        plot_tradeoff_multi(curve, args.plot)
    commit_outputs()  # the figure in place before the summary says it was written
    if args.json:
        print_json(curve.to_dict())
    elif args.csv:
        w = csv.writer(sys.stdout, lineterminator="\n")
        w.writerow(csv_columns(plant.p, None if curve.rate is None else plant.m))
        w.writerows(curve.csv_rows())
        for label, reason in curve.skipped:  # the table stays a table; what is missing is said
            sys.stderr.write(f"frictobs tradeoff: skipped {label}: {as_flags(reason)}\n")
    else:
        print(format_tradeoff_multi(curve, plant_path=args.plant))
        if args.plot is not None:
            print(f"  wrote the figure to {args.plot}")
    return 0
