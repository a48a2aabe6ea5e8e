"""The design at a sample rate (frictobs.analysis.sampled), against closed forms and the simulator."""

from __future__ import annotations

import math

import numpy as np
import pytest

from frictobs.analysis.sampled import sampled_check, sampled_loop
from frictobs.controller.zoh import zoh
from frictobs.model.paper import NOMINAL_K, NOMINAL_L, NOMINAL_N, PAPER_LAMBDA
from frictobs.model.problem import Gains, Problem
from frictobs.simulation import Sampling, simulate
from frictobs.synthesis.observer import synthesize

PAPER = Gains(L=NOMINAL_L, k=NOMINAL_K, N=NOMINAL_N)


def test_zoh_of_a_damped_integrator_is_its_closed_form():
    """x1' = x2, x2' = -a x2 + u: Phi and Gam by hand."""
    a, T = 3.0, 0.01
    Phi, Gam = zoh(np.array([[0.0, 1.0], [0.0, -a]]), np.array([[0.0], [1.0]]), T)
    e = math.exp(-a * T)
    assert np.allclose(Phi, [[1.0, (1 - e) / a], [0.0, e]], rtol=1e-13)
    assert np.allclose(Gam.ravel(), [(T - (1 - e) / a) / a, (1 - e) / a], rtol=1e-12)


def test_the_sampled_loop_tends_to_the_continuous_one(arm):
    """As the rate grows the sampled decay rate tends to min(-Re eig M, -Re eig(A + B N))."""
    d = synthesize(arm, lam=PAPER_LAMBDA, binding=False)
    errs = []
    for rate in (5e3, 5e4, 5e5, 5e6):
        c = sampled_check(d.problem, d.gains, scheme="zoh", rate=rate)
        errs.append(abs(c.sampled_rate - c.continuous_rate) / c.continuous_rate)
    assert errs == sorted(errs, reverse=True) and errs[-1] < 0.01
    assert c.continuous_rate == pytest.approx(20.0, rel=1e-9)  # the poles of A + B N: -20, -24


def _sample_by_hand(problem, gains, rate, slope):
    """One sample of the ZOH loop with the friction at ``slope``, written out by hand:
    (x, xh) -> (x+, xh+)."""
    p, Ts = problem.plant, 1.0 / rate
    Phl, Gml = zoh(p.A - slope * p.B @ p.E, p.B, Ts)
    Pho, Gmo = zoh(p.A + p.B @ gains.N - gains.L @ p.C, gains.L, Ts)

    def step(x, xh):
        y = p.C @ x
        z = p.E @ xh + gains.k @ (y - p.C @ xh)
        u = gains.N @ xh + slope * z
        return Phl @ x + Gml @ u, Pho @ xh + Gmo @ y

    return step


def _loop_by_hand(problem, gains, rate):
    """The same loop stepped sample by sample (friction at slope lambda), for 2000 samples
    from a unit state: the growth factor of the state norm."""
    step = _sample_by_hand(problem, gains, rate, problem.lam)
    x, xh = np.ones(problem.plant.n), np.zeros(problem.plant.n)
    norms = []
    for _ in range(2000):
        x, xh = step(x, xh)
        norms.append(np.linalg.norm(np.concatenate([x, xh])))
    return (norms[-1] / norms[-1001]) ** (1 / 1000)


@pytest.mark.parametrize(("R", "rate"), [(1000.0, 250.0), (1000.0, 5000.0), (100.0, 5000.0)])
def test_spectral_radius_is_the_growth_of_the_loop_written_by_hand(arm, R, rate):
    d = synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=R, binding=False)
    loop = sampled_loop(d.problem, d.gains, rate=rate, friction_slope=PAPER_LAMBDA)
    assert _loop_by_hand(d.problem, d.gains, rate) == pytest.approx(loop.spectral_radius, rel=1e-3)


def test_an_r1000_design_is_unstable_at_250_hz_like_the_simulator_says(arm):
    d = synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=1000.0, binding=False)
    bad = sampled_check(d.problem, d.gains, scheme="zoh", rate=250.0)
    assert bad.verdict == "unstable" and bad.spectral_radius > 1
    assert "grows at" in bad.describe() and "passes at" in bad.describe()
    run = simulate(arm, gains=d.gains, sampling=Sampling(rate=250.0, scheme="zoh"), T=2.0)
    assert run.metrics.diverged
    good = sampled_check(d.problem, d.gains, scheme="zoh", rate=5000.0)
    assert good.passed
    run = simulate(arm, gains=d.gains, sampling=Sampling(rate=5000.0, scheme="zoh"), T=2.0)
    assert not run.metrics.diverged and run.metrics.steady_state_error < 1e-6
    # the rate it names passes, and 2 % below it does not (bisection to 1 %)
    assert sampled_check(d.problem, d.gains, scheme="zoh", rate=bad.passes_at).passed
    assert not sampled_check(d.problem, d.gains, scheme="zoh", rate=bad.passes_at / 1.02).passed


