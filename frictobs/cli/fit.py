"""Identify friction from constant-velocity experiments: fit the asymmetric Stribeck model
with viscous friction of eq. (28)-(30) to (velocity, torque) pairs by least squares (eq. 31).

DATA.csv has a header row naming the columns `velocity` (rad/s) and `torque` (N m, the
average input torque at that constant velocity, with the sign of the motion; other names with
--columns, other units with --velocity-unit and --torque-scale); other columns are ignored and
rows with velocity 0 are dropped and counted. --raw (or --run-column) reads a per-sample log:
its constant-velocity runs are found (or taken from the run column) and fitted from one point
per run (the mean torque, with a batch-means standard error); rows at velocity 0 are counted
and said what was done with. delta is fixed at 1 unless a lack-of-fit F-test rejects it, then
free (--delta D or --free-delta to force one); lambda's interval includes that model choice.
Outliers in the residuals are flagged with the answer of --loss soft_l1. The fit reports each
parameter per sign of velocity with its standard error, the residual RMS, and the sector
constant lambda (eq. 5) with its uncertainty; --out (with --inertia and --name) writes a plant
of the form of eq. (27) with the fitted friction for `frictobs synthesize --plant`. A fit that
the data do not identify says so in the summary, on stderr and in --json ("identifiable":
false). Exit code 0 after a fit, 2 on bad data or options.
"""

from __future__ import annotations

import argparse
import math
import sys

from frictobs.cli._common import finite_float, print_json
from frictobs.cli._flags import as_flags
from frictobs.io.atomic import commit_outputs

__all__ = ["add_arguments", "format_fit", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "data", metavar="DATA.csv", help="CSV with columns 'velocity' [rad/s] and 'torque' [N m]"
    )
    parser.add_argument(
        "--form",
        choices=("exp", "rational"),
        default="exp",
        help="Stribeck curve: exponential (eq. 3, default) or rational (eq. 4)",
    )
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--delta",
        type=finite_float,
        metavar="D",
        default=None,
        help="fix the shape parameter delta >= 1 (default: 1 unless the F-test of delta fixed vs "
        "free rejects it, then free)",
    )
    group.add_argument(
        "--free-delta",
        action="store_true",
        help="estimate delta per sign of velocity, within [1, 10] (Assumption 1 needs delta >= 1)",
    )
    parser.add_argument(
        "--loss",
        choices=("linear", "soft_l1", "huber"),
        default="linear",
        help="linear = eq. (31) as printed (default); soft_l1 or huber resist gross outliers "
        "(inlier scale: 1.345 x MAD noise estimate)",
    )
    parser.add_argument(
        "--raw",
        action="store_true",
        help="DATA.csv is a per-sample log: fit one point per constant-velocity run (runs found from "
        "the velocity, and a time column if any)",
    )
    parser.add_argument(
        "--run-column", metavar="NAME", default=None, help="per-sample log with a run-id column NAME"
    )
    parser.add_argument(
        "--columns",
        metavar="T,V,TAU",
        default=None,
        help="header names of the time (or -), velocity and torque columns",
    )
    parser.add_argument(
        "--velocity-unit",
        choices=("rad/s", "rpm", "deg/s", "m/s", "mm/s"),
        default=None,
        help="unit of the velocity column (default rad/s, or m/s with --units linear); m/s and mm/s "
        "imply --units linear",
    )
    parser.add_argument(
        "--units",
        choices=("rotary", "linear"),
        default=None,
        help="the axis: rotary (default: rad/s, N m, N m s/rad, J [kg m^2]) or linear (m/s, N, N s/m, "
        "M [kg]); the table, --json and the plant of --out are in them",
    )
    parser.add_argument(
        "--torque-scale",
        type=finite_float,
        metavar="S",
        default=1.0,
        help="factor from the torque column to N m, or N for a linear axis (e.g. 9.84e-5 for %% of 9.84 "
        "mN m; default 1)",
    )
    parser.add_argument(
        "--inertia",
        type=finite_float,
        metavar="J",
        default=None,
        help="inertia J [kg m^2/rad] (a linear axis: mass M [kg]) of the plant file of --out (required "
        "with --out; the paper's arm: 0.026)",
    )
    parser.add_argument(
        "--name", metavar="TEXT", default=None, help="name of the plant of --out (required with --out)"
    )
    parser.add_argument(
        "--out",
        metavar="PLANT.toml",
        default=None,
        help="write a plant of the form of eq. (27) with the fitted friction (needs --inertia, --name)",
    )
    parser.add_argument(
        "--plot", metavar="FILE.png", default=None, help="save a figure of data, fit and residuals (Fig. 3)"
    )
    parser.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object instead of the table (with each branch's covariance of "
        "Fs, Fc, vs, Fv, delta)",
    )


