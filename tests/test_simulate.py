"""Set-valued closed-loop simulation (eq. 9-12): Fig. 4, closed forms, convergence, envelope."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.linalg as sla
from scipy.optimize import minimize_scalar

from frictobs import FrictionModel, Plant, StribeckBranch, rotating_arm
from frictobs.certificate import Certificate, observer_matrices
from frictobs.design import Design
from frictobs.errors import InputError, PlantFileError, ShapeError, StructureError
from frictobs.simulate import (
    FIG4_X0,
    FIG4_XHAT0,
    NOMINAL_K,
    NOMINAL_L,
    NOMINAL_N,
    fig4,
    perturbed_frictions,
    simulate,
    simulate_batch,
    simulate_design,
)

J = 0.026


def scaled(model: FrictionModel, factor: float) -> FrictionModel:
    """Fs and Fc of both branches times ``factor`` (over- or under-compensation)."""

    def sb(b: StribeckBranch) -> StribeckBranch:
        return StribeckBranch(
            Fs=b.Fs * factor, Fc=b.Fc * factor, vs=b.vs, delta=b.delta, Fv=b.Fv, form=b.form
        )

    return FrictionModel(sb(model.positive), sb(model.negative))


def arm_design(arm: Plant, k: float, L, N=NOMINAL_N, fraction: float = 0.98) -> Design:
    """A certified arm design built by hand: B'P = H fixes P up to p11 (p12 = -k J, p22 = J);
    the decay rate is the best generalised eigenvalue over p11 (no SDP solver involved)."""
    lam = arm.sector_constant
    L = np.asarray(L, float).reshape(2, 1)
    kv = np.array([k], float)
    M, _ = observer_matrices(arm.A, arm.B, arm.C, arm.E, lam, L, kv)

    def P_of(p11: float) -> np.ndarray:
        return np.array([[p11, -k * J], [-k * J, J]])

    def beta_of(p11: float) -> float:
        P = P_of(p11)
        if np.linalg.eigvalsh(P)[0] <= 0:
            return -np.inf
        return float(sla.eigh(-(P @ M + M.T @ P), 2 * P, eigvals_only=True)[0])

    lo = k * k * J * (1 + 1e-9)
    res = minimize_scalar(lambda t: -beta_of(lo * np.exp(t)), bounds=(0.0, 20.0), method="bounded")
    p11 = lo * np.exp(res.x)
    best = beta_of(p11)
    cert = Certificate(P=P_of(p11), beta=fraction * best)
    design = Design(
        plant=arm, lam=lam, L=L, k=kv, N=np.asarray(N, float).reshape(1, 2), certificate=cert, beta_sup=best
    )
    report = design.verify()
    assert report.passed, report.failures
    return design


# -- the paper's Fig. 4 experiment ------------------------------------------------------------
def test_fig4_with_compensation_reaches_the_setpoint():
    r = fig4()
    m = r.metrics
    assert abs(r.x[-1, 0]) < 1e-4  # the requirement; in fact rounding level:
    assert m.steady_state_error < 1e-12
    assert not m.limit_cycle and not m.diverged
    assert m.newton_failures == 0 and m.newton_max_iterations <= 5
    assert 0.3 < m.settling_time < 0.5  # 2 % band of 1.57 rad
    # initial torque: N xh0 + compensation at v_hat = k (y0 - xh1(0)) = -6.86 rad/s
    g_minus = rotating_arm().friction.negative.magnitude(98 * 0.07)
    assert m.peak_torque == pytest.approx(12.0 - g_minus, rel=1e-12)


def test_fig4_without_compensation_sticks_with_a_large_error():
    arm = rotating_arm()
    r = fig4(compensation=False)
    m = r.metrics
    assert m.steady_state_error == pytest.approx(0.36248, abs=2e-5)  # hardware: > 0.29 rad
    assert m.at_rest and m.rest_time == pytest.approx(0.302, abs=1e-3)
    assert m.transitions == 2 and not m.limit_cycle  # breakaway at t = 0, stick at 0.302 s
    stuck = r.t > 1.0
    assert np.all(r.mode[stuck] == 0) and np.all(r.velocity[stuck] == 0.0)  # exactly at rest
    assert np.ptp(r.x[stuck, 0]) == 0.0
    # at rest the friction is the stiction force that balances the input, inside [-Fs-, Fs+]
    lo, hi = arm.friction.static_limits
    assert np.all((r.friction[stuck] >= -lo) & (r.friction[stuck] <= hi))
    np.testing.assert_allclose(r.friction[stuck][:-1], r.u[stuck][:-1], rtol=0, atol=2e-3)
    # at the stuck equilibrium the observer (12) sees y = x1 constant: u = N xh* with
    # xh* = -(A + B N - L C)^-1 L y, and sticking needs |u| <= Fs
    Ao = arm.A + arm.B @ np.atleast_2d(NOMINAL_N) - np.reshape(NOMINAL_L, (2, 1)) @ arm.C
    xs = -np.linalg.solve(Ao, np.reshape(NOMINAL_L, (2, 1)) * r.x[-1, 0]).ravel()
    np.testing.assert_allclose(r.xhat[-1], xs, rtol=1e-6)
    assert abs(np.dot(NOMINAL_N, xs)) <= hi


def test_step_convergence_without_compensation():
    """First-order convergence of the stuck position as the step shrinks."""
    dts = [2e-4, 1e-4, 5e-5, 2.5e-5]
    ess = [fig4(compensation=False, dt=dt, record_every=10_000).metrics.steady_state_error for dt in dts]
    diffs = np.diff(ess)
    assert np.all(diffs > 0)  # monotone in the step
    ratios = diffs[:-1] / diffs[1:]
    assert np.all((ratios > 1.5) & (ratios < 2.6)), (ess, ratios)  # order 1
    limit = ess[-1] + diffs[-1] / (ratios[-1] - 1.0)  # sum of the remaining geometric corrections
    assert limit == pytest.approx(0.362494, abs=3e-6)
    assert abs(ess[1] - limit) < 2e-5  # the default step is within 2e-5 rad


def test_sampled_data_5khz_with_encoder_quantisation():
    cont = fig4()
    samp = fig4(rate=5000)
    quant = fig4(rate=5000, quantize=2e4)
    q = quant.setup.quantum
    assert q == pytest.approx(2 * math.pi / 2e4)
    assert samp.setup.substeps == 2 and samp.setup.dt == pytest.approx(1e-4)
    assert cont.metrics.steady_state_error < 1e-12 and samp.metrics.steady_state_error < 1e-12
    # with whole counts the arm stops on a count boundary: half a count from the set-point
    assert quant.metrics.steady_state_error == pytest.approx(q / 2, abs=1e-4 * q)
    assert quant.metrics.steady_state_error < 1e-3  # the paper's hardware figure
    assert not quant.metrics.limit_cycle
    # the measurement the controller used is on the count grid
    r_no = fig4(rate=5000, quantize=2e4, compensation=False)
    assert r_no.metrics.steady_state_error == pytest.approx(0.3593, abs=5e-4)
    assert abs(r_no.metrics.steady_state_error - fig4(compensation=False).metrics.steady_state_error) < 5e-3


def test_gear_ratio_scales_the_quantum_and_noise_is_seeded():
    a = fig4(rate=5000, quantize=2e4, gear_ratio=10, T=0.5)
    assert a.setup.quantum == pytest.approx(2 * math.pi / 2e5)
    n1 = fig4(rate=5000, noise=1e-4, seed=3, T=0.5)
    n2 = fig4(rate=5000, noise=1e-4, seed=3, T=0.5)
    n3 = fig4(rate=5000, noise=1e-4, seed=4, T=0.5)
    np.testing.assert_array_equal(n1.x, n2.x)
    assert not np.array_equal(n1.x, n3.x)


# -- closed forms ------------------------------------------------------------------------------
@pytest.mark.parametrize("b", [0.0, 0.05])
def test_coulomb_slide_to_rest_matches_the_closed_form(b):
    """J v' = -Fc sign(v) - b v from v0 > 0: stop time and stop position in closed form."""
    Fc, v0 = 0.4, 3.0
    plant = Plant(
        A=[[0, 1], [0, -b / J]], B=[[0], [1 / J]], C=[[1, 0]], E=[[0, 1]],
        friction=FrictionModel.coulomb(Fc), name="Coulomb block",
    )  # fmt: skip
    if b == 0:
        t_stop = J * v0 / Fc
        x_stop = J * v0**2 / (2 * Fc)
    else:
        t_stop = J / b * math.log(1 + b * v0 / Fc)
        x_stop = J / b * (v0 + Fc / b) * (1 - math.exp(-b * t_stop / J)) - Fc / b * t_stop
    for dt in (1e-3, 1e-4):
        r = simulate(
            plant, L=[10, 10], k=[5.0], N=[0, 0], x0=[0, v0], xhat0=[0, 0], T=1.0, dt=dt,
            compensation=False,
        )  # fmt: skip
        m = r.metrics
        assert m.at_rest and m.stick_events == 1 and m.slip_events == 0
        assert m.rest_time == pytest.approx(t_stop, abs=1.01 * dt)  # within one step
        # sliding with constant Coulomb force is integrated exactly; only the last step errs
        assert abs(r.x[-1, 0] - x_stop) < v0 * dt**2
        assert np.all(r.x[r.t > t_stop + dt, 1] == 0.0)


