"""Plant validation (section III assumptions), the arm preset (eq. 27) and plant files."""

from __future__ import annotations

import numpy as np
import pytest

from frictobs import (
    AssumptionError,
    InputError,
    NonFiniteError,
    Plant,
    PlantFileError,
    ShapeError,
    StructureError,
    load_plant,
    rotating_arm,
)
from frictobs.model.paper import ARM_FV_IN_A, ARM_INERTIA, TABLE_I

ARM = {"A": [[0, 1], [0, -3.0]], "B": [[0], [38.0]], "C": [[1, 0]], "E": [[0, 1]]}


def test_arm_preset_matches_eq_27_and_section_vb(arm):
    J = ARM_INERTIA
    np.testing.assert_allclose(arm.A, [[0, 1], [0, -ARM_FV_IN_A / J]])
    np.testing.assert_allclose(arm.B, [[0], [1 / J]])
    np.testing.assert_array_equal(arm.C, [[1, 0]])
    np.testing.assert_array_equal(arm.E, [[0, 1]])
    # Fv- in A, (Fv+ - Fv-) kept in g+ (section V.B)
    assert arm.friction.positive.Fv == pytest.approx(TABLE_I.positive.Fv - TABLE_I.negative.Fv)
    assert arm.friction.negative.Fv == 0.0
    # the plant's nonlinear element: lambda+ of eq. (6) with delta = 1, plus the extra viscous slope
    b = TABLE_I.positive
    assert arm.sector_constant == pytest.approx(-(b.Fs - b.Fc) / b.vs + 0.003, rel=1e-12)


@pytest.mark.parametrize(
    ("change", "error", "match"),
    [
        ({"A": [[0, 1, 0], [0, -3.0, 0]]}, ShapeError, "square"),
        ({"B": [[0], [1], [2]]}, ShapeError, r"B must have shape \(2, 1\), received shape \(3, 1\)"),
        ({"C": [[1, 0, 0]]}, ShapeError, "C must have shape"),
        ({"E": [[0, 1], [1, 0]]}, ShapeError, "E must have shape"),
        ({"A": [[0, 1], [0, float("nan")]]}, NonFiniteError, "non-finite"),
        ({"B": [[0], [float("inf")]]}, NonFiniteError, "non-finite"),
        ({"C": [[0, 1]], "A": [[0, 0], [0, -3.0]], "B": [[1], [1]]}, StructureError, "not observable"),
        ({"B": [[1], [0]]}, StructureError, "not controllable"),
        ({"A": "zero"}, InputError, "numeric"),
        ({"A": [[0, 1], [0, -3.0 + 1j]]}, InputError, "complex"),
        ({"B": [[False], [True]]}, InputError, "numeric"),
        ({"C": [[1, 0], [2, 0]]}, StructureError, "linearly dependent"),
        ({"B": [[0], [1e200]]}, InputError, "double precision"),
        ({"E": [[0, 0]]}, StructureError, "E of"),
    ],
)
def test_bad_plants_are_refused_with_what_was_received(change, error, match):
    with pytest.raises(error, match=match):
        Plant(**{**ARM, **change})


def test_unobservable_velocity_measurement():
    """Measuring the velocity only of the arm: position is unobservable."""
    with pytest.raises(StructureError, match="not observable"):
        Plant(**{**ARM, "C": [[0, 1]]})


def test_plant_file_roundtrip(tmp_path, arm):
    path = tmp_path / "arm.toml"
    path.write_text(arm.to_toml())
    back = load_plant(path)
    np.testing.assert_array_equal(back.A, arm.A)
    assert back.friction == arm.friction


def test_shipped_example_is_the_preset():
    from pathlib import Path

    example = Path(__file__).resolve().parents[1] / "examples" / "arm.toml"
    p = load_plant(example)
    arm = rotating_arm()
    np.testing.assert_allclose(p.A, arm.A)
    assert p.friction == arm.friction


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("A = [[0, 1], [0, -3.0]\n", "not valid TOML"),
        ("A = [[0, 1], [0, -3.0]]\nB = [[0], [38.0]]\nC = [[1, 0]]\n", "lacks E"),
        ("A = [[0, 1], [0, -3.0]]\nB = [[0], [38.0]]\nC = [[1, 0]]\nE = [[0, 1]]\nD = 1\n", "unknown key"),
        (
            "A = [[0, 1], [0, -3.0]]\nB = [[0], [38.0]]\nC = [[1, 0]]\nE = [[0, 1]]\n"
            "[friction]\nFs = 0.5\nFc = 0.3\nvs = 0.1\ndelta = 0.5\n",
            "Assumption 1",
        ),
        ('A = [[0, 1], [0, -3.0]]\nB = [[0], ["x"]]\nC = [[1, 0]]\nE = [[0, 1]]\n', "numbers"),
        ("A = [[0, 1], [0, -3.0]]\nB = [[0], [true]]\nC = [[1, 0]]\nE = [[0, 1]]\n", "numbers"),
        ("name = [1, 2]\nA = [[0, 1], [0, -3.0]]\nB = [[0], [38.0]]\nC = [[1, 0]]\nE = [[0, 1]]\n", "string"),
    ],
)
def test_malformed_plant_files(tmp_path, text, match):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises((PlantFileError, AssumptionError), match=match) as info:
        load_plant(path)
    assert str(path) in str(info.value)


def test_binary_plant_file_is_refused(tmp_path):
    path = tmp_path / "bin.toml"
    path.write_bytes(b"A = [[0, 1]]\xff\xfe\x00")
    with pytest.raises(PlantFileError, match="not UTF-8"):
        load_plant(path)


def test_missing_plant_file(tmp_path):
    with pytest.raises(PlantFileError, match="cannot read"):
        load_plant(tmp_path / "nope.toml")
