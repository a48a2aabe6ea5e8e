"""Robustness sweep of a design over friction mismatch and parameter uncertainty.

--vary NAME=LO:HI:N (repeat for a product grid) or --monte-carlo N with --spread PCT or
--from-fit FIT.json (the covariance of `frictobs fit --json`). NAME: Fs, Fc, vs, Fv, delta
(both branches), Fs+, Fs- ... (one branch), scale (Fs and Fc together, 1 nominal), J (inertia),
or comp.NAME (the compensator's friction instead of the plant's). Every run simulates the
design's closed loop (--rate, --quantize, --T) and reports its steady-state error, settling
time, verdict (at rest, limit cycle, hunting: amplitude, frequency) and peak torque; the
summary gives the fraction within --tolerance, the worst runs and, for a grid, the robustness
margin. A plant file with p friction elements takes --vary 'NAME[i]=LO:HI:N' or --monte-carlo N
--spread 'NAME[i]=REL' (a parameter of element i) and designs every run; --design D.json of such
a plant (`synthesize --plant FILE --out D.json`, without --plant) runs that design's L, K and N on
every run instead: each run covered by the design's certificate, re-certified, or not certified,
and simulated. Runs are cut into
--chunk runs per task for --scheduler inline (default), threads,
processes (a Dask LocalCluster) or tcp://HOST:PORT (a running Dask cluster); the table is the
same bit for bit whatever the scheduler. Exit code 0; 1 when the design fails its re-check;
2 on bad input; 130 when interrupted (no file is written then).
"""

from __future__ import annotations

import argparse
import sys
import time

from frictobs.cli._common import add_plant_argument, finite_float, positive_int, print_json
from frictobs.io.atomic import commit_outputs

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add = parser.add_argument
    add("--design", metavar="FILE", default=None,
        help="design JSON of `frictobs synthesize --json` (re-checked); or --k, --L, --N; a design of p "
        "friction elements (`synthesize --plant FILE --out`, without --plant): its gains on every run "
        "about its plant, each run's certificate said")  # fmt: skip
    for flag, text in (("--k", "k of eq. (10), one per output"), ("--L", "L of eq. (12), row by row"),
                       ("--N", "N, n numbers")):  # fmt: skip
        add(
            flag, type=finite_float, nargs="+", metavar="X", default=None, help=f"instead of --design: {text}"
        )
    add_plant_argument(parser)
    parser.set_defaults(plant=None)
    add("--vary", metavar="NAME=LO:HI:N", action="append", default=None,
        help="a grid axis (repeat for a product grid), e.g. scale=0.5:1.5:11")  # fmt: skip
    add("--monte-carlo", type=positive_int, metavar="N", default=None, help="N Monte Carlo runs")
    add("--spread", type=_spread, metavar="PCT|NAME[i]=REL", action="append", default=None,
        help="Monte Carlo: Fs, Fc, vs of each branch scaled by 1 + U(-PCT, PCT) %%; with a plant file "
        "of p friction elements NAME[i]=REL (repeatable): that parameter of element i drawn as nominal "
        "* (1 + U(-REL, REL)), e.g. 'Fs[1]=0.05'")  # fmt: skip
    add("--from-fit", metavar="FIT.json", default=None,
        help="Monte Carlo: draw from the covariance of `frictobs fit --json`")  # fmt: skip
    add("--rate", type=finite_float, metavar="HZ", default=None, help="sample rate [Hz] (default continuous)")
    add("--quantize", type=finite_float, metavar="COUNTS", default=None,
        help="encoder counts per revolution (needs --rate)")  # fmt: skip
    add("--noise", type=finite_float, metavar="STD", default=0.0,
        help="Gaussian measurement noise [rad] (needs --rate); run i's noise from (--seed, i)")  # fmt: skip
    from frictobs.cli.simulate import add_scheme_argument

    add_scheme_argument(parser)
    from frictobs.cli._load import add_load_torque
    from frictobs.cli._torque import add_max_torque

    add_max_torque(parser)
    from frictobs.cli.simulate import add_reference_arguments

    add_reference_arguments(parser)
    add_load_torque(parser)
    add("--compensation-gain", type=finite_float, metavar="C", default=1.0,
        help="scale the eq. (11) term by 0 < C <= 1 (outside Theorem 1; default 1)")  # fmt: skip
    add("--deadzone", type=finite_float, metavar="V", default=0.0,
        help="compensation at its v_hat = 0 value while |v_hat| < V [rad/s] (outside Theorem 1)")  # fmt: skip
    add("--T", type=finite_float, metavar="S", default=10.0, help="simulated time per run [s] (default 10)")
    add(
        "--x0", type=finite_float, nargs="+", metavar="X", default=None, help="initial state (default Fig. 4)"
    )
    add("--xhat0", type=finite_float, nargs="+", metavar="X", default=None,
        help="initial estimate (default Fig. 4)")  # fmt: skip
    add(
        "--seed", type=int, default=0, help="seed of the Monte Carlo draws, per run (seed, index) (default 0)"
    )
    add("--scheduler", default="inline", metavar="{inline,threads,processes,tcp://HOST:PORT}",
        help="where the chunks run (default inline: this process, all cores)")  # fmt: skip
    add(
        "--workers",
        type=positive_int,
        metavar="N",
        default=None,
        help="threads or LocalCluster workers (default: cores)",
    )
    add("--chunk", type=positive_int, metavar="N", default=None,
        help="runs per chunk (default 32; 1 with a plant file of p friction elements, every run a "
        "synthesis)")  # fmt: skip
    add("--max-runs", type=positive_int, metavar="N", default=None,
        help="the run budget: a sweep of more runs is refused before it starts (default 1e6)")  # fmt: skip
    add("--tolerance", type=finite_float, metavar="TOL", default=1e-3,
        help="a run is within when max |y| over the final window <= TOL, in units of y: rad, m on a "
        "linear axis (default 1e-3)")  # fmt: skip
    add("--out", metavar="FILE.csv|.parquet", default=None, help="write the table, one row per run")
    add("--plot", metavar="FILE.png", default=None,
        help="heat map (2-D grid), curve (1-D grid) or histograms (Monte Carlo); with a plant file of "
        "p friction elements: final |y_i|, beta and stick/slip events against the first varied or "
        "drawn parameter")  # fmt: skip
    add("--json", action="store_true", help="print one JSON object (spec, summary, every run)")
    add("--quiet", action="store_true", help="no progress bar (--progress off)")
    add("--progress", choices=("auto", "bar", "lines", "off"), default=None,
        help="progress of the runs on stderr: auto (a bar on a terminal; the default, off with --json "
        "or --quiet), bar, lines (plain lines for logs), off")  # fmt: skip
    from frictobs.cli._multi_sweep import add_multi_sweep_arguments

    add_multi_sweep_arguments(parser)


