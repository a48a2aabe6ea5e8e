"""A constant load torque (issue 20, item 4): the load in the plant and the simulator, and why the
observer augmented with d' = 0 is outside Theorem 1.

References share no code with the package: the loop's equilibrium under a load is derived here
by hand for the arm (x' = A x + B (u + d) - B F(E x) with the friction negligible); the
obstruction of the augmented KYP conditions is re-checked with plain numpy (the augmented
matrices built here from A, B, C, E, a P drawn with B_a'P = H_a, the entry of P M_a + M_a'P
that the structure pins at zero, and T_a(0)), and the cvxpy problem of the test is written here,
not taken from frictobs.synthesis. The estimating loop (outside Theorem 1) is checked against
what is proven about it (y = 0 at its rest points, a pole of A_a - L_a C_a at -W by the
characteristic polynomial written here), its sampled controller against the simulator (bit for
bit) and the compiled C header; the offsets measured with and without the estimate are
regression pins, labelled so.
"""

from __future__ import annotations

import numpy as np
import pytest

from frictobs.errors import InfeasibleError, InputError, PlantFileError, StructureError
from frictobs.model.friction import FrictionModel
from frictobs.model.load import augment_load, load_estimator_gains
from frictobs.model.plant import Plant
from frictobs.model.problem import Gains
from frictobs.simulation import Compensation, Sampling, simulate

from .cli_runner import run

J, FV = 0.026, 0.079
L_TABLE2, K_TABLE2, N_TABLE2 = (100.0, 80.0), 98.0, (-8.0, -0.9)


def nearly_frictionless(load: float) -> Plant:
    """The arm's linear part (J, Fv- in A) with a Coulomb level of 1e-9 N m and a load."""
    return Plant(A=[[0.0, 1.0], [0.0, -FV / J]], B=[[0.0], [1.0 / J]], C=[[1.0, 0.0]], E=[[0.0, 1.0]],
                 friction=FrictionModel.coulomb(1e-9), name="linear arm", load_torque=load)  # fmt: skip


def equilibrium_by_hand(d: float) -> tuple[float, float]:
    """(x1, xh1) at rest under the load d with u = N xh (no compensation), Table II's L and N.

    Plant at rest: x2 = 0 and N xh + d = 0. Observer at rest, with eps = xh1 - x1:
    xh2 = l1 eps (first row) and -Fv xh2 / J + (N xh) / J - l2 eps = 0 (second row), so
    eps = -d / (Fv l1 + J l2); then xh1 = (-d - n2 l1 eps) / n1 and x1 = xh1 - eps.
    """
    l1, l2 = L_TABLE2
    n1, n2 = N_TABLE2
    eps = -d / (FV * l1 + J * l2)
    xh1 = (-d - n2 * l1 * eps) / n1
    return xh1 - eps, xh1


# -- the load in the plant --------------------------------------------------------------------------
def test_issue20_item4_load_torque_in_the_plant_file(arm, tmp_path):
    loaded = arm.with_load_torque(0.2)
    assert loaded.load_torque == 0.2 and arm.load_torque == 0.0
    assert loaded.with_max_torque(5.0).load_torque == 0.2  # another limit keeps the load
    assert "load_torque" not in arm.to_dict() and loaded.to_dict()["load_torque"] == 0.2
    path = tmp_path / "loaded.toml"
    path.write_text(loaded.to_toml())
    from frictobs.model.plant import load_plant

    assert load_plant(path).load_torque == 0.2
    for bad in (float("nan"), float("inf"), "0.2", True, [0.2]):
        with pytest.raises(InputError, match="load_torque"):
            arm.with_load_torque(bad)
    bad_file = tmp_path / "bad.toml"
    bad_file.write_text(loaded.to_toml().replace("load_torque = 0.2", 'load_torque = "heavy"'))
    with pytest.raises(PlantFileError, match=r"bad\.toml.*load_torque.*heavy"):
        load_plant(bad_file)


