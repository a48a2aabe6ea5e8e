"""Issue 22 items 2 (N for p inputs, Theorem 2) and 3 (simulation with coupled set-valued frictions).

What is proven, re-derived and pinned here:

* closed-loop poles of the placed N: numpy's eigenvalues of A + B N against the requested ones;
  Theorem 2 against the two-mass drive's rigid-body mode (an eigenvalue at 0 of A, closed form);
* the Gauss-Seidel contraction factor against its closed form on a hand-made W, and the
  package's coupled solver against the enumeration solver of ``tests/independent_multi_sim.py``;
* the package's simulation against that separately written time stepping (no frictobs code, an
  enumeration of the stick / slide patterns instead of Gauss-Seidel) at two step sizes;
* the eq. (15) envelope in its proven discrete form, re-computed here from the recorded states
  and numpy's eigenvalues of P; the stuck end state against the force balance of each mass
  (|spring + damper + u_i| <= Fs_i, closed form);
* final errors of the paper-style start: the compensated run reaches the set-point to rounding
  (the friction cancelled once the observer has converged, so A + B N decays to zero); the
  uncompensated stuck offset (0.0519 rad) is a regression pin of this scheme (labelled so).
"""

from __future__ import annotations

import itertools
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from frictobs.checks.multi import theorem2_multi
from frictobs.controller.multi import sweep_cap
from frictobs.errors import InputError, ShapeError, StructureError
from frictobs.model.friction import FrictionModel
from frictobs.model.multi import MultiPlant, two_mass_drive
from frictobs.simulation.multi import coupling_factor, simulate_multi, solve_coupled, step_matrices
from frictobs.synthesis.multi import synthesize_multi
from frictobs.synthesis.multi_feedback import place_multi
from tests import independent_multi_sim as ref

POLES = [-10.0, -12.0, -14.0, -16.0]
X0 = [-1.57, 0.0, -1.2, 0.0]  # motor and load displaced, at rest
XH0 = [-1.5, 0.0, -1.25, 0.0]
FRICTIONS = [(0.12, 0.09, 0.05), (0.6, 0.4, 0.1)]  # (Fs, Fc, vs) of two_mass_drive()'s docstring


@pytest.fixture(scope="module")
def drive():
    plant = two_mass_drive()
    design = synthesize_multi(plant, decay_fraction=0.5)
    return plant, design, place_multi(plant, POLES)


# -- item 1 / 2: frictions per element, N, Theorem 2 ------------------------------------------------
def test_issue22_item2_two_mass_frictions_are_its_docstring_models():
    plant = two_mass_drive()
    assert plant.frictions is not None and len(plant.frictions) == 2
    for model, (Fs, Fc, vs), lam in zip(plant.frictions, FRICTIONS, (-0.6, -2.0), strict=True):
        assert (model.positive.Fs, model.positive.Fc, model.positive.vs) == (Fs, Fc, vs)
        assert model.sector_constant() == pytest.approx(lam, rel=1e-12)  # -(Fs - Fc) / vs
    assert plant.to_dict()["frictions"][1]["positive"]["Fs"] == 0.6


def test_issue22_item2_frictions_validated_against_lambdas():
    base = two_mass_drive()
    kw = dict(A=base.A, B=base.B, C=base.C, E=base.E)
    steep = FrictionModel.stribeck(Fs=0.6, Fc=0.2, vs=0.1)  # lambda = -4 < -2
    with pytest.raises(StructureError, match=r"sector constant -4 .*below its lambda_2 = -2"):
        MultiPlant(**kw, lambdas=[-0.6, -2.0], frictions=(base.frictions[0], steep))
    with pytest.raises(ShapeError, match="one FrictionModel per element"):
        MultiPlant(**kw, lambdas=[-0.6, -2.0], frictions=(base.frictions[0],))
    with pytest.raises(InputError, match="must be a FrictionModel"):
        MultiPlant(**kw, lambdas=[-0.6, -2.0], frictions=(base.frictions[0], 0.6))
    # a smaller lambda than the model's is allowed (a design for it covers the model)
    MultiPlant(**kw, lambdas=[-1.0, -3.0], frictions=base.frictions)


