"""Identify friction from constant-velocity experiments: fit the asymmetric Stribeck model
with viscous friction of eq. (28)-(30) to (velocity, torque) pairs by least squares (eq. 31).

DATA.csv has a header row naming the columns `velocity` (rad/s) and `torque` (N m, the
average input torque at that constant velocity, with the sign of the motion); other
columns are ignored and rows with velocity 0 are dropped. The fit reports each parameter
per sign of velocity with its standard error, the residual RMS, and the sector constant
lambda (eq. 5) with its uncertainty; --out writes the arm plant of eq. (27) with the fitted
friction as a plant file for `frictobs synthesize --plant`. A fit that the data do not
identify (confidence intervals wider than the values, residuals comparable to the torque)
says so in the summary, on stderr and in --json ("identifiable": false). Exit code 0 after a
fit, 2 on bad data or options.
"""

from __future__ import annotations

import argparse
import math
import sys

from frictobs.cli._common import finite_float, print_json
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
        default=1.0,
        help="fixed shape parameter delta >= 1 (default 1, as in Table I)",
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
        "--inertia",
        type=finite_float,
        metavar="J",
        default=0.026,
        help="arm inertia J [kg m^2/rad] for the plant file of --out (default 0.026, section V.A)",
    )
    parser.add_argument(
        "--out",
        metavar="PLANT.toml",
        default=None,
        help="write the arm plant (eq. 27) with the fitted friction",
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
    from frictobs.identification import PARAMETERS, UNITS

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
            "lambda [N m s/rad]",
            *(_pm(b.sector_constant, b.sector_constant_se) for b in (fit.positive, fit.negative)),
        )
    )
    rows.append(("RMS residual [N m]", f"{fit.positive.rms:.3g}", f"{fit.negative.rms:.3g}"))
    rows.append(("points", str(fit.positive.n), str(fit.negative.n)))
    widths = [max(len(r[i]) for r in rows) for i in range(3)]
    table = ["  " + "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
    lo, hi = fit.sector_constant_ci()
    lam_p, se_p = fit.plant_sector_constant
    dropped = f", {fit.n_zero_dropped} rows with v = 0 dropped" if fit.n_zero_dropped else ""
    delta = "free in [1, 10]" if fit.free_delta else "fixed"
    head = [
        f"frictobs fit: {fit.source}: {fit.velocity.size} points{dropped}",
        f"  model: asymmetric Stribeck (eq. 28-30), {fit.form} form, delta {delta}, "
        f"loss {fit.loss}, full viscous Fv per branch",
    ]
    scales = [b.f_scale for b in (fit.positive, fit.negative)]
    if scales[0] is not None:
        head.append(
            f"  robust loss inlier scale f_scale: {scales[0]:.3g} (v > 0), {scales[1]:.3g} (v < 0) N m"
        )
    if fit.identifiable:
        verdict = "  identified: every interval is narrower than its value"
    else:
        verdict = (
            f"  NOT IDENTIFIED by these data ({len(fit.warnings)} warning(s) on stderr): "
            "do not design with this model"
        )
    tail = [
        f"  (+/- one standard error; {100 * fit.confidence:g} % confidence intervals in --json)",
        f"  lambda = {fit.sector_constant:.5g} +/- {fit.sector_constant_se:.2g} N m s/rad "
        f"({fit.active_side} branch; {100 * fit.confidence:g} % CI [{lo:.4g}, {hi:.4g}])",
        f"  plant of --out: Fv = {fit.viscous_in_A:.5g} N m s/rad in A, friction element lambda = "
        f"{lam_p:.5g} +/- {se_p:.2g} N m s/rad",
        verdict,
    ]
    return "\n".join(head + table + tail)


def run(args: argparse.Namespace) -> int:
    from frictobs._validate import as_positive
    from frictobs.identification import fit_friction, read_friction_csv
    from frictobs.io.atomic import write_text

    as_positive("--inertia", args.inertia)
    data = read_friction_csv(args.data)
    fit = fit_friction(
        data.velocity,
        data.torque,
        form=args.form,
        delta="free" if args.free_delta else args.delta,
        loss=args.loss,
        source=data.source,
    )
    written = []
    if args.out is not None:
        write_text(args.out, fit.plant_toml(inertia=args.inertia), what="plant file")
        written.append(("plant file", args.out))
    if args.plot is not None:
        from frictobs.plotting.identification import plot_fit

        plot_fit(fit, path=args.plot)  # written atomically; an InputError names the file
        written.append(("figure", args.plot))
    commit_outputs()  # --out and --plot in place together (or neither) before anything is printed
    if args.json:
        out = fit.to_dict()
        out["inertia"] = args.inertia
        out["plant_file"] = args.out
        out["plot"] = args.plot
        print_json(out)
    else:
        print(format_fit(fit))
        for what, path in written:
            hint = f"  (next: frictobs synthesize --plant {path})" if what == "plant file" else ""
            print(f"  wrote {what} {path}{hint}")
    sys.stdout.flush()
    for w in fit.warnings:
        sys.stderr.write(f"frictobs fit: warning: {w}\n")
    return 0
