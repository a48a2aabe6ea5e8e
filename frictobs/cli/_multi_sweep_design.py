"""``frictobs sweep --design D.json`` for a p-element design file (``frictobs synthesize --plant FILE
--out D.json``): the design's L, K and N run on every plant of ``--vary 'NAME[i]=LO:HI:N'`` (a
grid) or ``--monte-carlo N --spread 'NAME[i]=REL' [--seed S]`` about the design's own plant
(:func:`frictobs.sweep.multi_design.sweep_multi_design`): each run's certificate (covered by the
design's, re-certified, or not certified) and simulation. The design file is re-checked on load;
its plant is the nominal one, so ``--plant`` is refused (as ``simulate --design``), and so are the
design options of the designed sweep."""

from __future__ import annotations

import argparse
from typing import Any

__all__ = ["format_sweep_multi_design", "multi_design_data", "run_sweep_multi_design"]

#: (flag, argparse dest): the options of the designed p-element sweep a given design does not take.
_DESIGN_OPTIONS = (
    ("--max-pole-radius", "max_pole_radius"),
    ("--max-k", "max_k"),
    ("--multiplier", "multiplier"),
    ("--decay-fraction", "decay_fraction"),
    ("--poles", "poles"),
)


def multi_design_data(path: str | None) -> Any:
    """The JSON of ``--design FILE`` when it is a p-element design (a theta per element and K
    p x m), else None (no file, or a p = 1 design, which the p = 1 sweep reads as before)."""
    if path is None:
        return None
    from frictobs.io.jsonio import read_json

    data = read_json(path, what="design file")
    multi = isinstance(data, dict) and "theta" in data and "K" in data and isinstance(data.get("plant"), dict)
    return data if multi else None


def _refuse(args: argparse.Namespace, plant: Any) -> None:
    from frictobs.cli._multi_sweep import SINGLE_ONLY
    from frictobs.controller.discrete import DEFAULT_SCHEME
    from frictobs.errors import InputError

    options = [(f, d, v) for f, d, v in SINGLE_ONLY if d != "design"]
    given = [flag for flag, dest, default in options if getattr(args, dest, default) != default]
    if getattr(args, "scheme", DEFAULT_SCHEME) != DEFAULT_SCHEME:
        given.append("--scheme")
    given += [flag for flag, dest in _DESIGN_OPTIONS if getattr(args, dest, None) is not None]
    if given:
        raise InputError(
            f"{', '.join(given)}: not for a sweep of a given design of {plant.name!r} (p = {plant.p}): its "
            "L, K and N are the design file's; it takes --vary NAME[i]=LO:HI:N or --monte-carlo N --spread "
            "NAME[i]=REL --seed, --x0, --xhat0, --T, --dt, --rate, --quantize, --scheduler, --workers, "
            "--chunk, --tolerance, --max-runs, --out, --plot, --json, --quiet and --progress"
        )


def _design(data: Any, args: argparse.Namespace) -> tuple[Any, Any]:
    """(design, N) of the design file, re-checked."""
    from frictobs.cli._multi_simulate import multi_design_from_dict
    from frictobs.errors import CertificateError, InputError

    source = f"design file {args.design!r}"
    if args.plant is not None:
        raise InputError(
            f"--plant with a p-element --design: the sweep varies the design's own plant (its friction "
            f"models are in {source}); drop --plant"
        )
    design = multi_design_from_dict(data, source=source)
    report = design.recheck()
    if not report.passed:
        raise CertificateError(
            f"{source} fails its re-check ({'; '.join(c.name for c in report.checks if not c.passed)}); "
            "synthesise it again: a sweep of a design states what its certificate covers"
        )
    N = (data.get("feedback") or {}).get("N")
    if N is None:
        raise InputError(
            f"{source} has no feedback N (every run simulates u = N xh + w); write it with frictobs "
            "synthesize --plant FILE --out"
        )
    return design, N