def test_the_papers_gains_at_5_khz(arm):
    c = sampled_check(Problem(arm, PAPER_LAMBDA), PAPER, scheme="zoh", rate=5000.0)
    assert c.passed and c.spectral_radius < 1 and c.observer_poles_ts < 0.01


def test_bad_rate_and_missing_feedback(arm):
    from frictobs.errors import InputError

    with pytest.raises(InputError, match="rate must be positive"):
        sampled_check(Problem(arm, PAPER_LAMBDA), PAPER, scheme="zoh", rate=0.0)
    with pytest.raises(InputError, match="needs N"):
        sampled_check(Problem(arm, PAPER_LAMBDA), Gains(L=NOMINAL_L, k=NOMINAL_K), scheme="zoh", rate=5000.0)


def _mp_sampled_decay(plant, lam, L, k, N, rate, dps=60):
    """Independent reference: the sampled loop of the module docstring in mpmath at ``dps``
    digits (ZOH by the matrix exponential of the augmented matrix, eigenvalues by mpmath);
    returns (spectral radius, -ln(rho) / Ts)."""
    import mpmath as mp

    with mp.workdps(dps):
        Ts = 1 / mp.mpf(rate)
        A, B, C, E = (mp.matrix(x.tolist()) for x in (plant.A, plant.B, plant.C, plant.E))
        L, N = mp.matrix(np.asarray(L).tolist()), mp.matrix(np.asarray(N).tolist())
        k = mp.matrix(np.asarray(k).reshape(1, -1).tolist())
        lam = mp.mpf(lam)
        n = A.rows

        def zoh_mp(F, G):
            m = G.cols
            aug = mp.zeros(n + m, n + m)
            for i in range(n):
                for j in range(n):
                    aug[i, j] = F[i, j] * Ts
                for j in range(m):
                    aug[i, n + j] = G[i, j] * Ts
            ex = mp.expm(aug)
            return ex[0:n, 0:n], ex[0:n, n : n + m]

        H = E - k * C
        Phi_l, Gam_l = zoh_mp(A - lam * B * E, B)
        Phi_o, Gam_o = zoh_mp(A + B * N - L * C, L)
        top_l, top_r = Phi_l + lam * Gam_l * k * C, Gam_l * (N + lam * H)
        bot_l, bot_r = Gam_o * C, Phi_o
        loop = mp.zeros(2 * n, 2 * n)
        for i in range(n):
            for j in range(n):
                loop[i, j], loop[i, n + j] = top_l[i, j], top_r[i, j]
                loop[n + i, j], loop[n + i, n + j] = bot_l[i, j], bot_r[i, j]
        rho = max(abs(v) for v in mp.eig(loop, left=False, right=False))
        return rho, -mp.log(rho) / Ts


@pytest.mark.parametrize("rate", [1e14, 1e13, 1e10, 5e3, 100.0])
def test_item6_sampled_verdict_at_extreme_rates_matches_mpmath(arm, rate):
    """verify --k 98 --L 100 80 --N -8 -0.9 --rate 1e14 said UNSTABLE (rho rounded above 1) and
    1e13 Hz reported 2.897 1/s: the decay rate against the 60-digit loop, at every rate."""
    import mpmath as mp

    problem = Problem(arm, PAPER_LAMBDA)
    gains = Gains(L=[[100.0], [80.0]], k=[98.0], N=[[-8.0, -0.9]])
    c = sampled_check(problem, gains, scheme="zoh", rate=rate)
    rho, decay = _mp_sampled_decay(arm, PAPER_LAMBDA, gains.L, gains.k, gains.N, rate)
    assert c.sampled_rate == pytest.approx(float(decay), rel=1e-7)
    assert c.spectral_radius == pytest.approx(float(rho), rel=1e-12)
    # the loop at the friction's high-speed slopes (the model's Fv of each branch) decides "unstable"
    fast = max(_mp_sampled_decay(arm, s, gains.L, gains.k, gains.N, rate)[0] for s in (0.003, 0.0))
    assert c.spectral_radius_free == pytest.approx(float(fast), rel=1e-12)
    assert (c.verdict == "unstable") == (fast >= 1)
    if rate >= 1e10:  # the truth decays (rho = 1 - 2.1e-14 at 1e14 Hz) at the continuous rate
        assert rho < 1 and float(mp.mpf(1) - rho) < 1e-8
        assert c.verdict == "ok" and c.runs is None and "too high to simulate" in c.not_simulated
        assert c.sampled_rate == pytest.approx(c.continuous_rate, rel=1e-6)
    if rate == 100.0:  # the loop at lambda grows, the high-speed one decays: the runs decide
        assert rho > 1 and fast < 1 and c.runs is not None
        assert c.verdict == {"settles": "ok", "hunts": "hunts", "diverges": "diverges"}[c.runs.outcome]
        assert "cannot settle where the friction's slope is lambda" in c.describe()


