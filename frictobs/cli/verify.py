"""Decide Theorem 1 (and Theorem 2 when --N is given) for given gains, exactly: minimality
of (M, B, H) (no pole-zero cancellation) and SPR of T(s) by a frequency-domain test, plus the
largest decay rate the gains certify, a re-checked KYP certificate and the most negative
lambda they tolerate.

Exit code 0 when the gains satisfy Theorem 1 (and 2), 1 when they do not, 2 on bad input.
"""

from __future__ import annotations

import argparse

from frictobs.cli._common import add_plant_argument, finite_float, load_plant_arg, print_json
from frictobs.cli._flags import as_flags
from frictobs.cli._lab import (
    add_lab_arguments,
    implicit_certificate_of,
    implicit_iss_of,
    lab_report_of,
    refuse_if_sampled_fails,
)
from frictobs.io.atomic import commit_outputs

__all__ = ["add_arguments", "run"]

#: (flag, metavar, required, help) of the number-list options.
_LISTS = (
    ("--k", "K", True, "weighting k of eq. (10), one number per output"),
    ("--L", "L", True, "observer gain L of eq. (12), n*m numbers row by row"),
    ("--N", "N", False, "state-feedback gain N (n numbers): also check Theorem 2"),
)


def _exact_note(report) -> str:
    """Which checks were decided in exact rational arithmetic (float64 could not decide them)."""
    n = sum(c.exact for c in report.checks)
    return "" if not n else f" ({n} checks decided exactly in rationals where float64 could not)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_plant_argument(parser)
    for flag, metavar, required, text in _LISTS:
        parser.add_argument(flag, type=finite_float, nargs="+", required=required, metavar=metavar, help=text)
    parser.add_argument(
        "--lambda",
        dest="lam",
        type=finite_float,
        default=None,
        metavar="LAM",
        help="sector constant lambda [N m s/rad]; default: the plant's friction model's",
    )
    add_lab_arguments(parser)
    from frictobs.cli._multi import add_multiplier_argument
    from frictobs.cli._torque import add_max_torque, add_start

    add_multiplier_argument(parser)

    add_max_torque(parser)
    add_start(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--plot", metavar="FILE.png", default=None,
        help="save Re T(jw), Re T(jw - beta) and the pole map of M and A + B N",
    )  # fmt: skip


def _lines(v) -> list[str]:
    import numpy as np

    yes = {True: "yes", False: "NO", None: "not checked"}
    m = v.minimality
    c = v.plant.unit.viscous
    lines = [
        f"frictobs verify: {v.plant.name}, lambda = {v.lam:.6g} {c}",
        f"  gains        k = {np.ravel(v.k).tolist()}   L = {np.ravel(v.L).tolist()}"
        + ("" if v.N is None else f"   N = {np.ravel(v.N).tolist()}"),
        f"  Theorem 1    {yes[v.theorem1]}",
        f"    (M, B) controllable  {yes[v.controllable]}",
        f"    (H, M) observable    {yes[v.observable]}"
        + ("" if m.cancellation is None else f"  (a zero cancels the pole at {m.cancellation:.4g})"),
        f"    T(s) SPR             {yes[v.spr.is_spr]}" + ("" if v.spr.is_spr else f"  ({v.spr.reason})"),
        f"      H B = {v.spr.hb:.6g}, Re T(0) = {v.spr.re_at_zero:.6g}, "
        f"lim w^2 Re T(jw) = {v.spr.tail:.6g}, M Hurwitz: {yes[v.spr.hurwitz]}",
        f"  Theorem 2    {yes[v.theorem2]}"
        + ("" if v.theorem2_check is None else f"  (max Re eig(A + B N) = {v.theorem2_check.value:.6g})"),
    ]
    if not v.theorem1:
        lines.append("  not certified: " + "; ".join(v.reasons))
        lines.append("  passivity    " + _passivity(v))
        return lines
    lines.append(f"  decay rate   these gains certify any beta < {v.beta_sup:.6g} 1/s")
    if v.certificate is not None:
        ok = v.certificate_report.passed
        lines.append(
            f"  certificate  P at beta = {v.certificate.beta:.6g}: alpha = {v.certificate.alpha:.4g}, "
            f"numpy re-check {'passed' if ok else 'FAILED: ' + '; '.join(v.certificate_report.failures)}"
            + _exact_note(v.certificate_report)
        )
    else:
        lines.append("  certificate  the SDP found no P that passes the numpy re-check (the decision stands)")
    lines.append(f"  robustness   Theorem 1 still holds for lambda down to {v.lambda_robust:.6g} {c}")
    lines.append("  passivity    " + _passivity(v))
    return lines


