"""Issue 19, item 3: the input-to-state bound of the implicit error map in the encoder quantum
(frictobs.controller.iss).

References share no code with frictobs: the perturbed map is ``tests/independent_implicit.py``
(numpy inverse, Stribeck branches written out, bisection on v) fed y = C x+ + n, the closed loop
of the ultimate-bound check is a scalar loop written out below (its own Newton solve of the
inclusion), and the gain of the quantum is recomputed from ``numpy.linalg.inv``.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from frictobs.controller.iss import implicit_iss_bound, iss_constants
from frictobs.errors import InputError, StructureError
from frictobs.model.encoder import encoder_quantum
from frictobs.model.paper import FIG4_X0, FIG4_XHAT0

from . import independent_implicit as ind
from .cli_runner import run
from .sim_designs import arm_design

RATES = np.logspace(1.0, 6.0, 11)  # 10 Hz to 1 MHz
PAIRS = 10_000
Q = encoder_quantum(20000.0)


@pytest.fixture(scope="module")
def table2(arm):
    return arm_design(arm, 98.0, (100.0, 80.0))  # Table II's gains, certified by hand


@pytest.fixture(scope="module")
def fast(arm):
    return arm_design(arm, 150.0, (200.0, 5000.0))


def _bound(d, rate, quantum=Q):
    p = d.plant
    P = d.certificate.P
    return implicit_iss_bound(
        p.A, p.B, p.C, p.E, d.L, d.k, P, beta=d.beta, lam=d.lam, rate=rate, quantum=quantum
    )


def _gain_reference(d, h):
    """c from numpy.linalg.inv: max over the two ends theta of |(h G L - (1 - theta)/b h G B w)|_P / 2."""
    p = d.plant
    G = np.linalg.inv(np.eye(2) - h * (p.A - d.L @ p.C))
    GB, GL = h * G @ p.B.ravel(), h * G @ d.L.ravel()
    H = p.E.ravel() - float(d.k[0]) * p.C.ravel()
    b = float(H @ GB)
    w = float(H @ GL) + float(d.k[0])
    P = d.certificate.P
    ends = (0.0, 1.0 / (1.0 + b * d.lam))
    return max(0.5 * math.sqrt(z @ P @ z) for z in (GL - (1.0 - t) / b * w * GB for t in ends))


def _pairs(rng, d, h, count):
    """Plant and observer states and torques as the contraction test's (stick and slide at every
    rate), a quarter of them with e = 0 exactly (the noise alone acts); the noise uniform in
    [-q/2, q/2], a tenth of it at +-q/2 and 30 % log-uniform down to 1e-6 q/2 (so that a
    noisy observer still sticks at the fast rates)."""
    k = float(d.k[0])
    top = 1.0 + max(0.0, math.log10(h * 1e3))
    x1 = rng.uniform(-2.0, 2.0, count)
    x2 = rng.choice([-1.0, 1.0], count) * 10.0 ** rng.uniform(-9.0, top, count)
    xh1 = x1 + rng.normal(0.0, 1e-3, count) * 10.0 ** rng.uniform(-6.0, 0.0, count)
    vh = rng.choice([-1.0, 1.0], count) * 10.0 ** rng.uniform(-9.0, top, count)
    xh2 = vh - k * (x1 - xh1)
    x, xh = np.column_stack([x1, x2]), np.column_stack([xh1, xh2])
    same = rng.random(count) < 0.25
    xh[same] = x[same]
    u = rng.uniform(-3.0, 3.0, count)
    n = rng.uniform(-0.5 * Q, 0.5 * Q, count)
    pick = rng.random(count)
    edge, small = pick < 0.1, pick > 0.7
    n[edge] = np.sign(n[edge]) * 0.5 * Q
    n[small] = np.sign(n[small]) * 0.5 * Q * 10.0 ** rng.uniform(-6.0, 0.0, np.count_nonzero(small))
    return x, xh, u, n, same


@pytest.mark.parametrize("which", ["table2", "fast"])
def test_issue19_item3_iss_bound_holds_on_random_pairs_with_encoder_noise(table2, fast, which):
    """sqrt(V(e+)) <= rho sqrt(V(e)) + 2 c |n| and (1 + 2 beta h) V(e+) <= V(e) + alpha n^2 +
    2 h |n| gamma sqrt(V(e+)) on 1e4 random pairs and noise values per rate, 10 Hz to 1 MHz, the
    plant and the observer stepped by the independent numpy map with y = C x+ + n: 0 violations.
    The gain c is the independent one, and attained (a stuck observer with e = 0); half of it is
    violated."""
    d = table2 if which == "table2" else fast
    p = d.plant
    P, beta = d.certificate.P, d.beta
    pos, neg = ind.branches(p.friction)
    rng = np.random.default_rng(1903 + (which == "fast"))
    for rate in RATES:
        h = 1.0 / rate
        bound = _bound(d, rate)
        c_ref = _gain_reference(d, h)
        assert bound.gain == pytest.approx(c_ref, rel=1e-9)
        assert bound.rho == pytest.approx(1.0 / math.sqrt(1.0 + 2.0 * beta * h), rel=1e-15)
        x, xh, u, n, same = _pairs(rng, d, h, PAIRS)
        xp, _, _, pstick = ind.plant_step(p.A, p.B, p.E, h, x, u, pos, neg)
        y = xp @ p.C.T + n[:, None]
        xhp, _, _, ostick = ind.observer_step(p.A, p.B, p.C, p.E, d.L, d.k, h, xh, y, u, pos, neg)
        for case in (pstick & ostick, ~pstick & ostick, pstick & ~ostick, ~pstick & ~ostick):
            assert case.mean() >= 0.0005, (rate, case.mean())
        e, ep = x - xh, xp - xhp
        s = np.sqrt(np.einsum("ij,jk,ik->i", e, P, e))
        sp = np.sqrt(np.einsum("ij,jk,ik->i", ep, P, ep))
        # rounding allowance: e+ is a difference of states each rounded to ~eps |x| (64 eps per state)
        size = np.abs(x).max(1) + np.abs(xh).max(1) + np.abs(xp).max(1) + np.abs(xhp).max(1)
        tol = 64 * 2.2e-16 * size * math.sqrt(np.linalg.norm(P, 2))
        an = np.abs(n)
        lin = sp - (bound.rho * s + 2.0 * bound.gain * an)
        assert np.count_nonzero(lin > tol + 1e-12 * sp) == 0, (rate, float(np.max(lin)))
        quad = (1.0 + 2.0 * beta * h) * sp**2 - (s**2 + bound.alpha * n**2 + 2.0 * h * an * bound.gamma * sp)
        qtol = 2.0 * (sp + s + 1e-300) * tol + 1e-11 * (s**2 + sp**2 + bound.alpha * n**2)
        assert np.count_nonzero(quad > qtol) == 0, (rate, float(np.max(quad / (s**2 + bound.alpha * n**2))))
        # the gain is attained: with e = 0, the observer stuck with and without the noise (the
        # plant stuck) moves by exactly 2 c |n| (theta = 0)
        stuck = same & ostick & pstick & (an > 0)
        ratio = sp[stuck] / (2.0 * bound.gain * an[stuck])
        assert ratio.size >= 5, rate
        assert ratio[np.argmax(an[stuck])] == pytest.approx(1.0, rel=1e-6), (
            rate
        )  # the largest n: least rounding
        half = sp - (bound.rho * s + bound.gain * an)
        assert np.count_nonzero(half > tol) > 0, rate  # the check can fail


def test_issue19_item3_ultimate_bounds_in_closed_form(table2):
    """The ultimate bounds from their constants: c q / (1 - rho), the fixed point of the quadratic
    bound (checked to solve its quadratic), the velocity and position bounds by Cauchy-Schwarz."""
    b = _bound(table2, 5000.0)
    h, beta, nu = 1.0 / 5000.0, table2.beta, 0.5 * Q
    assert b.ultimate_linear == pytest.approx(b.gain * Q / (1.0 - b.rho), rel=1e-9)
    s = b.ultimate_quadratic
    assert (1 + 2 * beta * h) * s**2 == pytest.approx(
        s**2 + b.alpha * nu**2 + 2 * h * nu * b.gamma * s, rel=1e-12
    )
    assert b.ultimate == min(b.ultimate_linear, b.ultimate_quadratic) == b.ultimate_quadratic
    Pinv = np.linalg.inv(table2.certificate.P)
    assert b.velocity == pytest.approx(math.sqrt(Pinv[1, 1]) * b.ultimate, rel=1e-12)
    assert b.position_counts == pytest.approx(math.sqrt(Pinv[0, 0]) * b.ultimate / Q, rel=1e-12)
    # the quadratic constants from their definitions (numpy, the arm's matrices)
    p, k, lam = table2.plant, float(table2.k[0]), table2.lam
    H = p.E.ravel() - k * p.C.ravel()
    Bv = p.B.ravel()
    L2 = table2.L.ravel() - lam * k * Bv
    M = p.A - table2.L @ p.C - lam * np.outer(Bv, H)
    HB = float(H @ Bv)
    assert b.alpha == pytest.approx((k * k + 2 * h * k * float(H @ L2)) / HB, rel=1e-12)
    g = table2.certificate.P @ L2 + k / HB * M.T @ H
    assert b.gamma == pytest.approx(math.sqrt(g @ Pinv @ g), rel=1e-9)


def _g(s, br):
    u = (s / br["vs"]) ** br["delta"]
    shape = math.exp(-u) if br["form"] == "exp" else 1.0 / (1.0 + u)
    return br["Fc"] + (br["Fs"] - br["Fc"]) * shape + br["Fv"] * s


def _dg(s, br):
    u = (s / br["vs"]) ** br["delta"]
    du = br["delta"] / br["vs"] * (s / br["vs"]) ** (br["delta"] - 1.0) if s > 0 or br["delta"] == 1 else 0.0
    dshape = -math.exp(-u) * du if br["form"] == "exp" else -du / (1.0 + u) ** 2
    return (br["Fs"] - br["Fc"]) * dshape + br["Fv"]


def _solve(a, b, pos, neg):
    """(v, f): v = a - b f, f in F(v), by Newton on s + b g(s) = |a| kept inside its bracket."""
    if -b * neg["Fs"] <= a <= b * pos["Fs"]:
        return 0.0, a / b
    br, sg = (pos, 1.0) if a > 0 else (neg, -1.0)
    aa = abs(a)
    lo, hi = 0.0, aa
    s = 0.5 * aa
    for _ in range(100):
        r = s + b * _g(s, br) - aa
        if r > 0:
            hi = s
        else:
            lo = s
        sn = s - r / (1.0 + b * _dg(s, br))
        if not lo < sn < hi:
            sn = 0.5 * (lo + hi)
        if abs(sn - s) <= 1e-15 * aa:
            s = sn
            break
        s = sn
    return sg * s, sg * _g(s, br)


def _closed_loop(d, rate, T, x0, xh0):
    """The implicit scheme's loop with the plant stepped by the same backward Euler, y rounded to
    the quantum: sqrt(V(e_j)) for j = 0..K (written out, scalar)."""
    p = d.plant
    pos, neg = ind.branches(p.friction)
    h = 1.0 / rate
    Gp = np.linalg.inv(np.eye(2) - h * p.A)
    Go = np.linalg.inv(np.eye(2) - h * (p.A - d.L @ p.C))
    Bv, Lv, Nv, E = p.B.ravel(), d.L.ravel(), d.N.ravel(), p.E.ravel()
    k = float(d.k[0])
    H = E - k * p.C.ravel()
    GBp, GBo, GLo = h * Gp @ Bv, h * Go @ Bv, h * Go @ Lv
    bp, bo = float(E @ GBp), float(H @ GBo)
    x, xh, u = np.array(x0, float), np.array(xh0, float), 0.0
    P = d.certificate.P
    out = [math.sqrt((x - xh) @ P @ (x - xh))]
    for _ in range(round(T * rate)):
        r = Gp @ x + GBp * u
        _, fx = _solve(float(E @ r), bp, pos, neg)
        x = r - GBp * fx
        y = Q * math.floor(x[0] / Q + 0.5)
        ro = Go @ xh + GBo * u + GLo * y
        _, f = _solve(float(H @ ro) + k * y, bo, pos, neg)
        xh = ro - GBo * f
        u = float(Nv @ xh) + f
        out.append(math.sqrt((x - xh) @ P @ (x - xh)))
    return np.array(out)


@pytest.mark.parametrize("rate", [1000.0, pytest.param(5000.0, marks=pytest.mark.slow)])
def test_issue19_item3_ultimate_bound_holds_in_a_simulated_run(fast, rate, capsys):
    """The loop simulated by the independent scalar map from Fig. 4's start and two others: every
    sample within rho^j s_0 + c q (1 - rho^j) / (1 - rho) and within the quadratic bound's
    s* + rho^j (s_0 - s*)+; the ratio of the final second's error to the ultimate bound reported."""
    b = _bound(fast, rate)
    worst = 0.0
    for x0, xh0 in ((FIG4_X0, FIG4_XHAT0), ((0.5, 0.0), (0.45, 0.3)), ((-0.05, 0.0), (-0.048, -0.01))):
        s = _closed_loop(fast, rate, 2.0, x0, xh0)
        j = np.arange(s.size)
        rj = b.rho**j
        lin = rj * s[0] + b.ultimate_linear * (1.0 - rj)
        quad = b.ultimate_quadratic + rj * max(s[0] - b.ultimate_quadratic, 0.0)
        assert np.all(s <= np.minimum(lin, quad) * (1 + 1e-9) + 1e-12)
        worst = max(worst, float(np.max(s[-int(rate) :])))
    assert worst <= b.ultimate
    with capsys.disabled():
        print(
            f"\n  ISS at {rate:g} Hz: simulated sqrt(V) over the final second {worst:.4g}, "
            f"bound {b.ultimate:.4g}, ratio {worst / b.ultimate:.3g}"
        )


