"""Issue 17, items 2 and 4: entry points take the values (a Problem, Gains, a Design), validate
once and carry a design's re-check; library messages name Python parameters and the command
line maps them to its flags through one table.

The references share no code with frictobs: the closed form beta < R of a binding pole disk
(every observer pole has |s| < R, so the decay rate -max Re eig(M) is below R), the
independent numpy KYP check of ``tests/independent.py``, and the package's source read with
``ast``.
"""

from __future__ import annotations

import ast
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from frictobs import Gains, InfeasibleError, InputError, Problem, synthesize, tradeoff, verify
from frictobs.cli import build_parser, main
from frictobs.cli._flags import FLAGS, as_flags, option_flags
from frictobs.model.paper import NOMINAL_K, NOMINAL_L, NOMINAL_N, PAPER_LAMBDA
from tests.cli_runner import run
from tests.independent import independent_check

PACKAGE = Path(__file__).resolve().parents[1] / "frictobs"

#: Files exempt from the counts below (none: every library module is counted).
OWNED_ELSEWHERE: set[str] = set()


def _library_files() -> list[Path]:
    return [f for f in sorted(PACKAGE.rglob("*.py")) if f.relative_to(PACKAGE).parts[0] != "cli"]


def _message_strings(path: Path) -> list[tuple[int, str]]:
    """(line, text) of every string constant of a module except docstrings (f-string parts
    included)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    docs = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            first = node.body[0] if node.body else None
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                docs.add(id(first.value))
    return [
        (node.lineno, node.value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in docs
    ]


# -- item 2: a design's re-check is done once and carried with it ---------------------------------


@pytest.fixture
def recheck_counter(monkeypatch):
    """Counts the computations of a design's re-check, per design (the designs are kept alive,
    so that no id is reused)."""
    import frictobs.synthesis.design as design_module

    original = design_module.recheck_design
    seen: list = []

    def counting(design, **kwargs):
        seen.append(design)
        return original(design, **kwargs)

    monkeypatch.setattr(design_module, "recheck_design", counting)
    return seen


def test_item2_synthesize_rechecks_its_design_exactly_once_without_the_knee(
    recheck_counter, tmp_path, capsys
):
    # synthesis, the summary, the JSON written by --out (to_dict) and the figure all use one re-check
    out, png = tmp_path / "d.json", tmp_path / "d.png"
    code = main(["synthesize", "--lambda", "-2.572", "--no-knee", "--out", str(out), "--plot", str(png)])
    printed = capsys.readouterr().out
    assert code == 0
    assert "verification (numpy, independent of the solver): PASSED" in printed
    assert out.stat().st_size > 0 and png.stat().st_size > 0
    assert len(recheck_counter) == 1


def test_item2_synthesize_rechecks_each_design_once_with_the_knee(recheck_counter, capsys):
    code = main(["synthesize", "--lambda", "-2.572", "--json"])
    capsys.readouterr()
    assert code == 0
    designs = {id(d) for d in recheck_counter}
    # the printed design and the knee's design: the knee is located from the searches of the 12
    # radii (R = 100, the design's own limits, is the printed design itself) and only the knee,
    # the one design of the curve that is printed, is certified (issue 18, item 18)
    assert len(designs) == len(recheck_counter) == 2
    printed, knee = recheck_counter
    assert printed.limits.max_pole_radius == 100.0
    assert knee.limits.max_pole_radius == pytest.approx(2.0 * 50.0 ** (7 / 11))  # the 8th of 12 radii


def test_item2_the_plant_type_is_checked_once_per_synthesize_run(monkeypatch, capsys):
    import frictobs.model.plant as plant_module

    original = plant_module.as_plant
    calls: list[str] = []

    def counting(name, value, **kwargs):
        calls.append(name)
        return original(name, value, **kwargs)

    for module in [m for name, m in sys.modules.items() if name.startswith("frictobs")]:
        if getattr(module, "as_plant", None) is original:
            monkeypatch.setattr(module, "as_plant", counting)
    assert main(["synthesize", "--lambda", "-2.572", "--no-knee", "--json"]) == 0
    capsys.readouterr()
    assert calls == ["plant"]


def test_item2_synthesize_takes_a_problem_and_the_plant_form_builds_the_same(arm):
    problem = Problem.of(arm, lam=PAPER_LAMBDA, max_pole_radius=40.0, max_k=1000.0)
    from_value = synthesize(problem, binding=False)
    from_plant = synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=40.0, binding=False)
    assert from_value.problem is problem and from_value.lambda_source == "given"
    np.testing.assert_array_equal(from_value.L, from_plant.L)
    np.testing.assert_array_equal(from_value.k, from_plant.k)
    assert from_value.beta == from_plant.beta
    # the pole disk binds on the arm: the closed form beta < R, reached within the search's rtol
    assert 40.0 * (1 - 2e-3) < from_value.beta < 40.0
    p = arm
    d = from_value
    assert independent_check(p.A, p.B, p.C, p.E, PAPER_LAMBDA, d.L, d.k, d.certificate.P, d.beta) == []


def test_item2_a_limit_beside_a_problem_is_refused_naming_it(arm):
    problem = Problem.of(arm, lam=PAPER_LAMBDA, max_pole_radius=40.0)
    with pytest.raises(InputError, match=r"^max_k cannot be given beside a Problem"):
        synthesize(problem, max_k=5.0)
    with pytest.raises(InputError, match=r"^lam cannot be given beside a Problem"):
        verify(problem, Gains(L=NOMINAL_L, k=NOMINAL_K), lam=-1.0)
    with pytest.raises(InputError, match="give either gains or k, L and N"):
        verify(problem, Gains(L=NOMINAL_L, k=NOMINAL_K), k=NOMINAL_K)


def test_item2_verify_takes_a_problem_and_gains(arm):
    gains = Gains(L=NOMINAL_L, k=NOMINAL_K, N=NOMINAL_N)
    by_value = verify(Problem(arm, PAPER_LAMBDA), gains, certificate=False)
    by_keywords = verify(arm, k=NOMINAL_K, L=NOMINAL_L, N=NOMINAL_N, lam=PAPER_LAMBDA, certificate=False)
    assert by_value.gains is gains
    assert by_value.passed and by_keywords.passed
    assert by_value.beta_sup == by_keywords.beta_sup
    # Theorem 1's decay rate cannot exceed that of M = A - L C - lambda B H (independent numpy)
    A, B, C, E = arm.A, arm.B, arm.C, arm.E
    H = E - np.atleast_2d(NOMINAL_K) @ C
    M = A - np.reshape(NOMINAL_L, (2, 1)) @ C - PAPER_LAMBDA * B @ H
    assert 0 < by_value.beta_sup <= -max(np.linalg.eigvals(M).real) * (1 + 1e-9)


def test_item2_tradeoff_takes_a_problem_whose_limits_it_shares(arm):
    problem = Problem.of(arm, lam=PAPER_LAMBDA, max_pole_radius=30.0, max_k=1000.0)
    curve = tradeoff(problem, radii=[10.0, 30.0])
    assert [p.radius for p in curve.points] == [10.0, 30.0]
    for point in curve.points:
        assert point.max_k == 1000.0 and point.design.limits.max_k == 1000.0
        assert point.radius * (1 - 2e-3) < point.beta < point.radius  # the closed form beta < R
        options = point.synthesize_options()
        assert options["max_pole_radius"] == point.radius and options["max_k"] == 1000.0
        # one N for the curve: poles at -R0/5 (1, 1.2) of the top radius R0 = 30
        assert sorted(float(complex(z).real) for z in options["poles"]) == pytest.approx([-7.2, -6.0])


def _isinstance_plant_sites(path: Path) -> list[str]:
    """``isinstance(..., Plant)`` calls of a module outside the function ``as_plant``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    inside = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and node.name == "as_plant":
            inside |= {id(n) for n in ast.walk(node)}
    out = []
    for node in ast.walk(tree):
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id == "isinstance"
            and len(node.args) == 2
            and "Plant" in re.findall(r"\w+", ast.unparse(node.args[1]))
            and id(node) not in inside
        ):
            out.append(f"{path.relative_to(PACKAGE)}:{node.lineno}")
    return out