def test_issue22_item2_place_multi_meets_the_poles_and_theorem2(drive):
    plant, _, fb = drive
    assert fb.N.shape == (2, 4)
    got = np.sort(np.linalg.eigvals(plant.A + plant.B @ fb.N).real)
    assert np.allclose(got, np.sort(POLES), rtol=1e-9, atol=0)
    assert theorem2_multi(plant, fb.N).passed
    # N = 0: A has the rigid-body eigenvalue 0 (no spring to ground), so Theorem 2 fails
    assert abs(np.min(np.abs(np.linalg.eigvals(plant.A)))) < 1e-12
    assert not theorem2_multi(plant, np.zeros((2, 4))).passed
    assert not theorem2_multi(plant, np.zeros((1, 4))).passed  # wrong shape
    with pytest.raises(InputError, match="negative real part"):
        place_multi(plant, [-1.0, -2.0, -3.0, 0.5])
    with pytest.raises(InputError, match="need 4 closed-loop poles"):
        place_multi(plant, [-1.0, -2.0])


# -- item 3: the coupled inclusion ---------------------------------------------------------------
def test_issue22_item3_contraction_factor_closed_form():
    W = np.array([[1.0, 0.3], [-0.2, 2.0]])
    # slopes 0: l_i = 1 / W_ii, kappa = max(0.3 / 1, 0.2 / 2)
    assert coupling_factor(W, np.zeros(2)) == pytest.approx(0.3, rel=1e-15)
    # slope -2 on element 2: l_2 = max(1/2, 2 / (1 - 4)) ... needs 1 + W_22 lambda > 0: lambda = -0.25
    assert coupling_factor(W, np.array([0.0, -0.25])) == pytest.approx(
        max(0.3, 0.2 * max(0.5, 0.25 / 0.5)), rel=1e-15
    )


def test_issue22_item3_gauss_seidel_equals_pattern_enumeration():
    from frictobs.controller.compensation import friction_rows

    rng = np.random.default_rng(22)
    models = [FrictionModel.stribeck(Fs=Fs, Fc=Fc, vs=vs) for Fs, Fc, vs in [*FRICTIONS, (0.3, 0.25, 0.02)]]
    fr = np.stack([friction_rows(m) for m in models])
    laws = [(ref.stribeck(Fs, Fc, vs), Fs) for Fs, Fc, vs in [*FRICTIONS, (0.3, 0.25, 0.02)]]
    lam = np.array([m.sector_constant() for m in models])
    worst, kinds = 0.0, set()
    for _ in range(80):
        d = rng.uniform(0.01, 0.1, 3)  # rows diagonally dominant: kappa <= 0.4 or so
        W = np.diag(d) + 0.2 * d[:, None] * rng.uniform(-1.0, 1.0, (3, 3)) * (1 - np.eye(3))
        kappa = coupling_factor(W, lam)
        assert kappa < 1
        a = rng.normal(0.0, 0.06, 3)
        f, v = np.zeros(3), np.zeros(3)
        icr = 1.0 / (1.0 + np.diag(W)[:, None] * np.stack([lam, lam], axis=1))
        kf, cap = kappa / (1 - kappa), sweep_cap(kappa)
        _, ok = solve_coupled(fr, a, W, 1.0 / np.diag(W), icr, np.ones(3), kf, kappa, cap, f, v)
        assert ok
        _, fref, pattern = ref.solve_inclusion(a, W, laws, (0, 0, 0))
        kinds.add(pattern)
        assert np.all((v == 0) == (np.array(pattern) == 0))
        worst = max(worst, float(np.max(np.abs(f - fref))))
    assert worst < 1e-12
    assert len(kinds) > 5  # stuck, sliding and mixed patterns were met