@pytest.mark.parametrize(
    "sampling",
    [None, Sampling(rate=5000.0, scheme="zoh"), Sampling(rate=5000.0, scheme="implicit")],
    ids=["continuous", "zoh", "implicit"],
)
@pytest.mark.parametrize("d", [0.2, -0.35])
def test_issue20_item4_load_moves_the_equilibrium_as_derived_by_hand(sampling, d):
    """Every mode ends at the rest point derived by hand: the load enters through B like u."""
    gains = Gains(L=np.reshape(L_TABLE2, (2, 1)), k=[K_TABLE2], N=np.reshape(N_TABLE2, (1, 2)))
    kw = {} if sampling is None else {"sampling": sampling}
    res = simulate(nearly_frictionless(d), gains=gains, x0=[0.0, 0.0], xhat0=[0.0, 0.0], T=6.0,
                   compensation=Compensation(enabled=False), **kw)  # fmt: skip
    x1, xh1 = equilibrium_by_hand(d)
    assert abs(x1) > 0.1  # the Table II loop has no integral action: a large offset
    np.testing.assert_allclose(res.x[-1, 0], x1, rtol=0, atol=1e-7)
    np.testing.assert_allclose(res.xhat[-1, 0], xh1, rtol=0, atol=1e-7)
    assert "load torque" in res.setup.envelope_caveat and res.setup.load_torque == d


# -- the augmented pair and Theorem 1 -----------------------------------------------------------
def augmented_by_hand(A, B, C, E):
    """A_a = [[A, B], [0, 0]], B_a = [B; 0], C_a = [C, 0], E_a = [E, 0] (written here)."""
    n = A.shape[0]
    Aa = np.zeros((n + 1, n + 1))
    Aa[:n, :n], Aa[:n, n] = A, B[:, 0]
    Ba = np.zeros((n + 1, 1))
    Ba[:n] = B
    Ca = np.zeros((C.shape[0], n + 1))
    Ca[:, :n] = C
    Ea = np.zeros((1, n + 1))
    Ea[:, :n] = E
    return Aa, Ba, Ca, Ea


def test_issue20_item4_augmented_plant_structure(arm):
    aug = augment_load(arm)
    for got, want in zip(
        (aug.A, aug.B, aug.C, aug.E), augmented_by_hand(arm.A, arm.B, arm.C, arm.E), strict=True
    ):
        np.testing.assert_array_equal(got, want)
    assert aug.load_state and aug.n == 3 and aug.friction is arm.friction
    # (C_a, A_a) observable: the rank of the observability matrix, computed here
    Ob = np.vstack([aug.C @ np.linalg.matrix_power(aug.A, i) for i in range(3)])
    assert np.linalg.matrix_rank(Ob) == 3
    # the structure is checked: a wrong load column, and a load the output cannot see at rest
    bad = aug.to_dict()
    bad["A"][1][2] = 1.0
    with pytest.raises(StructureError, match="structure of a load state"):
        Plant.from_dict(bad)
    # a plant whose C (sI - A)^-1 B vanishes at s = 0 (a spring-mass measured by its velocity)
    free = Plant(A=[[0.0, 1.0], [-1.0, -1.0]], B=[[0.0], [1.0]], C=[[0.0, 1.0]], E=[[0.0, 1.0]])
    with pytest.raises(StructureError, match=r"load state .* not observable"):
        augment_load(free)
    assert Plant.from_dict(aug.to_dict()).load_state  # the plant file keeps it
    with pytest.raises(PlantFileError, match="load_state must be true or false, received 'yes'"):
        Plant.from_dict({**aug.to_dict(), "load_state": "yes"})
    with pytest.raises(InputError, match="already has a load state"):
        augment_load(aug)


def test_issue20_item4_no_kyp_certificate_for_any_gains_numpy(arm):
    """For random L_a, k, lambda and every P with B_a'P = H_a: the load's diagonal entry of
    P M_a + M_a'P is zero, so P M_a + M_a'P < 0 is impossible, and T_a(0) = 0 (not SPR)."""
    Aa, Ba, Ca, Ea = augmented_by_hand(arm.A, arm.B, arm.C, arm.E)
    rng = np.random.default_rng(20)
    Jb = 1.0 / Ba[1, 0]
    for _ in range(200):
        La = rng.uniform(-1, 1, (3, 1)) * np.array([[1e3], [1e5], [1e4]])
        k, lam = rng.uniform(-500, 500), rng.uniform(-5, 5)
        Ha = Ea - k * Ca
        Ma = Aa - La @ Ca - lam * Ba @ Ha
        # every symmetric P with B_a'P = H_a: the second row of P is J H_a, the rest free
        p11, p13, p33 = rng.uniform(-1e3, 1e3, 3)
        P = np.array([[p11, -k * Jb, p13], [-k * Jb, Jb, 0.0], [p13, 0.0, p33]])
        np.testing.assert_allclose(Ba.T @ P, Ha, rtol=0, atol=1e-12 * max(1.0, abs(k)))
        Q = P @ Ma + Ma.T @ P
        assert abs(Q[2, 2]) <= 1e-9 * np.abs(Q).max()  # the load's diagonal entry: 2 H_a e_d = 0
        assert np.linalg.eigvalsh(Q)[-1] >= -1e-9 * np.abs(Q).max()  # never negative definite
        if abs(np.linalg.det(Ma)) > 1e-9 * np.abs(Ma).max() ** 3:
            T0 = float((Ha @ np.linalg.solve(-Ma, Ba)).item())
            assert abs(T0) <= 1e-9 * float(np.abs(Ha).max() * np.abs(np.linalg.solve(Ma, Ba)).max())


