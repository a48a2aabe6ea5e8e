"""``frictobs sweep --plant FILE --vary 'NAME[i]=LO:HI:N'`` (a grid) or ``--monte-carlo N --spread
'NAME[i]=REL' [--seed S]`` (seeded draws) for a plant file with p friction elements: every run a
new plant, its certified design (:func:`frictobs.sweep.multi.sweep_multi`), N by pole placement
and the set-valued simulation with compensation (continuous time, or with ``--rate R
[--quantize Q]`` the sampled controller with the encoders); the summary per element,
``--plot`` its figure, ``--chunk`` the runs per task of ``--scheduler``, ``--progress`` a bar of
runs on stderr. The sweep options for one friction element only are refused with one line, and
the design options of this sweep are refused for a p = 1 plant. A given p-element design
(``--design D.json``) is swept by :mod:`frictobs.cli._multi_sweep_design`."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = [
    "MULTI_SWEEP_OPTIONS",
    "SINGLE_ONLY",
    "add_multi_sweep_arguments",
    "element_runs",
    "format_sweep_multi",
    "position_unit_of",
    "refuse_multi_sweep_options",
    "run_sweep_multi",
    "sweep_what",
]

#: (flag, argparse dest, default): the sweep options a p-element plant does not take.
SINGLE_ONLY = (
    ("--design", "design", None),
    ("--k", "k", None),
    ("--L", "L", None),
    ("--N", "N", None),
    ("--from-fit", "from_fit", None),
    ("--noise", "noise", 0.0),
    ("--max-torque", "max_torque", None),
    ("--reference", "reference", None),
    ("--reversal-window", "reversal_window", 0.1),
    ("--load-torque", "load_torque", None),
    ("--compensation-gain", "compensation_gain", 1.0),
    ("--deadzone", "deadzone", 0.0),
)
#: (flag, argparse dest): the options of a p-element sweep only (default None).
MULTI_SWEEP_OPTIONS = (
    ("--max-pole-radius", "max_pole_radius"),
    ("--max-k", "max_k"),
    ("--multiplier", "multiplier"),
    ("--decay-fraction", "decay_fraction"),
    ("--poles", "poles"),
    ("--dt", "dt"),
)
#: The step of the continuous-time simulation of every run by default [s].
DEFAULT_DT = 1e-4


def add_multi_sweep_arguments(parser: argparse.ArgumentParser) -> None:
    """The design and simulation options of a sweep over a p-element plant file."""
    from frictobs.cli._common import DEFAULT_K, DEFAULT_RADIUS, finite_float

    add = parser.add_argument
    add("--max-pole-radius", type=finite_float, metavar="R", default=None,
        help=f"with a plant file of p friction elements: every run's observer poles inside |s| < R "
        f"[rad/s] (default {DEFAULT_RADIUS:g})")  # fmt: skip
    add("--max-k", type=finite_float, metavar="K", default=None,
        help=f"with a plant file of p friction elements: |K_ij| <= K (default {DEFAULT_K:g})")  # fmt: skip
    add("--multiplier", choices=("diagonal", "scalar"), default=None,
        help="with a plant file of p friction elements: the multiplier Theta of every run's design "
        "(default diagonal)")  # fmt: skip
    add("--decay-fraction", type=finite_float, metavar="F", default=None,
        help="with a plant file of p friction elements: every run designed at this fraction of its "
        "maximal decay rate (default 1)")  # fmt: skip
    add("--poles", type=complex, nargs="+", metavar="P", default=None,
        help="with a plant file of p friction elements: eig(A + B N) of every run [rad/s] (default "
        "-R/5 * (1, 1.2, 1.4, ...))")  # fmt: skip
    add("--dt", type=finite_float, metavar="SECONDS", default=None,
        help=f"with a plant file or a design of p friction elements: the backward-Euler step of every "
        f"run [s] (default {DEFAULT_DT:g})")  # fmt: skip


def refuse_multi_sweep_options(args: argparse.Namespace) -> None:
    """An InputError naming the p-element sweep options given for a p = 1 sweep."""
    from frictobs.errors import InputError

    given = [flag for flag, dest in MULTI_SWEEP_OPTIONS if getattr(args, dest, None) is not None]
    if given:
        raise InputError(
            f"{', '.join(given)}: for a sweep of a plant file with several friction elements "
            "([[friction]] tables), whose every run is designed; a p = 1 sweep runs the given design"
        )


def _refuse_single_only(args: argparse.Namespace, plant: Any) -> None:
    from frictobs.controller.discrete import DEFAULT_SCHEME
    from frictobs.errors import InputError

    options = (*SINGLE_ONLY, ("--scheme", "scheme", DEFAULT_SCHEME))
    given = [flag for flag, dest, default in options if getattr(args, dest, default) != default]
    if given:
        raise InputError(
            f"{', '.join(given)}: for sweeps of plants with one friction element only; {plant.name!r} has "
            f"p = {plant.p} (its sweep takes --vary NAME[i]=LO:HI:N or --monte-carlo N --spread NAME[i]=REL "
            "--seed, --max-pole-radius, --max-k, --multiplier, --decay-fraction, --poles, --x0, --xhat0, "
            "--T, --dt, --rate, --quantize, --scheduler, --workers, --chunk, --tolerance, --max-runs, "
            "--out, --plot, --json, --quiet and --progress; a design of it: --design D.json without --plant)"
        )


def element_runs(plant: Any, args: argparse.Namespace) -> dict[str, Any]:
    """The grid (``axes``) or the Monte Carlo draws (``monte_carlo``, ``spreads``, ``seed``) of
    the command line."""
    from frictobs.errors import InputError
    from frictobs.sweep.multi import parse_element_axis, parse_element_spread

    if args.vary and args.monte_carlo:
        raise InputError("give either --vary NAME[i]=LO:HI:N (a grid) or --monte-carlo N, not both")
    if not args.vary and not args.monte_carlo:
        raise InputError(
            f"nothing to sweep: give --vary NAME[i]=LO:HI:N (repeatable) or --monte-carlo N --spread "
            f"NAME[i]=REL, i the element of {plant.name!r} (1..{plant.p}), e.g. --vary "
            f"'Fs[{plant.p}]=0.5:0.7:3' or --monte-carlo 20 --spread 'Fs[{plant.p}]=0.05'"
        )
    if args.vary:
        if args.spread is not None:
            raise InputError("--spread applies to --monte-carlo N, not to --vary")
        return {"axes": [parse_element_axis(t) for t in args.vary]}
    if args.spread is None:
        raise InputError(
            f"--monte-carlo N needs --spread NAME[i]=REL (repeatable), e.g. --spread 'Fs[{plant.p}]=0.05' "
            f"for Fs of element {plant.p} +-5 %"
        )
    numbers = [s for s in args.spread if not isinstance(s, str)]
    if numbers:
        raise InputError(
            f"--spread {numbers[0]:g}: {plant.name!r} has p = {plant.p} friction elements; give each spread "
            f"as NAME[i]=REL, a fraction (e.g. --spread 'Fs[1]=0.05' for +-5 %)"
        )
    if args.seed < 0:
        raise InputError(f"--seed must be >= 0, received {args.seed}")
    spreads = [parse_element_spread(t) for t in args.spread]
    return {"monte_carlo": args.monte_carlo, "spreads": spreads, "seed": args.seed}


def run_sweep_multi(plant: Any, args: argparse.Namespace) -> int:
    """The sweep command for a :class:`~frictobs.model.multi.MultiPlant` (module docs)."""
    from frictobs._progress import notices
    from frictobs.cli._common import DEFAULT_K, DEFAULT_RADIUS, print_json
    from frictobs.errors import InputError
    from frictobs.io.atomic import commit_outputs
    from frictobs.sweep.multi import sweep_multi
    from frictobs.sweep.table import check_output_path, write_table

    if args.design is not None:
        raise InputError(
            f"--design {args.design}: a design for one friction element; {plant.name!r} has p = "
            f"{plant.p}: sweep a design of it alone (frictobs synthesize --plant FILE --out D.json, then "
            "frictobs sweep --design D.json), or drop --design to design every run"
        )
    _refuse_single_only(args, plant)
    runs = element_runs(plant, args)
    if args.x0 is None or args.xhat0 is None:
        raise InputError(
            f"a sweep of {plant.name!r} simulates every run: give its start --x0 and --xhat0 ({plant.n} "
            "numbers each; the Fig. 4 start is the arm's)"
        )
    if args.quantize is not None and args.rate is None:
        raise InputError("--quantize describes the sampled measurement: give --rate too")
    if args.out is not None:
        check_output_path(args.out)
    R = DEFAULT_RADIUS if args.max_pole_radius is None else args.max_pole_radius
    K = DEFAULT_K if args.max_k is None else args.max_k
    progress = args.progress or ("off" if args.json or args.quiet else "auto")
    with notices(progress, prefix="frictobs sweep"):
        result = sweep_multi(
            plant, **runs, x0=args.x0, xh0=args.xhat0, T=args.T,
            dt=DEFAULT_DT if args.dt is None else args.dt, max_pole_radius=R, max_k=K,
            multiplier=args.multiplier or "diagonal",
            decay_fraction=1.0 if args.decay_fraction is None else args.decay_fraction, poles=args.poles,
            tolerance=args.tolerance, max_runs=10_000 if args.max_runs is None else args.max_runs,
            rate=args.rate, quantize=args.quantize, scheduler=args.scheduler, workers=args.workers,
            chunk=1 if args.chunk is None else args.chunk, progress=progress,
        )  # fmt: skip
    if args.out is not None:
        write_table(args.out, result.columns)
    if args.plot is not None:
        from frictobs.plotting.sweep_multi import plot_sweep_multi

        plot_sweep_multi(result, path=args.plot)
    commit_outputs()  # --out and --plot in place together (or neither) before anything is printed
    if args.json:
        print_json(result.to_dict())
    else:
        print(format_sweep_multi(result, out=args.out, plot=args.plot))
    return 0


#: Rows of the run table printed (the rest is in --out and --json).
MAX_ROWS = 40


def position_unit_of(plant: Any) -> str:
    units = {u.position for u in plant.element_units}
    return units.pop() if len(units) == 1 else "units of y"


def sweep_what(result: Any) -> str:
    """``grid ...`` or ``Monte Carlo ...``: the runs of a sweep, with the law of the draws."""
    if result.draws is None:
        return "grid " + " x ".join(f"{a.label} {a.low:g}..{a.high:g} ({a.count})" for a in result.axes)
    d = result.draws
    law = ", ".join(
        f"{s.label} = {n:g} (1 + {s.rel:g} U(-1, 1))" for s, n in zip(d.spreads, d.nominal, strict=True)
    )
    return f"Monte Carlo ({law}, independent per parameter and run; seed {d.seed})"


def format_sweep_multi(result: Any, *, out: str | None = None, plot: str | None = None) -> str:
    """The readable summary of a p-element sweep and its run table."""
    import numpy as np

    from frictobs.cli._multi import frequency_unit

    plant, s, o, cols = result.plant, result.summary, result.options, result.columns
    pos = position_unit_of(plant)
    R, K = o["max_pole_radius"], o["max_k"]
    lim = "no pole limit" if R is None else f"|s| < {R:g} {frequency_unit(plant)}"
    lim += ", " + ("no K limit" if K is None else f"|K_ij| <= {K:g}")
    poles = "-R/5 (1, 1.2, 1.4, ...)" if o["poles"] is None else "--poles"
    rate, quantize = o.get("rate"), o.get("quantize")
    if rate is None:
        how = f"in continuous time (backward Euler, dt = {o['dt']:g} s)"
    else:
        how = (
            f"with the controller sampled at {rate:g} Hz (implicit scheme"
            + ("" if quantize is None else f", {quantize:g} counts per revolution on every output")
            + f"; plant steps <= {o['dt']:g} s)"
        )
    lines = [
        f"frictobs sweep: {len(result)} runs, {sweep_what(result)}, on {plant.name} (p = {plant.p} friction "
        "elements)",
        f"  each run     a certified design ({lim}, {o['multiplier']} multiplier, decay fraction "
        f"{o['decay_fraction']:g}), N placed at {poles}, the closed loop with compensation from --x0, "
        f"--xhat0 {how}, T = {o['T']:g} s",
    ]
    if s.designed:
        lines.append(
            f"  designed     {s.designed} of {s.runs}: beta {s.beta_min:.6g}..{s.beta_max:.6g} 1/s "
            "(proven: each (P, Theta) re-checked in numpy)"
            + ("" if not s.no_design else f"; {s.no_design} with no certified rate (the solver's answer, "
               "not a proof)")
        )  # fmt: skip
        ratio = float(np.nanmax(cols["envelope_ratio"]))
        lines += [
            f"  within       {s.within} of {s.designed} simulated runs end with max |y_i| <= "
            f"{s.tolerance:.3g} {pos} (simulated)",
            "  envelope     "
            + (
                ("every" if s.envelope_respected else "NOT every")
                + " simulated run within its proven discrete eq. (15) envelope "
                + f"(max |e_k| / bound = {ratio:.3g})"
                if s.envelope_proven
                else "not proven for these sampled runs ("
                + ("quantised measurements: e cannot decay below the quantum's scale"
                   if quantize is not None else "the plant steps dt < Ts between samples")
                + f"); max |e_k| / bound = {ratio:.3g} (simulated)"
            ),
        ]  # fmt: skip
        if rate is not None:
            lines.append(f"  hunting      {s.hunting} of {s.designed} sampled runs hunt (an element's "
                         "sliding direction keeps reversing in the final window; simulated)")  # fmt: skip
    else:
        lines.append(
            f"  designed     none of {s.runs}: the solver certified no rate (its answer, not a proof)"
        )
    if s.no_design:
        from frictobs.cli._flags import as_flags

        j = int(np.flatnonzero(cols["status"] == "no design")[0])
        lines.append(f"  no design    run {j}: {as_flags(cols['reason'][j])}")
    for e, u in zip(s.elements, plant.element_units, strict=True):
        lines.append(
            f"  element {e.element:<4d} lambda {e.lambda_min:.6g}..{e.lambda_max:.6g} {u.viscous}; "
            f"stuck at the end in {e.stuck_at_end} run(s), at most {e.stuck_time_max:.3g} s stuck, at most "
            f"{e.stick_events_max} stick and {e.slip_events_max} slip events in a run (simulated)"
        )
    labels = list(result.labels)
    lam = [f"lambda[{i + 1}]" for i in range(plant.p) if f"lambda[{i + 1}]" not in labels]  # not twice
    head = ["run", *labels, *lam, "beta", "alpha", "final |y|", *(f"stuck[{i + 1}]" for i in range(plant.p))]
    extra = []  # the sampled columns: hunting per element, final counts per output
    if rate is not None:
        extra = [f"hunting[{i + 1}]" for i in range(plant.p)]
        if quantize is not None:
            extra += [f"final_counts[{i + 1}]" for i in range(plant.m)]
    head += extra
    rows = []
    for j in range(min(len(result), MAX_ROWS)):
        designed = cols["status"][j] == "designed"
        row = [str(int(cols["run"][j])), *(f"{cols[n][j]:.6g}" for n in labels + lam)]
        if designed:
            row += [
                f"{cols['beta'][j]:.6g}",
                f"{cols['alpha'][j]:.4g}",
                f"{cols['final_position_error'][j]:.3e}",
            ]
            row += ["yes" if cols[f"final_stuck[{i + 1}]"][j] == 1.0 else "no" for i in range(plant.p)]
            row += [
                ("yes" if cols[c][j] == 1.0 else "no") if c.startswith("hunting") else f"{cols[c][j]:.3g}"
                for c in extra
            ]
        else:
            row += ["no design", "", "", *([""] * plant.p), *([""] * len(extra))]
        rows.append(row)
    widths = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(head)]
    lines.append(
        f"  runs         (beta [1/s], final |y| [{pos}] at T, stuck[i]: element i stuck at the end"
        + ("" if rate is None else ", hunting[i]: element i hunts")
        + ("" if quantize is None else ", final_counts[i]: |y_i(T)| in encoder counts")
        + ")"
    )
    lines.append("    " + "  ".join(h.rjust(w) for h, w in zip(head, widths, strict=True)))
    lines += ["    " + "  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    if len(result) > MAX_ROWS:
        lines.append(f"    ... {len(result) - MAX_ROWS} more runs (--out FILE.csv or --json has every run)")
    if out is not None:
        lines.append(f"  table        {out}")
    if plot is not None:
        lines.append(f"  figure       {plot}")
    return "\n".join(lines)