# -- item 3: the simulation against the independent stepping --------------------------------------
@pytest.mark.parametrize("compensation", [False, True])
def test_issue22_item3_agrees_with_independent_stepping_at_two_steps(drive, compensation):
    plant, design, fb = drive
    for dt in (2e-4, 1e-4):
        r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=1.0, dt=dt, compensation=compensation,
                           record_every=1)  # fmt: skip
        matrices = (plant.A, plant.B, plant.C, plant.E, design.L, design.K, fb.N)
        xs, xhs, stuck = ref.simulate(*matrices, FRICTIONS, X0, XH0, t_end=1.0, dt=dt,
                                      compensation=compensation)  # fmt: skip
        assert np.max(np.abs(xs - r.x)) <= 1e-11 * np.max(np.abs(xs))
        assert np.max(np.abs(xhs - r.xh)) <= 1e-11 * np.max(np.abs(xhs))
        for el, n_stuck in zip(r.elements, stuck, strict=True):
            assert el.stuck_time == pytest.approx(n_stuck * dt, abs=dt / 2)
        if not compensation:
            assert min(stuck) * dt > 0.35  # both elements stick in this window (measured 0.39, 0.45 s)


def _coupled_stage():
    """Two masses with a coupled inertia matrix (E B = M^-1 not diagonal): W's off-diagonal part
    is of the order of its diagonal at every dt, kappa = 0.56."""
    Mi = np.linalg.inv(np.array([[1.0, 0.45], [0.45, 0.8]]))
    Kq = np.array([[2.0, -1.0], [-1.0, 2.0]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Mi @ Kq, -0.05 * Mi]])
    B = np.vstack([np.zeros((2, 2)), Mi])
    E = np.hstack([np.zeros((2, 2)), np.eye(2)])
    C = np.hstack([np.eye(2), np.zeros((2, 2))])
    fr = [(0.5, 0.3, 0.1), (0.4, 0.3, 0.05)]
    models = tuple(FrictionModel.stribeck(Fs=a, Fc=b, vs=c) for a, b, c in fr)
    lambdas = [-(a - b) / c for a, b, c in fr]  # eq. (6) with delta = 1
    return MultiPlant(A=A, B=B, C=C, E=E, lambdas=lambdas, name="coupled stage", frictions=models), fr


def test_issue22_item3_strongly_coupled_stage_against_independent_stepping():
    plant, fr = _coupled_stage()
    design = synthesize_multi(plant, decay_fraction=0.5)
    fb = place_multi(plant, [-3.0, -4.0, -5.0, -6.0])
    x0, xh0 = [0.8, 0.0, -0.6, 0.0], [0.75, 0.0, -0.55, 0.0]
    for dt in (4e-4, 2e-4):
        r = simulate_multi(design, fb, x0=x0, xh0=xh0, t_end=2.0, dt=dt, compensation=False, record_every=1)
        assert 0.5 < r.kappa_plant < 1 and 0.5 < r.kappa_observer < 1  # measured 0.562
        assert r.max_sweeps_plant > 10 and r.solver_failures == 0  # measured 24 sweeps
        matrices = (plant.A, plant.B, plant.C, plant.E, design.L, design.K, fb.N)
        xs, xhs, stuck = ref.simulate(*matrices, fr, x0, xh0, t_end=2.0, dt=dt, compensation=False)
        assert np.max(np.abs(xs - r.x)) <= 1e-11 * np.max(np.abs(xs))
        assert np.max(np.abs(xhs - r.xh)) <= 1e-11 * np.max(np.abs(xhs))
        for el, n_stuck in zip(r.elements, stuck, strict=True):
            assert el.stuck_time == pytest.approx(n_stuck * dt, abs=dt / 2)
        assert min(stuck) * dt > 0.1 and r.envelope_respected  # both elements stick


def test_issue22_item3_first_order_in_dt(drive):
    # backward Euler is first order: the stuck offset's change halves with dt (measured 2.0e-4,
    # 9.4e-5, 4.5e-5 rad between 4e-4, 2e-4, 1e-4, 5e-5 s), so dt = 1e-4 is within ~1e-4 rad
    _, design, fb = drive
    ys = []
    for dt in (4e-4, 2e-4, 1e-4, 5e-5):
        r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=2.0, dt=dt, compensation=False,
                           record_every=round(2.0 / dt))  # fmt: skip
        ys.append(r.final_output)
    d = [float(np.max(np.abs(a - b))) for a, b in itertools.pairwise(ys)]
    assert all(1.8 < d[i] / d[i + 1] < 2.3 for i in range(2))
    assert d[-1] < 1e-4