def _pm(value: float, se: float, note: str = "") -> str:
    if note:
        return f"{value:.5g} ({note})"
    if math.isnan(se):
        return f"{value:.5g}"
    if math.isinf(se):
        return f"{value:.5g} +/- inf"
    return f"{value:.5g} +/- {se:.2g}"


def format_fit(fit) -> str:
    """The readable summary of a :class:`frictobs.identification.FrictionFit`: a small table."""
    from frictobs.identification import PARAMETERS

    u = fit.unit
    UNITS = u.friction_parameters()
    rows = [("parameter", "v > 0 (eq. 30)", "v < 0 (eq. 29)")]
    for p in PARAMETERS:
        cells = []
        for b in (fit.positive, fit.negative):
            if p in b.fixed:
                note = "fixed"
            elif p in ("vs", "delta") and "Fs" in b.at_bound:
                note = "no drop: not identifiable"
            elif p in b.at_bound:
                note = "at bound"
            else:
                note = ""
            cells.append(_pm(b.value(p), b.stderr[p], note))
        rows.append((f"{p} [{UNITS[p]}]", *cells))
    rows.append(
        (
            f"lambda [{u.viscous}]",
            *(_pm(b.sector_constant, b.sector_constant_se) for b in (fit.positive, fit.negative)),
        )
    )
    rows.append((f"RMS residual [{u.force}]", f"{fit.positive.rms:.3g}", f"{fit.negative.rms:.3g}"))
    rows.append(("points", str(fit.positive.n), str(fit.negative.n)))
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    table = ["  " + "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lo, hi = fit.sector_constant_ci()
    lam_p, se_p = fit.plant_sector_constant
    dropped = f", {fit.n_zero_dropped} rows with v = 0 dropped" if fit.n_zero_dropped else ""
    delta = "free in [1, 10]" if fit.free_delta else "fixed"
    if fit.model_choice is not None:
        delta += " (F-test)"
    head = [
        f"frictobs fit: {fit.source}: {fit.velocity.size} points{dropped}",
        f"  model: asymmetric Stribeck (eq. 28-30), {fit.form} form, delta {delta}, "
        f"loss {fit.loss}, full viscous Fv per branch",
    ]
    scales = [b.f_scale for b in (fit.positive, fit.negative)]
    if scales[0] is not None:
        head.append(
            f"  robust loss inlier scale f_scale: {scales[0]:.3g} (v > 0), {scales[1]:.3g} (v < 0) {u.force}"
        )
    if fit.identifiable:
        verdict = "  identified: every interval is narrower than its value"
    else:
        verdict = (
            f"  NOT IDENTIFIED by these data ({len(fit.warnings)} warning(s) on stderr): "
            "do not design with this model"
        )
    ci = f"{100 * fit.confidence:g} % CI [{lo:.4g}, {hi:.4g}]"
    if fit.model_choice is not None:
        lo_m, hi_m = fit.sector_constant_ci(model_choice=False)
        model = "delta free" if fit.free_delta else "delta = 1"
        ci = (
            f"{100 * fit.confidence:g} % CI [{lo_m:.4g}, {hi_m:.4g}] with {model}, "
            f"[{lo:.4g}, {hi:.4g}] with the model choice"
        )
    tail = [
        f"  (+/- one standard error; {100 * fit.confidence:g} % confidence intervals in --json)",
        f"  lambda = {fit.sector_constant:.5g} +/- {fit.sector_constant_se:.2g} {u.viscous} "
        f"({fit.active_side} branch; {ci})",
        f"  plant of --out: Fv = {fit.viscous_in_A:.5g} {u.viscous} in A, friction element lambda = "
        f"{lam_p:.5g} +/- {se_p:.2g} {u.viscous}",
        verdict,
    ]
    if fit.model_choice is not None:
        tail.insert(2, "  " + fit.model_choice.describe())
    if fit.outliers and fit.robust_refit is not None:
        r = fit.robust_refit
        tail.insert(
            -1,
            f"  OUTLIERS: {len(fit.outliers)} point(s) beyond 5 robust SD of the residuals; with --loss "
            f"soft_l1 lambda = {r['lambda']:.5g} +/- {r['lambda_stderr']:.2g} {u.viscous}: refit with it",
        )
    return "\n".join(head + table + tail)


def _columns(text: str | None) -> tuple[str, str, str] | None:
    from frictobs.errors import InputError

    if text is None:
        return None
    parts = [c.strip() for c in text.split(",")]
    if len(parts) != 3 or not all(parts):
        raise InputError(
            f"--columns needs three header names TIME,VELOCITY,TORQUE (TIME may be -), received {text!r}"
        )
    return parts[0], parts[1], parts[2]


def _read(args: argparse.Namespace):
    """(velocity [rad/s or m/s], torque [N m or N], source, run table or None) of DATA.csv."""
    from frictobs.identification import read_friction_csv
    from frictobs.identification.rawlog import read_log, run_means

    raw = args.raw or args.run_column is not None
    plain = args.columns is None and args.velocity_unit in ("rad/s", "m/s") and args.torque_scale == 1.0
    if plain and not raw:  # the per-point format of section V.A, with its checks
        data = read_friction_csv(args.data)
        return data.velocity, data.torque, data.source, None
    log = read_log(
        args.data,
        columns=_columns(args.columns),
        run_column=args.run_column,
        velocity_unit=args.velocity_unit,
        torque_scale=args.torque_scale,
    )
    if not raw:
        return log.velocity, log.torque, log.source, None
    table = run_means(log)
    return table.velocity, table.torque, log.source, table


def _units(args: argparse.Namespace) -> str:
    """The axis's system of units from --units and --velocity-unit (m/s and mm/s imply linear);
    sets the default velocity unit of the system. A rotary unit with --units linear (or the
    reverse) is an InputError."""
    from frictobs.errors import InputError
    from frictobs.identification.rawlog import LINEAR_VELOCITY_UNITS

    implied = None if args.velocity_unit is None else (
        "linear" if args.velocity_unit in LINEAR_VELOCITY_UNITS else "rotary"
    )  # fmt: skip
    units = args.units or implied or "rotary"
    if implied is not None and implied != units:
        raise InputError(
            f"--velocity-unit {args.velocity_unit} is a {implied} unit but --units is {units}: give a "
            f"{units} velocity unit ({'m/s, mm/s' if units == 'linear' else 'rad/s, rpm, deg/s'}) or "
            "drop --units"
        )
    if args.velocity_unit is None:
        args.velocity_unit = "m/s" if units == "linear" else "rad/s"
    return units


def run(args: argparse.Namespace) -> int:
    from frictobs._validate import as_positive
    from frictobs.errors import InputError
    from frictobs.identification import fit_friction
    from frictobs.io.atomic import write_text

    as_positive("--torque-scale", args.torque_scale)
    units = _units(args)
    if args.out is not None and (args.inertia is None or args.name is None):
        missing = [f for f, v in (("--inertia J", args.inertia), ("--name TEXT", args.name)) if v is None]
        raise InputError(
            f"--out needs {' and '.join(missing)}: the plant file holds the axis's inertia and name, "
            "which the friction data do not give (the paper's arm: --inertia 0.026 --name 'arm')"
        )
    if args.inertia is not None:
        as_positive("--inertia", args.inertia)
    velocity, torque, source, table = _read(args)
    delta = "free" if args.free_delta else ("auto" if args.delta is None else args.delta)
    fit = fit_friction(
        velocity, torque, form=args.form, delta=delta, loss=args.loss, source=source, units=units
    )
    written = []
    if args.out is not None:
        write_text(args.out, fit.plant_toml(inertia=args.inertia, name=args.name), what="plant file")
        written.append(("plant file", args.out))
    if args.plot is not None:
        from frictobs.plotting.identification import plot_fit

        plot_fit(fit, path=args.plot)  # written atomically; an InputError names the file
        written.append(("figure", args.plot))
    commit_outputs()  # --out and --plot in place together (or neither) before anything is printed
    if args.json:
        out = fit.to_dict()
        out["warnings"] = [as_flags(w) for w in out["warnings"]]  # as on stderr: the command's flags
        out["inertia"] = args.inertia
        out["name"] = args.name
        out["plant_file"] = args.out
        out["plot"] = args.plot
        out["raw_log"] = None if table is None else table.to_dict()
        print_json(out)
    else:
        text = format_fit(fit)
        if table is not None:
            first, rest = text.split("\n", 1)
            text = "\n".join([first, *("  log: " + line for line in table.describe()), rest])
        print(text)
        for what, path in written:
            hint = f"  (next: frictobs synthesize --plant {path})" if what == "plant file" else ""
            print(f"  wrote {what} {path}{hint}")
    sys.stdout.flush()
    for w in fit.warnings:
        sys.stderr.write(f"frictobs fit: warning: {as_flags(w)}\n")
    return 0
