"""The ``frictobs`` command: a thin layer over the public API.

Each sub-command lives in ``frictobs.cli.<name>`` with two functions,
``add_arguments(parser)`` and ``run(args) -> int``; heavy modules are imported inside
``run`` so that ``frictobs --help`` stays fast. Errors of the library
(:class:`frictobs.errors.FrictobsError`) become one line on stderr and the exit code of
the error class: 2 for bad input or usage, 1 when no design satisfies the request or a
check fails. All files one command writes are committed together at its end, or none
(:func:`frictobs.io.atomic.output_transaction`).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import re
import signal
import sys
import threading
import warnings
from collections.abc import Iterator, Sequence

from frictobs.errors import FrictobsError, InputError
from frictobs.io.atomic import output_transaction

__all__ = ["Terminated", "build_parser", "main"]

#: (name, one-line help) of every sub-command, in the order ``--help`` lists them.
COMMANDS: tuple[tuple[str, str], ...] = (
    ("synthesize", "design certified L, k (max decay rate) and N for a plant"),
    ("verify", "decide Theorem 1 (and 2) for given gains"),
    ("tradeoff", "the trade-off curve: decay rate against noise gain, alpha, gains, torque; its knee"),
    ("friction", "sector constant lambda of a friction model"),
    ("fit", "identify friction (eq. 31) from constant-velocity data, write a plant file"),
    ("simulate", "closed-loop simulation with set-valued friction (Fig. 4), sampled data, metrics"),
    ("export", "a design as a sampled-data controller for the target: C99 header or JSON"),
    ("sweep", "robustness sweep of a design: friction mismatch grids, Monte Carlo, on Dask clusters"),
    ("bench", "regression benchmarks: accuracy against the paper, speed against baselines"),
)


#: Negative real or complex numbers (-2.5, -1e-3, -10+5j) are values, not options.
_NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?([-+](\d+\.?\d*|\.\d+)([eE][-+]?\d+)?j)?$")


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors (exit code 2) and negative numbers as values."""

    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = _NEGATIVE_NUMBER

    def error(self, message: str) -> None:  # type: ignore[override]
        sys.stderr.write(f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")
        raise SystemExit(2)


class Terminated(KeyboardInterrupt):
    """SIGTERM during a command: unwinds as Ctrl-C does (a KeyboardInterrupt, so that no solver
    or loop mistakes it for a failure and no partial file is left), exit code 143."""


@contextlib.contextmanager
def _terminate_as_interrupt() -> Iterator[None]:
    """While a command runs, SIGTERM raises :class:`Terminated` (the previous handler is put
    back afterwards; outside the main thread signals cannot be handled and nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise Terminated

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


#: The epilog of every sub-command's --help: how its output files are written.
FILES_NOTE = (
    "Output files (--out, --csv, --plot, --envelope-plot) are committed together when the command "
    "has computed everything, or none of them (an error, Ctrl-C, SIGTERM): each is written to a "
    "temporary file next to it and renamed over it. A symbolic link is followed (the file it points "
    "to is replaced, the link stays); a character device (/dev/null) or a FIFO is written through; "
    "a read-only file, a directory, a socket or a block device is refused."
)


def build_parser() -> argparse.ArgumentParser:
    from frictobs import __version__

    parser = _Parser(
        prog="frictobs",
        description="Certified observer-based friction compensation for position-only machines.",
    )
    parser.add_argument("--version", action="version", version=f"frictobs {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, help_text in COMMANDS:
        module = importlib.import_module(f"frictobs.cli.{name}")
        p = sub.add_parser(
            name, help=help_text, description=(module.__doc__ or help_text).strip(), epilog=FILES_NOTE
        )
        module.add_arguments(p)
        p.set_defaults(_module=module)
    return parser


class _GuardedStdout:
    """``sys.stdout`` while a command runs: a failed write or flush (a full disk, /dev/full, an
    I/O error) becomes an :class:`InputError` naming standard output; a closed pipe stays a
    ``BrokenPipeError`` (the reader went away: not an error)."""

    def __init__(self, stream) -> None:
        self._stream = stream

    def _guard(self, method: str, *args):
        try:
            return getattr(self._stream, method)(*args)
        except BrokenPipeError:
            raise
        except OSError as exc:
            raise InputError(f"cannot write to standard output: {exc.strerror or exc}") from None
        except ValueError as exc:  # the stream was closed (an I/O operation on a closed file)
            raise InputError(f"cannot write to standard output: {exc}") from None

    def write(self, text: str) -> int:
        return self._guard("write", text)

    def writelines(self, lines) -> None:
        self._guard("writelines", lines)

    def flush(self) -> None:
        self._guard("flush")

    def __getattr__(self, name: str):
        return getattr(self._stream, name)


def _discard_stdout(stream) -> None:
    """After a failed write, point file descriptor 1 at /dev/null so that the interpreter's
    final flush of what is still buffered neither fails nor prints a second message."""
    import os

    if stream is sys.__stdout__ and stream is not None:
        with contextlib.suppress(OSError, ValueError):  # fd 1 may be gone: nothing is left to flush
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, stream.fileno())
            os.close(devnull)


def main(argv: Sequence[str] | None = None) -> int:
    if sys.stdout is None:  # started with file descriptor 1 closed (`frictobs ... >&-`)
        if sys.stderr is not None:
            sys.stderr.write(
                "frictobs: error: standard output is closed; redirect it to a file or /dev/null\n"
            )
        return 2
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command is None:
        parser.print_help()
        return 2
    stdout = sys.stdout
    sys.stdout = _GuardedStdout(stdout)  # type: ignore[assignment]
    try:
        with warnings.catch_warnings(), _terminate_as_interrupt(), output_transaction():
            # numpy's overflow/invalid-value warnings are not messages for the user: every
            # decision compares against its own rounding bound and a non-finite value fails its
            # check, and what cannot be computed is refused with an error of its own
            warnings.simplefilter("ignore", RuntimeWarning)
            code = int(args._module.run(args))
            sys.stdout.flush()  # inside the handlers: a full disk is reported, not lost at exit
            return code
    except Terminated:
        sys.stderr.write("frictobs: terminated\n")
        return 143
    except FrictobsError as exc:
        from frictobs.cli._flags import as_flags

        msg = as_flags(" ".join(str(exc).split()))  # the library names parameters, the CLI flags
        sys.stderr.write(f"frictobs {args.command}: error: {msg}\n")
        if msg.startswith("cannot write to standard output"):
            _discard_stdout(stdout)
        return exc.exit_code
    except KeyboardInterrupt:
        sys.stderr.write("frictobs: interrupted\n")
        return 130
    except BrokenPipeError:
        # the reader went away (e.g. `frictobs synthesize | head`): stop quietly
        import os

        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, stdout.fileno())
        return 0
    finally:
        sys.stdout = stdout


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