def test_item2_the_plant_type_is_checked_only_by_as_plant():
    sites = [s for f in sorted(PACKAGE.rglob("*.py")) for s in _isinstance_plant_sites(f)]
    assert {s.split(":")[0] for s in sites} <= OWNED_ELSEWHERE, sites
    # the reader finds what it looks for
    assert _isinstance_plant_sites(PACKAGE / "model" / "plant.py") == []
    assert "isinstance(value, Plant)" in (PACKAGE / "model" / "plant.py").read_text()


#: The hand-written integer check the helpers replace: ``isinstance(x, bool) or not
#: isinstance(x, (int, ...)``.
_HAND_INT = re.compile(r"isinstance\((\w[\w.]*), bool\) or not isinstance\(\1, \((int|numbers\.Integral)")


def test_item2_integer_and_entry_size_checks_have_one_home():
    hand, sizes = [], []
    for f in sorted(PACKAGE.rglob("*.py")):
        rel = str(f.relative_to(PACKAGE))
        text = f.read_text(encoding="utf-8")
        hand += [rel for _ in _HAND_INT.finditer(text)]
        if rel != "_validate.py" and re.search(r">\s*(MAX_ENTRY|1e100)\b", text):
            sizes.append(rel)
    assert set(hand) <= OWNED_ELSEWHERE, hand
    assert sizes == [], sizes
    assert _HAND_INT.search("if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:")


