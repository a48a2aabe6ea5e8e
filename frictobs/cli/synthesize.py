"""Design certified gains: L and k with maximal decay rate (KYP LMIs, Theorem 1) and N by
pole placement (Theorem 2), re-verified with numpy independently of the solver.

Without --plant the paper's 1-DOF arm (eq. 27, Table I) is used. With --from-fit FIT.json the
design is certified for the band of friction models the fit supports (lambda at the band's worst
slope) and the summary adds the proven ultimate bounds of the observer and position errors when
the compensation uses the fit's nominal model. The summary prints a
supremum ("LMI supremum < X") only when it is proven (closed form or a re-checked dual
certificate). Exit code 0 with a verified design, 1 when no design satisfies the limits (the
message says which limit and what is proven about it; with --json one JSON object with the
status and the reason), 2 on bad input.
"""

from __future__ import annotations

import argparse
import sys

from frictobs.cli._band import add_band_arguments, band_of, band_report_of, lambda_note
from frictobs.cli._common import (
    DEFAULT_K,
    DEFAULT_RADIUS,
    add_plant_argument,
    finite_float,
    fmt_poles,
    load_plant_arg,
    print_json,
    write_output,
)
from frictobs.cli._flags import as_flags, option_flags
from frictobs.cli._lab import (
    add_lab_arguments,
    implicit_certificate_of,
    implicit_iss_of,
    lab_report_of,
    refuse_if_sampled_fails,
)
from frictobs.cli._torque import add_max_torque, add_start, plant_with_limit, torque_report_of
from frictobs.io.atomic import commit_outputs