def test_issue22_item3_two_mass_paper_start(drive):
    _, design, fb = drive
    h = 1e-4
    runs = {c: simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=10.0, dt=h, compensation=c, record_every=5)
            for c in (True, False)}  # fmt: skip
    with_c, without = runs[True], runs[False]
    assert with_c.certified and with_c.theorem2 and with_c.solver_failures == 0
    # compensated: the set-point to rounding (measured 3.4e-16 rad)
    assert with_c.final_position_error < 1e-12
    # uncompensated: stuck away from it; both elements stuck at the end (regression pin: 0.0519 rad)
    assert without.final_position_error == pytest.approx(0.051928, rel=1e-3)
    assert all(e.final_stuck and e.stuck_time > 9.0 for e in without.elements)
    # the stuck end state: every mass's force balance lies within its stiction band (closed form)
    x = without.x[-1]
    u = fb.N @ without.xh[-1]
    ks, ds, bm, bl = 20.0, 0.02, 0.005, 0.02
    spring = ks * (x[0] - x[2]) + ds * (x[1] - x[3])
    assert abs(-spring - bm * x[1] + u[0]) <= 0.12 and abs(spring - bl * x[3] + u[1]) <= 0.6
    for r in runs.values():
        assert r.envelope_respected
        # the proven discrete envelope re-computed from the record: |e_k| <= alpha |e_0| q^k + floor
        ev = np.linalg.eigvalsh(design.P)
        alpha = np.sqrt(ev[-1] / ev[0])
        e = np.linalg.norm(r.x - r.xh, axis=1)
        k = np.round(r.t / h)
        bound = alpha * e[0] * (1.0 + 2.0 * design.beta * h) ** (-k / 2.0) + r.envelope_floor
        assert np.all(e <= bound)
        assert np.max(e / bound) <= r.envelope_ratio * (1 + 1e-12)


def test_issue22_item3_envelope_floor_covers_rounding_with_slow_feedback(drive):
    """A slow N (chosen for torque limits) keeps the state large while the observer error reaches
    rounding: |e| then sits at ~1e-12 of the state while the proven bound keeps falling. That is
    rounding, not a violation (the floor once was 1e-12 of the state and the run said the envelope
    was not respected)."""
    from frictobs.analysis.torque_multi import feedback_for_limit_multi

    _, design, _ = drive
    rep = feedback_for_limit_multi(design, max_torque=[5.0, 10.0], x0=X0, xhat0=XH0)
    r = simulate_multi(design, np.array(rep.N), x0=X0, xh0=XH0, t_end=2.0, dt=1e-4, record_every=1)
    e = np.linalg.norm(r.x - r.xh, axis=1)
    scale = max(float(np.max(np.abs(X0))), float(np.max(np.abs(XH0))), e[0])
    late = r.t > 0.5
    # the observer error is at rounding level from 0.5 s on while the plant is still far out
    assert np.max(e[late]) < 1e-10 * scale and np.min(np.abs(r.x[late, 0])) > 1e-3
    assert r.envelope_respected and r.envelope_floor == pytest.approx(1e-9 * scale)


def test_issue22_item3_python_backend_equals_numba(drive):
    _, design, fb = drive
    a = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=0.05, dt=1e-4, backend="python", record_every=1)
    b = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=0.05, dt=1e-4, backend="numba", record_every=1)
    assert np.max(np.abs(a.x - b.x)) <= 1e-13 * np.max(np.abs(a.x))
    assert a.max_sweeps_plant == b.max_sweeps_plant


