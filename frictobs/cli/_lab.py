"""Options and output shared by synthesize, verify and tradeoff: the sample rate and the
encoder (noise gain, predicted noise RMS, sampled-data check)."""

from __future__ import annotations

import argparse

from frictobs.cli._common import finite_float, positive_float

__all__ = [
    "add_lab_arguments",
    "implicit_certificate_of",
    "implicit_iss_of",
    "lab_report_of",
    "refuse_if_sampled_fails",
]


def add_lab_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--rate",
        type=finite_float,
        metavar="HZ",
        default=None,
        help="sample rate of the controller [Hz]: check the design sampled at it (ZOH: the linear "
        "loops and simulated runs), refuse it when the loop is unstable or its runs diverge there",
    )
    parser.add_argument(
        "--quantize",
        type=finite_float,
        metavar="COUNTS",
        default=None,
        help="encoder counts per revolution of the measured coordinate: predict the noise RMS of "
        "the friction argument for one count of white noise at --rate",
    )
    parser.add_argument(
        "--gear-ratio",
        type=positive_float,
        metavar="R",
        default=1.0,
        help="encoder revolutions per revolution of the measured coordinate (default 1)",
    )
    from frictobs.cli.simulate import add_scheme_argument

    add_scheme_argument(parser)  # the step of the sampled check's simulated runs


def lab_report_of(problem, gains, args: argparse.Namespace):
    """The :class:`frictobs.analysis.lab.LabReport` of the gains under the command's options."""
    from frictobs.analysis.lab import lab_report
    from frictobs.errors import InputError

    if args.quantize is not None and args.rate is None:
        raise InputError("--quantize needs --rate (the noise RMS is that of the sampled controller)")
    return lab_report(
        problem, gains, rate=args.rate, quantize=args.quantize, gear_ratio=args.gear_ratio, scheme=args.scheme
    )


def implicit_certificate_of(problem, gains, beta: float, rate: float | None):
    """The :class:`frictobs.controller.implicit.ImplicitCertificate` at ``rate`` (None without one)."""
    from frictobs.controller.implicit import implicit_certificate

    if rate is None:
        return None
    p = problem.plant
    return implicit_certificate(p.A, p.B, p.C, p.E, gains.L, gains.k, beta=beta, lam=problem.lam, rate=rate)


def implicit_iss_of(problem, gains, certificate, args: argparse.Namespace):
    """The :class:`frictobs.controller.iss.ImplicitISSBound` of the implicit scheme at ``--rate``
    behind the ``--quantize`` encoder (the paper's 20000 counts when not given on a rotary axis;
    a linear axis has no default encoder); None without a rate or an encoder, or for a plant with
    several outputs (the bound is stated for one encoder)."""
    from frictobs.controller.iss import implicit_iss_bound
    from frictobs.model.encoder import encoder_quantum
    from frictobs.model.paper import ENCODER_COUNTS

    p = problem.plant
    if args.rate is None or p.C.shape[0] != 1 or (p.units != "rotary" and args.quantize is None):
        return None
    counts = ENCODER_COUNTS if args.quantize is None else args.quantize
    return implicit_iss_bound(
        p.A, p.B, p.C, p.E, gains.L, gains.k, certificate.P, beta=certificate.beta, lam=problem.lam,
        rate=args.rate, quantum=encoder_quantum(counts, args.gear_ratio, units=p.units),
    )  # fmt: skip


def refuse_if_sampled_fails(report, *, what: str, units=None) -> None:
    """Raise the exit-1 error when the sampled-data check fails (its text in the plant's ``units``)."""
    from frictobs.errors import SamplingError
    from frictobs.model.units import units_of

    check = report.sampled
    if check is not None and not check.passed:
        state = {"diverges": "DIVERGING"}.get(check.verdict, check.verdict.upper())  # "is UNSTABLE"
        raise SamplingError(f"{what} {state} when sampled {check.describe(units=units_of(units))}")
