"""Simulate the closed loop of eq. (9)-(12) with set-valued friction (true stiction).

Without options this is the paper's Fig. 4 set-up: the 1-DOF arm (eq. 27, Table I), the
nominal gains of Table II (k = 98, L = [100, 80]', N = [-8, -0.9]), x(0) = [-1.57, 0],
xh(0) = [-1.5, 0], T = 10 s, continuous-time controller. --rate runs controller and observer
sampled with zero-order hold, --quantize rounds the measured position to whole encoder
counts. --design takes the JSON of `frictobs synthesize --json` (gains, compensator model and
the eq. (15) envelope to check); --plant then replaces the simulated plant. --plot writes a
Fig. 4-like figure with and without compensation. Exit code 0; 1 if the state diverged
(non-finite); 2 on bad input.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

from ._common import add_plant_argument, finite_float, print_json

__all__ = ["add_arguments", "run"]

#: The vector options: flag, metavar, help (default None: Table II and Fig. 4, filled in by _given).
_VECTORS = (
    ("--k", "K", "weighting k of eq. (10), one number per output (default: Table II, 98)"),
    ("--L", "L", "observer gain L of eq. (12), n*m numbers row by row (default: Table II, 100 80)"),
    ("--N", "N",
     "state-feedback gain N, n numbers (default: Table II, -8 -0.9; with --design: the design's)"),
    ("--x0", "X", "initial state, n numbers (default: Fig. 4, -1.57 0)"),
    ("--xhat0", "X", "initial estimate, n numbers (default: Fig. 4, -1.5 0)"),
)  # fmt: skip


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_plant_argument(parser)
    parser.add_argument(
        "--design", metavar="FILE", default=None,
        help="design JSON from `frictobs synthesize --json` (L, k, N, compensator friction, alpha, beta)",
    )  # fmt: skip
    for flag, metavar, text in _VECTORS:
        parser.add_argument(flag, type=finite_float, nargs="+", metavar=metavar, default=None, help=text)
    parser.add_argument(
        "--T", type=finite_float, metavar="SECONDS", default=10.0, help="simulated time [s] (default 10)"
    )
    parser.add_argument(
        "--dt", type=finite_float, metavar="SECONDS", default=None,
        help="plant integration step [s] (default 1e-4; with --rate the largest substep)",
    )  # fmt: skip
    parser.add_argument(
        "--rate", type=finite_float, metavar="HZ", default=None,
        help="sample rate of controller and observer [Hz], zero-order hold (the paper's: 5000); "
        "default: continuous time",
    )  # fmt: skip
    parser.add_argument(
        "--quantize", type=finite_float, metavar="COUNTS", default=None,
        help="encoder counts per revolution (needs --rate; the paper's encoder: 20000 per motor revolution)",
    )  # fmt: skip
    parser.add_argument(
        "--gear-ratio", type=finite_float, metavar="R", default=1.0,
        help="encoder-shaft revolutions per revolution of y (default 1: counts per revolution of y)",
    )  # fmt: skip
    parser.add_argument(
        "--noise", type=finite_float, metavar="STD", default=0.0,
        help="standard deviation of Gaussian measurement noise [rad] (needs --rate)",
    )  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="seed of the measurement noise (default 0)")
    parser.add_argument(
        "--no-compensation", action="store_true", help="u = N xh only (same observer), without eq. (11)"
    )
    parser.add_argument(
        "--plot", metavar="FILE.png", default=None,
        help="write a Fig. 4-like figure (with and without compensation) to this file",
    )  # fmt: skip
    parser.add_argument("--csv", metavar="FILE", default=None, help="write the time series as CSV")
    parser.add_argument("--json", action="store_true", help="print one JSON object with the metrics")


def _given(args: argparse.Namespace, defaults: dict, unavailable: Callable[[str], str] | None) -> dict:
    """``args.<key>`` for every key of ``defaults``, the default where it was not given;
    ``unavailable(key)``, when given, is the error instead of a default that does not apply."""
    from ..errors import InputError

    out = {}
    for key, default in defaults.items():
        value = getattr(args, key)
        if value is None:
            if unavailable is not None:
                raise InputError(unavailable(key))
            value = list(default)
        out[key] = value
    return out


def _gains(args: argparse.Namespace, plant, design) -> dict:
    from ..errors import InputError
    from ..simulate import NOMINAL_K, NOMINAL_L, NOMINAL_N

    if design is not None:
        if args.k is not None or args.L is not None:
            raise InputError("give either --design FILE or --k/--L, not both")
        N = args.N if args.N is not None else design.N
        if N is None:
            raise InputError(
                f"design {args.design!r} has no feedback gain N; give --N (n = {plant.n} numbers)"
            )
        return {"L": design.L, "k": design.k, "N": N}
    nominal_ok = plant.n == 2 and plant.m == 1
    return _given(
        args, {"k": NOMINAL_K, "L": NOMINAL_L, "N": NOMINAL_N},
        None if nominal_ok else lambda key: (
            f"--{key} is needed: the Table II defaults are for a plant with 2 states and 1 output, "
            f"{plant.name!r} has n = {plant.n}, m = {plant.m} (or give --design FILE)"
        ),
    )  # fmt: skip


def _initial(args: argparse.Namespace, plant) -> dict:
    from ..simulate import FIG4_X0, FIG4_XHAT0

    return _given(
        args, {"x0": FIG4_X0, "xhat0": FIG4_XHAT0},
        None if plant.n == 2 else lambda key: (
            f"--{key} is needed: the Fig. 4 default is for 2 states, {plant.name!r} has n = {plant.n}"
        ),
    )  # fmt: skip


def _text(result, other) -> str:
    s, m = result.setup, result.metrics
    mode = (
        "continuous time" if s.rate is None else f"sampled at {s.rate:g} Hz ({s.substeps} plant steps/sample)"
    )
    if s.quantum > 0:
        mode += f", quantum {s.quantum:.4g} rad"
    if s.noise > 0:
        mode += f", noise {s.noise:g} rad (seed {s.seed})"
    lines = [
        f"frictobs simulate: {s.plant}, {'with' if s.compensation else 'without'} compensation",
        f"  set-up       T = {s.T:g} s, dt = {s.dt:.3g} s, {mode}",
        f"  gains        k = {s.k}   L = {s.L}   N = {s.N}",
        f"  initial      x0 = {s.x0}   xhat0 = {s.xhat0}",
    ]
    lines += ["  " + line for line in m.summary().splitlines()]
    if other is not None:
        om = other.metrics
        lines.append(
            f"  compared     {'with' if other.setup.compensation else 'without'} compensation: "
            f"steady-state error {om.steady_state_error:.3e}, peak / RMS torque "
            f"{om.peak_torque:.4f} / {om.rms_torque:.4f}"
        )
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    from ..design import load_design
    from ..errors import InputError
    from ..simulate import DEFAULT_DT, envelope_caveat, simulate
    from ._common import load_plant_arg

    design = None if args.design is None else load_design(args.design)
    if design is not None:
        plant = design.plant if args.plant is None else load_plant_arg(args.plant)
        if (plant.n, plant.m) != (design.plant.n, design.plant.m):
            raise InputError(
                f"--plant has n = {plant.n}, m = {plant.m} but the design is for "
                f"n = {design.plant.n}, m = {design.plant.m}"
            )
    else:
        plant = load_plant_arg(args.plant)
    options = {
        **_gains(args, plant, design), **_initial(args, plant), "T": args.T, "dt": args.dt,
        "rate": args.rate, "quantize": args.quantize, "gear_ratio": args.gear_ratio,
        "noise": args.noise, "seed": args.seed,
    }  # fmt: skip
    caveat = ""
    if design is not None:
        options["compensator"] = design.plant.friction
        caveat = envelope_caveat(
            plant=plant, compensator=design.plant.friction, compensation=not args.no_compensation,
            rate=args.rate, quantize=args.quantize, noise=args.noise,
        )  # fmt: skip
        if not caveat:
            options["alpha"], options["beta"] = design.alpha, design.beta
    # keep at most about 1e6 recorded samples (metrics always use every step)
    step = args.dt if args.dt is not None else DEFAULT_DT
    if args.rate is not None:
        step = max(step, 1.0 / args.rate) if args.rate > 0 else step
    options["record_every"] = max(1, math.ceil(args.T / step / 1e6)) if step > 0 and args.T > 0 else 1
    result = simulate(plant, compensation=not args.no_compensation, **options)
    other = None
    if args.plot is not None:
        from ..plots import plot_response

        # the comparison run flips the compensation: the envelope never applies without it
        other_options = dict(options)
        if not args.no_compensation:
            other_options.pop("alpha", None)
            other_options.pop("beta", None)
        other = simulate(plant, compensation=args.no_compensation, **other_options)
        with_c, without_c = (other, result) if args.no_compensation else (result, other)
        plot_response(with_c, without_c, path=args.plot)
    if args.csv is not None:
        result.write_csv(args.csv)
    if args.json:
        out = {"compensation": result.setup.compensation, **result.metrics.to_dict()}
        out["setup"] = result.setup.to_dict()
        out["units"] = {
            "steady_state_error": "rad", "final_window_error": "rad", "oscillation_amplitude": "rad",
            "band": "rad", "settling_time": "s", "rest_time": "s", "oscillation_period": "s",
            "window": "s", "envelope_time": "s", "peak_torque": "N m", "rms_torque": "N m",
            "beta": "1/s", "final_velocity": "rad/s",
        }  # fmt: skip
        if other is not None:
            out["compared"] = {"compensation": other.setup.compensation, **other.metrics.to_dict()}
        if caveat:
            out["envelope_not_checked"] = caveat
        if args.plot is not None:
            out["plot"] = args.plot
        if args.csv is not None:
            out["csv"] = args.csv
        print_json(out)
    else:
        print(_text(result, other))
        if caveat:
            print(
                "  observer envelope (eq. 15) not checked: Theorem 1 assumes continuous, exact position "
                f"and the plant's friction in the compensator ({caveat})"
            )
        for label, path in (("figure", args.plot), ("time series", args.csv)):
            if path is not None:
                print(f"  wrote {label} to {path}")
    return 1 if result.metrics.diverged else 0