def test_issue22_item3_p1_arm_one_sweep():
    from frictobs.model.plant import rotating_arm

    plant = MultiPlant.from_plant(rotating_arm())
    design = synthesize_multi(plant, decay_fraction=0.5)
    r = simulate_multi(design, [[-8.0, -0.9]], x0=[-1.57, 0.0], xh0=[-1.5, 0.0], t_end=2.0, dt=1e-4)
    assert r.kappa_plant == 0.0 and r.kappa_observer == 0.0
    assert r.max_sweeps_plant == 1 and r.max_sweeps_observer == 1
    assert r.envelope_respected and r.final_position_error < 1e-3


def test_issue22_item3_bad_input(drive):
    plant, design, fb = drive
    with pytest.raises(InputError, match="must be a MultiDesign"):
        simulate_multi(plant, fb, x0=X0, xh0=XH0)
    with pytest.raises(ShapeError, match=r"finite \(2, 4\) array"):
        simulate_multi(design, np.zeros((1, 4)), x0=X0, xh0=XH0)
    with pytest.raises(ShapeError, match="x0 must have 4 entries"):
        simulate_multi(design, fb, x0=[0.0, 1.0], xh0=XH0)
    with pytest.raises(InputError, match="dt must be positive"):
        simulate_multi(design, fb, x0=X0, xh0=XH0, dt=-1e-4)
    with pytest.raises(InputError, match="backend must be"):
        simulate_multi(design, fb, x0=X0, xh0=XH0, backend="c")
    with pytest.raises(InputError, match="record_every"):
        simulate_multi(design, fb, x0=X0, xh0=XH0, record_every=0)
    bare = MultiPlant(A=plant.A, B=plant.B, C=plant.C, E=plant.E, lambdas=plant.lambdas)
    from dataclasses import replace

    with pytest.raises(InputError, match="no friction models"):
        simulate_multi(replace(design, plant=bare), fb, x0=X0, xh0=XH0)


def test_issue22_item3_unstable_feedback_stops_as_diverged(drive):
    plant, design, _ = drive
    N = np.array([[50.0, 0.0, 0.0, 0.0], [0.0, 0.0, 50.0, 0.0]])  # positive position feedback
    assert np.max(np.linalg.eigvals(plant.A + plant.B @ N).real) > 0
    r = simulate_multi(design, N, x0=X0, xh0=XH0, t_end=10.0)
    assert not r.theorem2 and r.diverged_at is not None and r.diverged_at < 10.0
    assert np.all(np.isfinite(r.x)) and r.t[-1] <= r.diverged_at
    assert r.envelope_respected  # the observer error does not depend on u (proven, any N)


def test_issue22_item3_coupled_step_refused_when_not_contracting():
    # a strongly coupled W (E B not diagonal, large dt): kappa >= 1 is refused with a remedy
    from frictobs.simulation.multi import _inclusion_constants

    models = tuple(FrictionModel.stribeck(Fs=Fs, Fc=Fc, vs=vs) for Fs, Fc, vs in FRICTIONS)
    W = np.array([[0.01, 0.02], [0.02, 0.01]])
    with pytest.raises(InputError, match=r"coupled too strongly.*smaller dt"):
        _inclusion_constants(W, models, "plant")
    _, _, W2 = step_matrices(np.zeros((2, 2)), np.eye(2), np.eye(2), 1e-3)
    assert _inclusion_constants(W2, models, "plant")[3] == 0.0


# -- item 5 / 7: the figure and the example ----------------------------------------------------------
def test_issue22_item3_figure(drive, tmp_path):
    from frictobs.plotting.multi import plot_multi

    _, design, fb = drive
    runs = [simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=0.5, compensation=c) for c in (True, False)]
    out = plot_multi(runs, outputs=("motor", "load"), path=tmp_path / "two_mass.png")
    assert (tmp_path / "two_mass.png").stat().st_size > 10_000
    assert len(out.axes) == 5  # y, |y|, v, the applied torques u, |e| with its envelope
    with pytest.raises(InputError, match="MultiSimResult"):
        plot_multi([design])


EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "two_mass.py"