def _spread(text: str) -> float | str:
    """argparse type of ``--spread``: a number (PCT), or ``NAME[i]=REL`` kept as text for a plant
    file with several friction elements (parsed with the plant)."""
    return text if "=" in text else finite_float(text)


def _percent(spreads: list | None) -> float | None:
    """The one ``--spread PCT`` of a p = 1 sweep."""
    from frictobs.errors import InputError

    if spreads is None:
        return None
    named = [s for s in spreads if isinstance(s, str)]
    if named:
        raise InputError(
            f"--spread {named[0]}: NAME[i]=REL spreads one element of a plant file with several friction "
            "elements; a p = 1 sweep takes one --spread PCT (Fs, Fc, vs of each branch)"
        )
    if len(spreads) > 1:
        raise InputError(f"give --spread PCT once for a p = 1 sweep, received {len(spreads)}")
    return spreads[0]


def _spec(args: argparse.Namespace):
    from frictobs.errors import InputError
    from frictobs.io.jsonio import read_json
    from frictobs.sweep import SweepSpec, parse_axis

    if args.vary and args.monte_carlo:
        raise InputError("give either --vary NAME=LO:HI:N (a grid) or --monte-carlo N, not both")
    if not args.vary and not args.monte_carlo:
        raise InputError("nothing to sweep: give --vary NAME=LO:HI:N (repeatable) or --monte-carlo N")
    spread = _percent(args.spread)
    if args.vary:
        if spread is not None or args.from_fit is not None:
            raise InputError("--spread and --from-fit apply to --monte-carlo N, not to --vary")
        return SweepSpec(axes=tuple(parse_axis(t) for t in args.vary), seed=args.seed)
    if (spread is None) == (args.from_fit is None):
        raise InputError("--monte-carlo N needs exactly one of --spread PCT or --from-fit FIT.json")
    if spread is not None:
        if not 0 < spread < 100:
            raise InputError(f"--spread must be a percentage in (0, 100), received {spread:g}")
        return SweepSpec(monte_carlo=args.monte_carlo, spread=spread / 100.0, seed=args.seed)
    fit = read_json(args.from_fit, what="fit file")
    return SweepSpec(monte_carlo=args.monte_carlo, fit=fit, seed=args.seed)


