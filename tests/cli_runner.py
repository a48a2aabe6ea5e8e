"""Running the `frictobs` command in-process for tests: exit code, stdout, stderr."""

from __future__ import annotations

import pytest

from frictobs.cli import main


def run(capsys, *argv: str) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``frictobs *argv`` (library errors return a code)."""
    code = main(list(argv))
    out = capsys.readouterr()
    return code, out.out, out.err


def run_usage(capsys, *argv: str) -> tuple[int, str, str]:
    """The same for usage errors, which argparse ends with SystemExit."""
    with pytest.raises(SystemExit) as info:
        main(list(argv))
    out = capsys.readouterr()
    return info.value.code, out.out, out.err
