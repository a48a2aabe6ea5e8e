"""frictobs' synthesis against a separately written reference bisection on seeded random plants.

The reference (tests/reference_synthesis.py) shares no code with the package: its own LMI,
scaling and bisection; its designs are decided by frictobs.checks.verification.verify (the exact
frequency-domain test). On every plant where the reference finds a design, frictobs must
find one too, with a decay rate of at least 99 % of the reference's, and every upper bound
frictobs reports as proven must lie above the reference's design.
"""

from __future__ import annotations

import numpy as np
import pytest

from frictobs import Plant, StructureError
from frictobs.errors import InfeasibleError
from frictobs.synthesis.observer import synthesize

from .reference_synthesis import reference_supremum

#: (R, K) pairs cycled over the seeds.
LIMITS = ((10.0, 100.0), (100.0, 1000.0), (5.0, 50.0))


def plant_of(seed: int):
    """Seeded random plant of the class: n = 2..8, m = 1..2, lambda in [-3, 3], limits cycled."""
    rng = np.random.default_rng([2026, seed])
    n, m = int(rng.integers(2, 9)), int(rng.integers(1, 3))
    plant = Plant(
        A=rng.normal(size=(n, n)),
        B=rng.normal(size=(n, 1)),
        C=rng.normal(size=(m, n)),
        E=rng.normal(size=(1, n)),
        name=f"random seed {seed}",
    )
    R, K = LIMITS[seed % len(LIMITS)]
    return plant, float(rng.uniform(-3.0, 3.0)), R, K


def compare(seed: int):
    """(reference beta or None, frictobs beta or None, frictobs' proven bound or None), or None
    when the seed does not give a plant of the class."""
    try:
        plant, lam, R, K = plant_of(seed)
    except StructureError:
        return None
    ref = reference_supremum(plant, lam, R, K)
    try:
        d = synthesize(plant, lam=lam, max_pole_radius=R, max_k=K, binding=False)
    except InfeasibleError:
        return (None if ref is None else ref[0], None, None, plant.n, plant.m)
    assert d.recheck().passed
    return (None if ref is None else ref[0], d.beta, d.beta_sup, plant.n, plant.m)


def _check(rows):
    ratios = []
    for seed, (ref, ours, bound, n, m) in rows.items():
        if ref is None:
            continue
        assert ours is not None, f"seed {seed}: the reference finds beta = {ref:.6g}, frictobs declined"
        assert ours >= 0.99 * ref, (
            f"seed {seed} (n={n}, m={m}): {ours:.6g} < 99 % of the reference's {ref:.6g}"
        )
        if bound is not None:
            assert bound >= ref, (
                f"seed {seed}: proven bound {bound:.6g} below the reference's design {ref:.6g}"
            )
        ratios.append(ours / ref)
    return np.array(ratios)


def test_twelve_plants():
    """Seeds 0-11: n from 2 to 8, both m; four of them have a reference design."""
    rows = {s: r for s in range(12) if (r := compare(s)) is not None}
    ratios = _check(rows)
    assert ratios.size >= 4


@pytest.mark.slow
def test_forty_plants():
    rows = {s: r for s in range(40) if (r := compare(s)) is not None}
    ratios = _check(rows)
    assert ratios.size >= 15


@pytest.mark.slow
def test_three_hundred_plants(capsys):
    """>= 300 plants of the class with both signs of lambda and three (R, K) pairs."""
    rows = {}
    seed = 40
    while len(rows) < 300:
        got = compare(seed)
        if got is not None:
            rows[seed] = got
        seed += 1
    ratios = _check(rows)
    both = sum(r[0] is not None for r in rows.values())
    assert both >= 150 and {r[4] for r in rows.values()} == {1, 2}
    q = np.percentile(ratios, [0, 5, 25, 50, 75, 95, 100])
    with capsys.disabled():
        print(
            f"\n  frictobs / reference over {ratios.size} plants with a reference design "
            f"(of {len(rows)}): min {q[0]:.4f}, 5% {q[1]:.4f}, 25% {q[2]:.4f}, median {q[3]:.4f}, "
            f"75% {q[4]:.4f}, 95% {q[5]:.4f}, max {q[6]:.4f}"
        )