# -- issue 19, item 1: a sampled-data verdict that is true ----------------------------------------


def _growth_by_hand(problem, gains, rate, slope):
    """The spectral radius of the loop of :func:`_sample_by_hand` with the friction at ``slope``:
    the sample applied to each unit vector of [x; xh] (its matrix, column by column), then
    numpy's eigenvalues."""
    n = problem.plant.n
    step = _sample_by_hand(problem, gains, rate, slope)
    loop = np.column_stack([np.concatenate(step(e[:n], e[n:])) for e in np.eye(2 * n)])
    return float(np.max(np.abs(np.linalg.eigvals(loop))))


def _servo():
    """The small servo of issue 19: J = 2.5e-4 kg m^2, exp-form Stribeck friction."""
    from frictobs.model.friction import FrictionModel, StribeckBranch
    from frictobs.model.plant import Plant

    return Plant(
        A=[[0.0, 1.0], [0.0, -7.2]], B=[[0.0], [4000.0]], C=[[1.0, 0.0]], E=[[0.0, 1.0]],
        friction=FrictionModel(
            positive=StribeckBranch(Fs=0.080, Fc=0.050, vs=0.02, delta=1.0, Fv=0.0, form="exp"),
            negative=StribeckBranch(Fs=0.075, Fc=0.046, vs=0.025, delta=1.0, Fv=0.0, form="exp"),
        ),
        name="servo",
    )  # fmt: skip


def test_issue19_item1_the_420_hz_design_is_refused(arm, capsys):
    """synthesize --max-pole-radius 1000 --rate 420 said OK; the simulator diverges at 420 Hz."""
    from .cli_runner import run

    d = synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=1000.0, binding=False)
    c = sampled_check(d.problem, d.gains, scheme="zoh", rate=420.0)
    assert c.verdict == "unstable" and not c.passed
    # the loop at the friction's high-speed slopes (Fv = 0.003 and 0), written out by hand, grows
    assert max(_growth_by_hand(d.problem, d.gains, 420.0, s) for s in (0.003, 0.0)) > 1.0
    run_ = simulate(arm, gains=d.gains, sampling=Sampling(rate=420.0, scheme="zoh"), T=10.0)
    assert run_.metrics.diverged
    # the rate it names passes, the simulator settles there
    assert (
        c.passes_at is not None and sampled_check(d.problem, d.gains, scheme="zoh", rate=c.passes_at).passed
    )
    at = simulate(arm, gains=d.gains, sampling=Sampling(rate=c.passes_at, scheme="zoh"), T=10.0)
    assert not at.metrics.diverged and at.metrics.steady_state_error < 1e-3
    argv = ("synthesize", "--lambda", "-2.572", "--max-pole-radius", "1000", "--rate", "420", "--no-knee",
            "--scheme", "zoh")  # fmt: skip
    code, _, err = run(capsys, *argv)
    assert code == 1 and "UNSTABLE when sampled at 420 Hz" in err and "3 diverged" in err


