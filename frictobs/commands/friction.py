"""Print the incremental sector constant lambda (eq. 5) of a symmetric friction model, by the
closed forms (6)/(7) and by a numerical minimum slope. Asymmetric models come through a
plant file (--plant).
"""

from __future__ import annotations

import argparse

from ._common import finite_float, print_json

__all__ = ["add_arguments", "run"]

MODELS = ("coulomb", "stribeck-exp", "stribeck-rational")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    src = parser.add_mutually_exclusive_group(required=True)
    src.add_argument("--model", choices=MODELS, help="friction model (eq. 1 with g of eq. 3 or 4)")
    src.add_argument("--plant", metavar="FILE", help="take the (possibly asymmetric) model of a plant file")
    parser.add_argument("--Fs", type=finite_float, help="static friction level [N m]")
    parser.add_argument("--Fc", type=finite_float, help="Coulomb friction level [N m]")
    parser.add_argument("--vs", type=finite_float, default=1.0, help="Stribeck velocity [rad/s]")
    parser.add_argument("--delta", type=finite_float, default=1.0, help="shape parameter (>= 1)")
    parser.add_argument("--Fv", type=finite_float, default=0.0, help="viscous coefficient [N m s/rad]")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _model(args: argparse.Namespace):
    from ..errors import InputError
    from ..friction import FrictionModel
    from ..plant import load_plant

    if args.plant is not None:
        plant = load_plant(args.plant)
        if plant.friction is None:
            raise InputError(f"plant file {args.plant!r} has no [friction] table")
        return plant.friction
    if args.Fc is None:
        raise InputError(f"--model {args.model} needs --Fc")
    if args.model == "coulomb":
        return FrictionModel.coulomb(args.Fc, Fv=args.Fv)
    if args.Fs is None:
        raise InputError(f"--model {args.model} needs --Fs (and --vs, --delta)")
    form = "exp" if args.model == "stribeck-exp" else "rational"
    return FrictionModel.stribeck(Fs=args.Fs, Fc=args.Fc, vs=args.vs, delta=args.delta, Fv=args.Fv, form=form)


def run(args: argparse.Namespace) -> int:
    from ..friction import rho_exponential, sigma_rational

    model = _model(args)
    closed = model.sector_constant()
    numeric = model.sector_constant(method="numeric")
    branches = {}
    for side in ("positive", "negative"):
        b = getattr(model, side)
        factor = None
        if not b.is_coulomb:
            factor = rho_exponential(b.delta) if b.form == "exp" else sigma_rational(b.delta)
        branches[side] = {**b.to_dict(), "lambda": b.sector_constant(), "rho_or_sigma": factor}
    if args.json:
        print_json(
            {"lambda": closed, "lambda_numeric": numeric, "model": model.to_dict(), "branches": branches}
        )
        return 0
    print(f"lambda = {closed:.6g} N m s/rad   (closed form, eq. 6/7; numerical minimum slope: {numeric:.6g})")
    for side, info in branches.items():
        if model.is_symmetric and side == "negative":
            break
        f = info["rho_or_sigma"]
        name = "Coulomb" if f is None else f"{info['form']} Stribeck, factor {f:.6g}"
        label = "both signs" if model.is_symmetric else side
        print(f"  {label:10s} {name}: lambda = {info['lambda']:.6g}")
    return 0
