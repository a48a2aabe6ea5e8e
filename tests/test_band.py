"""Issue 21 item 4: designs certified for a fit's friction band, with proven bounds under
compensation mismatch.

The references here share no code with the package: the Stribeck curves, their slopes, the band's
intervals and the error dynamics are written again below with numpy only; what the package
returns is checked against them, against its own proof's inequalities sampled on random states,
and against simulated runs.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from frictobs.analysis.band_sweep import band_sweep, extreme_members
from frictobs.analysis.mismatch import mismatch_bound, mismatch_level
from frictobs.errors import DataError, InputError
from frictobs.identification import fit_friction, read_friction_csv
from frictobs.identification.band import band_from_fit
from frictobs.synthesis.observer import synthesize
from tests.cli_runner import run

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "arm_friction.csv"
SIDES = ("positive", "negative")
PARAMS = ("Fs", "Fc", "vs", "Fv", "delta")


# -- independent references ------------------------------------------------------------------
def g_ref(v, Fs, Fc, vs, delta, form="exp"):
    """The Stribeck magnitude of eq. (3)/(4) without viscous part, at speeds v >= 0."""
    u = (np.asarray(v, dtype=float) / vs) ** delta
    s = np.exp(-u) if form == "exp" else 1.0 / (1.0 + u)
    return Fc + (Fs - Fc) * s


def force_ref(v, branches, fv_in_A):
    """The friction element (full model minus fv_in_A v) at v != 0; branches = (pos, neg) dicts."""
    v = np.asarray(v, dtype=float)
    p, n = branches
    pos = g_ref(np.abs(v), p["Fs"], p["Fc"], p["vs"], p["delta"]) + (p["Fv"] - fv_in_A) * np.abs(v)
    neg = g_ref(np.abs(v), n["Fs"], n["Fc"], n["vs"], n["delta"]) + (n["Fv"] - fv_in_A) * np.abs(v)
    return np.where(v > 0, pos, -neg)


def min_slope_ref(b):
    """A branch's minimal slope by finite differences on a dense grid (no closed form)."""
    v = np.unique(
        np.concatenate([np.linspace(1e-9, 5 * b["vs"], 200001), np.linspace(5 * b["vs"], 50 * b["vs"], 2001)])
    )
    g = g_ref(v, b["Fs"], b["Fc"], b["vs"], b["delta"]) + b["Fv"] * v
    return float(np.min(np.diff(g) / np.diff(v)))


def as_dict(branch):
    return {p: float(getattr(branch, p)) for p in PARAMS}


@pytest.fixture(scope="module")
def fit_json():
    data = read_friction_csv(str(EXAMPLE))
    fit = fit_friction(data.velocity, data.torque, source=data.source)
    return json.loads(json.dumps(fit.to_dict()))  # exactly as the file of `frictobs fit --json`


@pytest.fixture(scope="module")
def spread5(fit_json):
    band = band_from_fit(fit_json, spread=0.05)
    design = synthesize(band.plant(), lam=band.worst_slope()[0])
    return band, design, mismatch_bound(design, band)


# -- the band and its worst slope --------------------------------------------------------------
def test_issue21_item4_band_intervals_follow_the_stated_rules(fit_json):
    z95 = 1.959963984540054  # Phi^-1(0.975)
    band = band_from_fit(fit_json, coverage=0.95)
    for side, b in zip(SIDES, band.branches, strict=True):
        for p in ("Fs", "Fc", "vs", "Fv"):
            est, se = fit_json[side][p], fit_json[side]["stderr"][p]
            assert b.intervals[p] == pytest.approx((est - z95 * se, est + z95 * se), rel=1e-12)
        assert b.intervals["delta"] == (1.0, 1.0)  # fixed in the fit: no interval
    band = band_from_fit(fit_json, spread=0.05)
    for side, b in zip(SIDES, band.branches, strict=True):
        for p in ("Fs", "Fc", "vs", "Fv"):
            assert b.intervals[p] == pytest.approx(
                (0.95 * fit_json[side][p], 1.05 * fit_json[side][p]), rel=1e-12
            )
    assert band.viscous_in_A == min(fit_json["positive"]["Fv"], fit_json["negative"]["Fv"])


