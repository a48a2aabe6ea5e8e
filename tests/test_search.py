"""The search for the supremum (frictobs.synthesis.search) against oracles with a known answer."""

from __future__ import annotations

import math

import pytest

from frictobs.synthesis.search import Evaluation, UnboundedError, search_supremum


def _oracle(sup: float, *, proof: bool = True, jump: float = 0.0, unknown_above: float = math.inf):
    """Feasible below ``sup`` (exact rate beta + jump (sup - beta), at most sup); above it
    infeasible with a proof excluding [beta, inf), or unknown."""
    calls = []

    def evaluate(beta: float) -> Evaluation:
        calls.append(beta)
        if beta >= unknown_above:
            return Evaluation(beta, "unknown")
        scale = sup if 0 < sup < math.inf else 1.0
        if beta < sup:
            rate = beta + jump * (sup - beta) if sup < math.inf else beta
            margin = min((sup - beta) / scale, 1.0)
            return Evaluation(beta, "feasible", margin=margin, rate=rate, payload=("gains", beta))
        if proof:
            return Evaluation(
                beta, "infeasible", margin=-(beta - sup) / scale, excludes_from=beta, payload="proof"
            )
        return Evaluation(beta, "unknown", margin=-(beta - sup) / scale)

    return evaluate, calls


@pytest.mark.parametrize("sup", [0.003, 0.7, 9.99, 99.5])
def test_converges_under_a_closed_form_bound(sup):
    evaluate, _ = _oracle(sup)
    b = search_supremum(
        evaluate, start=5.0, hi=10.0 if sup < 10 else 100.0, hi_source="closed form", rtol=1e-3
    )
    assert b.best is not None
    assert b.lo <= sup and b.lo >= (1 - 1e-3) * b.hi
    assert b.hi_proven >= sup


def test_a_tight_closed_form_takes_few_evaluations():
    evaluate, calls = _oracle(10.0)  # the supremum is the bound itself
    b = search_supremum(evaluate, start=5.0, hi=10.0, hi_source="closed form", rtol=1e-3)
    assert b.lo >= 0.999 * 10.0 and len(calls) <= 5


def test_an_exact_rate_at_the_supremum_closes_the_bracket_quickly():
    evaluate, calls = _oracle(2.0, jump=1.0)  # the gains' exact rate is the supremum itself
    b = search_supremum(evaluate, start=5.0, hi=10.0, hi_source="closed form", rtol=1e-3)
    assert b.lo == pytest.approx(2.0) and len(calls) <= 4


def test_unknown_answers_are_soft_bounds_never_proofs():
    evaluate, _ = _oracle(2.0, proof=False)
    b = search_supremum(evaluate, start=5.0, hi=10.0, hi_source="closed form", rtol=1e-3)
    assert b.hi_proven == 10.0 and b.hi_source == "closed form"  # only the closed form is proven
    assert b.hi_soft is not None and b.lo >= 0.99 * b.hi_soft


def test_without_any_bound_the_search_grows_or_gives_up():
    evaluate, _ = _oracle(1e3)
    b = search_supremum(evaluate, start=1.0, hi=None, hi_source="", rtol=1e-3, cap=1e6)
    assert b.lo == pytest.approx(1e3, rel=1e-3)
    evaluate, _ = _oracle(math.inf)
    with pytest.raises(UnboundedError):
        search_supremum(evaluate, start=1.0, hi=None, hi_source="", rtol=1e-3, cap=1e6)


def test_nothing_feasible():
    evaluate, _ = _oracle(0.0)
    b = search_supremum(evaluate, start=5.0, hi=10.0, hi_source="closed form", rtol=1e-3)
    assert b.best is None and b.lo == 0.0
