"""Print the incremental sector constant lambda (eq. 5) of a friction model, by the closed
forms (6)/(7) and by a numerical minimum slope, and draw the friction curve (Fig. 3).

A symmetric model comes from --model and its parameters, an asymmetric one (eq. 28-30) from
a plant file (--plant). When the two values of lambda disagree, or the numeric one cannot be
computed reliably (a very large delta), a warning line on stderr says so; the closed form is
the value to use. --plot draws F(v) with the stiction interval [-Fs-, Fs+] at v = 0 and, with
--data, the measured points of a CSV (columns velocity, torque). Exit code 0, 2 on bad input.
"""

from __future__ import annotations

import argparse
import sys

from frictobs.cli._common import finite_float, print_json
from frictobs.io.atomic import commit_outputs

__all__ = ["add_arguments", "run"]

MODELS = ("coulomb", "stribeck-exp", "stribeck-rational")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--model", choices=MODELS, help="friction model (eq. 1 with g of eq. 3 or 4)")
    src.add_argument("--plant", metavar="FILE", help="take the (possibly asymmetric) model of a plant file")
    parser.add_argument("--Fs", type=finite_float, help="static friction level [N m; N on a linear axis]")
    parser.add_argument("--Fc", type=finite_float, help="Coulomb friction level [N m; N on a linear axis]")
    parser.add_argument(
        "--vs", type=finite_float, default=None,
        help="Stribeck velocity [rad/s; m/s on a linear axis] (required by the Stribeck models: no default)",
    )  # fmt: skip
    parser.add_argument("--delta", type=finite_float, default=None, help="shape parameter >= 1 (default 1)")
    parser.add_argument(
        "--Fv", type=finite_float, default=0.0, help="viscous coefficient [N m s/rad; N s/m on a linear axis]"
    )
    parser.add_argument(
        "--units", choices=("rotary", "linear"), default=None,
        help="the units of --model's parameters and of the output: rotary (default: N m, rad/s) or linear "
        "(N, m/s); with --plant, the plant file's",
    )  # fmt: skip
    parser.add_argument(
        "--plot", metavar="FILE.png", default=None, help="save the friction curve F(v) like Fig. 3"
    )
    parser.add_argument(
        "--data",
        metavar="DATA.csv",
        default=None,
        help="measured points to draw with --plot (velocity, torque)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _model(args: argparse.Namespace):
    from frictobs.errors import InputError
    from frictobs.model.friction import FrictionModel
    from frictobs.model.plant import load_plant

    if args.plant is not None:
        given = [f"--{k}" for k in ("Fs", "Fc", "vs", "delta") if getattr(args, k) is not None]
        if given or args.Fv != 0.0:
            raise InputError(f"--plant takes its friction from the file; drop {given or ['--Fv']}")
        plant = load_plant(args.plant)
        if plant.friction is None:
            raise InputError(f"plant file {args.plant!r} has no [friction] table")
        if args.units is not None and args.units != plant.units:
            raise InputError(
                f"--units {args.units} but plant file {args.plant!r} is in {plant.units} units; drop --units "
                "(the plant file's `units` decides)"
            )
        return plant, plant.friction
    if args.Fc is None:
        raise InputError(f"--model {args.model} needs --Fc")
    if args.model == "coulomb":
        extra = [f"--{k}" for k in ("Fs", "vs", "delta") if getattr(args, k) is not None]
        if extra:
            raise InputError(f"--model coulomb takes --Fc and --Fv only; {extra} describe a Stribeck curve")
        return None, FrictionModel.coulomb(args.Fc, Fv=args.Fv)
    if args.Fs is None:
        raise InputError(f"--model {args.model} needs --Fs (and --vs, --delta)")
    if args.vs is None:
        unit = "m/s" if args.units == "linear" else "rad/s"
        raise InputError(
            f"--model {args.model} needs --vs, the Stribeck velocity [{unit}]: it sets the slope of the drop "
            "(lambda scales with 1/vs), so there is no default"
        )
    form = "exp" if args.model == "stribeck-exp" else "rational"
    vs = args.vs
    delta = 1.0 if args.delta is None else args.delta
    return None, FrictionModel.stribeck(Fs=args.Fs, Fc=args.Fc, vs=vs, delta=delta, Fv=args.Fv, form=form)


def _viscous_in_A(plant) -> float:
    """The viscous coefficient a 1-DOF plant (eq. 27 layout) holds in A, else 0 [N m s/rad].

    For x = (position, velocity), y = position, A = [[0, 1], [0, a]], B = [0, b]' the
    velocity equation is J v' = u - F(v) - Fv v with J = 1/b and Fv = -a/b.
    """
    import numpy as np

    if plant is None or plant.n != 2:
        return 0.0
    A, B, C, E = plant.A, plant.B, plant.C, plant.E
    layout = (
        np.array_equal(C, [[1.0, 0.0]])
        and np.array_equal(E, [[0.0, 1.0]])
        and B[0, 0] == 0.0
        and B[1, 0] != 0.0
        and np.array_equal(A[0], [0.0, 1.0])
        and A[1, 0] == 0.0
    )
    return float(-A[1, 1] / B[1, 0]) if layout else 0.0


def _plot(args: argparse.Namespace, plant, model) -> None:
    from frictobs.identification import read_friction_csv
    from frictobs.plotting.identification import plot_friction

    data = None if args.data is None else read_friction_csv(args.data)
    fv = _viscous_in_A(plant)
    title = "friction curve (set-valued at v = 0, eq. 28)"
    if plant is not None:
        title = f"friction of {plant.name}"
    units = plant.units if plant is not None else (args.units or "rotary")
    plot_friction(model, extra_viscous=fv, data=data, path=args.plot, title=title, units=units)


def run(args: argparse.Namespace) -> int:
    from frictobs.errors import InputError
    from frictobs.model.friction import shape_factor

    if args.data is not None and args.plot is None:
        raise InputError("--data draws measured points on the figure; give --plot FILE.png as well")
    plant, model = _model(args)
    from frictobs.model.units import units_of

    u = units_of(plant.units if plant is not None else args.units)
    check = model.check_sector_constant()
    branches = {}
    for side in ("positive", "negative"):
        b = getattr(model, side)
        factor = None
        if not b.is_coulomb:
            factor = shape_factor(b.delta, b.form)
        branches[side] = {**b.to_dict(), "lambda": b.sector_constant(), "rho_or_sigma": factor}
    if args.plot is not None:
        _plot(args, plant, model)
    commit_outputs()  # the figure in place before the summary says it was written
    if args.json:
        print_json(
            {
                "lambda": check.closed_form,
                "lambda_numeric": check.numeric,
                "numeric_resolved": check.resolved,
                "numeric_velocity": check.velocity,
                "model": model.to_dict(),
                "branches": branches,
                "plot": args.plot,
                "warnings": list(check.warnings),
            }
        )
    else:
        print(
            f"lambda = {check.closed_form:.6g} {u.viscous}   (closed form, eq. 6/7; numerical minimum "
            f"slope: {check.numeric:.6g})"
        )
        for side, info in branches.items():
            if model.is_symmetric and side == "negative":
                break
            f = info["rho_or_sigma"]
            name = "Coulomb" if f is None else f"{info['form']} Stribeck, factor {f:.6g}"
            label = "both signs" if model.is_symmetric else side
            print(f"  {label:10s} {name}: lambda = {info['lambda']:.6g}")
        if args.plot is not None:
            print(f"  wrote figure {args.plot}")
    sys.stdout.flush()
    for w in check.warnings:
        sys.stderr.write(f"frictobs friction: warning: {w}\n")
    return 0
