"""Figures: the Fig. 3-like friction curve (Agg, no pyplot); responses: test_simulation_plots."""

from __future__ import annotations

import numpy as np
import pytest

from frictobs import TABLE_I
from frictobs.errors import InputError
from frictobs.plotting.identification import plot_friction
from frictobs.plotting.simulation import plot_response

PNG = b"\x89PNG\r\n\x1a\n"


def test_friction_curve_shows_the_stiction_interval(tmp_path):
    data = np.column_stack([np.linspace(-1, 1, 21), np.sign(np.linspace(-1, 1, 21)) * 0.45])
    fig = plot_friction(TABLE_I, data=data, path=tmp_path / "fig3.pdf")
    assert (tmp_path / "fig3.pdf").read_bytes()[:4] == b"%PDF"
    lines = fig.get_axes()[0].get_lines()
    seg = next(line for line in lines if line.get_label().startswith("stiction"))
    np.testing.assert_allclose(seg.get_ydata(), [-0.51, 0.57])
    np.testing.assert_allclose(seg.get_xdata(), [0.0, 0.0])
    pos = next(line for line in lines if line.get_label() == "model F(v)")
    v, f = pos.get_xdata(), pos.get_ydata()
    np.testing.assert_allclose(f, TABLE_I.force(v))
    assert f[0] == pytest.approx(0.57, abs=2e-3) and f[-1] == pytest.approx(0.39 + 0.082 * v[-1], rel=1e-3)


def test_plot_errors_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="SimulationResult"):
        plot_response("not a result")
    with pytest.raises(InputError, match=r"\(K, 2\)"):
        plot_friction(TABLE_I, data=[1, 2, 3])
    with pytest.raises(InputError, match="cannot write figure"):
        plot_friction(TABLE_I, path=tmp_path / "no" / "such" / "dir.png")