def test_issue22_item3_two_mass_example_runs(tmp_path):
    res = subprocess.run([sys.executable, str(EXAMPLE), "--out", str(tmp_path)],
                         capture_output=True, text=True, timeout=300)  # fmt: skip
    assert res.returncode == 0, res.stderr[-3000:]
    out = res.stdout
    assert "re-check of (P, Theta): passed" in out
    assert "Theorem 2 (A + B N Hurwitz): passed" in out
    errs = [float(x) for x in re.findall(r"final position error ([\d.e+-]+) rad", out)]
    assert len(errs) == 2 and errs[0] < 1e-12 and errs[1] > 0.04
    assert out.count("envelope respected: True") == 2
    assert (tmp_path / "two_mass.png").stat().st_size > 10_000


# -- the Gauss-Seidel sweep cap ----------------------------------------------------------------------
def _cap_reference(kappa: float) -> int:
    """The last sweep at which the solver can still be running (sweep_cap's docstring), from its
    defining inequality in 60-digit decimal arithmetic: the smallest n >= 0 with
    ``kfac (1 + u)^(n+1) kappa^n D <= 8 eps``, D = (2 (1 + u) + 16 M eps) (1 + u)^M, M = 2, and
    then (M + 1) n + 1; checked to be the smallest such n by the inequality itself."""
    from decimal import Decimal, localcontext

    with localcontext() as ctx:
        ctx.prec = 60
        k, eps, u = Decimal(kappa), Decimal(2) ** -52, Decimal(2) ** -53
        kfac = Decimal(kappa / (1.0 - kappa))  # the double the solver multiplies by
        D = (2 * (1 + u) + 32 * eps) * (1 + u) ** 2

        def holds(n: int) -> bool:
            return kfac * (1 + u) ** (n + 1) * k**n * D <= 8 * eps

        guess = ((kfac * D / (8 * eps)).ln() + (1 + u).ln()) / (-k.ln() - (1 + u).ln())
        n = max(0, int(guess.to_integral_value(rounding="ROUND_CEILING")))
        while n > 0 and holds(n - 1):
            n -= 1
        while not holds(n):
            n += 1
        return 3 * n + 1


@pytest.mark.parametrize("kappa", [1e-6, 8.944954001936547e-4, 0.25, 0.5, 0.9, 0.9890314899115741,
                                   0.9999520023038894])  # fmt: skip
def test_sweep_cap_is_its_inequality_plus_one_sweep(kappa):
    assert sweep_cap(kappa) == _cap_reference(kappa) + 1


def test_sweep_cap_edges_and_refusals():
    from frictobs.controller.multi import SWEEP_CEILING, inclusion_constants

    assert sweep_cap(0.0) == 1 and sweep_cap(1e-17) == 1  # sweep 1 passes the test (kfac <= 3.99 eps)
    assert sweep_cap(0.9999520023038894) < SWEEP_CEILING  # the two-joint stage's plant at dt = 2e-4
    for bad in (-0.1, 1.0, 1.5, float("nan")):
        with pytest.raises(InputError, match=r"kappa in \[0, 1\)"):
            sweep_cap(bad)
    # kappa = 1 - 1e-7 needs about 1.3e9 sweeps: refused with kappa and the remedy in one line
    models = tuple(FrictionModel.stribeck(Fs=Fs, Fc=Fc, vs=vs) for Fs, Fc, vs in FRICTIONS)
    c = -0.01 * (1.0 - 1e-7)  # symmetric: no weights lower kappa (sweep_weights)
    W = np.array([[0.01, c], [c, 0.01]])  # l_i = 1 / W_ii = 100 here
    with pytest.raises(InputError, match=r"may need \d+ sweeps at kappa = 0\.9999999 .*smaller dt") as exc:
        inclusion_constants(W, models, "plant")
    assert "\n" not in str(exc.value)