def test_frictionless_loop_equals_the_matrix_exponential():
    """With F = 0 the scheme is exact: z(t) = exp(A_cl t) z0, continuous and sampled."""
    arm = rotating_arm()
    plant = Plant(A=arm.A, B=arm.B, C=arm.C, E=arm.E, friction=FrictionModel.coulomb(0.0))
    L = np.reshape(NOMINAL_L, (2, 1))
    N = np.atleast_2d(NOMINAL_N)
    A, B, C = plant.A, plant.B, plant.C
    z0 = np.array([*FIG4_X0, *FIG4_XHAT0])
    r = simulate(plant, L=L, k=NOMINAL_K, N=N, x0=FIG4_X0, xhat0=FIG4_XHAT0, T=2.0, dt=3e-4)
    Acl = np.block([[A, B @ N], [L @ C, A + B @ N - L @ C]])
    for i in (1, 500, r.t.size - 1):
        z = sla.expm(Acl * r.t[i]) @ z0
        np.testing.assert_allclose(np.concatenate([r.x[i], r.xhat[i]]), z, rtol=1e-10, atol=1e-12)
    # sampled data with 3 substeps per sample: the discrete closed loop over one period
    rate = 1000.0
    Ts = 1 / rate
    s = simulate(plant, L=L, k=NOMINAL_K, N=N, x0=FIG4_X0, xhat0=FIG4_XHAT0, T=0.5, rate=rate, dt=Ts / 3)
    assert s.setup.substeps == 3
    aug = sla.expm(np.block([[A, B], [np.zeros((1, 3))]]) * Ts)
    Phi, Gam = aug[:2, :2], aug[:2, 2:]
    Ao = A + B @ N - L @ C
    aug_o = sla.expm(np.block([[Ao, L], [np.zeros((1, 3))]]) * Ts)
    Ad = np.block([[Phi, Gam @ N], [aug_o[:2, 2:] @ C, aug_o[:2, :2]]])
    z = z0.copy()
    for i in range(s.t.size):
        np.testing.assert_allclose(np.concatenate([s.x[i], s.xhat[i]]), z, rtol=1e-9, atol=1e-12)
        z = Ad @ z


