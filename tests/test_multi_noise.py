"""Issue 22 item 4: the noise gain and the trade-off curve for p friction elements.

References that share no code with the package: T_w(s) = -H (sI - M)^-1 (L - B Lambda K) - K
formed here from the plant's matrices and the gains, its largest singular value on a plain
log-spaced grid (numpy SVD), and the independent sweep with golden-section refinement of
tests/independent_noise.py; for p = 1 the package's own p = 1 noise gain (a different code path
to the same number); for the trade-off curve the numpy eigenvalue checks of test_multi and the
knee rule re-derived here from its definition.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from frictobs import rotating_arm
from frictobs.analysis.noise import noise_gain
from frictobs.analysis.noise_multi import noise_gain_multi
from frictobs.errors import InputError
from frictobs.model.multi import MultiPlant, load_multi_plant, two_mass_drive
from frictobs.model.paper import NOMINAL_K, NOMINAL_L, NOMINAL_N, PAPER_LAMBDA
from frictobs.model.problem import Gains, Problem
from frictobs.synthesis.multi import synthesize_multi

from .independent_noise import dense_hinf
from .test_multi import _random_plant

EXAMPLES = __import__("pathlib").Path(__file__).resolve().parent.parent / "examples"


def _tw_matrices(plant: MultiPlant, L, K):
    """(A, B, C, D) of T_w straight from the definitions (module docstring)."""
    L, K = np.asarray(L, float), np.asarray(K, float)
    Lam = np.diag(plant.lambdas)
    H = plant.E - K @ plant.C
    M = plant.A - L @ plant.C - plant.B @ Lam @ H
    return M, -(L - plant.B @ Lam @ K), H, -K


def _grid_sigma(A, B, C, D, w):
    """sigma_max(T_w(jw)) on the frequencies w, one numpy SVD each."""
    out = []
    for x in w:
        G = C @ np.linalg.solve(1j * x * np.eye(A.shape[0]) - A, B) + D
        out.append(np.linalg.svd(G, compute_uv=False)[0])
    return np.array(out)


def _check_against_references(plant, L, K):
    ng = noise_gain_multi(plant, L, K)
    A, B, C, D = _tw_matrices(plant, L, K)
    w0 = float(np.max(np.abs(np.linalg.eigvals(A))))
    grid = float(np.max(_grid_sigma(A, B, C, D, np.geomspace(1e-3 * w0, 1e3 * w0, 600))))
    feed = float(np.linalg.svd(D, compute_uv=False)[0])
    assert max(grid, feed) <= ng.gamma * (1 + 1e-12)
    assert ng.gamma <= ng.upper <= ng.gamma * (1 + 1e-3)  # widened where rounding cannot decide closer
    ref, _ = dense_hinf(A, B, C, D)
    assert ng.gamma == pytest.approx(ref, rel=1e-3)
    assert ng.feedthrough == pytest.approx(feed, rel=1e-12)
    if math.isfinite(ng.frequency):  # attained where it says
        assert _grid_sigma(A, B, C, D, [ng.frequency])[0] == pytest.approx(ng.gamma, rel=1e-9)
    for i, e in enumerate(ng.elements):  # row i alone
        ri, _ = dense_hinf(A, B, C[i : i + 1], D[i : i + 1])
        assert e.gamma == pytest.approx(ri, rel=1e-3)
        assert e.gamma <= e.upper
    gi = np.array(ng.element_gains)
    assert np.max(gi) <= ng.gamma * (1 + 1e-9) and ng.gamma <= math.sqrt(np.sum(gi**2)) * (1 + 1e-9)
    return ng


@pytest.fixture(scope="module")
def drive_design():
    return synthesize_multi(two_mass_drive())


def test_issue22_item4_noise_gain_two_mass_against_grid_reference(drive_design):
    """The two-mass design (R = 100, K = 1000): gamma is its feedthrough sigma_max(K) (the
    peak is at w -> inf), each element's gain the 2-norm of its row of K; the conditioned design
    (decay_fraction 0.5) is checked against the references the same way."""
    d = drive_design
    ng = _check_against_references(d.plant, d.L, d.K)
    print(f"two-mass: gamma = {ng.gamma:.6g}, elements {ng.element_gains}")
    d2 = synthesize_multi(two_mass_drive(), decay_fraction=0.5)
    _check_against_references(d2.plant, d2.L, d2.K)


def test_issue22_item4_noise_gain_two_joint_stage_against_grid_reference():
    plant = load_multi_plant(EXAMPLES / "two_joint_stage.toml")
    d = synthesize_multi(plant)
    ng = _check_against_references(plant, d.L, d.K)
    print(f"two-joint: gamma = {ng.gamma:.6g}, elements {ng.element_gains}")


@pytest.mark.parametrize(("seed", "p", "m"), [(1, 2, 2), (1, 3, 2), (7, 2, 1)])
def test_issue22_item4_noise_gain_random_plants_against_grid_reference(seed, p, m):
    """Seeded random p = 2, 3 plants, their certified designs under R = 20 (peaks at w = 0,
    at 2.8 rad/s and at w -> inf respectively: each branch of the bracketing is exercised)."""
    plant = _random_plant(seed, p, m)
    d = synthesize_multi(plant, max_pole_radius=20.0)
    assert d.recheck().passed
    _check_against_references(plant, d.L, d.K)


def test_issue22_item4_noise_gain_p1_equals_the_arm_noise_gain():
    """p = 1: the arm with the paper's gains (a mid-frequency peak, gamma = 341) and with the
    default design (gamma = |k|): the p-element gain equals noise_gain to 1e-9."""
    from frictobs.synthesis.observer import synthesize

    arm = rotating_arm()
    plant = MultiPlant.from_plant(arm, PAPER_LAMBDA)
    d = synthesize(arm, lam=PAPER_LAMBDA)
    for gains in (Gains(L=NOMINAL_L, k=NOMINAL_K, N=NOMINAL_N), d.gains):
        one = noise_gain(Problem(arm, PAPER_LAMBDA), gains)
        multi = noise_gain_multi(plant, gains.L, np.atleast_2d(gains.k))
        assert multi.gamma == pytest.approx(one.gamma, rel=1e-9)
        assert multi.elements[0].gamma == pytest.approx(one.gamma, rel=1e-9)
        assert multi.frequency == pytest.approx(one.frequency, rel=1e-6) or (
            math.isinf(multi.frequency) and math.isinf(one.frequency)
        )
    assert noise_gain_multi(plant, NOMINAL_L, np.atleast_2d(NOMINAL_K)).gamma == pytest.approx(341, rel=2e-3)


def test_issue22_item4_noise_gain_refuses_bad_input(drive_design):
    d = drive_design
    with pytest.raises(InputError, match="MultiPlant"):
        noise_gain_multi(rotating_arm(), d.L, d.K)
    with pytest.raises(InputError, match="K"):
        noise_gain_multi(d.plant, d.L, d.K[:1])
    with pytest.raises(InputError, match="Hurwitz"):
        noise_gain_multi(d.plant, np.zeros_like(d.L), np.zeros_like(d.K))


# -- the trade-off curve -----------------------------------------------------------------------
def _own_front(beta, cost):
    """The Pareto front by its definition (no point has a larger beta at a cost no larger, nor a
    smaller cost at a beta no smaller), sorted by cost."""
    keep = []
    for i in range(len(beta)):
        beaten = any(
            (beta[j] > beta[i] and cost[j] <= cost[i]) or (cost[j] < cost[i] and beta[j] >= beta[i])
            for j in range(len(beta))
        )
        if not beaten:
            keep.append(i)
    return sorted(keep, key=lambda i: cost[i])


def _own_knee(beta, cost, front):
    """The kneedle rule re-derived: the front point farthest above the chord through its ends in
    (log cost, log beta) normalised to the unit square (perpendicular distance, the same argmax)."""
    if len(front) < 3:
        return None
    x = np.log([cost[i] for i in front])
    y = np.log([beta[i] for i in front])
    x, y = (x - x[0]) / (x[-1] - x[0]), (y - y[0]) / (y[-1] - y[0])
    d = (y - x) / math.sqrt(2.0)
    j = int(np.argmax(d))
    return front[j] if d[j] > 0 else None


@pytest.fixture(scope="module")
def drive_curve():
    from frictobs.analysis.tradeoff_multi import tradeoff_multi

    return tradeoff_multi(two_mass_drive(), points=8)


def test_issue22_item4_tradeoff_points_all_verify_with_check_multi(drive_curve):
    """Every point of the two-mass curve (8 radii from 2 to 100 rad/s): its certificate passes
    check_multi and a plain-numpy re-check here under its own limits (beta < R, as proven), its
    alpha and t_1% re-derived from P, its gamma against the independent grid reference."""
    from frictobs.checks.multi import check_multi

    from .test_multi import _own_check

    curve = drive_curve
    assert len(curve.points) == 8 and curve.skipped == ()
    radii = np.geomspace(2.0, 100.0, 8)
    assert sorted(p.radius for p in curve.points) == pytest.approx(radii, rel=1e-12)
    for pt in curve.points:
        d, pl = pt.design, curve.plant
        assert check_multi(
            pl, d.L, d.K, d.P, d.theta, pt.beta, max_pole_radius=pt.radius, max_k=1000.0
        ).passed
        _own_check(pl.A, pl.B, pl.C, pl.E, pl.lambdas, d.L, d.K, d.P, d.theta, pt.beta, radius=pt.radius,
                   kmax=1000.0)  # fmt: skip
        assert 0 < pt.beta < pt.radius
        ev = np.linalg.eigvalsh(d.P)
        assert pt.alpha == pytest.approx(math.sqrt(ev[-1] / ev[0]), rel=1e-9)
        assert pt.t_1pct == pytest.approx(math.log(100 * pt.alpha) / pt.beta, rel=1e-12)
        A, B, C, D = _tw_matrices(pl, d.L, d.K)
        assert pt.gamma == pytest.approx(dense_hinf(A, B, C, D)[0], rel=1e-3)
        assert pt.max_K == pytest.approx(np.max(np.abs(d.K))) and pt.max_K <= 1000.0
    assert [p.beta for p in curve.points] == sorted(p.beta for p in curve.points)


def test_issue22_item4_tradeoff_knee_is_the_p1_rule_on_the_same_numbers(drive_curve):
    """The front and the knee of the curve equal the definitions re-derived here and the p = 1
    functions applied to the same (beta, gamma). Regression pin (the package's numbers, printed
    with -s): on the two-mass drive the front is R = 32.7, 57.19, 100 and the knee R = 57.19."""
    from frictobs.analysis.tradeoff import knee_index, pareto_front

    curve = drive_curve
    beta, gamma = [p.beta for p in curve.points], [p.gamma for p in curve.points]
    assert list(curve.front) == _own_front(beta, gamma) == pareto_front(beta, gamma)
    assert curve.knee == _own_knee(beta, gamma, curve.front) == knee_index(beta, gamma, curve.front)
    for p in curve.points:
        print(f"{p.label}: beta {p.beta:.4g} alpha {p.alpha:.3g} gamma {p.gamma:.4g} {p.element_gains}")
    assert [curve.points[i].label for i in curve.front] == ["R = 32.7", "R = 57.19", "R = 100"]  # pin
    assert curve.knee_point.label == "R = 57.19"  # pin


def test_issue22_item4_tradeoff_skips_and_refuses():
    from frictobs.analysis.tradeoff_multi import tradeoff_multi

    curve = tradeoff_multi(two_mass_drive(), radii=[0.1, 5.0])
    assert [p.label for p in curve.points] == ["R = 5"]
    assert curve.skipped[0][0] == "R = 0.1" and "could be certified" in curve.skipped[0][1]
    assert curve.knee is None
    with pytest.raises(InputError, match="MultiPlant"):
        tradeoff_multi(rotating_arm())
    with pytest.raises(InputError, match="points"):
        tradeoff_multi(two_mass_drive(), points=1)
    with pytest.raises(InputError, match="radius"):
        tradeoff_multi(two_mass_drive(), radii=[-1.0])
    from frictobs.errors import InfeasibleError

    with pytest.raises(InfeasibleError, match=r"R = 0\.1"):
        tradeoff_multi(two_mass_drive(), radii=[0.1])


def test_issue22_item4_cli_tradeoff_plant_text_json_csv(capsys, tmp_path):
    """``frictobs tradeoff --plant FILE`` for p = 2: the text table marks the front and the knee
    and says what is proven; --json holds each point's certificate (re-checked here) and noise
    gains; --csv the same rows with one gamma_i column per element; p = 1-only options refused."""
    import json

    from frictobs.checks.multi import check_multi

    from .cli_runner import run

    two_mass = str(EXAMPLES / "two_mass.toml")
    fig = tmp_path / "curve.png"
    code, out, _ = run(capsys, "tradeoff", "--plant", two_mass, "--max-pole-radius", "5", "20", "100",
                       "--plot", str(fig))  # fmt: skip
    assert code == 0
    assert "p = 2 friction elements" in out and "gamma_1  gamma_2" in out and "nothing here is" in out
    assert f"wrote the figure to {fig}" in out and fig.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, out, _ = run(capsys, "tradeoff", "--plant", two_mass, "--max-pole-radius", "50", "--points", "3",
                       "--json")  # fmt: skip
    assert code == 0
    data = json.loads(out)
    plant = load_multi_plant(two_mass)
    assert [p["radius"] for p in data["points"]] == pytest.approx([1.0, np.sqrt(50.0), 50.0])
    for p in data["points"]:
        d = p["design"]
        L, K, P, th = (np.array(d[k]) for k in ("L", "K", "P", "theta"))
        assert check_multi(plant, L, K, P, th, p["beta"], max_pole_radius=p["radius"], max_k=1000.0).passed
        assert len(p["element_gains"]) == 2 and p["gamma"] == p["noise_gain"]["gamma"]
    code, out, err = run(capsys, "tradeoff", "--plant", two_mass, "--max-pole-radius", "10", "--points", "2",
                         "--csv")  # fmt: skip
    rows = out.strip().splitlines()  # R = 0.2 cannot be certified: skipped, said on stderr
    assert code == 0 and rows[0] == "label,radius,max_k,beta,alpha,t_1pct,gamma,gamma_1,gamma_2,max_L,max_K"
    assert len(rows) == 2 and rows[1].startswith("R = 10,10.0,1000.0,")
    assert err.startswith("frictobs tradeoff: skipped R = 0.2: ") and len(err.strip().splitlines()) == 1
    for argv in (["--scheme", "zoh"], ["--lambda", "-1"], ["--no-simulation"], ["--max-torque", "1"]):
        code, _, err = run(capsys, "tradeoff", "--plant", two_mass, *argv)
        assert code == 2 and "one friction element only" in err and len(err.strip().splitlines()) == 1


# -- the noise-limited design ------------------------------------------------------------------
def test_issue22_item4_noise_limited_two_mass_design_rechecked(drive_design, drive_curve):
    """G = 100 on the two-mass drive: the returned gains' noise gain against the independent
    reference (<= G), their certificate by check_multi and the numpy re-check here under the
    limits they were found with, |K_ij| <= G (gamma >= sigma_max(K) >= |K_ij|), and beta no more
    than the unlimited design's nor than the proven R = 100. The curve has R = 32.7 (gamma 91.9)
    and R = 57.19 (gamma 115) on its front: the search lands between (regression pin, 1 %)."""
    from frictobs.analysis.noise_limit_multi import synthesize_noise_limited_multi
    from frictobs.checks.multi import check_multi

    from .test_multi import _own_check

    r = synthesize_noise_limited_multi(two_mass_drive(), max_noise_gain=100.0)
    d, pl = r.design, r.design.plant
    A, B, C, D = _tw_matrices(pl, d.L, d.K)
    ref, _ = dense_hinf(A, B, C, D)
    assert ref <= 100.0 and r.noise.gamma == pytest.approx(ref, rel=1e-3) and r.noise.upper <= 100.0
    R, K = d.max_pole_radius, d.max_k
    assert check_multi(pl, d.L, d.K, d.P, d.theta, d.beta, max_pole_radius=R, max_k=K).passed
    _own_check(pl.A, pl.B, pl.C, pl.E, pl.lambdas, d.L, d.K, d.P, d.theta, d.beta, radius=R, kmax=100.0)
    assert R <= 100.0 and K <= 100.0
    assert d.beta <= drive_design.beta * (1 + 1e-3) and r.upper_bound == 100.0
    front = [drive_curve.points[i] for i in drive_curve.front]
    assert front[0].radius < d.beta < front[1].radius
    print(f"G = 100: beta = {d.beta:.6g}, gamma = {r.noise.gamma:.6g}, R = {R:.6g}, K = {K:g}")
    assert d.beta == pytest.approx(42.26, rel=1e-2)  # regression pin


def test_issue22_item4_noise_limited_refusals():
    from frictobs.analysis.noise_limit_multi import synthesize_noise_limited_multi
    from frictobs.errors import InfeasibleError

    with pytest.raises(InputError, match="max_noise_gain"):
        synthesize_noise_limited_multi(two_mass_drive(), max_noise_gain=-1.0)
    with pytest.raises(InfeasibleError, match="raise `max_noise_gain`"):
        synthesize_noise_limited_multi(two_mass_drive(), max_noise_gain=100.0, max_pole_radius=0.05)


def test_issue22_item4_cli_synthesize_max_noise_gain_p2(capsys):
    """``synthesize --plant FILE --max-noise-gain 150``: the JSON design's certificate passes
    check_multi under the limits it used, its noise gain (and the reference's) is <= 150; the
    text says the limit, the limits used and the per-element gains."""
    import json

    from frictobs.checks.multi import check_multi

    from .cli_runner import run

    two_mass = str(EXAMPLES / "two_mass.toml")
    code, out, _ = run(capsys, "synthesize", "--plant", two_mass, "--max-noise-gain", "150", "--json")
    assert code == 0
    data = json.loads(out)
    plant = load_multi_plant(two_mass)
    L, K, P, th = (np.array(data[k]) for k in ("L", "K", "P", "theta"))
    assert check_multi(plant, L, K, P, th, data["beta"], max_pole_radius=data["max_pole_radius"],
                       max_k=data["max_k"]).passed  # fmt: skip
    assert data["noise_gain"]["upper"] <= 150.0 and dense_hinf(*_tw_matrices(plant, L, K))[0] <= 150.0
    assert data["noise_limit"]["max_noise_gain"] == 150.0
    code, out, _ = run(capsys, "synthesize", "--plant", two_mass, "--max-noise-gain", "150")
    assert code == 0 and "noise limit  gamma <= 150" in out and "limits used" in out
    assert "per element (row i of T_w" in out


def test_issue22_item4_tradeoff_noise_limited_points():
    """A curve of noise limits: each point's gamma is proven <= its G (and the reference agrees),
    its certificate re-checked under the limits it was found with; its synthesize options name
    G and the curve's limits."""
    from frictobs.analysis.tradeoff_multi import tradeoff_multi
    from frictobs.checks.multi import check_multi

    curve = tradeoff_multi(two_mass_drive(), noise_gains=[150.0])
    (pt,) = curve.points
    d = pt.design
    assert pt.label == "G = 150" and pt.noise.upper <= 150.0
    assert dense_hinf(*_tw_matrices(d.plant, d.L, d.K))[0] <= 150.0
    assert check_multi(
        d.plant, d.L, d.K, d.P, d.theta, pt.beta, max_pole_radius=pt.radius, max_k=pt.max_k
    ).passed
    assert pt.synthesize_options() == {"max_noise_gain": 150.0, "max_pole_radius": 100.0, "max_k": 1000.0}
    with pytest.raises(InputError, match="not both"):
        tradeoff_multi(two_mass_drive(), radii=[10.0], noise_gains=[150.0])


def test_issue22_item4_cli_verify_p2_prints_the_noise_gain(capsys, drive_design, monkeypatch):
    """``verify --plant FILE`` gives the noise gain of the given gains (text and JSON, equal to
    the library's); a noise gain that cannot be bracketed is said to be not known, never a number."""
    import json

    import frictobs.analysis.noise_multi as nm
    from frictobs.errors import NumericalError

    from .cli_runner import run

    d = drive_design
    flat = [f"{v:.17g}" for v in d.K.ravel()], [f"{v:.17g}" for v in d.L.ravel()]
    argv = ["verify", "--plant", str(EXAMPLES / "two_mass.toml"), "--k", *flat[0], "--L", *flat[1]]
    code, out, _ = run(capsys, *argv, "--json")
    assert code == 0
    ref = noise_gain_multi(load_multi_plant(EXAMPLES / "two_mass.toml"), d.L, d.K)
    got = json.loads(out)["noise_gain"]
    assert got["gamma"] == pytest.approx(ref.gamma, rel=1e-12)
    assert [e["gamma"] for e in got["elements"]] == pytest.approx(ref.element_gains, rel=1e-12)
    code, out, _ = run(capsys, *argv)
    assert code == 0 and f"gamma = {ref.gamma:.6g} rad/s per rad" in out

    def fails(*args, **kwargs):
        raise NumericalError("the noise gain could not be bracketed (test)")

    monkeypatch.setattr(nm, "noise_gain_multi", fails)
    code, out, _ = run(capsys, *argv)
    assert code == 0 and "noise gain   not known: the noise gain could not be bracketed (test)" in out
    code, out, _ = run(capsys, *argv, "--json")
    assert json.loads(out)["noise_gain"] == {
        "gamma": None,
        "reason": "the noise gain could not be bracketed (test)",
    }


@pytest.mark.slow
def test_issue22_item4_noise_gain_many_random_plants_against_grid_reference():
    """The reference comparison on seeded random plants (seeds 2-8, p = 2, 3, one and two outputs)
    at three pole radii: every certified design's gamma and gamma_i within the references."""
    from frictobs.errors import InfeasibleError

    checked = 0
    for seed in range(2, 9):
        for p in (2, 3):
            for m in (1, 2):
                plant = _random_plant(seed, p, m)
                for R in (5.0, 20.0, 100.0):
                    try:
                        d = synthesize_multi(plant, max_pole_radius=R)
                    except InfeasibleError:
                        continue
                    _check_against_references(plant, d.L, d.K)
                    checked += 1
    assert checked >= 30
