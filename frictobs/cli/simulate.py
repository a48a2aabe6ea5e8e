"""Simulate the closed loop of eq. (9)-(12) with set-valued friction (true stiction).

Without options this is the paper's Fig. 4 set-up: the 1-DOF arm (eq. 27, Table I), the
nominal gains of Table II (k = 98, L = [100, 80]', N = [-8, -0.9]), x(0) = [-1.57, 0],
xh(0) = [-1.5, 0], T = 10 s, continuous-time controller. --rate runs controller and observer
sampled with zero-order hold, --quantize rounds the measured position to whole encoder
counts. --design takes the JSON of `frictobs synthesize --json` (gains, compensator model and
the eq. (15) envelope to check), re-checked on load; --plant then replaces the simulated
plant. --compensation-gain and --deadzone are lab remedies against hunting (outside Theorem
1). --plot writes a Fig. 4-like figure with and without compensation, --envelope-plot the
observer error against eq. (15). --reference follows a trajectory (step, ramp, S-curve,
triangle or a CSV file) with feedforward, u = N (xh - x_r) + u_ff + F(v_hat), and reports the
tracking error; --compare (implied by --plot with a reference) also runs it without
compensation and with the velocity-feedback-only controller of equal bandwidth. Exit code 0;
1 if the run diverged or the design fails its re-check; 2 on bad input; 130 when interrupted (no
file is written then).
"""

from __future__ import annotations

import argparse

from frictobs.cli._common import add_plant_argument, finite_float, positive_int, print_json

__all__ = ["add_arguments", "run"]

#: The vector options: flag, metavar, help (default None: Table II and Fig. 4).
_VECTORS = (
    ("--k", "K", "weighting k of eq. (10), one number per output (default: Table II, 98)"),
    ("--L", "L", "observer gain L of eq. (12), n*m numbers row by row (default: Table II, 100 80)"),
    ("--N", "N",
     "state-feedback gain N, n numbers (default: Table II, -8 -0.9; with --design: the design's)"),
    ("--x0", "X", "initial state, n numbers (default: Fig. 4, -1.57 0, for 2-state plants)"),
    ("--xhat0", "X", "initial estimate, n numbers (default: Fig. 4, -1.5 0, for 2-state plants)"),
)  # fmt: skip


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_plant_argument(parser)
    add = parser.add_argument
    add(
        "--design",
        metavar="FILE",
        default=None,
        help="design JSON from `frictobs synthesize --json` (L, k, N, compensator friction, alpha, beta); "
        "re-checked on load, a failing design is refused (exit 1) unless --uncertified",
    )
    add(
        "--uncertified",
        action="store_true",
        help="simulate a --design that fails its re-check anyway; every output is marked UNCERTIFIED",
    )
    for flag, metavar, text in _VECTORS:
        add(flag, type=finite_float, nargs="+", metavar=metavar, default=None, help=text)
    add(
        "--T",
        type=finite_float,
        metavar="SECONDS",
        default=10.0,
        help="simulated time [s] (default 10), run as a whole number of steps or samples",
    )
    add(
        "--dt",
        type=finite_float,
        metavar="SECONDS",
        default=None,
        help="plant integration step [s] (default 1e-4; with --rate the largest substep)",
    )
    add(
        "--rate",
        type=finite_float,
        metavar="HZ",
        default=None,
        help="sample rate of controller and observer [Hz], zero-order hold (the paper's: 5000); "
        "default: continuous time",
    )
    add(
        "--quantize",
        type=finite_float,
        metavar="COUNTS",
        default=None,
        help="encoder counts per revolution (needs --rate; the paper's encoder: 20000 per motor revolution)",
    )
    add(
        "--gear-ratio",
        type=finite_float,
        metavar="R",
        default=1.0,
        help="encoder-shaft revolutions per revolution of y (default 1: counts per revolution of y)",
    )
    add(
        "--noise",
        type=finite_float,
        metavar="STD",
        default=0.0,
        help="standard deviation of Gaussian measurement noise [rad] (needs --rate)",
    )
    add("--seed", type=int, default=0, help="seed of the measurement noise (default 0)")
    add_scheme_argument(parser)
    from frictobs.cli._load import add_estimate_load, add_load_torque
    from frictobs.cli._torque import add_max_torque

    add_max_torque(parser)
    add_reference_arguments(parser, several=True)
    add = parser.add_argument
    add(
        "--velocity-feedback-only",
        action="store_true",
        help="the comparison controller of equal bandwidth: the same N on the measured position and its "
        "backward difference (one sample old, as the observer's state), no observer, no compensation "
        "(needs --rate)",
    )
    add(
        "--compare",
        action="store_true",
        help="with --reference: also run without compensation and --velocity-feedback-only (with "
        "--rate), and report their tracking errors (implied by --plot)",
    )
    add_load_torque(parser)
    add_estimate_load(parser)
    _add_compensation_and_output_arguments(parser)