# -- numerics of the friction step -------------------------------------------------------------
def test_explicit_friction_step_produces_a_spurious_limit_cycle():
    """Forward Euler with sign(0) = 0 at 5 kHz oscillates around the set-point; the implicit
    step at the same step does not (the exact solution converges, Theorems 1 and 2)."""
    ex = fig4(friction_step="explicit", dt=2e-4, T=30.0).metrics
    im = fig4(dt=2e-4, T=30.0).metrics
    assert ex.limit_cycle and ex.oscillation_amplitude > 1e-3 and ex.reversals_in_window > 10
    assert not im.limit_cycle and im.steady_state_error < 1e-12 and im.oscillation_amplitude < 1e-12


def test_step_too_large_for_a_unique_implicit_step_is_refused():
    # 1 + gam lambda+ <= 0 once h > J / 2.57 ~ 1e-2 s
    with pytest.raises(InputError, match="not unique"):
        fig4(dt=0.02, T=1.0)


@pytest.mark.parametrize("form,delta", [("rational", 1.0), ("exp", 2.0), ("rational", 3.0)])
def test_other_stribeck_forms_converge_without_newton_failures(form, delta):
    branch = StribeckBranch(Fs=0.57, Fc=0.39, vs=0.07, delta=delta, form=form)
    arm = rotating_arm()
    plant = Plant(A=arm.A, B=arm.B, C=arm.C, E=arm.E, friction=FrictionModel(branch))
    r = simulate(plant, L=NOMINAL_L, k=NOMINAL_K, N=NOMINAL_N, x0=FIG4_X0, xhat0=FIG4_XHAT0, T=5.0)
    assert r.metrics.newton_failures == 0
    assert r.metrics.steady_state_error < 1e-6