def test_gauss_seidel_dyadic_2x2_sweeps_in_closed_form():
    # W = [[1, -1/2], [-1/2, 1]], Coulomb frictions with a wide band (both stay stuck, f_i = a_i'),
    # a = 0, start f = (0, 1): sweep k gives f = (2^(1-2k), 2^(-2k)) exactly (every number is
    # dyadic: no rounding), kappa = 1/2, the change 3 * 2^(1-2k). The solution is 0, so a test
    # against the current |f| alone never holds (kfac delta = 3 |f_1|); against the start's
    # scale S = 1 it holds when 3 * 2^(1-2k) <= 8 eps = 2^-49, first at k = 26.
    from frictobs.controller.compensation import friction_rows
    from frictobs.controller.multi import inclusion_constants

    coulomb = FrictionModel.stribeck(Fs=100.0, Fc=100.0, vs=1.0)
    W = np.array([[1.0, -0.5], [-0.5, 1.0]])
    iwd, icr, wt, kappa, cap = inclusion_constants(W, (coulomb, coulomb), "plant")
    assert kappa == 0.5 and cap == sweep_cap(0.5) and wt.tolist() == [1.0, 1.0]
    fr = np.stack([friction_rows(coulomb)] * 2)
    k_closed = next(k for k in range(1, 100) if 3 * 2.0 ** (1 - 2 * k) <= 8 * 2.0**-52)
    assert k_closed == 26
    for k in (1, 2, 10, 25, 26):
        f, v = np.array([0.0, 1.0]), np.zeros(2)
        it, ok = solve_coupled(fr, np.zeros(2), W, iwd, icr, wt, 1.0, kappa, k, f, v)  # cap k: stop there
        assert it == k and ok == (k == 26)
        assert f.tolist() == [2.0 ** (1 - 2 * k), 2.0 ** (-2 * k)] and v.tolist() == [0.0, 0.0]
    f = np.array([0.0, 1.0])
    assert solve_coupled(fr, np.zeros(2), W, iwd, icr, wt, 1.0, kappa, cap, f, v) == (26, True) and cap > 26


def test_sweep_weights_closed_form_for_two_elements():
    # p = 2: with weights (1, 2^-k) or (2^-k, 1), the factor is max(T_12 2^k, T_21 2^-k) (rows
    # l_i |W_ij| wt_i / wt_j); the best over integers k, computed here, and never worse than wt = 1
    from frictobs.controller.multi import sweep_weights

    rng = np.random.default_rng(5)
    for _ in range(200):
        d = rng.uniform(0.001, 0.1, 2)
        W = np.diag(d) + np.array([[0.0, 1.0], [1.0, 0.0]]) * rng.uniform(-1, 1, (2, 2)) * d.max()
        slopes = -rng.uniform(0.0, 0.9, 2) / d  # 1 + W_ii lambda_i > 0
        lip = np.maximum(1.0 / d, -slopes / (1.0 + d * slopes))
        t12, t21 = lip[0] * abs(W[0, 1]), lip[1] * abs(W[1, 0])
        best = min(max(t12 * 2.0**k, t21 * 2.0**-k) for k in range(-80, 81))
        wt, kappa = sweep_weights(W, slopes)
        assert kappa == pytest.approx(best, rel=1e-12) and kappa <= coupling_factor(W, slopes)
        assert math.sqrt(t12 * t21) * (1 - 1e-12) <= kappa <= math.sqrt(2 * t12 * t21) * (1 + 1e-12)
        assert wt.max() == 1.0 and all(math.log2(w) == round(math.log2(w)) for w in wt)  # powers of two
        # the factor is what the weights give: max_i sum_j T_ij wt_i / wt_j
        assert kappa == pytest.approx(max(t12 * wt[0] / wt[1], t21 * wt[1] / wt[0]), rel=1e-12)