def add_reference_arguments(parser: argparse.ArgumentParser, *, several: bool = False) -> None:
    """``--reference SPEC`` and ``--reversal-window S`` (simulate, sweep); ``several``: one SPEC
    per measured output of a p-element plant (simulate)."""
    from frictobs.controller.reference import DEFAULT_REVERSAL_WINDOW

    add = parser.add_argument
    extra = {"nargs": "+"} if several else {}
    add(
        "--reference",
        metavar="SPEC",
        default=None,
        help="follow a reference with feedforward: step:A | ramp:V | scurve:A,V,ACC (a move of A rad, "
        "velocity <= V, acceleration ACC) | triangle:A,V (position between -A and A at speed V: "
        "velocity reversals) | FILE.csv (t, x_r [, v_r, a_r]); x0 and xhat0 default to its start"
        + ("; a plant with p elements takes one SPEC for every output or one per output" if several else ""),
        **extra,
    )
    add(
        "--reversal-window",
        type=finite_float,
        metavar="SECONDS",
        default=DEFAULT_REVERSAL_WINDOW,
        help=f"window after each velocity reversal of the reference in which the error at reversals is "
        f"measured [s] (default {DEFAULT_REVERSAL_WINDOW:g})",
    )


def parse_reference(args: argparse.Namespace):
    """The Reference of ``args.reference`` (None without one)."""
    if getattr(args, "reference", None) is None:
        return None
    from frictobs.controller.reference import Reference
    from frictobs.errors import InputError

    spec = args.reference
    if isinstance(spec, list):
        if len(spec) != 1:
            raise InputError(
                f"--reference: one SPEC for a plant with one friction element, received {len(spec)} ({spec})"
            )
        spec = spec[0]
    return Reference.parse(spec, reversal_window=args.reversal_window)


def add_scheme_argument(parser: argparse.ArgumentParser) -> None:
    """``--scheme {zoh,implicit}``: the sampled controller's step (simulate, sweep, export)."""
    from frictobs.controller.discrete import DEFAULT_SCHEME, SCHEMES

    parser.add_argument(
        "--scheme", choices=SCHEMES, default=DEFAULT_SCHEME,
        help="the sampled controller's step (with --rate): zoh (eq. 12 by zero-order hold, eq. 11 "
        "at the held state) or implicit (backward Euler, friction estimate set-valued at the new "
        f"argument); default {DEFAULT_SCHEME}",
    )  # fmt: skip


