"""Upper bounds (frictobs.synthesis.bounds): closed forms, and dual certificates re-checked in numpy."""

from __future__ import annotations

import numpy as np
import pytest

from frictobs.model.paper import ARM_FV_IN_A, ARM_INERTIA, PAPER_LAMBDA
from frictobs.model.problem import Problem
from frictobs.synthesis.bounds import closed_form_bound, prove_infeasible
from frictobs.synthesis.oracle import MarginOracle


def test_closed_forms_of_the_arm(arm):
    disk = closed_form_bound(Problem.of(arm, lam=PAPER_LAMBDA, max_pole_radius=50.0))
    assert disk.value == 50.0 and disk.limit == "max_pole_radius"
    k = closed_form_bound(Problem.of(arm, lam=PAPER_LAMBDA, max_k=200.0))
    assert k.limit == "max_k"
    assert k.value == pytest.approx(200.0 + (PAPER_LAMBDA + ARM_FV_IN_A) / ARM_INERTIA, rel=1e-12)
    both = closed_form_bound(Problem.of(arm, lam=PAPER_LAMBDA, max_pole_radius=1000.0, max_k=1000.0))
    assert both.limit == "max_k" and both.value == pytest.approx(904.115, abs=1e-3)


def _infeasible_at(problem, beta):
    oracle = MarginOracle(problem)
    oracle(0.5 * beta)  # centre the coordinates at a certified point first
    ev = oracle(beta)
    return oracle, ev


def test_dual_certificate_proves_the_k_bound(arm):
    """|k| <= 1000 with R = 1000: the supremum is 904.1 (closed form); at 920 a dual certificate
    proves infeasibility, re-checked in numpy, and excludes everything above 916."""
    problem = Problem.of(arm, lam=PAPER_LAMBDA, max_pole_radius=1000.0, max_k=1000.0)
    _, ev = _infeasible_at(problem, 920.0)
    assert ev.kind == "infeasible"
    bound = ev.payload
    assert bound.proven and bound.margin_bound < 0
    assert 904.1 < bound.excludes_from <= 920.0
    assert bound.uses_k  # the proof needs the |k| bound: it binds


def test_a_perturbed_dual_is_not_a_proof(arm):
    """The same multipliers, scaled wrongly in one block, no longer prove anything."""
    problem = Problem.of(arm, lam=PAPER_LAMBDA, max_pole_radius=1000.0, max_k=1000.0)
    oracle, _ = _infeasible_at(problem, 920.0)
    duals = oracle.solver.last_duals()
    assert prove_infeasible(oracle.best_coords, 920.0, duals).proven
    broken = {**duals, "decay": duals["decay"] + 10.0 * np.eye(2) * np.trace(duals["decay"])}
    assert not prove_infeasible(oracle.best_coords, 920.0, broken).proven


@pytest.mark.parametrize("R", [10.0, 100.0])
def test_above_the_disk_radius_is_proven_infeasible(arm, R):
    problem = Problem.of(arm, lam=PAPER_LAMBDA, max_pole_radius=R, max_k=1000.0)
    _, ev = _infeasible_at(problem, 1.05 * R)
    assert ev.kind == "infeasible" and R <= ev.excludes_from <= 1.05 * R