def test_issue19_item1_the_servo_at_5_khz_is_bounded_hunting():
    """Refused as UNSTABLE at 5 kHz (radius 1.66 at the friction's steepest slope); the simulator
    shows a bounded limit cycle of about a count."""
    servo = _servo()
    d = synthesize(servo, max_pole_radius=1000.0, max_k=20000.0, binding=False)
    c = sampled_check(d.problem, d.gains, scheme="zoh", rate=5000.0, quantize=20000.0)
    assert c.spectral_radius > 1.5 and _growth_by_hand(d.problem, d.gains, 5000.0, d.problem.lam) > 1.0
    assert c.spectral_radius_free < 1.0
    assert c.verdict == "hunts" and c.passed and c.runs.diverged == 0
    assert (
        "bounded limit cycle" in c.describe()
        and "cannot settle where the friction's slope is lambda" in c.describe()
    )
    q = c.runs.quantum
    assert q == pytest.approx(2 * math.pi / 20000.0) and 0.4 * q <= c.runs.amplitude <= 2.0 * q
    # another start, not one of the check's: bounded too
    other = simulate(servo, gains=d.gains, x0=[0.8, 0.0], xhat0=[0.75, 0.0], T=5.0,
                     sampling=Sampling(rate=5000.0, quantize=20000.0, scheme="zoh"))  # fmt: skip
    assert not other.metrics.diverged and other.metrics.steady_state_error < 5 * q


def _pairs():
    """(label, plant, gains) of the verdict table: arm designs of three radii, Table II, the servo."""
    from frictobs import rotating_arm
    from frictobs.model.paper import PAPER_LAMBDA as LAM

    arm = rotating_arm()
    out = [("Table II", arm, Problem(arm, LAM), PAPER)]
    for R in (20.0, 100.0, 1000.0):
        d = synthesize(arm, lam=LAM, max_pole_radius=R, binding=False)
        out.append((f"arm R={R:g}", arm, d.problem, d.gains))
    servo = _servo()
    d = synthesize(servo, max_pole_radius=1000.0, max_k=20000.0, binding=False)
    out.append(("servo R=1000", servo, d.problem, d.gains))
    return out


TEN_RATES = tuple(float(r) for r in np.geomspace(10.0, 20000.0, 10))


@pytest.mark.parametrize("rates", [(50.0, 420.0, 5000.0), pytest.param(TEN_RATES, marks=pytest.mark.slow)])
def test_issue19_item1_verdict_against_simulation(rates, capsys):
    """No OK that diverges from a start the check did not try; every UNSTABLE is a growing linear
    loop (by hand), and says so when its runs stay bounded; 5 designs x len(rates) pairs."""
    rows = []
    for label, plant, problem, gains in _pairs():
        for rate in rates:
            c = sampled_check(problem, gains, scheme="zoh", rate=rate, quantize=20000.0)
            other = simulate(plant, gains=gains, x0=[1.2, 0.0], xhat0=[1.15, 0.0], T=10.0,
                             sampling=Sampling(rate=rate, quantize=20000.0, scheme="zoh"))  # fmt: skip
            slopes = {plant.friction.positive.Fv, plant.friction.negative.Fv}  # at high speed
            fast = max(_growth_by_hand(problem, gains, rate, s) for s in slopes)
            if c.passed:
                assert not other.metrics.diverged, (label, rate, c.describe())
            if c.verdict == "unstable":
                assert fast > 1.0 - 1e-6, (label, rate)
                if c.runs.outcome != "diverges":
                    assert "from these starts" in c.describe()
            else:
                assert fast < 1.0 + 1e-6, (label, rate)
            if c.verdict == "diverges":
                assert c.runs.diverged > 0
            rows.append((label, rate, c.verdict, c.runs.outcome if c.runs else "-", other.metrics.diverged))
    assert len(rows) == 5 * len(rates)
    with capsys.disabled():
        print(f"\n  verdict vs simulation, {len(rows)} (design, rate) pairs")
        for label, rate, verdict, outcome, diverged in rows:
            print(
                f"  {label:14s} {rate:9.4g} Hz  {verdict:9s} runs {outcome:8s} "
                f"another start diverged {diverged}"
            )


def test_a_diverging_sampled_loop_is_refused_in_words_that_parse(capsys):
    """Table II at 10 Hz with the implicit scheme: the check's runs diverge; verify exits 1 with
    "the gains are DIVERGING when sampled" (not "are DIVERGES"), one line, no traceback. (At 20 Hz,
    this test's rate before issue 22, the three runs stay within +-0.29 rad for their 10 s, the
    small start's in the same cycle as the others: bounded hunting, no longer called diverging.)"""
    from .cli_runner import run

    code, _, err = run(capsys, "verify", "--lambda", "-2.572", "--k", "98", "--L", "100", "80",
                       "--N", "-8", "-0.9", "--rate", "10", "--scheme", "implicit")  # fmt: skip
    assert code == 1 and "the gains are DIVERGING when sampled at 10 Hz" in err
    assert "diverged" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