def test_issue21_item4_worst_slope_is_the_numeric_minimum_over_the_band(fit_json):
    band = band_from_fit(fit_json, spread=0.05)
    lam, corner = band.worst_slope()
    fvA = band.viscous_in_A
    # the corner attains it (finite differences, no closed form) ...
    attained = min(min_slope_ref(as_dict(corner.positive)), min_slope_ref(as_dict(corner.negative))) - fvA
    assert attained == pytest.approx(lam, rel=1e-4)
    # ... and no member of the band is steeper: corners and uniform draws
    members = band.corners()[::7] + band.sample(40, seed=3)
    assert all(band.contains(m) for m in members)
    for m in members:
        slope = min(min_slope_ref(as_dict(m.positive)), min_slope_ref(as_dict(m.negative))) - fvA
        assert slope >= lam - 1e-6 * abs(lam)
    # the band's lambda is below the fit's own (the band contains the estimate)
    assert lam < fit_json["lambda_plant"]


def test_issue21_item4_worst_slope_over_a_delta_interval_is_at_an_end():
    # rho(delta) of eq. (6) by brute force: the maximum over an interval sits at one of its ends
    def rho(delta):
        u = np.linspace(1e-9, 4.0, 400001)
        return float(np.max(delta * u ** (delta - 1) * np.exp(-(u**delta))))

    from frictobs.identification.band import BranchBand
    from frictobs.model.friction import StribeckBranch

    for lo, hi in ((1.0, 1.6), (1.2, 3.0), (2.5, 6.0)):
        nominal = StribeckBranch(Fs=0.5, Fc=0.3, vs=0.05, delta=lo, Fv=0.0)
        b = BranchBand("positive", "exp", nominal, {"Fs": (0.5, 0.5), "Fc": (0.3, 0.3), "vs": (0.05, 0.05),
                                                     "Fv": (0.0, 0.0), "delta": (lo, hi)})  # fmt: skip
        inner = max(rho(d) for d in np.linspace(lo, hi, 41))
        assert b.worst_slope()[0] == pytest.approx(-inner * 0.2 / 0.05, rel=1e-4)


# -- the mismatch level d + eps |v| ------------------------------------------------------------
def test_issue21_item4_mismatch_level_brackets_a_brute_force_supremum(fit_json):
    band = band_from_fit(fit_json, spread=0.05)
    level = mismatch_level(band)
    nominal = (as_dict(band.nominal.positive), as_dict(band.nominal.negative))
    v = np.concatenate([np.geomspace(1e-7, 10.0, 4000), -np.geomspace(1e-7, 10.0, 4000)])
    fvA = band.viscous_in_A
    f_hat = force_ref(v, nominal, fvA)
    worst = 0.0
    for m in band.corners() + band.sample(30, seed=1):
        br = (as_dict(m.positive), as_dict(m.negative))
        gap = force_ref(v, br, fvA) - f_hat
        fv_gap = np.where(v > 0, br[0]["Fv"] - nominal[0]["Fv"], br[1]["Fv"] - nominal[1]["Fv"])
        assert np.all(np.abs(fv_gap) <= level.eps * (1 + 1e-12))
        # the bounded part: the mismatch minus its viscous part
        worst = max(worst, float(np.max(np.abs(gap - fv_gap * v))))
    assert worst <= level.d
    assert level.attained <= level.d <= level.attained * (1 + 1e-3)
    assert worst == pytest.approx(level.attained, rel=1e-3)  # attained at a corner: the brute force finds it


def test_issue21_item4_stiction_set_valued_part_is_within_d(fit_json):
    """At v_hat = 0 the compensation is any value in [-Fs_hat-, Fs_hat+] (eq. 11); the nearest
    element of the plant's F(0) = [-Fs-, Fs+] is within d, for every member of the band."""
    band = band_from_fit(fit_json, spread=0.05)
    level = mismatch_level(band)
    rng = np.random.default_rng(5)
    hat = band.nominal
    for m in band.corners():
        for w in rng.uniform(-hat.negative.Fs, hat.positive.Fs, 20):
            nearest = min(max(w, -m.negative.Fs), m.positive.Fs)
            assert abs(w - nearest) <= level.d


