"""Figures of a simulation: Fig. 4-like responses and the observer error against eq. (15)."""

from __future__ import annotations

import numpy as np
import pytest

from frictobs import rotating_arm
from frictobs.errors import InputError
from frictobs.model.paper import ENCODER_COUNTS, SAMPLE_RATE
from frictobs.plotting.simulation import plot_envelope, plot_response
from frictobs.simulation import Sampling, fig4, simulate_design

from .sim_designs import arm_design, broken_design

PNG = b"\x89PNG\r\n\x1a\n"


def test_response_figure_has_four_labelled_panels_with_legends(tmp_path):
    lab = Sampling(rate=SAMPLE_RATE, quantize=ENCODER_COUNTS)
    with_c, without_c = fig4(T=1.0, sampling=lab), fig4(T=1.0, sampling=lab, compensation=False)
    path = tmp_path / "fig4.png"
    fig = plot_response(with_c, without_c, path=path)
    assert path.read_bytes()[:8] == PNG
    axes = fig.get_axes()
    labels = [a.get_ylabel() for a in axes]
    assert labels == [
        "position y [rad]",
        "estimated velocity\nE x̂ [rad/s]",
        "|y| [rad] (log)",
        "torque u [N m]\n(symlog)",
    ]
    assert axes[-1].get_xlabel() == "time t [s]"
    for ax in axes:
        texts = [t.get_text() for t in ax.get_legend().get_texts()]
        assert texts[:2] == ["with compensation", "without compensation"]
    pos = axes[0].get_lines()
    np.testing.assert_array_equal(pos[0].get_ydata(), with_c.y[:, 0])
    assert pos[0].get_linestyle() == "-" and pos[1].get_linestyle() == "--"
    np.testing.assert_array_equal(axes[1].get_lines()[0].get_ydata(), with_c.velocity_hat)
    assert axes[2].get_yscale() == "log"
    assert any(t.get_text().startswith("half a count") for t in axes[2].get_legend().get_texts())
    title = fig._suptitle.get_text()
    assert "with compensation (solid), without compensation (dashed)" in title and "5000 Hz" in title


def test_without_compensation_the_figure_says_so():
    without_c, with_c = fig4(T=0.5, compensation=False), fig4(T=0.5)
    fig = plot_response(without_c, with_c)
    title = fig._suptitle.get_text()
    assert "without compensation (solid), with compensation (dashed)" in title
    assert [t.get_text() for t in fig.get_axes()[0].get_legend().get_texts()] == [
        "without compensation", "with compensation",
    ]  # fmt: skip


def test_envelope_figure_shows_the_error_under_the_bound(tmp_path):
    design = arm_design(rotating_arm(), 150.0, (200.0, 5000.0))
    r = simulate_design(design, T=1.0)
    fig = plot_envelope(r, path=tmp_path / "env.png")
    assert (tmp_path / "env.png").read_bytes()[:8] == PNG
    ax = fig.get_axes()[0]
    assert ax.get_yscale() == "log" and "inside the bound" in ax.get_title()
    err, bound = ax.get_lines()
    np.testing.assert_allclose(
        bound.get_ydata(), design.alpha * np.linalg.norm(r.e[0]) * np.exp(-design.beta * r.t)
    )
    e = np.asarray(err.get_ydata(), float)
    ok = np.isfinite(e)
    assert np.all(e[ok] <= bound.get_ydata()[ok] * (1 + 1e-9) + 1e-12)
    sampled = plot_envelope(simulate_design(design, T=0.5, sampling=Sampling(rate=SAMPLE_RATE)))
    assert "bound not guaranteed: sampled-data control" in sampled.get_axes()[0].get_title()


def test_uncertified_runs_are_marked_in_the_titles():
    r = simulate_design(broken_design(rotating_arm()), T=0.3, uncertified=True)
    assert plot_response(r)._suptitle.get_text().startswith("UNCERTIFIED design: ")
    assert plot_envelope(r).get_axes()[0].get_title().startswith("UNCERTIFIED design: ")


def test_figure_errors_are_input_errors(tmp_path):
    with pytest.raises(InputError, match="SimulationResult"):
        plot_response("not a result")
    with pytest.raises(InputError, match="no envelope constants"):
        plot_envelope(fig4(T=0.1))
    with pytest.raises(InputError, match="unknown format 'xyz'"):
        plot_response(fig4(T=0.1), path=tmp_path / "f.xyz")
    with pytest.raises(InputError, match="cannot write figure"):
        plot_response(fig4(T=0.1), path=tmp_path / "no" / "dir.png")


def test_long_series_are_drawn_reduced_with_every_extreme_kept():
    from frictobs.plotting import simulation as plots

    t = np.linspace(0.0, 1.0, 10 * plots.MAX_POINTS + 7)
    y = np.sin(2 * np.pi * 997 * t) * np.exp(-t)
    y[12345] = 5.0  # a single spike survives
    tr, yr = plots._reduce(t, y)
    assert tr.size <= plots.MAX_POINTS and np.all(np.diff(tr) > 0)
    assert yr.max() == 5.0 and yr.min() == y.min()
    short = t[:100]
    assert plots._reduce(short, y[:100])[0] is short  # short series are drawn as they are
