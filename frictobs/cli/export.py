"""Export a design as a sampled-data controller for the target: a C99 header or JSON.

The observer of eq. (12) is discretised with zero-order hold at --rate exactly as the
simulator's --rate mode does, and the step (measure y, output u = N xh + F(z) of eq. (11),
update xh) is the simulator's, so that firmware and simulation agree. The design file is
re-checked on load, and the sampled-data check at --rate must pass (unstable or diverging: exit
1, unless --ignore-sampled-check). The file says what the certificate covers and what it does
not (sampling, quantisation).

Exit code 0 written, 1 the design fails its re-check or the sampled-data check, 2 bad input.
"""

from __future__ import annotations

import argparse
import sys

from frictobs.cli._common import finite_float
from frictobs.io.atomic import commit_outputs

__all__ = ["add_arguments", "run"]


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--design", metavar="FILE", required=True, help="design JSON of `frictobs synthesize --out`"
    )
    parser.add_argument("--rate", type=finite_float, metavar="HZ", required=True, help="sample rate [Hz]")
    parser.add_argument(
        "--format",
        dest="fmt",
        choices=("c", "json"),
        required=True,
        help="c: one C99 header; json: the numbers",
    )
    parser.add_argument(
        "--out", metavar="FILE", default=None, help="write here (atomically); default: stdout"
    )
    parser.add_argument(
        "--xhat0", type=finite_float, nargs="+", metavar="X", default=None,
        help="observer state after reset (n numbers); default zeros",
    )  # fmt: skip
    parser.add_argument(
        "--compensation-gain", type=finite_float, metavar="C", default=1.0,
        help="scale the compensation of eq. (11) (0 < C <= 1; outside Theorem 1 unless 1)",
    )  # fmt: skip
    parser.add_argument(
        "--deadzone", type=finite_float, metavar="V", default=0.0,
        help="|z| < V [rad/s] takes the z = 0 value of eq. (11) (outside Theorem 1 unless 0)",
    )  # fmt: skip
    from frictobs.cli.simulate import add_scheme_argument

    add_scheme_argument(parser)
    from frictobs.cli._torque import add_max_torque

    add_max_torque(parser)
    parser.add_argument(
        "--tracking", action="store_true",
        help="the step takes a reference sample: frictobs_step(s, y, xr, uff) with the reference state "
        "xr[n] and the feedforward torque uff, u = N (xh - xr) + uff + F(z) (JSON: \"tracking\": true)",
    )  # fmt: skip
    parser.add_argument(
        "--prefix", metavar="NAME", default="frictobs",
        help="C names: NAME_step, NAME_state, NAME_reset, NAME_UPPER_* (default frictobs; --format c)",
    )  # fmt: skip
    parser.add_argument(
        "--ignore-sampled-check", action="store_true",
        help="export even when the sampled-data check at --rate fails (the file records the verdict)",
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    from frictobs.cli._torque import design_with_limit
    from frictobs.controller.discrete import discrete_controller
    from frictobs.errors import InputError, SamplingError
    from frictobs.io.atomic import write_text
    from frictobs.io.c_header import c_header
    from frictobs.io.export import export_dict, summary_lines
    from frictobs.io.jsonio import dumps
    from frictobs.synthesis.design import load_design

    design = design_with_limit(load_design(args.design), args)
    if args.xhat0 is not None and len(args.xhat0) != design.plant.n:
        raise InputError(
            f"--xhat0 needs {design.plant.n} numbers (the observer state), received {len(args.xhat0)}"
        )
    ctl = discrete_controller(
        design, args.rate, xh0=args.xhat0, compensation_gain=args.compensation_gain, deadzone=args.deadzone,
        scheme=args.scheme, tracking=args.tracking,
    )  # fmt: skip
    data = export_dict(design, ctl)
    check = data["certificate"]["sampled_check"]
    text_check = data["certificate"]["sampled_check_text"]
    if not check["passed"] and not args.ignore_sampled_check:
        raise SamplingError(
            f"the design is {check['verdict'].upper()} when sampled {text_check}; "
            "nothing written (--ignore-sampled-check exports it anyway)"
        )
    summary = "\n".join(summary_lines(data))
    if args.fmt == "json" and args.prefix != "frictobs":
        raise InputError("--prefix names the C header's functions and constants: use it with --format c")
    text = dumps(data) + "\n" if args.fmt == "json" else c_header(ctl, summary=summary, prefix=args.prefix)
    if args.out is None:
        sys.stdout.write(text)
        return 0
    write_text(args.out, text, what="controller file")
    commit_outputs()  # in place before the summary says it was written
    kind = "C99 header" if args.fmt == "c" else "JSON"
    print(
        f"frictobs export: wrote {args.out} ({kind}, {len(text.encode())} bytes): {design.plant.name}, "
        f"n = {ctl.n}, m = {ctl.m}, {ctl.rate:g} Hz, {ctl.scheme} scheme"
        + (", step takes the reference (xr, uff)" if ctl.tracking else "")
    )
    print(f"  certificate  beta = {design.beta:.6g} 1/s, alpha = {design.alpha:.4g} (continuous, eq. 15)")
    print(f"  sampled      {check['verdict']}: {text_check}")
    print("  not covered  " + "; ".join(data["certificate"]["does_not_cover"]))
    return 0