# -- the proven bounds: their inequalities sampled on random states ----------------------------
def _sample_states(design, band, bound, count, seed):
    """(e, xh, plant friction at E x, compensation at v_hat, bounded mismatch part w, v_hat) for
    random states and band members, by the reference formulas."""
    p = design.problem.plant
    A, B, C, E = (np.asarray(x, float) for x in (p.A, p.B, p.C, p.E))
    L, k = design.gains.L.reshape(2, 1), design.gains.k.reshape(1, 1)
    rng = np.random.default_rng(seed)
    hat = (as_dict(band.nominal.positive), as_dict(band.nominal.negative))
    fvA = band.viscous_in_A
    members = band.sample(count, seed=seed)
    rows = []
    for i in range(count):
        br = (as_dict(members[i].positive), as_dict(members[i].negative))
        scale = 10.0 ** rng.uniform(-6, 0)
        e = rng.normal(size=2) * scale * np.array([1.0, 30.0])
        xh = rng.normal(size=2) * 10.0 ** rng.uniform(-4, 0) * np.array([1.0, 10.0])
        v_hat = (E @ xh + k @ C @ e).item()
        v_x = (E @ (xh + e)).item()
        f_x = float(force_ref(v_x, br, fvA))
        comp = bound.level.gain * float(force_ref(v_hat, hat, fvA))
        f_vhat = float(force_ref(v_hat, br, fvA))
        side = 0 if v_hat > 0 else 1
        w = (f_vhat - comp) - (br[side]["Fv"] - fvA - bound.level.gain * (hat[side]["Fv"] - fvA)) * v_hat
        edot = (A - L @ C) @ e - B[:, 0] * (f_x - comp)
        xhdot = (A + B @ design.gains.N.reshape(1, 2)) @ xh + L[:, 0] * (C @ e).item()
        rows.append((e, xh, edot, xhdot, w, f_vhat - comp))
    return rows


def test_issue21_item4_proven_inequalities_hold_on_random_states(spread5):
    band, design, bound = spread5
    P = design.certificate.P
    B = np.asarray(design.problem.plant.B, float)[:, 0]
    b = math.sqrt(float(B @ P @ B))
    Pj, S, a, omega, d = bound.P_joint, bound.S, bound.nu, bound.omega, bound.level.d
    worst_kyp, worst_joint = -math.inf, -math.inf
    for e, xh, edot, xhdot, w, delta in _sample_states(design, band, bound, 3000, seed=11):
        assert abs(w) <= d * (1 + 1e-9)
        V = float(e @ P @ e)
        # the KYP route: V' <= -2 beta V + 2 |e'PB| |delta|, and |e'PB| <= b sqrt(V)
        lhs = 2 * float(e @ P @ edot)
        rhs = -2 * design.beta * V + 2 * abs(float(e @ P @ B)) * abs(delta)
        worst_kyp = max(worst_kyp, (lhs - rhs) / max(abs(lhs), abs(rhs), 1e-300))
        assert abs(float(e @ P @ B)) <= b * math.sqrt(V) * (1 + 1e-9)
        # the joint certificate: U' <= -a U + omega w^2 (so U is ultimately <= omega d^2 / a)
        U = float(e @ Pj @ e + xh @ S @ xh)
        lhs = 2 * float(e @ Pj @ edot + xh @ S @ xhdot)
        rhs = -a * U + omega * w * w
        worst_joint = max(worst_joint, (lhs - rhs) / max(abs(lhs), abs(rhs), 1e-300))
    assert worst_kyp <= 1e-9
    assert worst_joint <= 1e-9