def test_issue19_item3_bad_input_is_a_clear_error(table2, arm):
    p = table2.plant
    args = (p.A, p.B, p.C, p.E, table2.L, table2.k)
    with pytest.raises(InputError, match="quantum"):
        implicit_iss_bound(
            *args, table2.certificate.P, beta=table2.beta, lam=table2.lam, rate=5000.0, quantum=0.0
        )
    with pytest.raises(InputError, match="rate"):
        implicit_iss_bound(
            *args, table2.certificate.P, beta=table2.beta, lam=table2.lam, rate=-1.0, quantum=Q
        )
    with pytest.raises(InputError, match="P must be"):
        iss_constants(*args, np.eye(3), lam=table2.lam, h=2e-4)
    with pytest.raises(StructureError, match="positive definite"):
        iss_constants(*args, -np.eye(2), lam=table2.lam, h=2e-4)
    with pytest.raises(InputError, match="one measured output"):
        iss_constants(
            p.A, p.B, np.eye(2), p.E, np.eye(2), [1.0, 0.0], table2.certificate.P, lam=table2.lam, h=2e-4
        )


def test_issue19_item3_synthesize_and_verify_print_the_iss_bound(capsys, table2):
    base = ("verify", "--k", "98", "--L", "100", "80", "--N", "-8", "-0.9", "--rate", "5000")
    code, out, err = run(capsys, *base)
    assert code == 0, err
    line = next(ln for ln in out.splitlines() if ln.startswith("  ISS bound"))
    assert f"q = {encoder_quantum(20000.0):.6g} rad" in line  # the paper's encoder by default
    scope = out.splitlines()[out.splitlines().index(line) + 1]
    assert "error map" in scope and "continuous plant" in scope
    code, out, err = run(capsys, *base, "--quantize", "4000", "--json")
    data = json.loads(out)["implicit_iss_bound"]
    assert data["quantum"] == pytest.approx(encoder_quantum(4000.0), rel=1e-15)
    beta = json.loads(out)["implicit_certificate"]["beta"]
    p = table2.plant
    P = np.array(json.loads(out)["P"])
    ref = implicit_iss_bound(p.A, p.B, p.C, p.E, table2.L, table2.k, P, beta=beta,
                             lam=table2.lam, rate=5000.0, quantum=encoder_quantum(4000.0))  # fmt: skip
    assert data["ultimate"] == pytest.approx(ref.ultimate, rel=1e-9)
    code, out, err = run(capsys, *base, "--json")
    assert data["ultimate"] == pytest.approx(
        5.0 * json.loads(out)["implicit_iss_bound"]["ultimate"], rel=1e-12
    )
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572", "--rate", "5000", "--no-knee", "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["implicit_iss_bound"]["rate"] == 5000.0 and "scope" in data["implicit_iss_bound"]
    assert data["implicit_iss_bound"]["position_counts"] > 0