def max_margin(A, B, C, E, lam):
    """The largest s with He(P Abar - Y C) <= -s I, P >= s I, B'P = t E - w C, t >= 0,
    tr P + t = 1 (the KYP LMI of eq. 18 in the change of variables, written here with cvxpy)."""
    import cvxpy as cp

    n = A.shape[0]
    P = cp.Variable((n, n), symmetric=True)
    Y = cp.Variable((n, 1))
    t, w, s = cp.Variable(), cp.Variable(), cp.Variable()
    Abar = A - lam * B @ E
    G = P @ Abar - Y @ C
    cons = [G + G.T << -s * np.eye(n), P >> s * np.eye(n), t * E - w * C == B.T @ P, t >= 0,
            cp.trace(P) + t == 1]  # fmt: skip
    cp.Problem(cp.Maximize(s), cons).solve(solver="CLARABEL")
    return float(s.value)


def test_issue20_item4_kyp_lmi_of_the_augmented_arm_has_no_margin(arm):
    """The same LMI has a positive margin for the arm and none for the augmented arm."""
    lam = -2.572
    A, B, C, E = (np.asarray(a) for a in (arm.A, arm.B, arm.C, arm.E))
    plain = max_margin(A, B, C, E, lam)
    assert plain > 1e-5  # 2.7e-5 in these units (tr P + t = 1)
    assert max_margin(*augmented_by_hand(A, B, C, E), lam) <= 1e-3 * plain  # zero to the solver's tolerance


def test_issue20_item4_synthesis_refuses_the_augmented_plant(arm, capsys):
    from frictobs.synthesis.observer import synthesize

    with pytest.raises(InfeasibleError, match=r"2 H_a e_d = 0.*T_a\(0\) = 0"):
        synthesize(augment_load(arm), lam=-2.572)
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572", "--estimate-load")
    assert code == 1 and out == ""
    assert err.count("\n") == 1 and err.startswith("frictobs synthesize: error: no observer of Theorem 1")


def test_issue20_item4_verify_says_no_for_augmented_gains(arm, capsys, tmp_path):
    """frictobs verify on the augmented arm with gains of the default design plus a load gain."""
    path = tmp_path / "aug.toml"
    path.write_text(augment_load(arm).to_toml())
    code, out, _ = run(capsys, "verify", "--plant", str(path), "--lambda", "-2.572", "--k", "195.85",
                       "--L", "295.8", "18986.1", "2585.0")  # fmt: skip
    assert code == 1
    assert "Theorem 1    NO" in out and "Re T(0) = -0 is not positive" in out
    assert "load state   T(0) = 0 for every gain" in out


# -- the load estimated (outside Theorem 1, simulated) ---------------------------------------------
def table2_gains():
    return Gains(L=np.reshape(L_TABLE2, (2, 1)), k=[K_TABLE2], N=np.reshape(N_TABLE2, (1, 2)))


def default_design_gains():
    """k, L, N of `frictobs synthesize --lambda -2.572` (the arm's default design; printed there)."""
    return Gains(L=[[295.8034896435602], [18986.13971233758]], k=[195.845533416334], N=[[-12.48, -1.065]])


