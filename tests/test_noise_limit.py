"""Synthesis under a noise-gain limit (frictobs.analysis.noise_limit), against the arm's closed form and
a dense grid of limits decided by the exact noise gain."""

from __future__ import annotations

import itertools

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


@pytest.mark.parametrize(("n", "seed"), [(2, 2), (3, 9)])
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
