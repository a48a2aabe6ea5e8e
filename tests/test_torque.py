"""The torque limit (issue 20, items 1 and 2): saturation everywhere, Theorem 1 under saturation,
and N chosen for the limit with a certified no-saturation region.

References share no code with the package: the saturation is ``numpy.clip``; the observer
envelope of eq. (15) is recomputed from the recorded x and xhat; the region's conditions are
re-derived here with numpy from Q, S and N (eigenvalues of the Lyapunov matrix, the supremum of
the torque over the ellipsoid sampled on its boundary, the start inside); the no-saturation claim
is checked against the simulated run.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from frictobs.analysis.torque import design_for_limit, limited_design, torque_report
from frictobs.controller.discrete import DiscreteController, discrete_controller
from frictobs.controller.saturation import saturate
from frictobs.errors import InfeasibleError, InputError
from frictobs.io.c_header import c_header
from frictobs.model.friction import FrictionModel, StribeckBranch
from frictobs.model.plant import Plant, load_plant
from frictobs.simulation import Recording, Sampling, simulate_design

from .c_runner import compile_and_run
from .cli_runner import run
from .sim_designs import arm_design

RATE = 5000.0
EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


@pytest.fixture(scope="module")
def table2(arm):
    """Table II's gains (k = 98, L = [100, 80], N = [-8, -0.9]), certified by hand (no solver)."""
    return arm_design(arm, 98.0, (100.0, 80.0))


def servo() -> Plant:
    """A small servo: J = 4e-4 kg m^2, Stribeck friction of a few mN m, a 0.3 N m drive."""
    J = 4e-4
    br = StribeckBranch(Fs=0.012, Fc=0.008, vs=0.05, delta=2.0, Fv=0.0)
    return Plant(A=[[0.0, 1.0], [0.0, -1e-4 / J]], B=[[0.0], [1.0 / J]], C=[[1.0, 0.0]], E=[[0.0, 1.0]],
                 friction=FrictionModel(br, br), name="small servo", max_torque=0.3)  # fmt: skip


# -- item 1: the limit in the plant --------------------------------------------------------------
def test_issue20_item1_max_torque_is_validated_and_named(arm):
    assert arm.with_max_torque(5).max_torque == (-5.0, 5.0)
    assert arm.with_max_torque([-2, 3]).max_torque == (-2.0, 3.0)
    for bad in (0.0, -1.0, [1.0, 2.0], [-1.0, -0.5], float("nan"), float("inf"), "5", [1, 2, 3], True):
        with pytest.raises(InputError, match="max_torque"):
            arm.with_max_torque(bad)
    # not above the compensation's largest torque (max(Fs+, Fs-) = 0.57 N m for Table I)
    with pytest.raises(InputError, match=r"max_torque.*0\.57"):
        arm.with_max_torque(0.5)


def test_issue20_item1_plant_file_round_trip_and_bad_value(arm, tmp_path):
    p = tmp_path / "arm.toml"
    p.write_text(arm.with_max_torque([-4, 6]).to_toml())
    assert "max_torque = [-4.0, 6.0]" in p.read_text()
    assert load_plant(p).max_torque == (-4.0, 6.0)
    p.write_text("max_torque = -3.0\n" + arm.to_toml())
    with pytest.raises(InputError, match=r"arm\.toml.*max_torque"):
        load_plant(p)


def test_issue20_item1_saturate_is_numpy_clip():
    rng = np.random.default_rng(3)
    u = np.concatenate([rng.normal(0, 10, 1000), [np.inf, -np.inf, 0.0, 3.0, -2.0]])
    got = np.array([saturate(float(v), -2.0, 3.0) for v in u])
    assert np.array_equal(got, np.clip(u, -2.0, 3.0))
    assert np.isnan(saturate(float("nan"), -2.0, 3.0))
    assert saturate(1e300, -np.inf, np.inf) == 1e300  # no limit: the demand itself