def test_numba_and_python_backends_agree():
    pytest.importorskip("numba")
    for kw in ({"T": 0.3}, {"T": 0.3, "rate": 5000, "quantize": 2e4, "noise": 2e-4, "seed": 1}):
        a = fig4(backend="numba", **kw)
        b = fig4(backend="python", **kw)
        assert a.setup.backend == "numba" and b.setup.backend == "python"
        for name in ("x", "xhat", "u", "friction", "v_hat"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-12, atol=1e-12)
        np.testing.assert_array_equal(a.mode, b.mode)
        assert a.metrics.transitions == b.metrics.transitions


# -- metrics -------------------------------------------------------------------------------------
def test_metrics_agree_with_the_recorded_series():
    r = fig4(T=3.0)
    m = r.metrics
    u = r.u[:-1]
    assert m.peak_torque == pytest.approx(np.abs(u).max(), rel=1e-15)
    assert m.rms_torque == pytest.approx(np.sqrt(np.mean(u**2)), rel=1e-12)
    stuck = np.concatenate([[True], r.mode[:-1] == 0])  # the arm starts at rest
    assert m.transitions == int(np.sum(stuck[1:] != stuck[:-1]))
    assert m.steady_state_error == abs(r.y[-1, 0])
    assert m.final_window_error == pytest.approx(np.abs(r.y[r.t >= 3.0 - m.window, 0]).max())
    json.dumps(r.to_dict())  # plain JSON
    text = r.csv_text().splitlines()
    assert text[0] == "t,x1,x2,xhat1,xhat2,y1,u,friction,v_hat,mode" and len(text) == r.t.size + 1


def test_at_rest_is_the_stick_mode_and_a_sliding_plant_reports_its_velocity():
    """at_rest means the stick mode at T (v = 0 exactly); a plant still sliding reports its
    velocity. Exact compensation with N = 0 and an exact estimate cancels the friction (eq. 11):
    the arm coasts on the viscous term of A alone, v(t) = v0 exp(-a t) with a = Fv / J, and never
    sticks; the step is exact for it but for rounding."""
    arm = rotating_arm()
    a, T = -arm.A[1, 1], 2.0
    for v0 in (-0.5, 2.0):
        r = simulate(arm, L=NOMINAL_L, k=NOMINAL_K, N=[0, 0], x0=[0, v0], xhat0=[0, v0], T=T)
        m = r.metrics
        assert not m.at_rest and m.rest_time is None and m.transitions == 0
        assert m.final_velocity == pytest.approx(v0 * math.exp(-a * T), abs=1e-10 * abs(v0))  # 2.3e-3 v0
        assert r.x[-1, 0] == pytest.approx(v0 / a * (1 - math.exp(-a * T)), rel=1e-10)
        assert f"no, sliding at T with velocity {m.final_velocity:+.3e} rad/s" in m.summary()
    # Fig. 4 with compensation reaches the set-point the same way, sliding; by T the arm is at
    # the set-point to rounding, and the compensation for a v_hat of either sign is +-Fs, the
    # stiction limit, so rounding decides whether it is stuck or slides at ~1e-16 rad/s
    r = fig4()
    m = r.metrics
    assert m.final_velocity == r.velocity[-1] and np.sign(m.final_velocity) == r.mode[-1]
    assert m.at_rest == (r.mode[-1] == 0) and abs(m.final_velocity) < 1e-14
    assert abs(r.x[-1, 0]) < 1e-14
    lo, hi = arm.friction.static_limits
    late = r.u[r.t > 5.0]
    assert np.all((np.abs(late - hi) < 1e-12) | (np.abs(late + lo) < 1e-12))
    # without compensation the arm sticks for good: v = 0 to the last bit
    m = fig4(compensation=False).metrics
    assert m.at_rest and m.final_velocity == 0.0 and "yes, stuck since t = 0.3021 s" in m.summary()