def test_issue21_item4_joint_certificate_rechecked_with_plain_numpy(spread5):
    band, design, bound = spread5
    p = design.problem.plant
    A, B, C, E = (np.asarray(x, float) for x in (p.A, p.B, p.C, p.E))
    L, k, N = design.gains.L.reshape(2, 1), design.gains.k.reshape(1, 1), design.gains.N.reshape(1, 2)
    H = E - k @ C
    M = A - L @ C - design.lam * B @ H
    Pj, S, a, omega = bound.P_joint, bound.S, bound.nu, bound.omega
    assert np.linalg.eigvalsh(Pj).min() > 0 and np.linalg.eigvalsh(S).min() > 0
    t = float(B[:, 0] @ Pj @ B[:, 0]) / (H @ B).item()
    assert t > 0 and np.allclose(B.T @ Pj, t * H, rtol=1e-9, atol=0)  # B'P~ = t H: the sector term drops
    for delta in (bound.level.eps, -bound.level.eps):
        Md = M - delta * B @ k @ C
        X12 = -delta * Pj @ B @ E + C.T @ L.T @ S
        X22 = S @ (A + B @ N) + (A + B @ N).T @ S + a * S
        X = np.block([[Pj @ Md + Md.T @ Pj + a * Pj, X12], [X12.T, X22]])
        g = np.concatenate([-(Pj @ B)[:, 0], np.zeros(2)])
        full = np.block([[X, g[:, None]], [g[None, :], np.array([[-omega * (1 + 1e-9)]])]])
        assert np.linalg.eigvalsh(0.5 * (full + full.T)).max() <= 1e-9 * np.abs(full).max()
    # and the reported ultimate bounds follow from (P~, S, omega / a) by Cauchy-Schwarz
    r = math.sqrt(omega / a) * bound.level.d
    c = C[0]
    assert bound.position_error <= r * math.sqrt(c @ np.linalg.solve(Pj, c) + c @ np.linalg.solve(S, c)) * (
        1 + 1e-9
    )
    assert bound.observer_error <= r * math.sqrt(c @ np.linalg.solve(Pj, c)) * (1 + 1e-9)
    assert bound.position_counts == pytest.approx(bound.position_error / (2 * math.pi / 20000))
    other = mismatch_bound(design, band, quantize=4096, gear_ratio=2.0)
    assert other.position_counts == pytest.approx(other.position_error / (2 * math.pi / (4096 * 2.0)))


# -- against simulation ------------------------------------------------------------------------
def test_issue21_item4_band_sweep_lies_inside_the_proven_bounds(spread5):
    band, design, bound = spread5
    sweep = band_sweep(design, band, bound, count=3, seed=2, T=4.0, window=1.0)
    assert all(band.contains(m) for m in sweep.models)
    assert len(sweep.models) == 6
    assert sweep.worst_position <= bound.position_error
    assert sweep.worst_observer <= bound.observer_error
    assert sweep.worst_position <= sweep.window_position and sweep.worst_observer <= sweep.window_observer
    assert sweep.inside
    # not vacuous: the mismatch shows (the all-high corner sticks off the set-point)
    assert sweep.position[0] > 1e-3 * bound.position_error


def test_issue21_item4_transient_bound_holds_along_a_simulated_run(spread5):
    from frictobs.model.plant import Plant
    from frictobs.simulation import Compensation, simulate

    band, design, bound = spread5
    plant = band.plant()
    low = extreme_members(band)[1]  # every parameter low: under-compensated, it keeps slipping
    run_plant = Plant(A=plant.A, B=plant.B, C=plant.C, E=plant.E, friction=band.element(low), name="low")
    x0, xh0 = np.array([-1.57, 0.0]), np.array([-1.5, 0.0])
    r = simulate(run_plant, gains=design.gains, model=plant, x0=x0, xhat0=xh0, T=3.0,
                 compensation=Compensation(model=band.element(band.nominal)))  # fmt: skip
    obs, pos = bound.transient(r.t, x0 - xh0, xh0)
    assert np.all(np.abs(r.x[:, 0]) <= pos)
    assert np.all(np.abs(r.x[:, 0] - r.xhat[:, 0]) <= obs)


# -- the comparison route of the KYP certificate, without viscous mismatch ----------------------
def test_issue21_item4_kyp_route_bounds_without_viscous_mismatch(fit_json):
    fit = json.loads(json.dumps(fit_json))
    for side in SIDES:
        fit[side]["stderr"]["Fv"] = None  # Fv held at its estimate: eps = 0
    band = band_from_fit(fit, coverage=0.95)
    design = synthesize(band.plant(), lam=band.worst_slope()[0])
    bound = mismatch_bound(design, band)
    assert bound.level.eps == 0.0
    assert math.isfinite(bound.comparison_position)
    # the closed form of the comparison system's fixed point: sqrt(V) <= b d / beta when eps = 0
    assert bound.sqrt_V == pytest.approx(bound.b * bound.level.d / bound.beta, rel=1e-12)
    assert bound.position_error <= bound.comparison_position
    for e, xh, _, xhdot, _, _ in _sample_states(design, band, bound, 500, seed=4):
        W, Q = float(xh @ bound.Q @ xh), bound.Q
        lhs = 2 * float(xh @ Q @ xhdot)  # W' <= -2 mu W + 2 sqrt(W) c_L sqrt(V)
        rhs = -2 * bound.mu * W + 2 * math.sqrt(W) * bound.c_L * math.sqrt(
            float(e @ design.certificate.P @ e)
        )
        assert lhs <= rhs + 1e-9 * max(abs(lhs), abs(rhs))


