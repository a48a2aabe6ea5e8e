"""Issue 17, items 5 and 6: the README is a front door, and the docs cannot go stale.

Every ``console`` block of README.md and docs/*.md is run and its printed output compared
(numbers within ``docs_runner.RTOL`` = 1e-3 relative, words exactly after whitespace
normalisation, ``...`` elisions); every ``python`` block is executed (see docs/developer.md).
"""

from __future__ import annotations

import functools
import re
import shlex

import pytest

from frictobs.cli import build_parser
from tests import docs_runner
from tests.docs_runner import ROOT, compare, doc_files, parse_blocks, parse_console, updated_output

FILES = doc_files()


@functools.cache
def _report(name: str) -> docs_runner.FileReport:
    """One run of a page's blocks, shared by the tests below."""
    return docs_runner.run_file(ROOT / name)


def _names() -> list[str]:
    return [str(p.relative_to(ROOT)) for p in FILES]


@pytest.mark.parametrize("name", _names())
def test_item6_every_block_of_the_page_runs_and_matches(name):
    report = _report(name)
    assert not report.failures, "\n\n".join(report.failures)
    # every console block of the page ran (none was skipped by a parse error)
    blocks = parse_blocks(ROOT / name)
    assert report.console_blocks == sum(b.lang == "console" for b in blocks)
    assert report.python_blocks == sum(b.lang == "python" for b in blocks)
    assert len(report.commands) == sum(len(parse_console(b)) for b in blocks if b.lang == "console")


def test_item6_docs_test_runs_command_and_python_blocks(capsys):
    reports = [_report(n) for n in _names()]
    commands = sum(len(r.commands) for r in reports)
    frictobs_commands = sum(c.command.command.startswith("frictobs ") for r in reports for c in r.commands)
    console = sum(r.console_blocks for r in reports)
    python = sum(r.python_blocks for r in reports)
    with capsys.disabled():
        print(
            f"\ndocs test: {commands} commands ({frictobs_commands} frictobs) in {console} console blocks, "
            f"{python} python blocks, over {len(reports)} pages"
        )
    assert frictobs_commands > 0 and console > 0 and python > 0
    # the README and each docs page named in the issue exist and run something
    assert {p.name for p in FILES} >= {
        "README.md",
        "guide.md",
        "cli.md",
        "formats.md",
        "theory.md",
        "lab.md",
        "troubleshooting.md",
        "developer.md",
    }


def _edited(line: str, factor: float) -> str:
    """The line with its first number other than 0 multiplied by ``factor``."""
    for m in docs_runner.NUMBER.finditer(line):
        value = float(m.group(0))
        if value != 0.0:
            return line[: m.start()] + repr(value * factor) + line[m.end() :]
    raise AssertionError(f"no nonzero number in {line!r}")


def test_item6_a_deliberately_edited_number_in_a_block_makes_it_fail():
    # a real block of the README, as run: it matches; the same block with one number off by
    # 1 % (ten times the tolerance) does not, and one off by 1e-4 (a tenth of it) still does
    run = next(
        c for c in _report("README.md").commands if c.command.command.startswith("frictobs synthesize")
    )
    expected = list(run.command.expected)
    assert compare("\n".join(expected), run.output) is None
    i = next(i for i, ln in enumerate(expected) if "beta  =" in ln)
    for factor, fails in ((1.01, True), (0.99, True), (1 + 1e-4, False)):
        copy = list(expected)
        copy[i] = _edited(copy[i], factor)
        assert copy[i] != expected[i]
        problem = compare("\n".join(copy), run.output)
        assert (problem is not None) is fails, (factor, copy[i], problem)
        if fails:
            assert "beta  =" in problem  # the message shows the line that differs
    # a changed word fails as well
    copy = list(expected)
    copy[i] = copy[i].replace("beta", "gamma", 1)
    assert compare("\n".join(copy), run.output) is not None