def test_under_and_over_compensation():
    """Under-compensation leaves a stuck error that grows with the deficit; over-compensation
    makes the arm hunt: a limit cycle whose amplitude and period do not depend on the step."""
    arm = rotating_arm()
    errors = [fig4(compensator=scaled(arm.friction, f)).metrics for f in (0.8, 0.9, 0.95)]
    ess = [m.steady_state_error for m in errors]
    assert all(m.at_rest and not m.limit_cycle for m in errors)
    assert ess[0] > ess[1] > ess[2] > 1e-2
    assert ess[0] < fig4(compensation=False).metrics.steady_state_error
    over = [
        fig4(compensator=scaled(arm.friction, 1.2), T=60.0, window=30.0, dt=dt, record_every=100).metrics
        for dt in (1e-4, 5e-5)
    ]
    for m in over:
        assert m.limit_cycle and not m.at_rest
    assert over[0].oscillation_amplitude == pytest.approx(0.214, abs=2e-3)
    assert over[0].oscillation_amplitude == pytest.approx(over[1].oscillation_amplitude, rel=1e-3)
    assert over[0].oscillation_period == pytest.approx(over[1].oscillation_period, rel=1e-3)


# -- the eq. (15) envelope along trajectories ----------------------------------------------------
def _initial_conditions(seed: int, count: int):
    rng = np.random.default_rng(seed)
    yield FIG4_X0, FIG4_XHAT0
    for _ in range(count):
        yield rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2)


@pytest.mark.parametrize("k,L", [(98.0, (100.0, 80.0)), (150.0, (200.0, 5000.0)), (300.0, (400.0, 30000.0))])
def test_observer_error_stays_in_the_envelope_hand_certified(k, L):
    arm = rotating_arm()
    design = arm_design(arm, k, L)
    for x0, xh0 in _initial_conditions(7, 3):
        m = simulate_design(design, x0=x0, xhat0=xh0, T=3.0, record_every=50).metrics
        assert m.alpha == design.alpha and m.beta == design.beta
        assert m.envelope_ok and m.envelope_ratio <= 1.0, (x0, xh0, m.envelope_ratio)


def test_observer_error_stays_in_the_envelope_synthesized():
    synthesis = pytest.importorskip("frictobs.synthesis")
    arm = rotating_arm()
    for radius, fraction in ((20.0, 1.0), (100.0, 1.0), (400.0, 1.0), (1000.0, 0.9)):
        design = synthesis.synthesize(arm, max_pole_radius=radius, max_k=1e4, decay_fraction=fraction)
        assert design.verify().passed
        for x0, xh0 in _initial_conditions(int(radius), 2):
            m = simulate_design(design, x0=x0, xhat0=xh0, T=2.0, record_every=50).metrics
            assert m.envelope_ok, (radius, x0, xh0, m.envelope_ratio)


def test_simulate_design_needs_n_and_matching_sizes():
    arm = rotating_arm()
    d = arm_design(arm, 98.0, (100.0, 80.0))
    bare = Design(plant=arm, lam=d.lam, L=d.L, k=d.k, N=None, certificate=d.certificate)
    with pytest.raises(InputError, match="no feedback gain N"):
        simulate_design(bare)
    assert simulate_design(bare, N=NOMINAL_N, T=0.2, x0=FIG4_X0).metrics.envelope_ok
    other = Plant(A=np.eye(3) * -1 + np.eye(3, k=1), B=[[0], [0], [1]], C=[[1, 0, 0]], E=[[0, 0, 1]],
                  friction=arm.friction)  # fmt: skip
    with pytest.raises(InputError, match="n = 3"):
        simulate_design(d, plant=other)