def test_sweep_weights_do_not_help_a_symmetric_coupling_and_a_stall_is_said():
    # T_12 = T_21: wt = 1 is optimal, kappa stays 0.99957 and the stopping test asks for a change
    # below an ulp; this start stalls in rounding after 13 sweeps (regression pin of the stall
    # rule: unconverged, long before its cap)
    from frictobs.controller.compensation import friction_rows
    from frictobs.controller.multi import inclusion_constants

    models = (FrictionModel.stribeck(Fs=0.5, Fc=0.3, vs=0.1), FrictionModel.stribeck(Fs=0.4, Fc=0.3, vs=0.05))
    d, c = 0.0072653451047524535, -0.007262196362245392
    W = np.array([[d, c], [c, d]])
    iwd, icr, wt, kappa, cap = inclusion_constants(W, models, "plant")
    assert wt.tolist() == [1.0, 1.0] and kappa == pytest.approx(0.9995666079915458, rel=1e-12)
    fr = np.stack([friction_rows(m) for m in models])
    f, v = np.array([0.015343438973659047, 0.10830617630346218]), np.zeros(2)
    a = np.array([0.012718195744787138, -0.0050264796423801095])
    it, ok = solve_coupled(fr, a, W, iwd, icr, wt, kappa / (1 - kappa), kappa, cap, f, v)
    assert (it, ok) == (13, False) and cap > 10**5


def test_simulate_multi_plant_runs_the_designs_controller_against_another_plant(drive):
    # plant=: the simulated machine; the observer and compensation stay the design's. The design's
    # own plant (another object, equal) gives the default run bit for bit, its envelope proven
    plant, design, fb = drive
    base = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=0.3, dt=1e-4)
    twin = MultiPlant(A=plant.A, B=plant.B, C=plant.C, E=plant.E, lambdas=plant.lambdas, name="twin",
                      frictions=plant.frictions)  # fmt: skip
    same = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=0.3, dt=1e-4, plant=twin)
    assert np.array_equal(same.x, base.x) and np.array_equal(same.xh, base.xh) and same.envelope_proven
    # a heavier load friction: the plant's friction f changes, the observer's model does not; the
    # observer's step is the design's (its first estimate fh(0) is F(z(0)) of the design's models)
    heavy = two_mass_drive(load_friction=FrictionModel.stribeck(Fs=0.66, Fc=0.44, vs=0.1))
    other = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=0.3, dt=1e-4, plant=heavy)
    assert not other.envelope_proven and other.certified and not np.array_equal(other.x, base.x)
    assert np.array_equal(other.fh[0], base.fh[0]) and np.array_equal(other.xh[0], base.xh[0])
    for bad, words in (
        ("plant", "must be a MultiPlant"),
        (two_mass_drive(actuated="motor"), "does not fit the design's controller"),
        (two_mass_drive(encoders="motor"), "does not fit the design's controller"),
    ):
        with pytest.raises(InputError, match=words) as exc:
            simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=0.1, dt=1e-4, plant=bad)
        assert "\n" not in str(exc.value)


def test_a_knife_edge_creep_is_not_counted_as_stick_slip():
    # the compensated drive with faster feedback: at a torque equal to stiction the motor creeps at
    # |v| ~ 1e-18 rad/s between exactly stuck steps; counted against 1e-9 vs (VELOCITY_FLOOR) it
    # sticks once at every dt (an exact-zero rule gave 3316 and 1924 events at 2e-4 and 1e-4 s),
    # and the time stuck converges with dt (first order: the differences halve)
    from frictobs.simulation.multi import VELOCITY_FLOOR

    plant = two_mass_drive()
    design = synthesize_multi(plant, decay_fraction=0.5)
    fb = place_multi(plant, [-20.0, -24.0, -28.0, -32.0])
    stuck = []
    for dt in (2e-4, 1e-4, 5e-5):
        r = simulate_multi(design, fb, x0=X0, xh0=XH0, t_end=10.0, dt=dt, record_every=round(1e-3 / dt))
        motor = r.elements[0]
        assert (motor.stick_events, motor.slip_events) == (1, 1) and motor.final_stuck
        assert abs(r.x[-1, 1]) <= VELOCITY_FLOOR * 0.05  # still creeping at the rounding level
        stuck.append(motor.stuck_time)
    d1, d2 = stuck[1] - stuck[0], stuck[2] - stuck[1]
    assert 0 < d2 < d1 < 0.1 and 1.4 < d1 / d2 < 2.6  # measured 0.0325, 0.0187