def _add_compensation_and_output_arguments(parser: argparse.ArgumentParser) -> None:
    add = parser.add_argument
    add("--no-compensation", action="store_true", help="u = N xh only (same observer), without eq. (11)")
    add(
        "--compensation-gain",
        type=finite_float,
        metavar="C",
        default=1.0,
        help="remedy: scale the eq. (11) term by 0 < C <= 1 (default 1; outside Theorem 1 when C < 1)",
    )
    add(
        "--deadzone",
        type=finite_float,
        metavar="V",
        default=0.0,
        help="remedy: for |v_hat| < V [rad/s] the compensation takes its v_hat = 0 value of eq. (11) "
        "(default 0; outside Theorem 1 when V > 0)",
    )
    add(
        "--max-steps",
        type=positive_int,
        metavar="N",
        default=None,
        help="work budget: refuse runs needing more integration steps (default 1e8, about 10 s)",
    )
    add(
        "--max-samples",
        type=positive_int,
        metavar="N",
        default=None,
        help="recording budget: keep at most N samples of the time series (default 1e6; the metrics "
        "use every step)",
    )
    add(
        "--plot",
        metavar="FILE.png",
        default=None,
        help="write a Fig. 4-like figure (with and without compensation) to this file",
    )
    add(
        "--envelope-plot",
        metavar="FILE.png",
        default=None,
        help="with --design: write the observer error |e(t)| against the eq. (15) bound (log axis)",
    )
    add("--csv", metavar="FILE", default=None, help="write the time series as CSV")
    add("--json", action="store_true", help="print one JSON object with the metrics")
    add("--progress", choices=("auto", "bar", "lines", "off"), default="auto",
        help="progress of the integration on stderr: auto (a bar on a terminal; the default), bar, "
        "lines (plain lines for logs), off")  # fmt: skip


def load_checked_design(path: str, *, uncertified: bool):
    """The design of ``path``, re-checked on load: a failing design raises CertificateError
    (exit 1) unless ``uncertified``; then it is returned unchecked and simulate_design marks it."""
    from frictobs.synthesis.design import load_design

    return load_design(path, recheck=not uncertified)


def _options(args: argparse.Namespace, *, compensation: bool, feedback: str = "observer") -> dict:
    from frictobs.simulation import Compensation, Integrator, Recording, Sampling

    integ = {"dt": args.dt} if args.dt is not None else {}
    if args.max_steps is not None:
        integ["max_steps"] = args.max_steps
    rec = {} if args.max_samples is None else {"max_samples": max(2, args.max_samples)}
    return {
        "T": args.T,
        "sampling": Sampling(
            rate=args.rate,
            quantize=args.quantize,
            gear_ratio=args.gear_ratio,
            noise=args.noise,
            seed=args.seed,
            scheme="zoh" if feedback == "difference" else args.scheme,
        ),
        "integrator": Integrator(**integ),
        "recording": Recording(**rec),
        "compensation": Compensation(
            enabled=compensation and feedback == "observer", gain=args.compensation_gain,
            deadzone=args.deadzone if feedback == "observer" else 0.0,
        ),
        "reference": args.reference_obj,
        "feedback": feedback,
    }  # fmt: skip