def run(args: argparse.Namespace) -> int:
    from frictobs._progress import notices
    from frictobs.cli._common import load_plant_arg
    from frictobs.cli._load import plant_with_load
    from frictobs.cli._multi import multi_plant_of
    from frictobs.cli._multi_sweep import refuse_multi_sweep_options, run_sweep_multi
    from frictobs.cli._multi_sweep_design import multi_design_data, run_sweep_multi_design
    from frictobs.cli._torque import plant_with_limit
    from frictobs.cli.simulate import parse_reference
    from frictobs.errors import InputError
    from frictobs.model.problem import Gains
    from frictobs.simulation import Compensation, Sampling
    from frictobs.sweep import DEFAULT_CHUNK, DEFAULT_MAX_RUNS, sweep
    from frictobs.sweep.schedulers import check_scheduler
    from frictobs.sweep.table import check_output_path, write_table
    from frictobs.synthesis.design import load_design

    given = multi_design_data(args.design)  # a p-element design file: its gains on every run
    if given is not None:
        return run_sweep_multi_design(given, args)
    multi = multi_plant_of(args.plant)  # a plant file with p friction elements: a design per run
    if multi is not None:
        return run_sweep_multi(multi, args)
    refuse_multi_sweep_options(args)
    spec = _spec(args)
    reference = parse_reference(args)
    check_scheduler(args.scheduler)
    if args.out is not None:
        check_output_path(args.out)
    if args.quantize is not None and args.rate is None:
        raise InputError("--quantize needs --rate (the encoder is read by the sampled controller)")
    if args.noise != 0.0 and args.rate is None:
        raise InputError("--noise needs --rate (measurement noise is added at the samples)")
    remedy = Compensation(gain=args.compensation_gain, deadzone=args.deadzone)  # validates both
    if args.seed < 0:
        raise InputError(f"--seed must be >= 0, received {args.seed}")
    given = [g is not None for g in (args.k, args.L, args.N)]
    if args.design is not None:
        if any(given):
            raise InputError("give either --design FILE or --k, --L, --N, not both")
        design = load_design(args.design)
        if design.N is None:
            raise InputError(
                f"design {args.design!r} has no feedback gain N; synthesise it with N (Theorem 2)"
            )
        model = plant_with_limit(design.plant, args)
        plant = plant_with_load(model if args.plant is None else load_plant_arg(args.plant), args)
        gains = design.gains
        args.source = args.design
    else:
        if not all(given):
            raise InputError(
                "give --design FILE, or all of --k, --L and --N "
                "(e.g. Table II: --k 98 --L 100 80 --N -8 -0.9)"
            )
        model = plant_with_limit(load_plant_arg(args.plant), args)
        plant = plant_with_load(model, args)
        gains = Gains.for_plant(model, L=args.L, k=args.k, N=args.N)
        args.source = "k = {}, L = {}, N = {}".format(
            *(" ".join(f"{x:g}" for x in v) for v in (args.k, args.L, args.N))
        )
    fit_units = None if spec.fit is None else spec.fit.get("unit_system", "rotary")
    if fit_units is not None and fit_units != plant.units:
        raise InputError(
            f"--from-fit {args.from_fit} is a fit in {fit_units} units, the plant {plant.name!r} is "
            f"{plant.units}: draw from a fit of this axis (frictobs fit --units)"
        )
    chunk = DEFAULT_CHUNK if args.chunk is None else args.chunk
    progress = args.progress or ("off" if args.json or args.quiet else "auto")
    t0 = time.perf_counter()
    with notices(progress, prefix="frictobs sweep"):
        result = sweep(
            plant, spec, gains=gains, model=model, tolerance=args.tolerance, scheduler=args.scheduler,
            chunk=chunk, workers=args.workers, progress=progress, x0=args.x0,
            max_runs=DEFAULT_MAX_RUNS if args.max_runs is None else args.max_runs,
            xhat0=args.xhat0, T=args.T, compensation=remedy,
            **({} if reference is None else {"reference": reference}),
            sampling=Sampling(rate=args.rate, quantize=args.quantize, noise=args.noise, scheme=args.scheme,
                              units=plant.units),
        )  # fmt: skip
    wall = time.perf_counter() - t0
    failures = result.recheck()
    if failures:
        from frictobs.errors import CertificateError

        raise CertificateError("the sweep's table fails its re-check: " + "; ".join(failures))
    if args.out is not None:
        write_table(args.out, result.columns)
    if args.plot is not None:
        from frictobs.plotting.sweep import plot_sweep

        plot_sweep(result, path=args.plot, title=args.source, units=plant.units)
    commit_outputs()  # --out and --plot in place together (or neither) before anything is printed
    if args.json:
        out = result.to_dict()
        out.update(design=args.source, plant=plant.name, rate=args.rate, quantize=args.quantize, T=args.T,
                   scheme=args.scheme if args.rate is not None else None,
                   noise=args.noise, compensation_gain=args.compensation_gain, deadzone=args.deadzone,
                   load_torque=plant.load_torque, wall_time=wall,
                   reference=None if reference is None else reference.to_dict())  # fmt: skip
        print_json(out)
    else:
        print(_text(args, result, plant.name, wall, load=plant.load_torque, units=plant.units))
    return 0