# -- batch ---------------------------------------------------------------------------------------
def test_batch_equals_single_runs():
    arm = rotating_arm()
    members = perturbed_frictions(arm.friction, 5, spread=0.2, seed=11)
    assert members == perturbed_frictions(arm.friction, 5, spread=0.2, seed=11)
    kw = {"L": NOMINAL_L, "k": NOMINAL_K, "N": NOMINAL_N, "x0": FIG4_X0, "xhat0": FIG4_XHAT0, "T": 2.0}
    batch = simulate_batch(arm, members, **kw)
    assert len(batch) == 5
    for i, f in enumerate(members):
        plant = Plant(A=arm.A, B=arm.B, C=arm.C, E=arm.E, friction=f)
        single = simulate(plant, compensator=arm.friction, **kw)
        np.testing.assert_allclose(batch.x_final[i], single.x[-1], rtol=1e-12, atol=1e-15)
        assert batch.metrics[i] == single.metrics
    py = simulate_batch(arm, members[:2], backend="python", **{**kw, "T": 0.2})
    nb = simulate_batch(arm, members[:2], **{**kw, "T": 0.2})
    np.testing.assert_allclose(py.x_final, nb.x_final, rtol=1e-12, atol=1e-15)
    json.dumps(batch.to_dict())


def test_batch_takes_the_options_of_simulate_except_noise_and_series():
    arm = rotating_arm()
    members = perturbed_frictions(arm.friction, 2, seed=1)
    kw = {"L": NOMINAL_L, "k": NOMINAL_K, "N": NOMINAL_N, "T": 0.2}
    batch = simulate_batch(arm, members, **kw)
    assert batch.setup.dt == 1e-4 and batch.metrics[0].window == pytest.approx(0.2 / 5)  # the defaults
    assert batch.setup.seed is None and batch.setup.noise == 0.0
    for bad in ({"noise": 1e-4}, {"seed": 1}, {"record_every": 2}, {"dtt": 1e-4}):
        with pytest.raises(TypeError, match=next(iter(bad))):
            simulate_batch(arm, members, **kw, **bad)
    with pytest.raises(TypeError, match="'N'"):
        simulate_batch(arm, members, L=NOMINAL_L, k=NOMINAL_K)


# -- input errors ----------------------------------------------------------------------------------
def test_bad_input_is_reported_with_what_was_received():
    arm = rotating_arm()
    kw = {"L": NOMINAL_L, "k": NOMINAL_K, "N": NOMINAL_N}
    with pytest.raises(ShapeError, match=r"shape \(3, 1\)"):
        simulate(arm, L=[1, 2, 3], k=NOMINAL_K, N=NOMINAL_N)
    with pytest.raises(ShapeError, match="x0 must have 2 entries"):
        simulate(arm, x0=[1, 2, 3], **kw)
    with pytest.raises(InputError, match="give a sample rate"):
        simulate(arm, quantize=2e4, **kw)
    with pytest.raises(InputError, match="T must be positive"):
        simulate(arm, T=-1, **kw)
    with pytest.raises(InputError, match="both alpha and beta"):
        simulate(arm, alpha=2.0, **kw)
    with pytest.raises(InputError, match="window"):
        simulate(arm, T=1.0, window=2.0, **kw)
    with pytest.raises(InputError, match="friction_step"):
        simulate(arm, friction_step="euler", **kw)
    with pytest.raises(InputError, match="backend"):
        simulate(arm, backend="gpu", **kw)
    with pytest.raises(InputError, match="record_every"):
        simulate(arm, record_every=0, **kw)
    with pytest.raises(PlantFileError, match="no friction model"):
        simulate(Plant(A=arm.A, B=arm.B, C=arm.C, E=arm.E), **kw)
    with pytest.raises(StructureError, match="E B"):
        simulate(Plant(A=arm.A, B=-arm.B, C=arm.C, E=arm.E, friction=arm.friction), **kw)
    with pytest.raises(InputError, match="spread"):
        perturbed_frictions(arm.friction, 3, spread=1.5)