@pytest.mark.parametrize("scheme", ["zoh", "implicit"])
def test_issue20_item1_kernel_step_and_c_header_agree_bit_for_bit_on_a_saturating_run(arm, table2, scheme,
                                                                                       tmp_path):  # fmt: skip
    d = limited_design(table2, 2.0)
    r = simulate_design(d, sampling=Sampling(rate=RATE, quantize=20000, scheme=scheme), T=2.0,
                        x0=[-3.0, 0.0], xhat0=[-2.9, 0.0])  # fmt: skip
    m = r.metrics
    assert m.time_saturated > 0.2 and m.peak_torque == 2.0 and m.peak_torque_demanded > 10.0
    saturated = np.abs(r.u) == 2.0
    assert saturated.sum() > 1000
    ctl = discrete_controller(d, RATE, xh0=[-2.9, 0.0], scheme=scheme)
    ys = r.y_meas[:, 0]
    u_py = ctl.run(ys)
    assert np.array_equal(u_py[:-1], r.u[:-1])  # the kernel's applied torque, bit for bit
    again = DiscreteController.from_dict(json.loads(json.dumps(ctl.to_dict())))
    assert np.array_equal(again.run(ys), u_py)
    main = (
        '#include <stdio.h>\n#include "ctl.h"\n'
        "int main(void)\n{\n    frictobs_state s;\n    double y;\n    frictobs_reset(&s);\n"
        '    while (scanf("%lf", &y) == 1) printf("%.17g\\n", frictobs_step(&s, y));\n    return 0;\n}\n'
    )
    feed = "\n".join(f"{v:.17g}" for v in ys) + "\n"
    u_c = compile_and_run(tmp_path, c_header(ctl), main, feed, extra=("-ffp-contract=off",))
    assert np.array_equal(u_c, u_py)


def test_issue20_item1_unlimited_header_is_unchanged_by_the_limit_code(table2):
    h = c_header(discrete_controller(table2, RATE))
    assert "FROBS_U_HI" not in h and "FROBS_GAMB" not in h and "ud = u;" not in h


def test_issue20_item1_controller_system_saturates_and_feeds_the_observer_the_applied_torque(table2):
    pytest.importorskip("control")
    d = limited_design(table2, 1.0)
    sys_ = d.controller_system(rate=RATE, scheme="zoh")  # the implicit one: tests/test_implicit.py
    ctl = discrete_controller(d, RATE, scheme="zoh")
    ys = np.concatenate([np.full(200, -1.0), np.linspace(-1.0, 0.0, 300)])
    xh = np.zeros(2)
    u_sys = []
    for y in ys:
        u_sys.append(float(sys_._out(0.0, xh, np.array([y]))[0]))
        xh = sys_._rhs(0.0, xh, np.array([y]))
    u_sys = np.array(u_sys)
    assert np.max(np.abs(u_sys)) == 1.0 and np.sum(np.abs(u_sys) == 1.0) > 50
    assert np.array_equal(u_sys, ctl.run(ys))


def test_issue20_item1_theorem1_envelope_holds_while_the_drive_saturates_for_seconds(table2):
    """Continuous time, exact model: the observer error stays inside alpha |e0| exp(-beta t) of
    eq. (15) through a run that saturates for more than a second."""
    d = limited_design(table2, 1.0)
    x0, xh0 = np.array([-8.0, 0.0]), np.array([-7.5, 3.0])
    r = simulate_design(d, x0=x0, xhat0=xh0, T=4.0, recording=Recording(max_samples=4001))
    m = r.metrics
    assert m.time_saturated > 1.0, m.time_saturated
    assert m.envelope_ratio is not None and m.envelope_ok  # the kernel's check
    e = np.linalg.norm(r.x - r.xhat, axis=1)  # recomputed here from the recorded states
    bound = d.alpha * np.linalg.norm(x0 - xh0) * np.exp(-d.beta * r.t)
    assert np.all(e <= bound * (1 + 1e-9) + 1e-12)
    sat = np.abs(r.u) == 1.0
    assert np.all(e[sat] <= bound[sat])  # inside also while saturated
    assert "SATURATED for" in m.summary()