def test_issue20_item4_load_estimator_gains(arm):
    g = load_estimator_gains(arm, default_design_gains(), rate=5.0)
    np.testing.assert_array_equal(g.N, [[-12.48, -1.065, -1.0]])
    # the characteristic polynomial of A_a - L_a C_a is s p(s) + l_d / J for the arm (C adj(sI -
    # A + L C) B = 1/J), p(s) = s^2 + (l1 + Fv/J) s + l2 + l1 Fv/J; one pole at -5
    aug = augment_load(arm)
    poles = np.linalg.eigvals(aug.A - g.L @ aug.C)
    l1, l2 = g.L[0, 0], g.L[1, 0]
    charpoly = [1.0, l1 + FV / J, l2 + l1 * FV / J, g.L[2, 0] / J]  # s p(s) + l_d / J
    np.testing.assert_allclose(np.sort_complex(np.roots(charpoly)),
                               np.sort_complex(poles), rtol=1e-9)  # fmt: skip
    assert np.min(np.abs(poles + 5.0)) < 1e-9 * np.abs(poles).max()  # -5 is a pole, exactly
    with pytest.raises(InputError, match="load rate"):
        load_estimator_gains(arm, table2_gains(), rate=-1.0)


@pytest.mark.parametrize(
    "sampling",
    [None, Sampling(rate=5000.0, quantize=20000), Sampling(rate=5000.0, quantize=20000, scheme="implicit")],
    ids=["continuous", "zoh", "implicit"],
)
def test_issue20_item4_estimated_load_removes_the_offset(arm, sampling):
    """The arm (default design's gains) under 0.2 N m from Fig. 4's start: an offset of about 90
    counts without the estimate; with it y = 0 in continuous time (every rest point of the
    estimating loop has xh = 0, so y = C xh = 0) and within one count at 5 kHz with 2e4 counts.
    The bounds are regression pins of these runs (measured: 3.24e-2 / 2.87e-2 / 2.97e-2 rad
    without, 3.0e-15 / 1.6e-4 / 6.6e-5 rad with, at T = 6 s)."""
    kw = {} if sampling is None else {"sampling": sampling}
    loaded = arm.with_load_torque(0.2)
    gains = default_design_gains()
    plain = simulate(loaded, gains=gains, model=arm, T=6.0, **kw)
    est = simulate(augment_load(loaded), gains=load_estimator_gains(arm, gains), model=augment_load(arm),
                   x0=[-1.57, 0.0, 0.0], xhat0=[-1.5, 0.0, 0.0], T=6.0, **kw)  # fmt: skip
    q = 2 * np.pi / 20000
    assert plain.metrics.at_rest and plain.metrics.steady_state_error > 80 * q  # stuck with an offset
    assert est.setup.load_state and "load state" in est.setup.envelope_caveat
    if sampling is None:
        assert est.metrics.at_rest and est.metrics.steady_state_error < 1e-12
        assert est.xhat[-1, 2] == pytest.approx(0.2, abs=1e-9)  # regression pin (d_hat is not unique at rest)
    else:
        assert est.metrics.steady_state_error <= q


def test_issue20_item4_cli_load_options(arm, capsys, tmp_path):
    code, out, _ = run(capsys, "simulate", "--load-torque", "0.2", "--T", "2", "--progress", "off")
    assert code == 0 and "load         d = 0.2 N m" in out and "does not estimate it" in out
    code, out, _ = run(capsys, "simulate", "--load-torque", "0.2", "--estimate-load", "--T", "2",
                       "--progress", "off")  # fmt: skip
    assert code == 0 and "estimated by the observer's load state" in out and "outside Theorem 1" in out
    code, _, err = run(capsys, "simulate", "--load-rate", "3", "--T", "2")
    assert code == 2 and err.count("\n") == 1 and "--load-rate is for --estimate-load" in err
    code, _, err = run(capsys, "simulate", "--estimate-load", "--x0", "1", "2", "3", "--T", "2")
    assert code == 2 and err.count("\n") == 1 and "--x0 takes the plant's 2 states" in err
    from .sim_designs import arm_design

    design = tmp_path / "design.json"
    design.write_text(arm_design(arm, 98.0, L_TABLE2).to_json())
    code, _, err = run(capsys, "simulate", "--design", str(design), "--estimate-load", "--envelope-plot",
                       str(tmp_path / "e.png"), "--T", "2")  # fmt: skip
    assert code == 2 and err.count("\n") == 1 and "no envelope to plot" in err
    assert not (tmp_path / "e.png").exists()