# -- the command ---------------------------------------------------------------------------------
def test_issue21_item4_cli_from_fit_reports_the_band_certificate(capsys, tmp_path, fit_json):
    path = tmp_path / "fit.json"
    path.write_text(json.dumps(fit_json))
    code, out, err = run(
        capsys, "synthesize", "--from-fit", str(path), "--band-spread", "5", "--no-knee", "--json"
    )
    assert code == 0, err
    d = json.loads(out)
    fvA = min(fit_json["positive"]["Fv"], fit_json["negative"]["Fv"])
    # the band's lambda by the closed form of eq. (6) at the corner, written here again
    f = fit_json
    lam = min(
        0.95 * f[s]["Fv"] - (1.05 * f[s]["Fs"] - 0.95 * f[s]["Fc"]) / (0.95 * f[s]["vs"]) for s in SIDES
    )
    lam -= fvA
    assert d["lambda"] == pytest.approx(lam, rel=1e-12)
    assert d["band"]["lambda"] == pytest.approx(lam, rel=1e-12)
    mb = d["mismatch_bound"]
    assert mb["proven"] and 0 < mb["observer_error"] < mb["position_error"] < 1.0
    assert mb["position_counts"] == pytest.approx(mb["position_error"] / (2 * math.pi / 20000))
    assert "no torque saturation" in mb["scope"]
    assert d["compensation_choice"]["best"] == "c = 1"
    code, out, _ = run(capsys, "synthesize", "--from-fit", str(path), "--no-knee", "--quantize", "4096")
    assert code == 0
    line = next(x for x in out.splitlines() if x.startswith("  band bound"))
    observer_rad = float(line.split("|C e| <= ")[1].split(" rad")[0])
    observer_counts = float(line.split("rad (")[1].split(" counts")[0])
    assert observer_counts == pytest.approx(observer_rad / (2 * math.pi / 4096), rel=5e-3)  # counts of 4096
    assert "95 % interval of each parameter" in out and "band bound   ultimately" in out and "(proven)" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (("--coverage", "0.9"), "--coverage needs --from-fit"),
        (("--from-fit", "{fit}", "--plant", "x.toml"), "do not give --plant"),
        (("--from-fit", "{fit}", "--lambda", "-3"), "do not give --lambda"),
        (("--from-fit", "{fit}", "--coverage", "1.5"), "--coverage must be a level in (0, 1)"),
        (("--from-fit", "{fit}", "--band-spread", "150"), "--band-spread must be a percentage"),
        (("--from-fit", "{design}"), "looks like a design file"),
    ],
)
def test_issue21_item4_cli_refuses_what_does_not_combine(capsys, tmp_path, fit_json, argv, message):
    fit, design = tmp_path / "fit.json", tmp_path / "design.json"
    fit.write_text(json.dumps(fit_json))
    design.write_text(json.dumps({"L": [1, 2], "k": [3]}))
    argv = [a.format(fit=fit, design=design) for a in argv]
    code, _, err = run(capsys, "synthesize", "--no-knee", *argv)
    assert code == 2
    assert message in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err


def _with_stderr(fit, side, name, value):
    out = json.loads(json.dumps(fit))
    out[side]["stderr"][name] = value
    return out