# -- item 2: the region and N for the limit --------------------------------------------------------
def _independent_region_check(d, rep, vertices):
    """Re-derive the region from (N, Q, S) with code of this file only."""
    p = d.plant
    N = np.array(rep.N).reshape(1, 2)
    Q, S = np.array(rep.Q), np.array(rep.S)
    lam = d.lam
    H = p.E - d.k.reshape(1, -1) @ p.C
    M = p.A - d.L @ p.C - lam * p.B @ H
    assert np.all(np.linalg.eigvalsh(Q) > 0) and np.all(np.linalg.eigvalsh(S) > 0)
    SB = (S @ p.B).ravel()
    assert np.allclose(SB / np.linalg.norm(SB), H.ravel() / np.linalg.norm(H), rtol=0, atol=1e-9)
    Acl = p.A + p.B @ N
    D = np.block([[Acl @ Q + Q @ Acl.T, d.L @ p.C], [(d.L @ p.C).T, S @ M + M.T @ S]])
    assert np.max(np.linalg.eigvalsh(D)) <= 1e-9 * np.max(np.abs(D))
    xh0 = np.array(rep.xhat0)
    r0 = xh0 @ np.linalg.inv(Q) @ xh0 + max((v - xh0) @ S @ (v - xh0) for v in vertices)
    # sup over {V <= r0} of |N xh| + Fs + |Fv| |E xh + k C e|, sampled on the boundary
    W = np.block([[Q, np.zeros((2, 2))], [np.zeros((2, 2)), np.linalg.inv(S)]])
    Lw = np.linalg.cholesky(W)
    th = np.random.default_rng(0).normal(size=(4, 20000))
    z = Lw @ (th / np.linalg.norm(th, axis=0)) * np.sqrt(r0)
    fr = p.friction
    fs, fv = max(fr.static_limits), max(abs(fr.positive.Fv), abs(fr.negative.Fv))
    u_max = np.abs(N @ z[:2]) + fs + fv * np.abs(p.E @ z[:2] + (d.k @ p.C) @ z[2:])
    return r0, float(u_max.max())


def test_issue20_item2_region_of_the_designs_N_rechecked_and_the_simulated_peak_below_it(table2):
    d = limited_design(table2, 20.0)
    rep = torque_report(d, x0=[-1.57, 0.0], xhat0=[-1.57, 0.0])
    assert rep.check.passed and rep.inside
    r0, sampled = _independent_region_check(d, rep, np.array([[-1.57, 0.0]]))
    assert abs(r0 - rep.check.start_level) <= 1e-9 * r0
    assert sampled <= rep.check.peak_bound * (1 + 1e-9)  # the bound covers the ellipsoid
    # |N xh0| + Fs is a lower bound of any bound (the start is in the set): 8 * 1.57 + 0.57
    assert rep.check.peak_bound >= 8 * 1.57 + 0.57
    sim = simulate_design(d, x0=[-1.57, 0.0], xhat0=[-1.57, 0.0], T=3.0)
    assert sim.metrics.time_saturated == 0.0
    assert sim.metrics.peak_torque <= rep.check.peak_bound <= 20.0


def test_issue20_item2_arm_N_chosen_for_the_limit_inside_and_outside(table2):
    d0 = limited_design(table2, 5.0)
    d, rep = design_for_limit(d0, x0=[-1.57, 0.0], xhat0=[-1.5, 0.0])
    assert rep.inside and rep.check.peak_bound <= 5.0 and rep.feedback == "chosen for the limit"
    _independent_region_check(d, rep, np.array([[-1.57, 0.0]]))
    assert d.recheck().passed
    assert rep.feedback_decay < rep.unlimited_decay  # the speed given up for the limit
    inside = simulate_design(d, x0=[-1.57, 0.0], xhat0=[-1.5, 0.0], T=5.0)
    assert inside.metrics.time_saturated == 0.0
    assert inside.metrics.peak_torque <= rep.check.peak_bound <= 5.0
    # a start 4 times farther: outside the region, saturates, and the envelope still holds
    far = simulate_design(limited_design(d, 1.0), x0=[-6.28, 0.0], xhat0=[-6.0, 0.0], T=5.0)
    assert far.metrics.time_saturated > 0.0 and far.metrics.envelope_ok
    assert torque_report(limited_design(d, 1.0), x0=[-6.28, 0.0], xhat0=[-6.0, 0.0]).inside is False


def test_issue20_item2_small_servo_inside_and_outside():
    from frictobs import synthesize

    plant = servo()
    d0 = synthesize(plant, max_pole_radius=200.0, max_k=1000.0)
    d, rep = design_for_limit(d0, x0=[0.5, 0.0], xhat0=[0.5, 0.0])
    assert rep.inside and rep.check.peak_bound <= 0.3
    _independent_region_check(d, rep, np.array([[0.5, 0.0]]))
    sim = simulate_design(d, x0=[0.5, 0.0], xhat0=[0.5, 0.0], T=3.0)
    assert sim.metrics.time_saturated == 0.0 and sim.metrics.peak_torque <= 0.3
    out = simulate_design(d, x0=[5.0, 0.0], xhat0=[4.9, 0.0], T=3.0)
    assert out.metrics.time_saturated > 0.0 and out.metrics.peak_torque == 0.3 and out.metrics.envelope_ok
    assert not torque_report(d, x0=[5.0, 0.0], xhat0=[4.9, 0.0]).inside


