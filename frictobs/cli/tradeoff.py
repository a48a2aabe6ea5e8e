"""The trade-off curve of the synthesis: certified designs from slow to fast, with their costs.

Each point is a design synthesised under one pole radius (``--max-pole-radius R1 R2 ...``, or
``--points`` radii log-spaced from R/50 to R for a single R, default 100) or under one noise-gain
limit (``--max-noise-gain G1 G2 ...``). For each: beta, alpha, the certified 1 % time
ln(100 alpha)/beta of eq. (15), the noise gain gamma, max |L|, |k|, with ``--rate`` and
``--quantize`` the predicted noise RMS and the sampled-data verdict, and the peak torque of the
Fig. 4 run (``--no-simulation`` skips it). The Pareto front (beta against gamma) is marked
with ``*``, its knee with ``<- knee``; for the built-in arm the paper's Table II gains are
placed on the same axes. Exit code 0, 1 when no point is feasible, 2 on bad input.
"""

from __future__ import annotations

import argparse

from frictobs.cli._common import add_plant_argument, finite_float, load_plant_arg, print_json
from frictobs.cli._lab import add_lab_arguments
from frictobs.io.atomic import commit_outputs

__all__ = ["add_arguments", "run"]


def _points(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, received {text!r}") from None
    if not 2 <= value <= 200:
        raise argparse.ArgumentTypeError(f"expected 2 to 200 points, received {value}")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_plant_argument(parser)
    add = parser.add_argument
    add("--lambda", dest="lam", type=finite_float, default=None, metavar="LAM",
        help="sector constant lambda [N m s/rad]; default: the plant's friction model's")  # fmt: skip
    add("--max-pole-radius", type=finite_float, nargs="+", metavar="R", default=None,
        help="one R: --points radii from R/50 to R (default 100 rad/s); several: those radii")  # fmt: skip
    add("--max-noise-gain", type=finite_float, nargs="+", metavar="G", default=None,
        help="noise-gain limits instead of radii: the fastest design with gamma <= G for each G")  # fmt: skip
    add("--max-k", type=finite_float, metavar="K", default=1000.0, help="|k| <= K (default 1000)")
    add("--points", type=_points, default=12, metavar="N", help="radii for a single R (default 12)")
    add_lab_arguments(parser)
    add("--no-simulation", action="store_true", help="skip the Fig. 4 run of each design (peak torque)")
    add("--plot", metavar="FILE.png", default=None, help="write the figure (atomically)")
    from frictobs.cli._torque import add_max_torque, add_start

    add_max_torque(parser)
    add_start(parser)
    out = parser.add_mutually_exclusive_group()
    out.add_argument("--json", action="store_true", help="print one JSON object")
    out.add_argument("--csv", action="store_true", help="print the table as CSV")


def _fmt(value, spec: str = ".4g") -> str:
    return "-" if value is None else format(value, spec)


def _table(curve) -> list[str]:
    head = f"  {'design':>12} {'beta':>9} {'alpha':>9} {'t_1%':>8} {'gamma':>8} {'max|L|':>9} {'|k|':>8}"
    head += f" {'noise RMS':>10} {'sampled':>9} {'peak u':>7}"
    runs = curve.rate is not None  # the sampled behaviour at the rate: the check's own runs
    if runs:
        head += f" {'hunting':>7} {'final':>7} {'rev/s':>7} {'runs |u|':>8}"
    lines = [head]
    rows = [(i, p) for i, p in enumerate(curve.points)] + ([(None, curve.nominal)] if curve.nominal else [])
    for i, p in rows:
        mark = " <- knee" if i is not None and i == curve.knee else ""
        star = "*" if i is not None and i in curve.front else " "
        lines.append(
            f" {star}{p.label:>12} {p.beta:>9.4g} {p.alpha:>9.3g} {p.t_1pct:>8.3g} {p.gamma:>8.4g} "
            f"{p.max_L:>9.4g} {p.k:>8.4g} {_fmt(p.noise_rms, '.3g'):>10} {_fmt(p.sampled, 's'):>9} "
            f"{_fmt(p.peak_torque, '.3g'):>7}"
            + (
                f" {_fmt(p.hunting_runs, 's'):>7} {_fmt(p.final_error_counts, '.3g'):>7} "
                f"{_fmt(p.reversals_per_second, '.3g'):>7} {_fmt(p.runs_peak_torque, '.3g'):>8}"
                if runs
                else ""
            )
            + mark
        )
    return lines


def run(args: argparse.Namespace) -> int:
    import csv
    import sys

    from frictobs.analysis.tradeoff import CSV_COLUMNS, tradeoff
    from frictobs.cli._flags import option_flags
    from frictobs.cli._multi import multi_plant_of
    from frictobs.errors import InputError
    from frictobs.model.paper import NOMINAL_K, NOMINAL_L, NOMINAL_N
    from frictobs.model.problem import Gains

    multi = multi_plant_of(args.plant)  # a plant file with p friction elements: the p-element curve
    if multi is not None:
        from frictobs.cli._tradeoff_multi import run_tradeoff_multi

        return run_tradeoff_multi(multi, args)
    if args.quantize is not None and args.rate is None:
        raise InputError("--quantize needs --rate (the noise RMS is that of the sampled controller)")
    if args.max_pole_radius is not None and args.max_noise_gain is not None and len(args.max_pole_radius) > 1:
        raise InputError("give several --max-pole-radius or several --max-noise-gain, not both")
    from frictobs.cli._torque import plant_with_limit

    plant = plant_with_limit(load_plant_arg(args.plant), args)
    radii = args.max_pole_radius
    R = radii[0] if radii is not None and len(radii) == 1 else (max(radii) if radii else 100.0)
    nominal = Gains(L=NOMINAL_L, k=NOMINAL_K, N=NOMINAL_N) if args.plant is None else None
    curve = tradeoff(
        plant, lam=args.lam, radii=radii if radii is not None and len(radii) > 1 else None,
        noise_gains=args.max_noise_gain, max_pole_radius=R, max_k=args.max_k, points=args.points,
        rate=args.rate, quantize=args.quantize, gear_ratio=args.gear_ratio, scheme=args.scheme,
        peak_torque=not args.no_simulation, nominal=nominal,
    )  # fmt: skip
    regions, limited_knee = _torque_regions(curve, args) if plant.max_torque is not None else ({}, None)
    if args.plot is not None:
        from frictobs.plotting.tradeoff import plot_tradeoff

        plot_tradeoff(curve, args.plot, title=f"{plant.name}: decay rate against its costs")
    commit_outputs()  # the figure in place before the summary says it was written
    if args.json:
        out = curve.to_dict()
        if plant.max_torque is not None:
            out["torque"] = {
                "regions": {
                    curve.points[i].label: (None if r is None else r.to_dict()) for i, r in regions.items()
                },
                "knee_under_limit": None if limited_knee is None else curve.points[limited_knee].label,
            }
        print_json(out)
    elif args.csv:
        w = csv.writer(sys.stdout, lineterminator="\n")
        w.writerow(CSV_COLUMNS)
        w.writerows(curve.csv_rows())
        for label, reason in curve.skipped:  # the table stays a table; what is missing is said
            sys.stderr.write(f"frictobs tradeoff: skipped {label}: {reason}\n")
    else:
        knee, u = curve.knee_point, plant.unit
        print(f"frictobs tradeoff: {plant.name}, lambda = {curve.points[0].design.lam:.6g} {u.viscous}, "
              f"{len(curve.points)} certified designs (* Pareto front of beta against gamma)")  # fmt: skip
        print("\n".join(_table(curve)))
        for label, reason in curve.skipped:
            print(f"  skipped      {label}: {reason}")
        if args.rate is not None:
            unit = "counts" if args.quantize is not None else u.position
            print(f"  front        only designs that pass the sampled check at {args.rate:g} Hz without "
                  "hunting are on the front; the knee: the largest knee criterion, ties to the least final "
                  f"error (final: of the check's simulated runs, in {unit}; hunting: runs that hunt or "
                  "grow)")  # fmt: skip
            if curve.ranking_note:
                print(f"  ranking      {curve.ranking_note}")
            if args.quantize is not None:
                scope = "" if args.scheme == "zoh" else f"; not known for the {args.scheme} scheme"
                print("  noise RMS    of s = E x - z for one count of white noise: the ZOH controller's "
                      f"linear loop at the slope lambda (a prediction{scope})")  # fmt: skip
        if knee is not None:
            flag = option_flags(knee.synthesize_options())
            print(f"  knee         {knee.label}: beta = {knee.beta:.4g} 1/s at gamma = {knee.gamma:.4g}; "
                  f"frictobs synthesize {flag} gets it")  # fmt: skip
        if plant.max_torque is not None:
            print("\n".join(_torque_lines(curve, regions, limited_knee, plant.max_torque, u)))
        if args.plot is not None:
            print(f"  wrote the figure to {args.plot}")
    return 0


def _torque_regions(curve, args: argparse.Namespace) -> tuple[dict, int | None]:
    """The certified no-saturation region of each design's N from the start, and the knee under
    the limit: the knee if its start is certified, else the fastest such design of the front."""
    from frictobs.analysis.torque import torque_report
    from frictobs.errors import FrictobsError

    start = {"x0": args.x0, "xhat0": args.xhat0, "x0_box": args.x0_box}
    regions = {}
    for i, p in enumerate(curve.points):
        if p.design is None:
            continue
        try:
            regions[i] = torque_report(p.design, **start)
        except FrictobsError:
            regions[i] = None
    inside = [i for i in curve.front if regions.get(i) is not None and regions[i].inside]
    if curve.knee in inside:
        return regions, curve.knee
    return regions, max(inside, key=lambda i: curve.points[i].beta) if inside else None


def _torque_lines(curve, regions: dict, knee: int | None, limit, u) -> list[str]:
    lo, hi = limit
    parts = [
        f"{curve.points[i].label}: {'-' if r is None else format(r.check.scale, '.3g')}x"
        for i, r in regions.items()
    ]
    lines = [f"  {u.force_noun:<12} limit [{lo:g}, {hi:g}] {u.force}; certified no-saturation region of "
             "each N (multiple of the start): " + ", ".join(parts)]  # fmt: skip
    if knee is None:
        lines.append(
            f"  knee (limit) no design of the front keeps the {u.force_noun} provably below the limit "
            "from the start"
        )
    else:
        r = regions[knee]
        pt = curve.points[knee]
        lines.append(f"  knee (limit) {pt.label}: beta = {pt.beta:.4g} 1/s, proven peak {u.force_noun} <= "
                     f"{r.check.peak_bound:.4g} {u.force} from the start")  # fmt: skip
    return lines
