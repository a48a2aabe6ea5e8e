"""Export a design as a sampled-data controller for the target: a C99 header or JSON.

The observer of eq. (12) is discretised with zero-order hold at --rate exactly as the
simulator's --rate mode does, and the step (measure y, output u = N xh + F(z) of eq. (11),
update xh) is the simulator's, so that firmware and simulation agree. The design file is
re-checked on load, and the sampled-data check at --rate must pass (unstable or diverging: exit
1, unless --ignore-sampled-check). The file says what the certificate covers and what it does
not (sampling, quantisation). With --plant FILE of p friction elements the p-element controller
(the implicit scheme) is written instead, as --json OUT and/or --header OUT.h, with the sampled
verdict of its simulated runs at --rate (--quantize, --max-torque per element).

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
        "--design", metavar="FILE", default=None,
        help="design JSON of `frictobs synthesize --out` (required, except with a --plant file of p "
        "friction elements)",
    )  # fmt: skip
    parser.add_argument(
        "--plant", metavar="FILE", default=None,
        help="a plant file with p friction elements: export its controller (--json OUT, --header OUT.h); "
        "the design from --design or synthesised at synthesize's defaults",
    )  # fmt: skip
    parser.add_argument("--rate", type=finite_float, metavar="HZ", required=True, help="sample rate [Hz]")
    parser.add_argument(
        "--format",
        dest="fmt",
        choices=("c", "json"),
        default=None,
        help="c: one C99 header; json: the numbers (required, except with --plant of p elements)",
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
    parser.add_argument(
        "--json", dest="json_out", metavar="OUT", default=None,
        help="--plant of p elements: write the controller's JSON here (atomically)",
    )  # fmt: skip
    parser.add_argument(
        "--quantize", type=finite_float, metavar="COUNTS", default=None,
        help="--plant of p elements: encoder counts per revolution of each output, for the sampled "
        "verdict's simulated runs",
    )  # fmt: skip
    parser.add_argument(
        "--header", metavar="OUT.h", default=None,
        help="--plant of p elements: write the controller's C99 header here (atomically)",
    )  # fmt: skip


def run(args: argparse.Namespace) -> int:
    from frictobs.cli._multi import multi_plant_of
    from frictobs.cli._torque import design_with_limit
    from frictobs.controller.discrete import discrete_controller
    from frictobs.errors import InputError, SamplingError
    from frictobs.io.atomic import write_text
    from frictobs.io.c_header import c_header
    from frictobs.io.export import export_dict, summary_lines
    from frictobs.io.jsonio import dumps
    from frictobs.synthesis.design import load_design

    multi = multi_plant_of(args.plant)  # a plant file with p friction elements
    if multi is not None or (args.plant is None and _is_multi_design_file(args.design)):
        from frictobs.cli._export_multi import run_export_multi

        return run_export_multi(multi, args)
    _single_arguments(args)
    design = design_with_limit(load_design(args.design), args)
    if args.plant is not None:
        _same_plant(design, args.plant)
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


def _single_arguments(args: argparse.Namespace) -> None:
    """The p = 1 export's own arguments: --design and --format given, --json and --header not."""
    from frictobs.errors import InputError

    missing = [flag for flag, value in (("--design FILE", args.design), ("--format {c,json}", args.fmt))
               if value is None]  # fmt: skip
    if missing:
        raise InputError(
            f"the following arguments are required: {', '.join(missing)} (without a --plant file of p "
            "friction elements)"
        )
    extra = [flag for flag, value in (("--json", args.json_out), ("--header", args.header),
                                      ("--quantize", args.quantize)) if value is not None]  # fmt: skip
    if extra:
        raise InputError(
            f"{', '.join(extra)}: for a --plant file with p friction elements; the p = 1 export writes "
            "--format c|json to --out"
        )


def _same_plant(design, path: str) -> None:
    """A p = 1 --plant file must be the design's plant (A, B, C, E): the export is the design's."""
    from frictobs.cli._export_multi import close_matrices
    from frictobs.errors import InputError
    from frictobs.model.plant import load_plant

    plant = load_plant(path)
    if not all(close_matrices(getattr(plant, k), getattr(design.plant, k)) for k in ("A", "B", "C", "E")):
        raise InputError(
            f"plant file {path!r} is not the plant of the design file (A, B, C or E differ): the p = 1 "
            "export takes its plant from --design; omit --plant or synthesise for that plant"
        )


def _is_multi_design_file(path: str | None) -> bool:
    """Whether ``path`` is the design file of ``synthesize --plant FILE`` for p friction elements
    (a file that cannot be read is left to the p = 1 export, which says why)."""
    if path is None:
        return False
    from frictobs.cli._multi_simulate import _is_multi_design
    from frictobs.errors import FrictobsError
    from frictobs.io.jsonio import read_json

    try:
        return _is_multi_design(read_json(path, what="design file"))
    except FrictobsError:
        return False
