"""Synthesis under a noise-gain limit (frictobs.analysis.noise_limit), against the arm's closed form and
a dense grid of limits decided by the exact noise gain."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from frictobs import InfeasibleError
from frictobs.analysis.noise import noise_gain
from frictobs.analysis.noise_limit import synthesize_noise_limited
from frictobs.bench import random_plant
from frictobs.model.paper import ARM_FV_IN_A, ARM_INERTIA, PAPER_LAMBDA
from frictobs.synthesis.observer import synthesize
from frictobs.synthesis.solve import LMICache

from .test_noise import _dense_gamma


@pytest.mark.parametrize("G", [110.0, 150.0, 200.0, 300.0])
def test_arm_reaches_the_closed_form_of_the_noise_limit(arm, G):
    """gamma >= |k| and SPR of the arm needs beta < |k| + (lambda + Fv)/J, so
    beta(G) < G + (lambda + Fv)/J; the design reaches 99 % of it, with gamma <= G (re-checked
    by a dense sweep)."""
    bound = G + (PAPER_LAMBDA + ARM_FV_IN_A) / ARM_INERTIA
    r = synthesize_noise_limited(arm, lam=PAPER_LAMBDA, max_noise_gain=G, max_pole_radius=1000.0)
    assert r.beta >= 0.99 * bound
    assert r.upper_bound.value == pytest.approx(bound, rel=1e-12)
    assert _dense_gamma(arm, PAPER_LAMBDA, r.design.L, r.design.k) <= G * (1 + 1e-9)
    assert r.noise.gamma <= G
    assert r.design.recheck().passed


def test_a_noise_limit_below_what_spr_needs_is_refused(arm):
    kmin = -(PAPER_LAMBDA + ARM_FV_IN_A) / ARM_INERTIA  # 95.885: SPR needs |k| above it
    with pytest.raises(InfeasibleError, match=r"SPR needs \|k\| > 95.88"):
        synthesize_noise_limited(arm, lam=PAPER_LAMBDA, max_noise_gain=0.999 * kmin)


@pytest.mark.parametrize(("n", "seed"), [(2, 2), pytest.param(3, 9, marks=pytest.mark.slow)])
def test_random_plants_at_least_as_fast_as_a_grid_of_limits(n, seed):
    """On a 6 x 6 grid of (R, K) the best design with exact gamma <= G is no faster."""
    pr = random_plant(n, seed)
    d0 = synthesize(pr.plant, lam=pr.lam, max_pole_radius=10.0, max_k=100.0, binding=False)
    G = 0.5 * noise_gain(d0.problem, d0.gains).gamma
    r = synthesize_noise_limited(pr.plant, lam=pr.lam, max_noise_gain=G, max_pole_radius=10.0, max_k=100.0)
    assert r.noise.gamma <= G
    cache, grid = LMICache(), []
    for R, K in itertools.product(np.geomspace(0.3, 10.0, 6), np.geomspace(3.0, 100.0, 6)):
        try:
            d = synthesize(
                pr.plant, lam=pr.lam, max_pole_radius=R, max_k=K, binding=False, cache=cache,
                controller_bandwidth=2.0,
            )  # fmt: skip
        except InfeasibleError:
            continue
        if noise_gain(d.problem, d.gains).gamma <= G:
            grid.append(d.beta)
    assert grid, "the grid found no admissible design: the test says nothing"
    assert r.beta >= max(grid) * (1 - 1e-6)


def _independent_rate_certified(plant, lam, L, k, beta) -> bool:
    """Theorem 1 at decay rate beta for these gains, from the definitions in numpy: M + beta I
    Hurwitz and Re T(jw - beta) > 0 on 0 and 4,000 log-spaced frequencies, with the tail
    lim w^2 Re T(jw - beta) > 0 (T(s) = H (sI - M)^-1 B, H B > 0)."""
    L, k = np.asarray(L, float), np.asarray(k, float).reshape(1, -1)
    H = plant.E - k @ plant.C
    Mb = plant.A - L @ plant.C - lam * plant.B @ H + beta * np.eye(plant.n)
    if np.max(np.linalg.eigvals(Mb).real) >= 0 or not (H @ plant.B).item() > 0:
        return False
    if not (-(H @ Mb @ plant.B).item()) > 0:
        return False
    w = np.concatenate(([0.0], np.geomspace(1e-3, 1e6, 4000)))
    Z = 1j * w[:, None, None] * np.eye(plant.n)[None] - Mb[None]
    T = (H[None] @ np.linalg.solve(Z, np.broadcast_to(plant.B.astype(complex), (w.size, plant.n, 1))))[
        :, 0, 0
    ]
    return bool(np.all(T.real > 0))


@pytest.mark.parametrize("G", [110.0, 150.0])
def test_item2_noise_limited_beta_sup_is_the_proven_closed_form(arm, G, capsys):
    """Issue 18 item 2: `synthesize --lambda -2.572 --max-noise-gain 110 --max-pole-radius 1000
    --no-knee --json` reported beta_sup = 14.11436, the dual bound of its (R, K) sub-problem,
    while the issue's gains (k = 109.999989, L = [126.8239, 1519.5716], |k| <= 110, poles within
    1000) certify beta = 14.1154. The JSON's beta_sup, its upper_bound and the stats bracket
    must be the closed form the text prints: for the arm (C B = 0) beta < (G |C Abar B| -
    E Abar B) / E B with Abar = A - lambda B E (computed here from the matrices)."""
    from .cli_runner import run

    lam = -2.572
    Abar = arm.A - lam * arm.B @ arm.E
    closed = (G * abs((arm.C @ Abar @ arm.B).item()) - (arm.E @ Abar @ arm.B).item()) / (arm.E @ arm.B).item()
    if G == 110.0:  # the gains are within the limits and certify more than 14.11436
        assert _independent_rate_certified(
            arm, lam, [[126.82390723450001], [1519.5715781284284]], [109.999989], 14.1150
        )
        assert closed > 14.1150
    code, out, _ = run(capsys, "synthesize", "--lambda", "-2.572", "--max-noise-gain", f"{G:g}",
                       "--max-pole-radius", "1000", "--no-knee", "--json")  # fmt: skip
    assert code == 0
    d = json.loads(out)
    assert d["beta_sup"] == pytest.approx(closed, rel=1e-12)
    assert d["upper_bound"]["value"] == d["beta_sup"] == d["noise_limit"]["upper_bound"]["value"]
    lo, hi = d["stats"]["bracket"]
    assert lo == d["beta"] <= hi == d["beta_sup"]
    code, text, _ = run(capsys, "synthesize", "--lambda", "-2.572", "--max-noise-gain", f"{G:g}",
                        "--max-pole-radius", "1000", "--no-knee")  # fmt: skip
    assert code == 0 and f"< {closed:.6g}, closed form" in text