# -- the `frictobs simulate` command ---------------------------------------------------------------
def _cli(capsys, *argv):
    from frictobs.cli import main

    code = main(["simulate", *argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def _design_json(design: Design) -> str:
    """The file `frictobs synthesize --json` writes (its JSON conversion of numpy values)."""
    from frictobs.commands._common import _jsonable

    return json.dumps(_jsonable(design.to_dict()))


def test_cli_defaults_reproduce_fig4(capsys):
    code, out, err = _cli(capsys, "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["compensation"] is True and data["units"]["steady_state_error"] == "rad"
    assert data["steady_state_error"] < 1e-4
    setup = data["setup"]
    assert setup["k"] == [98.0] and setup["L"] == [[100.0], [80.0]] and setup["N"] == [-8.0, -0.9]
    assert setup["x0"] == [-1.57, 0.0] and setup["xhat0"] == [-1.5, 0.0] and setup["T"] == pytest.approx(10.0)
    code, out, err = _cli(capsys, "--no-compensation", "--json")
    assert code == 0 and json.loads(out)["steady_state_error"] == pytest.approx(0.36248, abs=2e-5)
    code, out, err = _cli(capsys, "--rate", "5000", "--quantize", "20000", "--T", "10")
    assert code == 0 and "sampled at 5000 Hz" in out and "steady-state error" in out


def test_cli_accepts_a_design_file_and_writes_csv_and_plot(capsys, tmp_path):
    arm = rotating_arm()
    design = arm_design(arm, 150.0, (200.0, 5000.0))
    path = tmp_path / "design.json"
    path.write_text(_design_json(design), encoding="utf-8")
    csv_path, png = tmp_path / "run.csv", tmp_path / "fig4.png"
    code, out, err = _cli(
        capsys, "--design", str(path), "--T", "2", "--json", "--csv", str(csv_path), "--plot", str(png)
    )
    assert code == 0, err
    data = json.loads(out)
    assert data["envelope_ok"] is True and data["alpha"] == pytest.approx(design.alpha)
    assert data["setup"]["k"] == [150.0] and data["compared"]["compensation"] is False
    rows = csv_path.read_text().splitlines()
    assert rows[0].startswith("t,x1,x2,xhat1,xhat2") and len(rows) == 2.0 / 1e-4 + 2
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize(
    "argv,needle",
    [
        (("--L", "1", "2", "3"), "L must have shape (2, 1)"),
        (("--design", "missing.json"), "cannot read design file"),
        (("--quantize", "20000"), "give a sample rate"),
        (("--T", "-1"), "T must be positive"),
        (("--dt", "0.05", "--T", "1"), "not unique"),
        (("--x0", "1", "2", "3"), "x0 must have 2 entries"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_code_2(capsys, argv, needle):
    code, out, err = _cli(capsys, *argv)
    assert code == 2 and out == ""
    assert needle in err and err.count("\n") == 1 and err.startswith("frictobs simulate: error:")


def test_cli_design_with_gains_is_refused(capsys, tmp_path):
    path = tmp_path / "d.json"
    path.write_text(_design_json(arm_design(rotating_arm(), 98.0, (100.0, 80.0))), encoding="utf-8")
    code, _, err = _cli(capsys, "--design", str(path), "--k", "90")
    assert code == 2 and "not both" in err


def test_pure_python_fallback_without_numba():
    """With numba unimportable the same API runs the plain kernel (and says so)."""
    import subprocess
    import sys

    code = (
        "import sys; sys.modules['numba'] = None\n"
        "from frictobs.simulate import fig4\n"
        "r = fig4(T=0.2)\n"
        "print(r.setup.backend, repr(float(r.x[-1, 0])))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout.split()
    assert out[0] == "python"
    assert float(out[1]) == pytest.approx(fig4(T=0.2).x[-1, 0], rel=1e-12)


def test_envelope_is_not_claimed_outside_theorem_1():
    """Sampling or quantisation leave Theorem 1's assumptions: no eq. (15) verdict then."""
    from frictobs import rotating_arm
    from frictobs.simulate import envelope_caveat
    from frictobs.synthesis import synthesize

    arm = rotating_arm()
    d = synthesize(arm, lam=-2.572, max_pole_radius=50.0, decay_fraction=0.9, binding=False)
    assert envelope_caveat(plant=arm, compensator=arm.friction) == ""
    assert "sampled" in envelope_caveat(plant=arm, compensator=arm.friction, rate=5000.0)
    sampled = simulate_design(d, T=1.0, rate=5000.0, quantize=20000)
    assert sampled.metrics.envelope_ratio is None
    exact = simulate_design(d, T=1.0)
    assert exact.metrics.envelope_ok