def run_sweep_multi_design(data: Any, args: argparse.Namespace) -> int:
    """The sweep command for a p-element design file (module docstring)."""
    from frictobs._progress import notices
    from frictobs.cli._common import print_json
    from frictobs.cli._multi_sweep import DEFAULT_DT, element_runs
    from frictobs.errors import InputError
    from frictobs.io.atomic import commit_outputs
    from frictobs.sweep.multi_design import sweep_multi_design
    from frictobs.sweep.table import check_output_path, write_table

    design, N = _design(data, args)
    plant = design.plant
    _refuse(args, plant)
    runs = element_runs(plant, args)
    if args.x0 is None or args.xhat0 is None:
        raise InputError(
            f"a sweep of a design of {plant.name!r} simulates every run: give its start --x0 and --xhat0 "
            f"({plant.n} numbers each)"
        )
    if args.quantize is not None and args.rate is None:
        raise InputError("--quantize describes the sampled measurement: give --rate too")
    if args.out is not None:
        check_output_path(args.out)
    progress = args.progress or ("off" if args.json or args.quiet else "auto")
    with notices(progress, prefix="frictobs sweep"):
        result = sweep_multi_design(
            design, N=N, **runs, x0=args.x0, xh0=args.xhat0, T=args.T,
            dt=DEFAULT_DT if args.dt is None else args.dt, tolerance=args.tolerance,
            max_runs=10_000 if args.max_runs is None else args.max_runs, rate=args.rate,
            quantize=args.quantize, scheduler=args.scheduler, workers=args.workers,
            chunk=1 if args.chunk is None else args.chunk, progress=progress,
        )  # fmt: skip
    if args.out is not None:
        write_table(args.out, result.columns)
    if args.plot is not None:
        from frictobs.plotting.sweep_multi import plot_sweep_multi

        title = f"frictobs sweep of the design {args.design} on {plant.name}"
        plot_sweep_multi(result, path=args.plot, title=title)
    commit_outputs()  # --out and --plot in place together (or neither) before anything is printed
    if args.json:
        print_json({"design_file": args.design, **result.to_dict()})
    else:
        print(format_sweep_multi_design(result, source=args.design, out=args.out, plot=args.plot))
    return 0


#: Rows of the run table printed (the rest is in --out and --json).
MAX_ROWS = 40


def _vec(values: Any) -> str:
    return "[" + ", ".join(f"{v:.6g}" for v in values) + "]"


def _viscous(plant: Any) -> str:
    units = [u.viscous for u in plant.element_units]
    return units[0] if len(set(units)) == 1 else "(" + ", ".join(units) + ")"


def _how(o: dict) -> str:
    rate, quantize = o["rate"], o["quantize"]
    if rate is None:
        return f"in continuous time (backward Euler, dt = {o['dt']:g} s)"
    return (
        f"with the controller sampled at {rate:g} Hz (implicit scheme"
        + ("" if quantize is None else f", {quantize:g} counts per revolution on every output")
        + f"; plant steps <= {o['dt']:g} s)"
    )


def _certificate_lines(result: Any) -> list[str]:
    s, d = result.summary, result.design
    lines = [
        "  certificate  of the design's L, K with each run's friction models in the observer (re-identified "
        "frictions, the gains kept); the runs below simulate the design's controller as it is",
        f"  covered      {s.covered} of {s.runs}: every lambda_i at or above the design's: covered by the "
        f"design's certificate (proven), beta {s.design_beta:.6g} 1/s",
    ]
    if s.recertified:
        lines.append(
            f"  re-certified {s.recertified} of {s.runs}: a lambda_i below the design's (or A, B varied); "
            f"a (P, Theta) of the given L, K for the run, re-checked in numpy (proven): beta "
            f"{s.beta_min:.6g}..{s.beta_max:.6g} 1/s"
        )
    else:
        lines.append(f"  re-certified 0 of {s.runs}")
    if s.not_certified:
        guessed = s.not_certified - s.not_certified_proven
        parts = []
        if guessed:
            parts.append(f"{guessed} with none found ({d.multiplier} multiplier; the solver's answer, not a "
                         "proof of failure)")  # fmt: skip
        if s.not_certified_proven:
            parts.append(f"{s.not_certified_proven} proven to have none (M of the run not Hurwitz)")
        lines.append(f"  not certified {s.not_certified} of {s.runs}: " + "; ".join(parts))
    else:
        lines.append(f"  not certified 0 of {s.runs}")
    return lines