def _runner(args: argparse.Namespace):
    """``run(compensation: bool, progress, feedback) -> SimulationResult`` for the plant, gains and
    design of ``args``."""
    from frictobs.cli._common import load_plant_arg
    from frictobs.cli._load import estimating_run, plant_with_load
    from frictobs.cli._torque import design_with_limit, plant_with_limit
    from frictobs.errors import InputError
    from frictobs.model.paper import NOMINAL_K, NOMINAL_L, NOMINAL_N
    from frictobs.model.problem import Gains
    from frictobs.simulation import simulate, simulate_design

    if args.uncertified and args.design is None:
        raise InputError("--uncertified applies to a design; give --design FILE")
    if args.envelope_plot is not None and args.design is None:
        raise InputError("--envelope-plot needs --design FILE (the alpha and beta of its certificate)")
    init = {"x0": args.x0, "xhat0": args.xhat0}
    args.reference_obj = parse_reference(args)
    if args.velocity_feedback_only and args.rate is None:
        raise InputError("--velocity-feedback-only is a sampled controller: give --rate")
    if args.compare and args.reference_obj is None:
        raise InputError("--compare compares tracking controllers: give --reference SPEC")
    if args.estimate_load and (args.reference_obj is not None or args.velocity_feedback_only):
        raise InputError(
            "--estimate-load does not combine with --reference or --velocity-feedback-only (regulation "
            "with the observer only)"
        )
    if args.load_rate is not None and not args.estimate_load:
        raise InputError("--load-rate is for --estimate-load")
    if args.estimate_load and (args.envelope_plot is not None or args.uncertified):
        raise InputError(
            "--estimate-load runs an observer outside Theorem 1: it has no envelope to plot and no "
            "certificate to waive (drop --envelope-plot / --uncertified)"
        )

    def options(comp: bool) -> dict:
        return _options(args, compensation=comp)

    if args.design is not None:
        if args.k is not None or args.L is not None:
            raise InputError("give either --design FILE or --k/--L, not both")
        design = design_with_limit(load_checked_design(args.design, uncertified=args.uncertified), args)
        plant = None if args.plant is None else load_plant_arg(args.plant)
        if args.load_torque is not None or args.estimate_load:
            plant = plant_with_load(design.plant if plant is None else plant, args)
        if args.estimate_load:
            if args.N is not None:
                raise InputError("give --N without --design, or the design's own N, with --estimate-load")
            return estimating_run(plant, design.plant, design.gains, args, options)
        return lambda comp, progress, feedback="observer": simulate_design(
            design, plant=plant, N=args.N, uncertified=args.uncertified, **init,
            **_options(args, compensation=comp, feedback=feedback), progress=progress,
        )  # fmt: skip
    model = plant_with_limit(load_plant_arg(args.plant), args)
    plant = plant_with_load(model, args)
    given = {"k": args.k, "L": args.L, "N": args.N}
    if plant.n == 2 and plant.m == 1:
        defaults = {"k": NOMINAL_K, "L": NOMINAL_L, "N": NOMINAL_N}
        given = {key: defaults[key] if v is None else v for key, v in given.items()}
    for key, v in given.items():
        if v is None:
            raise InputError(
                f"--{key} is needed: the Table II defaults are for a plant with 2 states and 1 output, "
                f"{plant.name!r} has n = {plant.n}, m = {plant.m} (or give --design FILE)"
            )
    gains = Gains.for_plant(model, **given)
    if args.estimate_load:
        return estimating_run(plant, model, gains, args, options)
    return lambda comp, progress, feedback="observer": simulate(
        plant,
        gains=gains,
        model=model,
        **init,
        **_options(args, compensation=comp, feedback=feedback),
        progress=progress,
    )


def _with_progress(run_one, mode: str, desc: str):
    """``run_one(comp)`` under a progress display of integration steps (closed after the run)."""
    from frictobs._progress import notices, step_progress

    def run(comp: bool, feedback: str = "observer"):
        callback, shown = step_progress(desc, mode=mode)
        try:
            with notices(mode, prefix=desc):
                return run_one(comp, callback, feedback)
        finally:
            if shown is not None:
                shown.close()

    return run


def run(args: argparse.Namespace) -> int:
    from frictobs.cli._multi_simulate import multi_simulation_of, run_simulate_multi
    from frictobs.cli._simulate_report import json_report, text_report, write_outputs

    multi = multi_simulation_of(args)  # a plant or design file with p friction elements
    if multi is not None:
        return run_simulate_multi(args, *multi)

    simulate_one = _with_progress(_runner(args), args.progress, "frictobs simulate")
    feedback = "difference" if args.velocity_feedback_only else "observer"
    result = simulate_one(not args.no_compensation and feedback == "observer", feedback)
    other = velocity_only = None
    tracking = args.reference_obj is not None
    compare = args.compare or (tracking and args.plot is not None)
    if (args.plot is not None or compare) and not result.metrics.diverged:
        # the comparison run flips the compensation (velocity-feedback-only: against the observer's)
        other = simulate_one(True) if feedback == "difference" else simulate_one(args.no_compensation)
        if compare and feedback == "observer" and args.rate is not None:
            velocity_only = simulate_one(False, "difference")
    write_outputs(args, result, other, velocity_only)
    if args.json:
        print_json(json_report(args, result, other, velocity_only))
    else:
        print(text_report(args, result, other, velocity_only))
    return 1 if result.metrics.diverged else 0