@pytest.fixture(scope="module")
def estimating_runs(arm):
    """The estimating loop at 5 kHz with 2e4 counts, 2 s from Fig. 4's start under 0.2 N m, both schemes."""
    gains = load_estimator_gains(arm, default_design_gains())
    out = {}
    for scheme in ("zoh", "implicit"):
        out[scheme] = simulate(augment_load(arm.with_load_torque(0.2)), gains=gains, model=augment_load(arm),
                               x0=[-1.57, 0.0, 0.0], xhat0=[-1.5, 0.0, 0.0], T=2.0,
                               sampling=Sampling(rate=5000.0, quantize=20000, scheme=scheme))  # fmt: skip
    return gains, out


def estimating_controller(arm, gains, scheme):
    from dataclasses import dataclass

    from frictobs.controller.discrete import discrete_controller
    from frictobs.model.problem import Problem, ProblemAndGains

    @dataclass(frozen=True)
    class Uncertified(ProblemAndGains):  # the augmented problem and its gains, no certificate
        problem: Problem
        gains: Gains

    pg = Uncertified(Problem(augment_load(arm), -2.572), gains)
    return discrete_controller(pg, 5000.0, xh0=[-1.5, 0.0, 0.0], scheme=scheme)


@pytest.mark.parametrize("scheme", ["zoh", "implicit"])
def test_issue20_item4_estimating_controller_is_the_simulators_bit_for_bit(arm, estimating_runs, scheme):
    """The sampled controller with the load state (n + 1 = 3 observer states) returns the
    simulator's torques exactly when fed its recorded measurements."""
    gains, runs = estimating_runs
    r = runs[scheme]
    ctl = estimating_controller(arm, gains, scheme)
    assert ctl.n == 3 and r.xhat.shape[1] == 3
    u = ctl.run(r.y_meas[:, 0])
    assert np.array_equal(u, r.u), float(np.max(np.abs(u - r.u)))
    assert np.ptp(r.xhat[:, 2]) > 0.1  # the load state moves


def test_issue20_item4_estimating_c_header_matches(arm, estimating_runs, tmp_path):
    import shutil
    import subprocess

    from frictobs.io.c_header import c_header

    cc = shutil.which("cc")
    if cc is None:
        pytest.skip("no C compiler (cc) on this machine: the header cannot be compiled here")
    gains, runs = estimating_runs
    r = runs["zoh"]
    ctl = estimating_controller(arm, gains, "zoh")
    (tmp_path / "ctl.h").write_text(c_header(ctl, summary="outside Theorem 1: simulated only"))
    (tmp_path / "main.c").write_text(
        '#include <stdio.h>\n#include "ctl.h"\n'
        "int main(void)\n{\n    frictobs_state s;\n    double y;\n    frictobs_reset(&s);\n"
        '    while (scanf("%lf", &y) == 1) printf("%.17g\\n", frictobs_step(&s, y));\n    return 0;\n}\n'
    )
    exe = tmp_path / "ctl"
    cmd = [cc, "-std=c99", "-Wall", "-Werror", "-O2", "-ffp-contract=off", "main.c", "-o", str(exe), "-lm"]
    res = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    feed = "\n".join(f"{v:.17g}" for v in r.y_meas[:, 0]) + "\n"
    res = subprocess.run([str(exe)], input=feed, capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    u_c = np.array([float(v) for v in res.stdout.split()])
    assert u_c.size == r.u.size
    assert np.max(np.abs(u_c - r.u) / np.maximum(np.abs(r.u), 1e-300)) <= 1e-12


def test_issue20_item4_batch_members_carry_their_own_load(arm):
    """A batch of plants with different loads: each member ends where its single run ends (the
    load is a member column), bit for bit; a member without load is the unloaded run."""
    from frictobs.simulation import simulate_batch

    gains = table2_gains()
    loads = (0.0, 0.2, -0.3)
    plants = [arm.with_load_torque(d) for d in loads]
    s = Sampling(rate=5000.0, quantize=20000)
    batch = simulate_batch(arm, gains=gains, plants=plants, T=1.0, sampling=s, threads=1)
    for i, p in enumerate(plants):
        single = simulate(p, gains=gains, model=arm, T=1.0, sampling=s)
        np.testing.assert_array_equal(batch.x_final[i], single.x[-1])
    assert len({float(x[0]) for x in batch.x_final}) == 3  # the loads moved the final positions apart