# -- item 4: library messages name parameters; the command line shows its flags -------------------

_FLAG = re.compile(r"(?<![\w-])--[a-z][a-z0-9-]*")


def test_item4_no_library_message_names_a_command_line_flag():
    found = [
        f"{f.relative_to(PACKAGE)}:{line}: {text!r}"
        for f in _library_files()
        for line, text in _message_strings(f)
        if _FLAG.search(text)
    ]
    assert {s.split(":")[0] for s in found} <= OWNED_ELSEWHERE, "\n".join(found)
    assert _FLAG.search("a larger --max-k is faster") and not _FLAG.search("x -- y, -2.5, a-b")


def test_item4_every_parameter_a_library_message_names_has_a_flag():
    parser = build_parser()
    options = {
        opt
        for action in parser._subparsers._group_actions
        for sub in action.choices.values()
        for a in sub._actions
        for opt in a.option_strings
    }
    assert set(FLAGS.values()) <= options, set(FLAGS.values()) - options
    named = {
        name
        for f in _library_files()
        if str(f.relative_to(PACKAGE)) not in OWNED_ELSEWHERE
        for _, text in _message_strings(f)
        for name in re.findall(r"`([A-Za-z_]\w*)`", text)
    }
    assert named and named <= set(FLAGS), sorted(named - set(FLAGS))


def test_item4_the_table_turns_parameters_into_flags():
    assert as_flags("`max_noise_gain` = 40 admits no design; raise `max_noise_gain`") == (
        "--max-noise-gain 40 admits no design; raise --max-noise-gain"
    )
    assert as_flags("give `N` or `poles`; A + B N") == "give --N or --poles; A + B N"
    assert as_flags("`not_a_parameter` stays") == "`not_a_parameter` stays"
    assert option_flags({"max_pole_radius": 24.10981, "max_k": 1000.0, "poles": ["-24", "-20"]}) == (
        "--max-pole-radius 24.1098 --max-k 1000 --poles -24 -20"
    )


def test_item4_a_python_call_is_told_the_parameter_and_the_cli_its_flag(arm, capsys):
    # SPR needs |k| > -(lambda + Fv)/J = 95.88 on the arm (C B = 0): max_k = 90 admits no design
    with pytest.raises(InfeasibleError) as info:
        synthesize(arm, lam=PAPER_LAMBDA, max_pole_radius=None, max_k=90.0)
    assert "`max_k` = 90 is below what SPR needs (|k| > 95.88" in str(info.value)
    assert "--max-k" not in str(info.value)
    code, _, err = run(capsys, "synthesize", "--lambda", "-2.572", "--max-k", "90", "--no-knee")
    assert code == 1
    assert "--max-k 90 is below what SPR needs (|k| > 95.88" in err and "`" not in err


def test_item4_the_cli_prints_the_flag_in_the_binding_advice(arm, capsys):
    code, out, err = run(capsys, "synthesize", "--lambda", "-2.572", "--no-knee")
    assert code == 0, err
    assert (
        "binding      max_pole_radius: the pole disk limits the decay rate: "
        "a larger --max-pole-radius is faster" in out
    )
    design = synthesize(arm, lam=PAPER_LAMBDA, binding=True)
    assert (
        design.binding.advice == "the pole disk limits the decay rate: a larger `max_pole_radius` is faster"
    )
