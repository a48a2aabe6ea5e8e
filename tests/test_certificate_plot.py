"""The certificate figure: the drawn Re T curves are Re T(jw) recomputed with plain numpy, the
pole map holds the eigenvalues, the disk and the -beta line, and the title says what is proven."""

from __future__ import annotations

import numpy as np
import pytest

from frictobs.checks.verification import verify
from frictobs.errors import InputError
from frictobs.model.problem import Gains, Limits, Problem
from frictobs.plotting.certificate import plot_certificate, plot_design, plot_verification

from .cli_runner import run
from .sim_designs import arm_design


def _re_t(M, B, H, w):
    return np.array([(H @ np.linalg.solve(1j * x * np.eye(M.shape[0]) - M, B)).item().real for x in w])


def _lines(ax):
    return {ln.get_label(): ln for ln in ax.get_lines()}


def test_curves_are_re_t_and_the_shifted_re_t(arm):
    d = arm_design(arm, 98.0, (100.0, 80.0))
    fig = plot_design(d)
    ax, axp = fig.axes[:2]
    M, H = d.problem.error_matrices(d.gains)
    lines = _lines(ax)
    plain = next(ln for k, ln in lines.items() if k.startswith("Re T(jω): SPR"))
    shifted = next(ln for k, ln in lines.items() if k.startswith("Re T(jω - β)") and ": SPR" in k)
    w = plain.get_xdata()
    np.testing.assert_allclose(plain.get_ydata(), _re_t(M, arm.B, H, w), rtol=1e-6)
    np.testing.assert_allclose(shifted.get_ydata(), _re_t(M + d.beta * np.eye(2), arm.B, H, w), rtol=1e-6)
    assert np.all(shifted.get_ydata() > 0) and ax.get_yscale() == "log"
    # the pole map: eig M and eig(A + B N) where the markers are, the -beta line
    pl = _lines(axp)
    em = pl["eig M (observer error)"]
    got = np.sort_complex(em.get_xdata() + 1j * em.get_ydata())
    np.testing.assert_allclose(got, np.sort_complex(np.linalg.eigvals(M)), rtol=1e-12)
    ec = pl["eig(A + B N) (feedback)"]
    np.testing.assert_allclose(np.sort(ec.get_xdata()), np.sort(np.linalg.eigvals(arm.A + arm.B @ d.N).real))
    assert pl[f"Re s = -β = {-d.beta:.4g} 1/s"].get_xdata()[0] == -d.beta
    assert (
        "certified decay rate" in fig._suptitle.get_text() and "re-check passed" in fig._suptitle.get_text()
    )


def test_the_pole_disk_is_drawn_with_its_radius(arm):
    d = arm_design(arm, 98.0, (100.0, 80.0))
    problem = Problem(arm, d.lam, Limits(max_pole_radius=30.0, max_k=None))
    fig = plot_certificate(problem, d.gains, beta=d.beta)
    disk = _lines(fig.axes[1])["|s| = R = 30 rad/s"]
    r = np.hypot(disk.get_xdata(), disk.get_ydata())
    np.testing.assert_allclose(r, 30.0, rtol=1e-12)
    assert "frequency-domain test: T(s) SPR, T(s - β) SPR" in fig._suptitle.get_text()


def test_a_failing_verification_says_so_and_marks_the_crossing(arm):
    v = verify(arm, k=[98], L=[[97], [80]], N=[[-8, -0.9]], lam=-2.572)  # l1 < k: not SPR (README)
    assert not v.theorem1
    fig = plot_verification(v)
    ax = fig.axes[0]
    title = fig._suptitle.get_text()
    assert "Theorem 1 does NOT hold" in title and "certified" not in title
    assert ax.get_yscale() == "symlog"
    cross = next(ln for k, ln in _lines(ax).items() if k.startswith("Re T = 0 at"))
    wc = cross.get_xdata()[0]
    M, H = v.problem.error_matrices(v.gains)
    lo, hi = _re_t(M, arm.B, H, [wc * 0.999, wc * 1.001])
    assert lo * hi < 0  # Re T changes sign there (an independent evaluation)
    assert not any(k.startswith("Re s = -β") for k in _lines(fig.axes[1]))


def test_cli_verify_plot_writes_a_png(capsys, tmp_path):
    out = tmp_path / "cert.png"
    code, text, err = run(
        capsys, "verify", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9", "--plot", str(out)
    )
    assert code == 0, err
    assert f"wrote figure {out}" in text
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, err = run(capsys, "verify", "--k", "98", "--L", "100", "80", "--plot", str(tmp_path / "x.bad"))
    assert code == 2 and "unknown format" in err


def test_bad_arguments(arm):
    d = arm_design(arm, 98.0, (100.0, 80.0))
    with pytest.raises(InputError, match="beta"):
        plot_certificate(d.problem, d.gains, beta=float("nan"))
    with pytest.raises(InputError, match="Design"):
        plot_design(d.gains)
    assert isinstance(d.gains, Gains)


def test_cli_synthesize_plot_draws_the_design(capsys, tmp_path):
    out = tmp_path / "design.png"
    argv = (
        "synthesize",
        "--max-pole-radius",
        "50",
        "--decay-fraction",
        "0.9",
        "--no-knee",
        "--plot",
        str(out),
    )
    code, text, err = run(capsys, *argv)
    assert code == 0, err
    assert f"wrote figure {out}" in text
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