def test_issue21_item4_band_refuses_an_unresolved_drop_and_an_unbounded_vs(fit_json):
    with pytest.raises(DataError, match=r"vs = .* <= 0"):
        band_from_fit(_with_stderr(fit_json, "positive", "vs", 1.0))
    with pytest.raises(DataError, match="Stribeck drop is not resolved"):
        band_from_fit(_with_stderr(fit_json, "negative", "Fs", 0.2))
    with pytest.raises(DataError, match="infinite standard error"):
        band_from_fit(_with_stderr(fit_json, "negative", "Fc", "inf"))
    with pytest.raises(InputError, match="not both"):
        band_from_fit(fit_json, coverage=0.9, spread=0.05)
    # a fit made without an inertia (its JSON says "inertia": null): no J is assumed
    with pytest.raises(InputError, match="has no inertia"):
        band_from_fit({**fit_json, "inertia": None}, spread=0.05)
    assert band_from_fit({**fit_json, "inertia": None}, spread=0.05, inertia=0.03).inertia == 0.03


def test_issue21_item4_a_compensation_gain_below_one_raises_d_on_a_symmetric_band(fit_json):
    band = band_from_fit(fit_json, spread=0.05)
    full, part = mismatch_level(band), mismatch_level(band, gain=0.95)
    for b in band.branches:  # the stiction limit v -> 0+ alone: Fs hi - c Fs_hat
        assert part.d >= b.intervals["Fs"][1] - 0.95 * b.nominal.Fs
    assert part.d > full.d
    # at c = 1 the limit v -> 0+ of a symmetric band is 5 % of Fs: d is at least that
    assert full.d >= max(0.05 * b.nominal.Fs for b in band.branches) * (1 - 1e-12)


def test_issue21_item4_regression_pin_of_the_example_band(spread5):
    """Regression pin (values the package produced for the example fit and a +-5 % band, not an
    independent reference: the tests above check them)."""
    band, _, bound = spread5
    assert band.worst_slope()[0] == pytest.approx(-3.6515, rel=1e-4)
    assert bound.level.d == pytest.approx(0.02878, rel=1e-3)
    assert bound.level.eps == pytest.approx(0.00417, rel=1e-2)
    assert bound.observer_error == pytest.approx(5.86e-4, rel=0.05)
    assert bound.position_error == pytest.approx(0.0320, rel=0.05)


def test_issue21_item4_cli_band_sweep_per_compensation_inside_its_proven_bound(capsys, tmp_path, fit_json):
    path = tmp_path / "fit.json"
    path.write_text(json.dumps(fit_json))
    argv = (
        "synthesize",
        "--from-fit",
        str(path),
        "--band-spread",
        "5",
        "--no-knee",
        "--band-sweep",
        "1",
        "--json",
    )
    code, out, err = run(capsys, *argv)
    assert code == 0, err
    choice = json.loads(out)["compensation_choice"]
    proven = {c["compensation"]: c["position_error"] for c in choice["candidates"]}
    assert [s["compensation"] for s in choice["simulated"]] == list(proven)
    for s in choice["simulated"]:  # simulated (4 band members) inside the bound proven for that gain
        assert 0 < s["worst_position"] <= proven[s["compensation"]]
    assert choice["best_simulated"] in proven


def test_issue21_item4_free_delta_band_level_and_slope_against_brute_force():
    data = read_friction_csv(str(EXAMPLE))
    fit = json.loads(json.dumps(fit_friction(data.velocity, data.torque, delta="free", source="x").to_dict()))
    band = band_from_fit(fit, coverage=0.95)
    assert any(b.intervals["delta"][1] > b.intervals["delta"][0] for b in band.branches)
    lam, _ = band.worst_slope()
    level = mismatch_level(band)
    hat = (as_dict(band.nominal.positive), as_dict(band.nominal.negative))
    v = np.concatenate([np.geomspace(1e-7, 10.0, 3000), -np.geomspace(1e-7, 10.0, 3000)])
    fvA = band.viscous_in_A
    worst = 0.0
    for m in band.corners()[::64] + band.sample(10, seed=8):
        br = (as_dict(m.positive), as_dict(m.negative))
        fv_gap = np.where(v > 0, br[0]["Fv"] - hat[0]["Fv"], br[1]["Fv"] - hat[1]["Fv"])
        worst = max(worst, float(np.max(np.abs(force_ref(v, br, fvA) - force_ref(v, hat, fvA) - fv_gap * v))))
        slope = min(min_slope_ref(br[0]), min_slope_ref(br[1])) - fvA
        assert slope >= lam - 1e-6 * abs(lam)
    assert worst <= level.d
