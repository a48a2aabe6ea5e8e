"""The constant-load options of the commands that simulate or sweep: ``--load-torque D`` (a load on
the simulated plant) and, for simulate, ``--estimate-load`` with ``--load-rate W`` (the observer with
a load state; outside Theorem 1, simulated only)."""

from __future__ import annotations

import argparse
from typing import Any

from frictobs.cli._common import finite_float

__all__ = ["add_estimate_load", "add_load_torque", "estimating_run", "plant_with_load"]


def add_load_torque(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--load-torque", type=finite_float, metavar="D", default=None,
        help="a constant load torque D [N m] on the simulated plant, acting like u through B "
        "(x' = A x + B (u + D) - B F(E x); gravity, a preload, an offset); the controller does not "
        "know it (default: the plant file's load_torque, or 0)",
    )  # fmt: skip


def add_estimate_load(parser: argparse.ArgumentParser) -> None:
    add = parser.add_argument
    add("--estimate-load", action="store_true",
        help="the observer with a load state d' = 0 (L_a = [L; l_d], the same k) and u = N xh - d_hat + "
        "eq. (11): outside Theorem 1 (no KYP certificate exists for it), simulated only")  # fmt: skip
    add("--load-rate", type=finite_float, metavar="W", default=None,
        help="with --estimate-load: the load estimate's rate W [1/s], l_d = W / (C (-W I - A + L C)^-1 B) "
        "puts a pole of A_a - L_a C_a at -W (default: a quarter of the slowest rate of A + B N)")  # fmt: skip


def plant_with_load(plant: Any, args: argparse.Namespace) -> Any:
    """``plant`` with the load of --load-torque (unchanged without the option)."""
    d = getattr(args, "load_torque", None)
    return plant if d is None else plant.with_load_torque(d)


def estimating_run(plant: Any, model: Any, gains: Any, args: argparse.Namespace, options: Any):
    """``run(compensation: bool, progress)`` of the loop with the load-estimating observer: the
    plant and the model augmented with a load state (the plant's state starts at 0, the load acts
    through ``load_torque``), the gains of :func:`frictobs.model.load.load_estimator_gains`, and
    the starts of --x0 / --xhat0 (default Fig. 4) with d(0) = d_hat(0) = 0."""
    import numpy as np

    from frictobs.errors import InputError
    from frictobs.model.load import augment_load, load_estimator_gains
    from frictobs.model.paper import FIG4_X0, FIG4_XHAT0
    from frictobs.simulation import simulate

    gains_a = load_estimator_gains(model, gains, rate=args.load_rate)
    starts = []
    for name, value, default in (("--x0", args.x0, FIG4_X0), ("--xhat0", args.xhat0, FIG4_XHAT0)):
        if value is None:
            if model.n != 2:
                raise InputError(
                    f"{name} is needed ({model.n} numbers): the default is Fig. 4's, for 2 states"
                )
            value = default
        if len(value) != model.n:
            raise InputError(
                f"{name} takes the plant's {model.n} states (the load state starts at 0), "
                f"received {len(value)}"
            )
        starts.append(np.append(np.asarray(value, float), 0.0))
    sim, mod = augment_load(plant), augment_load(model)
    return lambda comp, progress, feedback="observer": simulate(
        sim, gains=gains_a, model=mod, x0=starts[0], xhat0=starts[1], **options(comp), progress=progress
    )
