"""Friction data files: the CSV format of frictobs fit, the example file, synthetic experiments."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from frictobs.errors import DataError, InputError
from frictobs.identification import (
    FrictionData,
    fit_friction,
    read_friction_csv,
    synthetic_experiment,
    write_friction_csv,
)
from frictobs.model.paper import TABLE_I

from .friction_cases import EXAMPLE, TOL, worst_error


# -- CSV --------------------------------------------------------------------------------------
def test_example_file_is_the_seeded_table_i_experiment():
    data = read_friction_csv(EXAMPLE)
    v, t = synthetic_experiment(TABLE_I, seed=0)
    assert np.allclose(data.velocity, v, rtol=1e-5, atol=0)
    assert np.allclose(data.torque, t, rtol=0, atol=1e-6)
    fit = fit_friction(data.velocity, data.torque)
    assert worst_error(fit, TABLE_I, TOL) <= 1.0


def test_csv_extra_columns_header_case_and_zero_rows(tmp_path):
    v, t = synthetic_experiment(TABLE_I, seed=7)
    path = tmp_path / "d.csv"
    lines = ["time, Torque ,VELOCITY,note"]
    lines += [f"{i},{float(b)!r},{float(a)!r},x" for i, (a, b) in enumerate(zip(v, t, strict=True))]
    lines += ["", "99,0.123,0,hold", "100,-0.3,0.0,hold", "101,0.0,-0,hold"]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    data = read_friction_csv(path)
    assert data.n == 83
    fit = fit_friction(data.velocity, data.torque, source=data.source)
    assert fit.n_zero_dropped == 3 and fit.velocity.size == 80
    ref = fit_friction(v, t)
    assert fit.positive.branch == ref.positive.branch and fit.negative.branch == ref.negative.branch


def test_write_and_read_round_trip(tmp_path):
    v, t = synthetic_experiment(TABLE_I, seed=0)
    write_friction_csv(tmp_path / "x.csv", v, t)
    assert (tmp_path / "x.csv").read_text() == EXAMPLE.read_text()


@settings(max_examples=60, deadline=None)
@given(
    rows=st.lists(
        st.tuples(
            # the format's range: magnitudes between 1e-100 and 1e100, or 0 (DATA_MIN, DATA_MAX)
            st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False).filter(
                lambda x: x == 0 or abs(x) >= 1e-100
            ),
            st.floats(-1e3, 1e3, allow_nan=False, allow_infinity=False).filter(
                lambda x: x == 0 or abs(x) >= 1e-100
            ),
        ),
        min_size=1,
        max_size=30,
    )
)
def test_csv_write_read_round_trip_property(tmp_path_factory, rows):
    """Property: read(write(v, t)) gives v to 6 significant digits and t to 6 decimals."""
    v, t = (np.array(c) for c in zip(*rows, strict=True))
    path = tmp_path_factory.mktemp("csv") / "d.csv"
    write_friction_csv(path, v, t)
    data = read_friction_csv(path)
    assert data.n == len(rows) and data.source == str(path)
    np.testing.assert_array_equal(data.velocity, [float(f"{x:.6g}") for x in v])
    np.testing.assert_array_equal(data.torque, [float(f"{x:.6f}") for x in t])
    assert not data.velocity.flags.writeable and not data.torque.flags.writeable


def test_values_outside_the_range_of_the_fit_are_refused(tmp_path):
    with pytest.raises(DataError, match="row 2: velocity 5e-324 is outside what the fit can use"):
        write_friction_csv(tmp_path / "x.csv", [0.1, 5e-324], [0.4, 0.5])
    path = tmp_path / "y.csv"
    path.write_text("velocity,torque\n0.1,0.4\n-0.1,1e101\n")
    with pytest.raises(DataError, match="line 3: torque is '1e101', outside what the fit can use"):
        read_friction_csv(path)
    path.write_text("velocity,torque\n0.0,0.4\n-1e-100,-1e100\n")  # 0 and the ends of the range
    assert read_friction_csv(path).n == 2


def test_write_refuses_non_finite_and_mismatched(tmp_path):
    with pytest.raises(DataError, match="row 2 has a non-finite velocity or torque"):
        write_friction_csv(tmp_path / "x.csv", [0.1, np.nan], [0.4, 0.5])
    with pytest.raises(DataError, match="velocity has 2 entries but torque has 1"):
        write_friction_csv(tmp_path / "x.csv", [0.1, 0.2], [0.4])
    assert not (tmp_path / "x.csv").exists()


def test_friction_data_holds_read_only_copies():
    v = np.array([0.1, -0.1])
    data = FrictionData(velocity=v, torque=[0.5, -0.4], source="lab")
    v[0] = 9.0
    assert data.velocity.tolist() == [0.1, -0.1] and not data.torque.flags.writeable
    np.testing.assert_array_equal(data.points(), [[0.1, 0.5], [-0.1, -0.4]])
    with pytest.raises(DataError, match="velocity has 2 entries but torque has 3"):
        FrictionData(velocity=[1, 2], torque=[1, 2, 3])


def test_synthetic_experiment_is_seeded_table_i():
    v, t = synthetic_experiment(TABLE_I, n_per_side=5, noise=0.0)
    np.testing.assert_allclose(v, np.r_[-np.geomspace(0.005, 2, 5)[::-1], np.geomspace(0.005, 2, 5)])
    np.testing.assert_allclose(t, TABLE_I.force(v), rtol=0, atol=0)
    a, b = synthetic_experiment(seed=4, outliers=3), synthetic_experiment(seed=4, outliers=3)
    np.testing.assert_array_equal(a[1], b[1])
    # three outliers of +/- 0.3 N m on top of the noise of 0.005 N m
    assert (np.abs(a[1] - TABLE_I.force(a[0])) > 0.25).sum() == 3
    with pytest.raises(InputError, match="speed_range"):
        synthetic_experiment(speed_range=(1.0, 0.5))
