"""The feedback gain N for per-element torque limits of a p-element design (issue 22 item 4, the
p-element form of issue 20 item 2).

References share no code with the package: the region's conditions are re-derived here with
plain numpy from (N, Q, S) and the plant's matrices (the eigenvalues of the Lyapunov matrix, the
columns of S B against the rows of H, the start level, and each element's torque over the
ellipsoid sampled on its boundary and at its maximiser); the friction bounds are the two-mass
drive's numbers as written in its docstring. The proven peak per element is checked against the
simulated run (the demanded torque recorded by the run, and rebuilt here from its recorded
states as u = N xh + w with |w_i| <= Fs_i + |Fv_i| |z_i|).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from frictobs.analysis.torque_multi import element_limits, feedback_for_limit_multi
from frictobs.errors import InputError, ShapeError
from frictobs.model.friction import FrictionModel
from frictobs.model.multi import MultiPlant, two_mass_drive
from frictobs.simulation.multi import simulate_multi
from frictobs.synthesis.multi import synthesize_multi
from frictobs.synthesis.multi_feedback import default_poles_multi, place_multi

from .cli_runner import run

TWO_MASS = Path(__file__).resolve().parent.parent / "examples" / "two_mass.toml"
X0 = np.array([-1.57, 0.0, -1.2, 0.0])  # the paper-style start of examples/two_mass.py
XH0 = np.array([-1.5, 0.0, -1.25, 0.0])
LIMITS = [5.0, 10.0]  # N m, motor and load drive
START = ["--x0", "-1.57", "0", "-1.2", "0", "--xhat0", "-1.5", "0", "-1.25", "0"]
#: Fs_i = max(Fs+, Fs-) and Fv_i of the drive's frictions (two_mass_drive's docstring: 0.12 and
#: 0.6 N m, no viscous part in the frictions; the viscous coefficients are in A).
FS = np.array([0.12, 0.6])
FV = np.array([0.0, 0.0])


@pytest.fixture(scope="module")
def drive():
    return synthesize_multi(two_mass_drive(), decay_fraction=0.5)


@pytest.fixture(scope="module")
def chosen(drive):
    return feedback_for_limit_multi(drive, max_torque=LIMITS, x0=X0, xhat0=XH0)


def _own_region(design, rep, vertices, fs, fv, limits, *, samples=20000):
    """The region re-derived with plain numpy: (r0, sampled sup per element, attained sup per element,
    element scales). Asserts Q > 0, S > 0, S B_i parallel to H_i' with t_i > 0 and the decay LMI
    negative semidefinite at a little decay."""
    plant = design.plant
    A, B, C, E = (np.asarray(m, dtype=float) for m in (plant.A, plant.B, plant.C, plant.E))
    L, K = np.asarray(design.L), np.asarray(design.K)
    N, Q, S = np.array(rep.N), np.array(rep.Q), np.array(rep.S)
    n, p = B.shape
    H = E - K @ C
    M = A - L @ C - B @ np.diag(plant.lambdas) @ H
    assert np.linalg.eigvalsh(Q)[0] > 0 and np.linalg.eigvalsh(S)[0] > 0
    SB = S @ B
    for i in range(p):
        t = SB[:, i] @ H[i] / (H[i] @ H[i])
        assert t > 0
        assert np.linalg.norm(SB[:, i] - t * H[i]) <= 1e-9 * np.linalg.norm(SB[:, i])
    Acl = A + B @ N
    a = 1e-6
    D = np.block([[Acl @ Q + Q @ Acl.T + 2 * a * Q, L @ C], [(L @ C).T, S @ M + M.T @ S + 2 * a * S]])
    assert np.max(np.linalg.eigvalsh(0.5 * (D + D.T))) <= 1e-9 * np.max(np.abs(D))
    xh0 = np.array(rep.xhat0)
    r0 = xh0 @ np.linalg.inv(Q) @ xh0 + max((v - xh0) @ S @ (v - xh0) for v in vertices)
    # the ellipsoid {V <= r0} in z = (xh, e): z = sqrt(r0) chol(W) u, |u| = 1
    W = np.block([[Q, np.zeros((n, n))], [np.zeros((n, n)), np.linalg.inv(S)]])
    Lw = np.linalg.cholesky(W)
    u = np.random.default_rng(7).normal(size=(2 * n, samples))
    z = Lw @ (u / np.linalg.norm(u, axis=0)) * np.sqrt(r0)
    xh, e = z[:n], z[n:]
    sampled, attained, scales = [], [], []
    for i in range(p):
        torque = np.abs(N[i] @ xh) + fs[i] + fv[i] * np.abs(E[i] @ xh + (K @ C)[i] @ e)
        sampled.append(float(torque.max()))
        best = 0.0  # the maximiser of each sign pair's linear form over the ellipsoid
        for s in (1.0, -1.0):
            g = np.concatenate([N[i] + s * fv[i] * E[i], s * fv[i] * (K @ C)[i]])
            zs = np.sqrt(r0) * W @ g / np.sqrt(g @ W @ g)
            best = max(best, abs(N[i] @ zs[:n]) + fs[i] + fv[i] * abs(E[i] @ zs[:n] + (K @ C)[i] @ zs[n:]))
        attained.append(best)
        lo, hi = limits[i]
        scales.append((min(-lo, hi) - fs[i]) / (best - fs[i]))
    return r0, np.array(sampled), np.array(attained), np.array(scales)


# -- the library ------------------------------------------------------------------------------------
def test_issue22_item4_torque_region_rederived_with_plain_numpy(drive, chosen):
    """N chosen for [5, 10] N m on the two-mass drive from the paper-style start: every number of
    the report re-derived here (the start level, each element's supremum attained by the
    ellipsoid's maximiser, the region), the start inside, both elements' proven peaks within
    their limits, and the speed given up against the unlimited default N (poles -R/5 (1, 1.2,
    ...), R = 100: decay 20 1/s, closed form of the placement)."""
    rep = chosen
    assert rep.inside and rep.feedback == "chosen for the limit"
    r0, sampled, attained, scales = _own_region(drive, rep, X0[None, :], FS, FV, [(-5, 5), (-10, 10)])
    c = rep.check
    assert abs(r0 - c.start_level) <= 1e-9 * r0 and r0 <= 1.0 + 1e-9
    np.testing.assert_allclose(c.peak_bound, attained, rtol=1e-9)
    assert np.all(sampled <= attained * (1 + 1e-12)) and np.all(sampled >= 0.9 * attained)
    np.testing.assert_allclose(c.element_scale, scales, rtol=1e-9)
    assert c.scale == pytest.approx(scales.min(), rel=1e-9) and c.scale >= 1.0
    assert np.all(attained <= np.array(LIMITS))
    # the start is a point of the ellipsoid: each bound is at least the torque at the start
    N = np.array(rep.N)
    assert np.all(attained >= np.abs(N @ XH0) + FS)
    assert rep.unlimited_decay == pytest.approx(20.0, rel=1e-6)  # place_multi: poles to 1e-6
    assert 0 < rep.feedback_decay < rep.unlimited_decay
    assert drive.recheck().passed


def test_issue22_item4_torque_two_mass_simulated_peak_within_the_proven_peak(drive, chosen):
    """The limit binds: the unlimited default N demands more than [5, 10] N m from the start in
    the continuous-time run (simulated); the chosen N demands at most the proven peak per element
    (simulated, the torque recorded by the run, and rebuilt here from the recorded states:
    u - N xh is the compensation, within Fs_i of each element)."""
    N = np.array(chosen.N)
    default = place_multi(drive.plant, default_poles_multi(4, 20.0)).N
    fast = simulate_multi(drive, default, x0=X0, xh0=XH0, t_end=1.0, dt=1e-4, record_every=1)
    assert np.all(np.max(np.abs(fast.u), axis=0) > np.array(LIMITS))
    sim = simulate_multi(drive, N, x0=X0, xh0=XH0, t_end=3.0, dt=1e-4, record_every=1)
    assert sim.diverged_at is None and sim.solver_failures == 0
    peak = np.max(np.abs(sim.u), axis=0)
    assert np.all(peak <= np.array(chosen.peak_bound))
    w = sim.u - sim.xh @ N.T  # the compensation, rebuilt from the recorded states
    assert np.all(np.abs(w) <= FS[None, :] * (1 + 1e-12))
    assert np.all(np.max(np.abs(sim.xh @ N.T), axis=0) + FS <= np.array(chosen.peak_bound))


def test_issue22_item4_torque_region_is_homogeneous_in_the_start(drive):
    """For a given N the region is a multiple s of the start (the conditions are homogeneous in
    (Q, S)): the placed N at -10 .. -16 rad/s holds [5, 10] N m from 0.092 of the paper-style start
    (regression pin, 1e-3); 0.9 s times the start is inside with region 1/0.9 (to 1e-6: the LMI is
    posed at a normalised start, measured 1e-8 over four decades of start size), 1.1 s outside; a
    box of starts around a point is certified for at most the point's multiple."""
    poles = [-10.0, -12.0, -14.0, -16.0]
    rep = feedback_for_limit_multi(drive, max_torque=LIMITS, x0=X0, xhat0=XH0, poles=poles)
    s = rep.check.scale
    assert not rep.inside and rep.check.valid and s == pytest.approx(0.09195, rel=1e-3)
    assert rep.feedback == "placed at the given poles"
    _own_region(drive, rep, X0[None, :], FS, FV, [(-5, 5), (-10, 10)], samples=2000)
    near = feedback_for_limit_multi(drive, max_torque=LIMITS, x0=0.9 * s * X0, xhat0=0.9 * s * XH0,
                                    poles=poles)  # fmt: skip
    assert near.inside and near.check.scale == pytest.approx(1 / 0.9, rel=1e-6)
    far = feedback_for_limit_multi(drive, max_torque=LIMITS, x0=1.1 * s * X0, xhat0=1.1 * s * XH0,
                                   poles=poles)  # fmt: skip
    assert not far.inside
    box = feedback_for_limit_multi(drive, max_torque=LIMITS, x0=X0, x0_box=[0.05, 0.0, 0.05, 0.0],
                                   xhat0=XH0, poles=poles)  # fmt: skip
    assert len(box.x0_vertices) == 16 and box.check.scale <= s * (1 + 1e-3)


def test_issue22_item4_torque_from_rest_the_proven_peak_is_the_stiction(drive):
    """From rest (x0 = xhat0 = 0) the ellipsoid is the point 0: the proven peak of element i is its
    stiction Fs_i alone (0.12 and 0.6 N m, closed form), and every multiple of the start is certified."""
    N = place_multi(drive.plant, [-10.0, -12.0, -14.0, -16.0]).N
    rep = feedback_for_limit_multi(drive, max_torque=LIMITS, x0=np.zeros(4), xhat0=np.zeros(4), N=N)
    assert rep.inside and rep.check.start_level == 0.0 and rep.check.scale == np.inf
    assert rep.check.peak_bound == tuple(FS.tolist()) and rep.feedback == "given"


def test_issue22_item4_torque_viscous_compensation_rederived_and_simulated():
    """With viscous friction in both elements (Fv = 0.01 and 0.05 N m s/rad) the bound carries
    the compensation's |Fv_i| |z_i| (four sign pairs per element): re-derived here, and the
    simulated peak per element within it."""
    fr1 = FrictionModel.stribeck(Fs=0.12, Fc=0.09, vs=0.05, Fv=0.01)
    fr2 = FrictionModel.stribeck(Fs=0.6, Fc=0.4, vs=0.1, Fv=0.05)
    d = synthesize_multi(two_mass_drive(motor_friction=fr1, load_friction=fr2), decay_fraction=0.5)
    fv = np.array([0.01, 0.05])
    rep = feedback_for_limit_multi(d, max_torque=[[-4.0, 5.0], 10.0], x0=X0, xhat0=XH0)
    assert rep.inside and rep.limits == ((-4.0, 5.0), (-10.0, 10.0))
    _, sampled, attained, scales = _own_region(d, rep, X0[None, :], FS, fv, [(-4, 5), (-10, 10)])
    np.testing.assert_allclose(rep.check.peak_bound, attained, rtol=1e-9)
    assert np.all(sampled <= attained * (1 + 1e-12)) and min(scales) >= 1.0
    assert attained[0] <= 4.0 and attained[1] <= 10.0  # the asymmetric limit: the nearer side
    N = np.array(rep.N)
    sim = simulate_multi(d, N, x0=X0, xh0=XH0, t_end=2.0, dt=1e-4, record_every=1)
    assert np.all(np.max(np.abs(sim.u), axis=0) <= attained)
    z = sim.z
    w = sim.u - sim.xh @ N.T
    assert np.all(np.abs(w) <= (FS + fv * np.abs(z)) * (1 + 1e-9) + 1e-12)


def test_issue22_item4_torque_p1_through_the_new_function_agrees_with_the_p1_function(arm):
    """A p = 1 design through feedback_for_limit_multi against design_for_limit and torque_report
    (the p = 1 functions, not made p-general): the arm with lambda = -2.572, R = 20, a 5 N m limit,
    Fig. 4's start. Both bisect the same decay grid and r m^2 is the p = 1 tau, so N, the proven
    peak and the region agree to the solver's accuracy (the p = 1 LMI is posed in the plant's
    coordinates, the p-element one balanced; measured: 4e-3 on N, 1e-3 on the peak, 2e-5 on the
    region of a given N)."""
    from frictobs import synthesize
    from frictobs.analysis.torque import design_for_limit, limited_design, torque_report

    d1 = limited_design(synthesize(arm, lam=-2.572, max_pole_radius=20.0), 5.0)
    dm = synthesize_multi(MultiPlant.from_plant(arm, -2.572), max_pole_radius=20.0)
    assert np.array_equal(dm.L, d1.L) and dm.beta == d1.beta
    start = {"x0": [-1.57, 0.0], "xhat0": [-1.5, 0.0]}
    _, r1 = design_for_limit(d1, **start)
    rm = feedback_for_limit_multi(dm, max_torque=5.0, **start)
    np.testing.assert_allclose(np.ravel(rm.N), r1.N, rtol=1e-2)
    assert rm.check.peak_bound[0] == pytest.approx(r1.check.peak_bound, rel=1e-3)
    assert rm.feedback_decay == pytest.approx(r1.feedback_decay, rel=1e-2)
    g1 = torque_report(d1, **start)
    gm = feedback_for_limit_multi(dm, max_torque=(-5.0, 5.0), N=d1.N, **start)
    assert gm.check.scale == pytest.approx(g1.check.scale, rel=1e-4)
    assert gm.check.peak_bound[0] == pytest.approx(g1.check.peak_bound, rel=1e-4)


def test_issue22_item4_torque_bad_input_is_refused_with_the_parameter_named(drive):
    assert element_limits(3.0, 2) == ((-3.0, 3.0),) * 2
    assert element_limits([3.0, [-1.0, 2.0]], 2) == ((-3.0, 3.0), (-1.0, 2.0))
    assert element_limits([-1.0, 2.0], 1) == ((-1.0, 2.0),)
    for bad in ([1.0, 2.0, 3.0], -1.0, [1.0, "x"], [[1.0, 2.0], 3.0], None, True):
        with pytest.raises(InputError, match="max_torque"):
            element_limits(bad, 2)
    with pytest.raises(InputError, match="`x0` and `xhat0`"):
        feedback_for_limit_multi(drive, max_torque=5.0)
    with pytest.raises(InputError, match=r"max_torque.*\[2\].*0\.6"):
        feedback_for_limit_multi(drive, max_torque=[5.0, 0.5], x0=X0, xhat0=XH0)
    with pytest.raises(InputError, match="`poles` or `N`"):
        feedback_for_limit_multi(drive, max_torque=5.0, x0=X0, xhat0=XH0, poles=[-1, -2, -3, -4],
                                 N=np.zeros((2, 4)))  # fmt: skip
    with pytest.raises(ShapeError, match="`N`"):
        feedback_for_limit_multi(drive, max_torque=5.0, x0=X0, xhat0=XH0, N=np.zeros((1, 4)))
    with pytest.raises(InputError, match="not Hurwitz"):
        feedback_for_limit_multi(drive, max_torque=5.0, x0=X0, xhat0=XH0, N=np.zeros((2, 4)))
    with pytest.raises(InputError, match="MultiDesign"):
        feedback_for_limit_multi(object(), max_torque=5.0, x0=X0, xhat0=XH0)
    bare = MultiPlant(A=drive.plant.A, B=drive.plant.B, C=drive.plant.C, E=drive.plant.E,
                      lambdas=drive.plant.lambdas)  # fmt: skip
    from dataclasses import replace

    with pytest.raises(InputError, match="no friction models"):
        feedback_for_limit_multi(replace(drive, plant=bare), max_torque=5.0, x0=X0, xhat0=XH0)


# -- the command line ---------------------------------------------------------------------------------
def test_issue22_item4_torque_cli_chooses_N_and_refuses_a_start_outside_the_region(capsys):
    base = ["synthesize", "--plant", str(TWO_MASS), "--decay-fraction", "0.5", *START]
    code, out, err = run(capsys, *base, "--max-torque", "5", "10")
    assert code == 0, err
    assert (
        "torque-limit LMI: N = Y Q^-1" in out and "(chosen for the limit, " in out and " SDP solves)" in out
    )
    assert "proven peak torque per element from the start <= [" in out and "inside the limits" in out
    assert (
        "(unlimited default N: 20 1/s)" in out
        and "re-check   (numpy, independent of the solver): PASSED" in out
    )
    code, out, err = run(capsys, *base, "--max-torque", "5", "10", "--json")
    assert code == 0, err
    data = json.loads(out)
    t = data["torque"]
    assert data["status"] == "ok" and t["inside"] and t["feedback"] == "chosen for the limit"
    assert data["feedback"]["N"] == t["N"] and data["feedback"]["source"] == "torque-limit LMI"
    assert t["max_torque"] == [[-5.0, 5.0], [-10.0, 10.0]] and t["recheck"]["passed"]
    assert t["peak_torque_bound"][0] <= 5.0 and t["peak_torque_bound"][1] <= 10.0
    poles = ["--poles", "-10", "-12", "-14", "-16"]
    code, out, err = run(capsys, *base, "--max-torque", "5", "10", *poles)
    assert code == 1 and out == "" and len(err.strip().splitlines()) == 1
    assert "outside the certified no-saturation region" in err and "0.09" in err and "Traceback" not in err
    code, out, err = run(capsys, *base, "--max-torque", "5", "10", *poles, "--json")
    data = json.loads(out)
    assert code == 1 and data["status"] == "outside_region" and not data["torque"]["inside"]
    assert data["feedback"]["source"] == "pole placement"


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--max-torque", "5", "10", "3", *START], "--max-torque takes U (every element), 2 numbers"),
        (["--max-torque", "5"], "give `x0` and `xhat0`"),
        (
            ["--x0", "1", "0", "0", "0"],
            "--x0: the start of the no-saturation region, taken with --max-torque",
        ),
        (["--max-torque", "0.5", *START], "element(s) [2] does not exceed"),
    ],
)
def test_issue22_item4_torque_cli_bad_options_one_line(capsys, argv, needle):
    code, out, err = run(capsys, "synthesize", "--plant", str(TWO_MASS), *argv)
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1
    assert needle.replace("`x0`", "--x0").replace("`xhat0`", "--xhat0") in err