def _text(
    args: argparse.Namespace, result, plant: str, wall: float, *, load: float = 0.0, units: str = "rotary"
) -> str:
    from frictobs.model.units import units_of

    s, spec, u = result.summary, result.spec, units_of(units)
    if spec.is_grid:
        what = "grid " + " x ".join(f"{a.name} {a.low:g}..{a.high:g} ({a.count})" for a in spec.axes)
    else:
        law = (
            f"+-{spec.spread * 100:g} % on Fs, Fc, vs"
            if spec.fit is None
            else f"fit {args.from_fit}: its normal law truncated to Fs >= Fc > 0, vs > 0, Fv >= 0, "
            "delta >= 1; Fv columns: the friction element's part, A keeps the rest"
        )
        what = f"Monte Carlo {spec.monte_carlo} ({law}, seed {spec.seed})"
    mode = "continuous" if args.rate is None else f"{args.rate:g} Hz ({args.scheme})"
    if args.quantize is not None:
        mode += f", {args.quantize:g} counts"
    if args.noise:
        mode += f", noise {args.noise:g} {u.position}"
    if load != 0.0:
        mode += f"; load d = {load:g} {u.force} (not estimated)"
    if args.compensation_gain != 1.0 or args.deadzone:
        mode += (f"; compensation gain {args.compensation_gain:g}, dead-zone {args.deadzone:g} {u.velocity} "
                 "(outside Theorem 1)")  # fmt: skip
    if args.reference is not None:
        mode += f"; following {args.reference}"
    lines = [
        f"frictobs sweep: {len(result)} runs, {what}",
        f"  design       {args.source} on {plant}; {mode}; T = {args.T:g} s",
        f"  within       {s.within} of {s.runs} ({100 * s.fraction:.1f} %) with max |y| over the final "
        f"window <= {s.tolerance:.3g} {u.position} and no hunting"
        + (
            f" ({s.hunting_inside} hunting run(s) inside the tolerance not counted)"
            if s.hunting_inside
            else ""
        ),
        "  verdicts     " + ", ".join(f"{k} {v}" for k, v in s.verdicts.items()),
    ]
    if s.band is not None:
        b = s.band
        frac = f" ({100 * b['within'] / b['runs']:.1f} %)" if b["runs"] else ""
        lines.append(
            f"  fit's band   {b['within']} of the {b['runs']} draws inside the fit's {100 * b['level']:g} % "
            f"joint confidence region are within{frac} (simulated)"
        )
    if s.margin is not None:
        lines.append(f"  margin       {s.margin.describe()}  (grid runs only)")
    cols = result.columns
    if "tracking_max_error" in cols:
        import numpy as np

        lines.append(
            f"  tracking     error max over runs {np.nanmax(cols['tracking_max_error']):.3e} {u.position}, "
            "RMS "
            f"{np.nanmin(cols['tracking_rms_error']):.3e}..{np.nanmax(cols['tracking_rms_error']):.3e} "
            f"{u.position} "
            "(simulated); within, verdicts and worst runs measure |y| against the origin, not the reference"
        )
    lines.append("  worst runs")
    for w in s.worst:
        pars = ", ".join(f"{n} = {w[n]:.4g}" for n in spec.names)
        lines.append(
            f"    run {w['run']:<6d} {pars}: {w['verdict']}, "
            f"final-window error {w['final_window_error']:.3e} {u.position}"
        )
    rate = len(result) / wall if wall > 0 else float("inf")
    lines.append(
        f"  scheduler    {result.scheduler}, {result.chunk} runs per chunk; {wall:.1f} s ({rate:.3g} runs/s)"
    )
    if args.out is not None:
        lines.append(f"  table        {args.out}")
    if args.plot is not None:
        lines.append(f"  figure       {args.plot}")
    sys.stdout.flush()
    return "\n".join(lines)
