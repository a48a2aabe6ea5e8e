"""python-control bridge for plants with p friction elements (``multi_plant_from_statespace``):
the two-mass drive built from a ``control.StateSpace`` is the package's own drive (the same
design bit for bit), its lambdas are the closed-form Stribeck sector constants, and what is not a
continuous-time p-input system with D = 0 is refused with one line."""

from __future__ import annotations

import numpy as np
import pytest

from frictobs.errors import InputError, ShapeError
from frictobs.interop.control import multi_plant_from_statespace, plant_from_statespace
from frictobs.model.friction import FrictionModel
from frictobs.model.multi import MultiPlant, two_mass_drive
from frictobs.synthesis.multi import synthesize_multi

control = pytest.importorskip("control")


@pytest.fixture(scope="module")
def drive():
    return two_mass_drive()


def _ss(plant, **kw):
    return control.ss(plant.A, plant.B, plant.C, 0, name="drive from control", **kw)


def test_two_mass_drive_from_statespace_is_the_drive(drive):
    plant = multi_plant_from_statespace(_ss(drive), E=drive.E, frictions=list(drive.frictions))
    assert isinstance(plant, MultiPlant) and plant.p == 2 and plant.name == "drive from control"
    # eq. (6) with delta = 1: lambda = -(Fs - Fc) / vs, motor (0.12, 0.09, 0.05), load (0.6, 0.4, 0.1)
    assert plant.lambdas == pytest.approx([-(0.12 - 0.09) / 0.05, -(0.6 - 0.4) / 0.1], rel=1e-12)
    a, b = synthesize_multi(plant, decay_fraction=0.5), synthesize_multi(drive, decay_fraction=0.5)
    assert a.beta == b.beta and np.array_equal(a.P, b.P) and np.array_equal(a.L, b.L)
    assert np.array_equal(a.K, b.K) and np.array_equal(a.theta, b.theta) and a.recheck().passed


def test_lambdas_without_frictions_and_actuated_units(drive):
    plant = multi_plant_from_statespace(
        _ss(drive), E=drive.E, lambdas=[-0.5, -1.5], units=("rotary", "linear"), actuated=(True, False)
    )
    assert plant.lambdas.tolist() == [-0.5, -1.5] and plant.frictions is None
    assert plant.units == ("rotary", "linear") and plant.actuated == (True, False)


def test_refusals_are_one_line(drive):
    cases = [
        (lambda: multi_plant_from_statespace(control.tf([1], [1, 1]), E=[[1.0]], lambdas=[-1.0]),
         r"control\.StateSpace"),
        (lambda: multi_plant_from_statespace(control.ss(drive.A, drive.B, drive.C, np.ones((2, 2))),
                                             E=drive.E, lambdas=[-1, -1]), "direct feedthrough"),
        (lambda: multi_plant_from_statespace(control.c2d(_ss(drive), 1e-3), E=drive.E, lambdas=[-1, -1]),
         "discrete-time"),
        (lambda: multi_plant_from_statespace(_ss(drive), E=drive.E[:1], lambdas=[-1, -1]), "E"),
        (lambda: multi_plant_from_statespace(_ss(drive), E=drive.E), "give lambdas="),
        (lambda: multi_plant_from_statespace(_ss(drive), E=drive.E, frictions=drive.frictions[:1]),
         "list of 2 FrictionModel"),
        (lambda: multi_plant_from_statespace(_ss(drive), E=drive.E, frictions="stribeck"),
         "list of 2 FrictionModel"),
        (lambda: multi_plant_from_statespace(_ss(drive), E=[[0, np.nan, 0, 0], [0, 0, 0, 1]],
                                             lambdas=[-1, -1]), "E"),
    ]  # fmt: skip
    for build, words in cases:
        with pytest.raises((InputError, ShapeError), match=words) as info:
            build()
        assert "\n" not in str(info.value)


def test_a_friction_weaker_than_its_lambda_is_refused(drive):
    weak = FrictionModel.stribeck(Fs=0.12, Fc=0.09, vs=0.05)  # sector constant -0.6
    with pytest.raises(InputError, match="sector"):
        multi_plant_from_statespace(_ss(drive), E=drive.E, frictions=[weak, weak], lambdas=[-0.5, -0.5])


def test_the_single_input_bridge_points_to_the_multi_one(drive):
    with pytest.raises(InputError, match="multi_plant_from_statespace"):
        plant_from_statespace(_ss(drive), E=drive.E[:1])
