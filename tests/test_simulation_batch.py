"""The batch entry point: members equal single runs, bit for bit, whatever the order or chunking."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest

from frictobs import rotating_arm
from frictobs.errors import InputError
from frictobs.model.paper import (
    ARM_INERTIA,
    ENCODER_COUNTS,
    FIG4_T,
    NOMINAL_K,
    NOMINAL_L,
    NOMINAL_N,
    SAMPLE_RATE,
)
from frictobs.model.plant import Plant
from frictobs.model.problem import Gains
from frictobs.simulation import (
    Compensation,
    Integrator,
    Sampling,
    _driver,
    perturbed_frictions,
    simulate,
    simulate_batch,
)

GAINS = Gains(L=NOMINAL_L, k=NOMINAL_K, N=NOMINAL_N)
NOISY = Sampling(rate=SAMPLE_RATE, quantize=ENCODER_COUNTS, noise=1e-4)


def _members():
    """Six members that differ in plant friction, inertia, compensator model and noise seed."""
    arm = rotating_arm()
    frictions = perturbed_frictions(arm.friction, 6, spread=0.2, seed=11)
    plants = [rotating_arm(inertia=ARM_INERTIA * f) for f in (0.8, 0.9, 1.0, 1.1, 1.2, 1.3)]
    compensators = perturbed_frictions(arm.friction, 6, spread=0.05, seed=3)
    seeds = [(42, i) for i in range(6)]
    return arm, {"frictions": frictions, "plants": plants, "compensators": compensators, "seeds": seeds}


def _single(arm, cols, i, **kw):
    p = cols["plants"][i]
    plant = Plant(A=p.A, B=p.B, C=p.C, E=p.E, friction=cols["frictions"][i], name=p.name)
    sampling = Sampling(rate=SAMPLE_RATE, quantize=ENCODER_COUNTS, noise=1e-4, seed=cols["seeds"][i])
    comp = Compensation(model=cols["compensators"][i])
    return simulate(plant, gains=GAINS, model=arm, sampling=sampling, compensation=comp, **kw)


def test_every_member_is_the_single_run_with_its_inputs():
    arm, cols = _members()
    batch = simulate_batch(arm, gains=GAINS, T=1.0, sampling=NOISY, **cols)
    assert len(batch) == 6 and batch.seeds == tuple(cols["seeds"])
    for i in range(6):
        single = _single(arm, cols, i, T=1.0)
        np.testing.assert_array_equal(batch.x_final[i], single.x[-1])
        np.testing.assert_array_equal(batch.xhat_final[i], single.xhat[-1])
        assert batch.metrics[i] == single.metrics
    assert len({m.steady_state_error for m in batch.metrics}) == 6  # the members do differ
    json.dumps(batch.to_dict())


def test_results_do_not_depend_on_member_order_or_chunking(monkeypatch):
    arm, cols = _members()
    whole = simulate_batch(arm, gains=GAINS, T=0.5, sampling=NOISY, **cols)
    order = [4, 1, 5, 0, 3, 2]
    shuffled = simulate_batch(
        arm, gains=GAINS, T=0.5, sampling=NOISY, **{k: [v[i] for i in order] for k, v in cols.items()}
    )
    monkeypatch.setattr(_driver, "CHUNK_WORK", 101)  # chunks of 8 samples
    halves = [
        simulate_batch(arm, gains=GAINS, T=0.5, sampling=NOISY, **{k: v[s] for k, v in cols.items()})
        for s in (slice(0, 2), slice(2, 6))
    ]
    cut_metrics = halves[0].metrics + halves[1].metrics
    cut_x = np.vstack([h.x_final for h in halves])
    for j, i in enumerate(order):
        np.testing.assert_array_equal(shuffled.x_final[j], whole.x_final[i])
        assert shuffled.metrics[j] == whole.metrics[i]
    np.testing.assert_array_equal(cut_x, whole.x_final)
    assert cut_metrics == whole.metrics


def test_the_python_twin_runs_the_same_batch():
    pytest.importorskip("numba")
    arm, cols = _members()
    few = {k: v[:2] for k, v in cols.items()}
    nb = simulate_batch(arm, gains=GAINS, T=0.2, sampling=NOISY, **few)
    py = simulate_batch(
        arm, gains=GAINS, T=0.2, sampling=NOISY, integrator=Integrator(backend="python"), **few
    )
    np.testing.assert_allclose(py.x_final, nb.x_final, rtol=1e-12, atol=1e-15)
    assert [m.transitions for m in py.metrics] == [m.transitions for m in nb.metrics]


def test_batch_reports_hunting_divergence_and_progress_per_member():
    arm = rotating_arm()
    lab = Sampling(rate=SAMPLE_RATE, quantize=ENCODER_COUNTS, scheme="zoh")  # the ZOH controller hunts
    calls = []
    ok = simulate_batch(arm, gains=GAINS, frictions=[arm.friction] * 2, sampling=lab,
                        progress=lambda done, total: calls.append((done, total)))  # fmt: skip
    assert list(ok.hunting) == [True, True] and not ok.diverged.any()
    total = 2 * round(FIG4_T * SAMPLE_RATE) * 2  # members x samples x substeps
    assert calls[-1] == (total, total) and all(a[0] <= b[0] for a, b in itertools.pairwise(calls))
    unstable = Gains(L=NOMINAL_L, k=NOMINAL_K, N=[[8.0, 0.9]])
    bad = simulate_batch(arm, gains=unstable, frictions=[arm.friction] * 2, T=2.0, sampling=lab)
    assert bad.diverged.all() and all(m.diverged_at < 1.0 for m in bad.metrics)


@pytest.mark.parametrize(
    "kwargs,needle",
    [
        ({}, "at least one of frictions, plants, compensators or seeds"),
        ({"frictions": []}, "the batch is empty"),
        ({"frictions": [None]}, "frictions[0] must be a FrictionModel"),
        ({"plants": ["arm"]}, "plants[0] must be a Plant"),
        ({"frictions": [rotating_arm().friction] * 2, "seeds": [1]}, "differ in length"),
        ({"seeds": 3}, "seeds must be a sequence"),
        ({"frictions": [rotating_arm().friction], "threads": 0}, "threads must be an integer"),
    ],
)
def test_bad_batches_are_input_errors(kwargs, needle):
    if "threads" in kwargs:
        pytest.importorskip("numba")
    with pytest.raises(InputError) as info:
        simulate_batch(rotating_arm(), gains=GAINS, T=0.1, **kwargs)
    assert needle in str(info.value)


def test_member_plants_need_the_nominal_output_and_velocity_rows():
    arm = rotating_arm()
    other = Plant(A=arm.A, B=arm.B, C=[[2.0, 0.0]], E=arm.E, friction=arm.friction)
    with pytest.raises(InputError, match="C and E of the nominal plant"):
        simulate_batch(arm, gains=GAINS, plants=[other], T=0.1)