def test_item6_comparison_rules():
    printed = "head line 1.0\n  a = 2.5 rad\n  b = -3e-05 1/s\n  timing 123 ms, 4 solves\ntail 7\n"
    assert compare(printed, printed) is None
    # whitespace is normalised, numbers compared within 1e-3 relative
    assert (
        compare(
            "head  line 1.0005\na = 2.5 rad\nb = -3.0009e-05 1/s\ntiming 123 ms, 4 solves\ntail 7", printed
        )
        is None
    )
    assert compare("head line 1.0011\n...", printed) is not None  # 1.1e-3 > 1e-3
    assert compare("head line 1\na = 2.5 rad\n...\ntail 7", printed) is None  # `...` skips lines
    assert compare("head line 1\n...\nb = -3e-05 1/s\n  timing ...\ntail 7", printed) is None  # prefix
    assert compare("head line 1\n...\ntail 8", printed) is not None
    assert compare("head line 1\n...", printed) is None  # trailing lines elided
    assert compare("head line 1\na = 2.5 rad", printed) is not None  # unshown lines fail
    assert compare("head line 1\na = 2.5 m\n...", printed) is not None  # a word differs
    assert compare("head line 1\na = 2.5 rad 9\n...", printed) is not None  # an extra number
    # words that hold digits are words: a version or a name, not numbers
    assert compare("cvxpy 1.9.3 x0", "cvxpy 1.9.4 x0") is not None
    assert compare("t_1% = 0.597", "t_2% = 0.597") is not None


def test_item6_update_substitutes_fresh_numbers_and_keeps_elisions():
    run = next(
        c for c in _report("README.md").commands if c.command.command.startswith("frictobs synthesize")
    )
    expected = list(run.command.expected)
    i = next(i for i, ln in enumerate(expected) if "beta  =" in ln)
    stale = list(expected)
    stale[i] = _edited(stale[i], 1.05)
    assert compare("\n".join(stale), run.output) is not None
    new, whole = updated_output(tuple(stale), run.output)
    assert not whole and new == expected  # the printed number back, every elision kept
    assert compare("\n".join(new), run.output) is None
    # words changed: the whole output is taken
    new, whole = updated_output(("something else entirely",), run.output)
    assert whole and compare("\n".join(new), run.output) is None


def _sh_frictobs_commands() -> list[tuple[str, list[str]]]:
    out = []
    for path in FILES:
        for block in parse_blocks(path):
            if block.lang != "sh":
                continue
            for line in block.text.replace("\\\n", " ").splitlines():
                argv = shlex.split(line, comments=True)
                if "frictobs" in argv:  # `pip install . && frictobs synthesize ...`
                    argv = argv[argv.index("frictobs") :]
                    if "&&" in argv:
                        argv = argv[: argv.index("&&")]
                    out.append((f"{block.where}: {line.strip()}", argv[1:]))
    return out


def test_item6_frictobs_commands_of_blocks_that_do_not_run_parse():
    commands = _sh_frictobs_commands()
    assert len(commands) >= 10
    parser = build_parser()
    for where, argv in commands:
        try:
            parser.parse_args(argv)
        except SystemExit as exc:  # argparse's usage error
            raise AssertionError(f"{where}: the CLI refuses these options") from exc


def test_item5_readme_is_a_front_door():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert len(text.splitlines()) <= 200
    # the two quick-start commands, exactly
    assert "pip install . && frictobs synthesize --lambda -2.572\n" in text
    assert 'pip install ".[test]" && python -m pytest\n' in text
    # the five steps, in order: fit -> plant file -> synthesize -> check at the rate -> simulate/export
    steps = [
        text.index(s)
        for s in ("frictobs fit ", "my_axis.toml", "--out design.json", "--rate 5000", "frictobs export")
    ]
    assert steps == sorted(steps)
    # every link to docs/ points to a page that exists, and every page is linked
    linked = set(re.findall(r"\]\((docs/[\w.-]+\.md)", text))
    assert linked == {str(p.relative_to(ROOT)) for p in FILES[1:]}


def test_item5_links_between_pages_resolve():
    for path in FILES:
        text = path.read_text(encoding="utf-8")
        for target, anchor in re.findall(r"\]\(([\w./-]+\.md)(?:#([\w-]+))?\)", text):
            dest = (path.parent / target).resolve()
            assert dest.is_file(), f"{path.name}: link to {target}"
            if anchor:
                headings = re.findall(r"^#+ (.+)$", dest.read_text(encoding="utf-8"), flags=re.M)
                slugs = {re.sub(r"[^\w\- ]", "", h).strip().lower().replace(" ", "-") for h in headings}
                assert anchor in slugs, f"{path.name}: link to {target}#{anchor}"