__all__ = ["add_arguments", "format_design", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_plant_argument(parser)
    parser.add_argument(
        "--lambda",
        dest="lam",
        type=finite_float,
        metavar="LAM",
        default=None,
        help="sector constant lambda of eq. (5) [N m s/rad]; default: that of the plant's friction model",
    )
    parser.add_argument(
        "--max-pole-radius",
        type=finite_float,
        metavar="R",
        default=DEFAULT_RADIUS,
        help=f"observer poles inside |s| < R [rad/s] (default {DEFAULT_RADIUS:g})",
    )
    parser.add_argument(
        "--max-k",
        type=finite_float,
        metavar="K",
        default=DEFAULT_K,
        help=f"bound |k| <= K on the weighting of eq. (10) (default {DEFAULT_K:g})",
    )
    parser.add_argument(
        "--poles",
        type=complex,
        nargs="+",
        metavar="P",
        default=None,
        help="closed-loop poles of A + B N [rad/s], e.g. -20 -24 or -10+5j -10-5j "
        "(default: -R/5 * (1, 1.2, 1.4, ...))",
    )
    parser.add_argument(
        "--decay-fraction",
        type=finite_float,
        metavar="F",
        default=1.0,
        help="design at this fraction of the maximal decay rate: below 1 trades speed for a "
        "smaller alpha (default 1)",
    )
    parser.add_argument(
        "--max-noise-gain",
        type=finite_float,
        metavar="G",
        default=None,
        help="the fastest design whose noise gain gamma = ||T_w||_inf (rad/s per rad of position "
        "noise) is at most G, searched within --max-pole-radius and --max-k",
    )
    add_lab_arguments(parser)
    add_band_arguments(parser)
    from frictobs.cli._multi import add_multiplier_argument

    add_multiplier_argument(parser)
    add_max_torque(parser)
    add_start(parser, band=True)
    parser.add_argument(
        "--estimate-load", action="store_true",
        help="design for the plant augmented with a constant load state d' = 0 through B (the observer "
        "would estimate d and the controller cancel it); refused with the reason (exit 1): no KYP "
        "certificate exists for it (docs/theory.md, 'A constant load')",
    )  # fmt: skip
    parser.add_argument(
        "--no-knee",
        action="store_true",
        help="skip the trade-off curve (12 searches, the knee's design certified) that names the knee "
        "of beta against gamma",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object instead of the summary")
    parser.add_argument(
        "--out", metavar="FILE.json", default=None, help="also write the design JSON to FILE (atomically)"
    )
    parser.add_argument(
        "--plot", metavar="FILE.png", default=None,
        help="save Re T(jw), Re T(jw - beta) and the pole map of M and A + B N with the disk and -beta",
    )  # fmt: skip


def _vec(x) -> str:
    import numpy as np

    return "[" + ", ".join(f"{v:.6g}" for v in np.ravel(x)) + "]"


def _decay_line(beta: float, bound, scope: str = "under the limits") -> str:
    head = f"beta  = {beta:.6g} 1/s"
    if bound is None:
        return head + "   (no upper bound proven: how far below the supremum this is, is not known)"
    kind = "closed form" if bound.source.startswith("closed form") else "dual certificate, re-checked"
    gap = 1.0 - beta / bound.value
    pct = f"{100 * gap:.2f}" if gap >= 1e-3 else f"{100 * gap:.1g}"  # 0.07 %, 0.003 %
    return head + f"   (supremum {scope} < {bound.value:.6g}, {kind}; within {pct} %)"


def format_design(design, *, lam_note: str, defaults: list[str], noise_limit=None) -> str:
    """The readable summary of a design."""
    import numpy as np

    p = design.plant
    u = p.unit
    lim = design.limits
    report = design.recheck()
    st = design.stats
    lines = [
        f"frictobs synthesize: {p.name} (n = {p.n} states, m = {p.m} output{'s' if p.m > 1 else ''})",
        f"  lambda       {design.lam:.6g} {u.viscous} ({lam_note})",
        "  limits       observer poles |s| < "
        + ("none" if lim.max_pole_radius is None else f"{lim.max_pole_radius:g} {u.frequency}")
        + ", |k| <= "
        + ("none" if lim.max_k is None else f"{lim.max_k:g}")
        + (f"   (defaults: {', '.join(defaults)})" if defaults else ""),
        f"  binding      {design.binding.value}: {as_flags(design.binding.advice)}",
        f"  decay rate   {_decay_line(design.beta, design.upper_bound)}",
    ]
    if noise_limit is not None:
        G = noise_limit.max_noise_gain
        lines[2] = lines[2].replace("  limits       ", "  limits used  ")
        lines[3] = (
            f"  noise limit  gamma <= {G:g}: the fastest design found in {len(noise_limit.trials)} "
            "syntheses over the pole radius and the k limit"
        )
        skipped = noise_limit.skipped
        if skipped:
            lines[3] += (
                f"; {len(skipped)} skipped, their noise gain not computable ({skipped[0].note}), "
                "taken as above the limit"
            )
        lines[4] = "  decay rate   " + _decay_line(
            design.beta, noise_limit.upper_bound, f"among gains with gamma <= {G:g}"
        )
    lines += [
        f"  overshoot    alpha = {design.alpha:.4g}   |e(t)| <= alpha |e(0)| exp(-beta t)  (eq. 15)",
        f"  observer     k = {_vec(design.k)}   L = {_vec(design.L)}"
        + ("" if p.m == 1 else f" (rows of {p.m})"),
        f"               poles of M = A - L C - lambda B H: {fmt_poles(design.observer_poles)}",
        f"  feedback     N = {_vec(design.N)}   poles of A + B N: {fmt_poles(design.controller_poles)}"
        + f"   ({st.feedback})",
        "  P            " + np.array2string(design.certificate.P, precision=6, prefix="               "),
        f"  verification (numpy, independent of the solver): {'PASSED' if report.passed else 'FAILED'}"
        + (
            " (checks marked exact: in rationals, where float64 cannot decide)"
            if any(c.exact for c in report.checks)
            else ""
        ),
    ]
    for c in report.checks:
        mark = "ok" if c.passed else "FAIL"
        if c.requirement == "true":  # a yes/no check
            lines.append(f"    [{mark}] {c.name}: {'yes' if c.passed else 'no'}")
        else:
            lines.append(f"    [{mark}] {c.name}: {c.shown_value()} (needs {c.requirement})")
    via = "" if st.path == "direct" and st.solver == "CLARABEL" else " via cvxpy"  # the store calls Clarabel
    lines.append(
        f"  solver       {st.solver.title()}{via}, {st.path} path: {st.solves} solves "
        f"({st.search_solves} in the search over {st.evaluations} decay rates), "
        f"{st.solve_seconds * 1e3:.0f} ms solving, {st.total_seconds * 1e3:.0f} ms in all"
    )
    if design.alpha > 100 and st.decay_fraction == 1.0:
        lines.append(
            "  note         alpha is large at the maximal decay rate; --decay-fraction 0.9 trades 10 % of "
            "beta for a better conditioned certificate"
        )
    return "\n".join(lines)


def _lambda_note(args: argparse.Namespace, plant) -> tuple[str, str | None]:
    model_lam = None if plant.friction is None else plant.sector_constant
    if args.lam is None:
        return "sector constant of the plant's friction model", None
    note = "given by --lambda"
    warning = None
    if model_lam is not None:
        note += f"; friction model: {model_lam:.6g}"
        if args.lam > model_lam + 1e-12 * abs(model_lam):
            warning = (
                f"frictobs synthesize: warning: --lambda {args.lam:g} is above the friction model's "
                f"sector constant {model_lam:.6g}; the certificate holds only for friction whose "
                f"slope never drops below {args.lam:g}"
            )
    return note, warning


def _design(plant, args: argparse.Namespace, cache):
    """(design, the noise-limited search or None); ``cache`` (an LMICache) is shared with the knee."""
    common = {
        "lam": args.lam,
        "max_pole_radius": args.max_pole_radius,
        "max_k": args.max_k,
        "poles": args.poles,
        "cache": cache,
    }
    if args.max_noise_gain is None:
        from frictobs.synthesis.observer import synthesize

        return synthesize(plant, decay_fraction=args.decay_fraction, **common), None
    from frictobs.analysis.noise_limit import synthesize_noise_limited
    from frictobs.errors import InputError

    if args.decay_fraction != 1.0:
        raise InputError("--decay-fraction and --max-noise-gain do not combine (the noise limit sets beta)")
    limited = synthesize_noise_limited(plant, max_noise_gain=args.max_noise_gain, **common)
    return limited.design, limited


def _knee(design, args: argparse.Namespace, cache):
    """(the knee of the default trade-off curve (radii up to --max-pole-radius) or None, a note
    or None). The knee is advice: when it cannot be computed the design stands and the note
    says why; with --rate only designs that pass the sampled check at that rate can be it."""
    if args.no_knee or args.max_noise_gain is not None or args.max_pole_radius is None:
        return None, None
    from frictobs.analysis.tradeoff import knee
    from frictobs.errors import FrictobsError

    try:  # located from the curve's searches; only the knee's design is certified
        curve = knee(  # the design's lambda and limits, the command's rate and encoder
            design.problem, rate=args.rate, quantize=args.quantize, gear_ratio=args.gear_ratio, cache=cache,
            known=design, scheme=args.scheme,
        )  # fmt: skip
    except FrictobsError as exc:
        return None, "the knee of the trade-off was not computed: " + " ".join(str(exc).split())
    note = None
    if curve.skipped:
        note = (
            f"{len(curve.skipped)} of the trade-off's designs were skipped ("
            + "; ".join(f"{label}: {reason}" for label, reason in curve.skipped)
            + ")"
        )
    if curve.knee_point is None:
        why = curve.ranking_note or "fewer than 3 designs on the Pareto front"
        note = "no knee of the trade-off: " + why + ("" if note is None else "; " + note)
    return curve.knee_point, note


def _knee_for_limit(knee, note, args: argparse.Namespace):
    """(the knee or None, its torque report or None, the note) under the torque limit: the knee's
    observer with N chosen for the limit from the command's start (as synthesize chooses it
    without --poles), or no knee, with the reason, when no N keeps the torque provably below it."""
    from frictobs.cli._torque import torque_report_of
    from frictobs.errors import FrictobsError

    try:
        _, report = torque_report_of(knee.design, args, choose=True)
    except FrictobsError as exc:
        why = f"no knee under the torque limit: for the knee's observer ({knee.label}) " + " ".join(
            str(exc).split()
        )
        return None, None, why if note is None else why + "; " + note
    return knee, report, note


def _knee_options(knee, report) -> dict:
    """The options that reproduce the knee: under a torque limit without --poles (N is chosen
    for the limit, as for the knee's report) and with the limit."""
    options = knee.synthesize_options()
    if report is not None:
        options.pop("poles", None)
        options["max_torque"] = [float(v) for v in report.limit]
    return options


def _knee_line(knee, report=None, units=None) -> str:
    from frictobs.model.units import units_of

    u = units_of(units)
    limit = (
        ""
        if report is None
        else f"; N chosen for the {u.force_noun} limit: proven peak {u.force_noun} <= "
        f"{report.check.peak_bound:.4g} {u.force} from the start"
    )
    return (
        f"  trade-off    knee of beta against gamma: beta = {knee.beta:.4g} 1/s, gamma = {knee.gamma:.4g}, "
        f"alpha = {knee.alpha:.3g}, t_1% = {knee.t_1pct:.3g} s{limit}; "
        f"frictobs synthesize {option_flags(_knee_options(knee, report))} gets it "
        "(frictobs tradeoff draws the curve)"
    )


def run(args: argparse.Namespace) -> int:
    from frictobs.errors import CertificateError, InfeasibleError, SamplingError

    if args.from_fit is None:  # a plant file with p friction elements: the p-element design
        from frictobs.cli._multi import multi_plant_of, run_synthesize_multi

        multi = multi_plant_of(args.plant)
        if multi is not None:
            return run_synthesize_multi(multi, args)
    band = band_of(args)
    if band is not None:
        args.lam = band.worst_slope()[0]
    plant = plant_with_limit(load_plant_arg(args.plant) if band is None else band.plant(), args)
    from frictobs.cli._multi import refuse_multiplier

    refuse_multiplier(args, plant)
    if args.estimate_load:
        from frictobs.model.load import augment_load

        plant = augment_load(plant)
    defaults = []
    if args.max_pole_radius == DEFAULT_RADIUS:
        defaults.append(f"--max-pole-radius {DEFAULT_RADIUS:g}")
    if args.max_k == DEFAULT_K:
        defaults.append(f"--max-k {DEFAULT_K:g}")
    if args.poles is None:
        defaults.append("--poles -R/5*(1, 1.2, ...)")
    lam_note, warning = _lambda_note(args, plant) if band is None else (lambda_note(band), None)
    try:
        from frictobs.synthesis.solve import LMICache

        cache = LMICache()  # one compiled LMI for the design and the 12 syntheses of the knee
        design, limited = _design(plant, args, cache)
        # with a torque limit: N chosen for it (no --poles), or the region of the given poles' N
        design, torque = torque_report_of(design, args, choose=args.poles is None)
        # with --from-fit, --quantize alone counts the band's bounds (no sampled check without --rate)
        lab_args = (
            args
            if band is None or args.rate is not None
            else argparse.Namespace(**{**vars(args), "quantize": None})
        )
        lab = lab_report_of(design.problem, design.gains, lab_args)
        refuse_if_sampled_fails(lab, what="the design is", units=design.plant.units)
    except (InfeasibleError, CertificateError, SamplingError) as exc:
        if args.json:  # one object on stdout, so that scripts can read why
            status = {InfeasibleError: "infeasible", CertificateError: "certificate_failed"}.get(
                type(exc), "sampled_unstable"
            )
            print_json({
                "status": status,
                "reason": as_flags(" ".join(str(exc).split())),
                "what_to_try": "a higher --rate or slower poles (smaller --max-pole-radius)"
                if status == "sampled_unstable"
                else "relax --max-pole-radius / --max-k / --max-noise-gain, or lower --decay-fraction",
            })  # fmt: skip
        raise
    if warning:
        sys.stderr.write(warning + "\n")
    knee, knee_note = _knee(design, args, cache)
    knee_torque = None
    if torque is not None and knee is not None:
        knee, knee_torque, knee_note = _knee_for_limit(knee, knee_note, args)
    implicit = implicit_certificate_of(design.problem, design.gains, design.beta, args.rate)
    out = {"status": "ok", **design.to_dict(), "lab": lab.to_dict(units=design.plant.unit)}
    iss = (
        None if implicit is None else implicit_iss_of(design.problem, design.gains, design.certificate, args)
    )
    if implicit is not None:
        out["implicit_certificate"] = implicit.to_dict()
    if iss is not None:
        out["implicit_iss_bound"] = iss.to_dict(units=design.plant.unit)
    if torque is not None:
        out["torque"] = torque.to_dict()
    out["defaults_used"] = defaults
    if limited is not None:
        out["noise_limit"] = limited.to_dict()
    if knee is not None:
        out["knee"] = {**knee.to_dict(), "synthesize_flags": option_flags(_knee_options(knee, knee_torque))}
        if knee_torque is not None:
            out["knee"]["torque"] = knee_torque.to_dict()
    if knee_note is not None:
        out["knee_note"] = as_flags(knee_note)
    band_report = None if band is None else band_report_of(design, band, args)
    if band_report is not None:
        out.update(band_report.to_dict())
    if args.out is not None:
        write_output(args.out, out, what="design file")
    if args.plot is not None:
        from frictobs.plotting.certificate import plot_design

        plot_design(design, path=args.plot)
    if band_report is not None and args.band_plot is not None:
        from frictobs.plotting.band import plot_band_bounds

        count = 5 if args.band_sweep is None else args.band_sweep
        plot_band_bounds(design, band, band_report.bound, count=count, path=args.band_plot, x0=args.x0,
                         xhat0=args.xhat0)  # fmt: skip
    commit_outputs()  # --out and --plot in place together (or neither) before anything is printed
    if args.json:
        print_json(out)
        return 0
    text = format_design(design, lam_note=lam_note, defaults=defaults, noise_limit=limited)
    lines = text.split("\n")
    at = next(i for i, line in enumerate(lines) if line.startswith("  P  "))
    u = design.plant.unit
    extra = [] if torque is None else torque.lines(units=u)
    extra += [as_flags(line) for line in lab.lines(units=u)] + ([] if implicit is None else implicit.lines())
    extra += [] if iss is None else iss.lines(units=u)
    extra += [] if band_report is None else band_report.lines()
    if knee is not None:
        extra.append(
            _knee_line(knee, knee_torque, u)
            + ("" if band is None else f"; add --from-fit {args.from_fit} and its band")
        )
    extra += [f"  note         {as_flags(knee_note)}"] if knee_note is not None else []
    print("\n".join(lines[:at] + extra + lines[at:]))
    if args.out is not None:
        print(f"  wrote the design to {args.out}")
    if args.plot is not None:
        print(f"  wrote figure {args.plot}")
    if band_report is not None and args.band_plot is not None:
        print(f"  wrote figure {args.band_plot}")
    return 0