def test_issue20_item2_no_N_found_for_the_limit_is_infeasible_and_says_it_is_not_a_proof(table2):
    # the invariant-ellipsoid LMI is a sufficient condition: its infeasibility proves nothing about N
    with pytest.raises(InfeasibleError, match="max_torque") as info:
        design_for_limit(limited_design(table2, 1.0), x0=[-10.0, 0.0], xhat0=[-9.0, 0.0])
    text = str(info.value)
    assert "not a proof that no N exists" in text and "no feedback gain was found" in text


def test_issue20_item2_cli_refuses_a_start_outside_the_region_of_given_poles(capsys, tmp_path):
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572", "--no-knee", "--max-torque", "5",
                         "--poles", "-24", "-20")  # fmt: skip
    assert code == 1 and "outside the certified no-saturation region" in err and "Traceback" not in err
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572", "--no-knee", "--max-torque", "5",
                         "--max-pole-radius", "20", "--json")  # fmt: skip
    assert code == 0, err
    data = json.loads(out)
    assert data["plant"]["max_torque"] == [-5.0, 5.0]
    t = data["torque"]
    assert t["inside"] and t["peak_torque_bound"] <= 5.0 and t["feedback"] == "chosen for the limit"
    assert data["N"] == [t["N"]]
    code, out, err = run(capsys, "synthesize", "--max-torque", "1", "2", "3")
    assert code == 2 and "--max-torque takes U or LO HI" in err


def test_issue20_item2_noise_limited_default_poles_follow_the_radius_used(arm):
    from frictobs.analysis.noise_limit import synthesize_noise_limited

    r = synthesize_noise_limited(arm, lam=-2.572, max_noise_gain=150, max_pole_radius=1000)
    d = r.design
    R = d.limits.max_pole_radius
    assert R < 1000
    poles = np.sort(np.linalg.eigvals(d.plant.A + d.plant.B @ d.N).real)
    assert np.allclose(poles, -R / 5 * np.array([1.2, 1.0]), rtol=1e-6)


def test_issue20_item2_synthesize_knee_respects_the_limit_and_its_flags_reproduce_it(capsys):
    """Under --max-torque the knee is named with N chosen for the limit (its flags carry the limit
    and no --poles); re-synthesised from those flags, its simulated peak torque from the start
    stays below the limit, and its observer (beta, gamma) is the knee's."""
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572", "--max-torque", "5", "--json")
    assert code == 0, err
    knee = json.loads(out)["knee"]
    flags = knee["synthesize_flags"].split()
    assert "--poles" not in flags and flags[flags.index("--max-torque") + 1 :][:2] == ["-5", "5"]
    assert knee["torque"]["inside"] and knee["torque"]["peak_torque_bound"] <= 5.0
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572", "--no-knee", "--json", *flags)
    assert code == 0, err
    again = json.loads(out)
    assert abs(again["beta"] - knee["beta"]) <= 1e-3 * knee["beta"]
    from frictobs.synthesis.design import Design

    d = Design.from_dict(again)
    assert d.recheck().passed
    sim = simulate_design(d, x0=[-1.57, 0.0], xhat0=[-1.5, 0.0], T=5.0).metrics
    assert sim.time_saturated == 0.0 and sim.peak_torque_demanded <= 5.0


def test_issue20_item2_a_small_start_with_no_observer_error_gets_a_rechecked_N():
    """The linear stage of the examples (600 N drive) from -0.01 m with the observer on the
    plant (e(0) = 0): the bisection on the decay rate counts a rate only when numpy re-derives
    its certificate, so the chosen N is certified (it was refused as failing its re-check);
    the region is re-derived here and the simulated force stays below the bound."""
    from frictobs import synthesize

    plant = load_plant(str(EXAMPLES / "linear_axis.toml"))
    start = {"x0": [-0.01, 0.0], "xhat0": [-0.01, 0.0]}
    d, rep = design_for_limit(synthesize(plant, max_pole_radius=100.0), **start)
    assert rep.inside and rep.check.peak_bound <= 600.0 and rep.feedback == "chosen for the limit"
    _independent_region_check(d, rep, np.array([start["x0"]]))
    sim = simulate_design(d, **start, T=2.0).metrics
    assert sim.time_saturated == 0.0 and sim.peak_torque_demanded <= rep.check.peak_bound