def _summary_lines(result: Any) -> list[str]:
    import numpy as np

    from frictobs.cli._multi_sweep import position_unit_of

    s, cols, plant = result.summary, result.columns, result.plant
    pos = position_unit_of(plant)
    lines = _certificate_lines(result)
    t2 = "PASSED in every run" if s.theorem2 else f"FAILED in {int(np.sum(cols['theorem2'] != 1.0))} run(s)"
    lines.append(f"  Theorem 2    A + B N Hurwitz (the design's N, each run's plant): {t2}")
    lines.append(f"  within       {s.within} of {s.runs} runs end with max |y_i| <= {s.tolerance:.3g} {pos} "
                 "(simulated)")  # fmt: skip
    proven = cols["envelope_proven"] == 1.0
    if s.envelope_proven:
        ratio = float(np.max(cols["envelope_ratio"][proven]))
        held = "every one within it" if s.envelope_respected else "NOT every one within it"
        lines.append(f"  envelope     proven for {s.envelope_proven} of {s.runs} runs (the design's own "
                     f"plant): {held} (max |e_k| / bound = {ratio:.3g})")  # fmt: skip
    if s.envelope_proven < s.runs:
        ratio = float(np.max(cols["envelope_ratio"][~proven]))
        why = (
            "the controller's friction models and plant are the design's, the run's plant is another: no "
            "certificate covers the mismatch; or sampled with quantised samples or plant steps dt < Ts"
        )
        lines.append(f"  envelope     not proven for {s.runs - s.envelope_proven} run(s) ({why}); max "
                     f"|e_k| / (the design's bound) = {ratio:.3g} (simulated)")  # fmt: skip
    if result.options["rate"] is not None:
        lines.append(f"  hunting      {s.hunting} of {s.runs} sampled runs hunt (simulated)")
    worst = ", ".join(f"{j} ({cols['final_position_error'][j]:.3e} {pos})" for j in s.worst)
    lines.append(f"  worst        runs by final max |y_i|: {worst} (simulated)")
    for e, u in zip(s.elements, plant.element_units, strict=True):
        lines.append(
            f"  element {e.element:<4d} lambda {e.lambda_min:.6g}..{e.lambda_max:.6g} {u.viscous}; "
            f"stuck at the end in {e.stuck_at_end} run(s), at most {e.stuck_time_max:.3g} s stuck, at most "
            f"{e.stick_events_max} stick and {e.slip_events_max} slip events in a run (simulated)"
        )
    return lines


def _table_lines(result: Any) -> list[str]:
    from frictobs.cli._multi_sweep import position_unit_of

    plant, cols = result.plant, result.columns
    labels = list(result.labels)
    lam = [f"lambda[{i + 1}]" for i in range(plant.p) if f"lambda[{i + 1}]" not in labels]
    stuck = [f"stuck[{i + 1}]" for i in range(plant.p)]
    head = ["run", *labels, *lam, "certificate", "beta", "final |y|", *stuck]
    rows = []
    for j in range(min(len(result), MAX_ROWS)):
        beta = cols["beta"][j]
        rows.append([
            str(int(cols["run"][j])), *(f"{cols[n][j]:.6g}" for n in labels + lam), str(cols["status"][j]),
            "-" if beta != beta else f"{beta:.6g}", f"{cols['final_position_error'][j]:.3e}",
            *("yes" if cols[f"final_stuck[{i + 1}]"][j] == 1.0 else "no" for i in range(plant.p)),
        ])  # fmt: skip
    widths = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(head)]
    lines = [
        f"  runs         (certificate: covered / re-certified / not certified; beta [1/s] of the run's "
        f"certificate, - none; final |y| [{position_unit_of(plant)}] at T; stuck[i]: element i stuck at the "
        "end)",
        "    " + "  ".join(h.rjust(w) for h, w in zip(head, widths, strict=True)),
    ]
    lines += ["    " + "  ".join(c.rjust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    if len(result) > MAX_ROWS:
        lines.append(f"    ... {len(result) - MAX_ROWS} more runs (--out FILE.csv or --json has every run)")
    return lines


def format_sweep_multi_design(
    result: Any, *, source: str = "the design", out: str | None = None, plot: str | None = None
) -> str:
    """The readable summary of a sweep of a given p-element design and its run table."""
    from frictobs.cli._multi_sweep import sweep_what

    plant, d, o = result.plant, result.design, result.options
    lines = [
        f"frictobs sweep: {len(result)} runs, {sweep_what(result)}, of the design {source} on {plant.name} "
        f"(p = {plant.p} friction elements)",
        f"  design       lambdas {_vec(d.plant.lambdas)} {_viscous(plant)}, beta = "
        f"{d.beta:.6g} 1/s, alpha = {d.alpha:.4g} (re-checked in numpy); its L, K and N in every run",
        f"  each run     the run's certificate for the given gains, and the closed loop with compensation "
        f"(the design's controller and friction models, the run's plant) from --x0, --xhat0 {_how(o)}, "
        f"T = {o['T']:g} s",
        *_summary_lines(result),
        *_table_lines(result),
    ]
    if out is not None:
        lines.append(f"  table        {out}")
    if plot is not None:
        lines.append(f"  figure       {plot}")
    return "\n".join(lines)
