"""Run the fenced blocks of README.md and docs/*.md and compare their printed output.

What runs (see docs/developer.md, "How the docs test works"):

* ```` ```console ```` blocks: every line that starts with ``$ `` is a command, the lines after
  it (up to the next ``$ `` line) are its expected output. ``$ frictobs ...`` runs in this process
  through :func:`frictobs.cli.main` (stdout and stderr into one stream, as a terminal shows them);
  ``$ frictobs ... > FILE`` writes stdout to FILE (the block then shows stderr only);
  ``$ echo $?`` prints the exit code of the previous command and ``$ cat FILE`` a file. Any other
  command is an error: a block that must not run is marked ```` ```sh ```` or ```` ```text ````.
* ```` ```python ```` blocks are executed, in order, sharing one namespace per Markdown file.
* A block with ``file=NAME`` after its language (```` ```toml file=plant.toml ````) is written to
  NAME before the blocks after it run.
* Every other block (``sh``, ``text``, ``c``, ``json``, ``toml`` without ``file=``) is not run.

The blocks of one Markdown file run in order in one temporary directory that holds a copy of
``examples/``, so a command may use a file that an earlier block wrote.

The comparison of expected and printed output is line by line after whitespace normalisation:
the words of each line must be equal, and every number in it equal within the relative tolerance
:data:`RTOL` (``|a - b| <= RTOL max(|a|, |b|)``). Blank lines are ignored. An expected line that
is exactly ``...`` stands for any number of printed lines (also none); an expected line that
ends in `` ...`` is a prefix of the printed line (the rest of that line is omitted).

``python -m tests.docs_runner`` checks every file and prints the counts; ``--update`` rewrites
the output of each console block from a fresh run (numbers substituted in place, keeping the
elisions; a block whose words changed is rewritten whole, and said so). The test
(``tests/test_docs.py``) never rewrites anything.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import os
import re
import shlex
import shutil
import sys
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: Relative tolerance of every number compared (stated in docs/developer.md).
RTOL = 1e-3

#: An expected line that stands for any number of printed lines.
ELISION = "..."

_FENCE = re.compile(r"^(?P<indent>[ \t]*)```(?P<info>.*)$")

#: A number: not part of a word or of a dotted version (x0, t_1%, 1.9.3 are words); an
#: imaginary unit may follow (3.374j).
NUMBER = re.compile(r"(?<![\w.])[-+]?(?:\d+\.\d*|\.\d+|\d+)(?:[eE][-+]?\d+)?(?=j?(?!\w)(?!\.\d))")


def doc_files(root: Path = ROOT) -> list[Path]:
    """README.md and every docs/*.md, in a fixed order."""
    return [root / "README.md", *sorted((root / "docs").glob("*.md"))]


@dataclass(frozen=True)
class Block:
    """One fenced block: its language, ``key=value`` attributes, text and place in the file."""

    path: Path
    line: int  # 1-based line of the opening fence
    lang: str
    attrs: dict[str, str]
    text: str
    indent: str
    body: tuple[int, int]  # 0-based [start, end) lines of the body in the file

    @property
    def where(self) -> str:
        return f"{self.path.name}:{self.line}"


def parse_blocks(path: Path, text: str | None = None) -> list[Block]:
    """Every fenced block of a Markdown file (fences may be indented, e.g. inside a list)."""
    lines = (path.read_text(encoding="utf-8") if text is None else text).splitlines()
    blocks: list[Block] = []
    i = 0
    while i < len(lines):
        m = _FENCE.match(lines[i])
        if m is None:
            i += 1
            continue
        indent, info = m.group("indent"), m.group("info").split()
        lang = info[0] if info else ""
        attrs = dict(a.split("=", 1) for a in info[1:] if "=" in a)
        j = i + 1
        while j < len(lines) and lines[j].strip() != "```":
            j += 1
        if j == len(lines):
            raise ValueError(f"{path.name}:{i + 1}: fenced block is not closed")
        body = [ln[len(indent) :] if ln.startswith(indent) else ln.lstrip() for ln in lines[i + 1 : j]]
        blocks.append(Block(path, i + 1, lang, attrs, "\n".join(body), indent, (i + 1, j)))
        i = j + 1
    return blocks


# --- console blocks -------------------------------------------------------------------------


@dataclass(frozen=True)
class Command:
    """One ``$ ...`` line of a console block and its expected output lines."""

    command: str
    expected: tuple[str, ...]
    first_output_line: int  # index of the first expected line in the block's body


def parse_console(block: Block) -> list[Command]:
    """The commands of a console block; commands ending in a backslash continue on the next line."""
    body = block.text.splitlines()
    commands: list[Command] = []
    i = 0
    if body and not body[0].startswith("$ "):
        raise ValueError(f"{block.where}: a console block starts with a `$ ` command line")
    while i < len(body):
        cmd = body[i][2:]
        while cmd.endswith("\\") and i + 1 < len(body):
            i += 1
            cmd = cmd[:-1] + " " + body[i].strip()
        i += 1
        start = i
        while i < len(body) and not body[i].startswith("$ "):
            i += 1
        commands.append(Command(cmd.strip(), tuple(body[start:i]), start))
    return commands


def _tokens(line: str) -> tuple[str, list[str]]:
    """(template, numbers): the line with each number replaced by ``#`` and its whitespace
    normalised, and the numbers as printed."""
    numbers = NUMBER.findall(line)
    template = " ".join(NUMBER.sub("#", line).split())
    return template, numbers


def _close(a: str, b: str, rtol: float) -> bool:
    x, y = float(a), float(b)
    return x == y or abs(x - y) <= rtol * max(abs(x), abs(y))


def _line_match(expected: str, actual: str, rtol: float, numbers: bool) -> bool:
    exp = expected.rstrip()
    prefix = exp.strip() != ELISION and exp.endswith(ELISION)
    if prefix:
        exp = exp[: -len(ELISION)]
    t_exp, n_exp = _tokens(exp)
    t_act, n_act = _tokens(actual)
    if prefix:
        if not t_act.startswith(t_exp) or len(n_act) < len(n_exp):
            return False
    elif t_exp != t_act or len(n_exp) != len(n_act):
        return False
    return not numbers or all(_close(a, b, rtol) for a, b in zip(n_exp, n_act, strict=False))


def _nonblank(lines) -> list[tuple[int, str]]:
    return [(i, ln) for i, ln in enumerate(lines) if ln.strip()]


def align(
    expected: list[str], actual: list[str], *, rtol: float = RTOL, numbers: bool = True
) -> list[tuple[int, int]] | None:
    """Pairs (expected line, printed line) of a match, or None when the output does not match.

    Blank lines are ignored; an expected ``...`` line matches any number of printed lines."""
    exp, act = _nonblank(expected), _nonblank(actual)
    memo: dict[tuple[int, int], list[tuple[int, int]] | None] = {}

    def go(i: int, j: int) -> list[tuple[int, int]] | None:
        if (i, j) in memo:
            return memo[(i, j)]
        if i == len(exp):
            res = [] if j == len(act) else None
        elif exp[i][1].strip() == ELISION:
            res = None
            for jj in range(j, len(act) + 1):
                rest = go(i + 1, jj)
                if rest is not None:
                    res = rest
                    break
        elif j < len(act) and _line_match(exp[i][1], act[j][1], rtol, numbers):
            rest = go(i + 1, j + 1)
            res = None if rest is None else [(exp[i][0], act[j][0]), *rest]
        else:
            res = None
        memo[(i, j)] = res
        return res

    sys.setrecursionlimit(max(sys.getrecursionlimit(), 4 * (len(exp) + len(act)) + 1000))
    return go(0, 0)


def compare(expected: str, actual: str, *, rtol: float = RTOL) -> str | None:
    """None when the printed output matches the expected text, else what differs."""
    exp_lines, act_lines = expected.splitlines(), actual.splitlines()
    if align(exp_lines, act_lines, rtol=rtol) is not None:
        return None
    # say where: the first expected line (not an elision) that no printed line matches in order
    j = 0
    for e in exp_lines:
        if not e.strip() or e.strip() == ELISION:
            continue
        k = next((jj for jj in range(j, len(act_lines)) if _line_match(e, act_lines[jj], rtol, True)), None)
        if k is None:
            near = next(
                (
                    act_lines[jj]
                    for jj in range(j, len(act_lines))
                    if _line_match(e, act_lines[jj], rtol, False)
                ),
                None,
            )
            hint = f"\n  printed:  {near.strip()}" if near is not None else ""
            return f"expected: {e.strip()}{hint}\n--- printed output ---\n{actual}"
        j = k + 1
    return f"the printed output has lines the block does not show\n--- printed output ---\n{actual}"


# --- running --------------------------------------------------------------------------------


@dataclass
class CommandRun:
    """One command as run: its block, expected and printed output, exit code, the verdict."""

    block: Block
    command: Command
    output: str
    code: int
    problem: str | None


@dataclass
class FileReport:
    """What ran in one Markdown file."""

    path: Path
    commands: list[CommandRun] = field(default_factory=list)
    console_blocks: int = 0
    python_blocks: int = 0
    files_written: int = 0
    errors: list[str] = field(default_factory=list)

    @property
    def failures(self) -> list[str]:
        out = list(self.errors)
        for c in self.commands:
            if c.problem is not None:
                out.append(f"{c.block.where}: $ {c.command.command}\n{c.problem}")
        return out


@contextlib.contextmanager
def _in_dir(path: Path) -> Iterator[None]:
    old_cwd, old_cols = Path.cwd(), os.environ.get("COLUMNS")
    os.chdir(path)
    os.environ["COLUMNS"] = "100"  # argparse wraps --help to the terminal width
    try:
        yield
    finally:
        os.chdir(old_cwd)
        if old_cols is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = old_cols


def run_command(command: str, last_code: int) -> tuple[str, int]:
    """(printed output, exit code) of one console command, in the current directory."""
    argv = shlex.split(command)
    if argv == ["echo", "$?"]:
        return f"{last_code}\n", last_code
    if len(argv) == 2 and argv[0] == "cat":
        return Path(argv[1]).read_text(encoding="utf-8"), 0
    if not argv or argv[0] != "frictobs":
        raise ValueError(
            f"cannot run `{command}` (only frictobs, echo $?, cat FILE); mark the block sh or text"
        )
    from frictobs.cli import main

    target = None
    if len(argv) > 2 and argv[-2] == ">":  # `$ frictobs ... > FILE`: stdout into FILE
        argv, target = argv[:-2], argv[-1]
    buf = io.StringIO()
    out = io.StringIO() if target is not None else buf
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(buf):
        try:
            code = main(argv[1:])
        except SystemExit as exc:  # --help, usage errors
            code = exc.code if isinstance(exc.code, int) else 0
    if target is not None:
        Path(target).write_text(out.getvalue(), encoding="utf-8")
    return buf.getvalue(), int(code)


def run_file(path: Path, *, rtol: float = RTOL) -> FileReport:
    """Run every block of one Markdown file in a fresh temporary directory."""
    report = FileReport(path)
    blocks = parse_blocks(path)
    namespace: dict[str, object] = {"__name__": f"docs:{path.name}"}
    with tempfile.TemporaryDirectory(prefix="frictobs-docs-") as tmp:
        shutil.copytree(ROOT / "examples", Path(tmp) / "examples")
        with _in_dir(Path(tmp)):
            last_code = 0
            for block in blocks:
                if "file" in block.attrs:
                    Path(block.attrs["file"]).write_text(block.text + "\n", encoding="utf-8")
                    report.files_written += 1
                if block.lang == "console":
                    report.console_blocks += 1
                    try:
                        commands = parse_console(block)
                    except ValueError as exc:
                        report.errors.append(str(exc))
                        continue
                    for cmd in commands:
                        try:
                            output, last_code = run_command(cmd.command, last_code)
                        except (ValueError, OSError) as exc:
                            report.errors.append(f"{block.where}: {exc}")
                            break
                        problem = compare("\n".join(cmd.expected), output, rtol=rtol)
                        report.commands.append(CommandRun(block, cmd, output, last_code, problem))
                elif block.lang == "python":
                    report.python_blocks += 1
                    code = compile(block.text, f"{path.name}:{block.line}", "exec")
                    try:
                        exec(code, namespace)
                    except Exception as exc:  # reported as the block's failure, with its place
                        report.errors.append(
                            f"{block.where}: python block raised {type(exc).__name__}: {exc}"
                        )
    return report


# --- updating -------------------------------------------------------------------------------


def _substitute(expected: str, actual: str) -> str:
    """The expected line with its numbers replaced by the printed line's (same template)."""
    printed = iter(NUMBER.findall(actual))
    return NUMBER.sub(lambda m: next(printed, m.group(0)), expected)


def updated_output(expected: tuple[str, ...], output: str) -> tuple[list[str], bool]:
    """(new expected lines, rewritten whole?) for one command."""
    act = output.rstrip("\n").splitlines()
    pairs = align(list(expected), act, numbers=False)
    if pairs is None:
        return act, True
    new = list(expected)
    for i, j in pairs:
        new[i] = _substitute(expected[i], act[j])
    return new, False


def update_file(report: FileReport) -> list[str]:
    """Rewrite the console outputs of one file from its run; returns notes of whole rewrites."""
    lines = report.path.read_text(encoding="utf-8").splitlines()
    notes: list[str] = []
    # edit from the end of the file so that earlier line numbers stay valid
    for run in sorted(
        report.commands, key=lambda r: (r.block.line, r.command.first_output_line), reverse=True
    ):
        new, whole = updated_output(run.command.expected, run.output)
        if whole:
            notes.append(f"{run.block.where}: $ {run.command.command}: rewritten whole (re-add elisions)")
        start = run.block.body[0] + run.command.first_output_line
        end = start + len(run.command.expected)
        lines[start:end] = [(run.block.indent + ln) if ln else ln for ln in new]
    report.path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return notes


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m tests.docs_runner", description=__doc__.split("\n")[0])
    parser.add_argument("files", nargs="*", type=Path, help="Markdown files (default: README.md, docs/*.md)")
    parser.add_argument("--update", action="store_true", help="rewrite each console block's output")
    args = parser.parse_args(argv)
    files = [p.resolve() for p in args.files] or doc_files()
    failed = 0
    for path in files:
        report = run_file(path)
        print(
            f"{path.relative_to(ROOT)}: {len(report.commands)} commands in {report.console_blocks} console "
            f"blocks, {report.python_blocks} python blocks, {len(report.failures)} failures"
        )
        if args.update:
            for note in update_file(report):
                print("  " + note)
            for err in report.errors:
                print("  " + err)
        else:
            for f in report.failures:
                print("  " + f.replace("\n", "\n    "))
        failed += bool(report.failures)
    return 1 if failed and not args.update else 0


if __name__ == "__main__":
    sys.exit(main())