def _passivity(v) -> str:
    """The output-feedback passivity index line (frictobs.checks.verification.passivity_index)."""
    what = "output-feedback passivity index of H (sI - A + L C)^-1 B: "
    rho = v.passivity_index
    c = v.plant.unit.viscous
    if rho is None:
        bound = 1e8 * max(abs(v.lam), 1.0)
        return what + f"none found (Theorem 1 holds with these gains for no lambda up to {bound:.3g} {c})"
    if rho == float("inf"):
        return what + "unbounded (Theorem 1 holds for every lambda tried)"
    tail = "" if v.theorem1 else f"; Theorem 1 would hold for lambda > {-rho:.6g} {c}"
    return what + f"rho = {rho:.6g} {c}" + tail


def run(args: argparse.Namespace) -> int:
    from frictobs.checks.verification import verify
    from frictobs.cli._multi import multi_plant_of, refuse_multiplier, run_verify_multi
    from frictobs.cli._torque import plant_with_limit, torque_report_of
    from frictobs.errors import InputError

    multi = multi_plant_of(args.plant)  # a plant file with p friction elements
    if multi is not None:
        return run_verify_multi(multi, args)
    plant = plant_with_limit(load_plant_arg(args.plant), args)
    refuse_multiplier(args, plant)
    v = verify(plant, k=args.k, L=args.L, N=args.N, lam=args.lam)
    torque = None
    if plant.max_torque is not None:
        if v.N is None:
            raise InputError("--max-torque needs --N (the region is that of the feedback)")
        if not v.theorem1:
            raise InputError("--max-torque: the gains do not satisfy Theorem 1, so no region is certified")
        _, torque = torque_report_of(v, args, choose=False)
    if args.rate is not None and v.N is None:
        raise InputError("--rate needs --N (the sampled loop includes the feedback)")
    lab = lab_report_of(v.problem, v.gains, args) if v.theorem1 else None
    implicit = None
    if lab is not None and v.certificate is not None and v.certificate_report.passed:
        implicit = implicit_certificate_of(v.problem, v.gains, v.certificate.beta, args.rate)
    iss = None if implicit is None else implicit_iss_of(v.problem, v.gains, v.certificate, args)
    if args.plot is not None:
        from frictobs.plotting.certificate import plot_verification

        plot_verification(v, path=args.plot)
    commit_outputs()  # the figure in place before the summary says it was written
    if args.json:
        u = plant.unit
        print_json({**v.to_dict(), "lab": None if lab is None else lab.to_dict(units=u),
                    "torque": None if torque is None else torque.to_dict(),
                    "implicit_certificate": None if implicit is None else implicit.to_dict(),
                    "implicit_iss_bound": None if iss is None else iss.to_dict(units=u)})  # fmt: skip
    else:
        u = plant.unit
        lab_lines = [] if lab is None else [as_flags(line) for line in lab.lines(units=u)]
        torque_lines = [] if torque is None else torque.lines(units=u)
        extra = ([] if implicit is None else implicit.lines()) + ([] if iss is None else iss.lines(units=u))
        if plant.load_state:  # the NO above holds for every gain (frictobs.model.load)
            extra.append(
                "  load state   T(0) = 0 for every gain: the load's column of M is B, so no gains satisfy "
                "Theorem 1 for this plant (docs/theory.md, 'A constant load')"
            )
        print("\n".join(_lines(v) + torque_lines + lab_lines + extra))
        if args.plot is not None:
            print(f"  wrote figure {args.plot}")
    if lab is not None:
        refuse_if_sampled_fails(lab, what="the gains are", units=plant.units)
    return 0 if v.passed else 1
