"""The one runner of the three CLIs (fs-ecu, fs-hil, fs-reach): the same exit codes, one-line errors.

Why one place: every command must fail the same way, whatever goes wrong.

* bad input the user can fix (argument, path, config, table, data file): :class:`UsageError`,
  ``prog command: error: ...`` on stderr, exit 2;
* a failure at run time (the CAN bus, the disk): :class:`RunFailure`, one line, exit 1;
* Ctrl-C (SIGINT): ``prog command: interrupted``, exit 130;
* none of these prints a traceback. A closed stdout (``| head``) ends quietly with exit 1.

Commands validate everything before they start any work (see :mod:`fs_ecu.cli_paths`), and
write files atomically (:mod:`fs_ecu.model.atomic`), so a failure or Ctrl-C changes no output.
Syntax errors stay argparse's (usage line + error line, exit 2).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
from typing import Sequence

from fs_ecu.model.errors import FsEcuError

__all__ = ["CliError", "UsageError", "RunFailure", "run_cli", "EXIT_OK", "EXIT_FAILED", "EXIT_INPUT",
           "EXIT_INTERRUPTED", "one_line"]

EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED = 0, 1, 2, 130


class CliError(FsEcuError):
    """An error shown as one line on stderr; `code` is the exit status."""

    code = EXIT_INPUT

    def __init__(self, message: str, code: int | None = None) -> None:
        super().__init__(message)
        if code is not None:
            self.code = code


class UsageError(CliError):
    """Bad input the user can fix: exit 2."""


class RunFailure(CliError):
    """The command could not do its work (bus, disk, ...): exit 1."""

    code = EXIT_FAILED


def _prefix(prog: str, args: argparse.Namespace | None) -> str:
    command = getattr(args, "command", None) if args is not None else None
    return f"{prog} {command}" if command else prog


def one_line(text: str) -> str:
    """A message on one line: libraries (YAML, python-can) put context on lines of their own."""
    parts = [ln.strip() for ln in str(text).splitlines()]
    return " ".join(p for p in parts if p and set(p) != {"^"})


def _say(prefix: str, text: str, lead: str = "") -> None:
    text = one_line(text)
    try:
        print(f"{lead}{prefix}: {text}", file=sys.stderr, flush=True)
    except (OSError, ValueError):  # stderr gone: nothing left to tell
        pass


def _flush_std() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass


def run_cli(prog: str, parser: argparse.ArgumentParser, argv: Sequence[str] | None = None) -> int:
    """Parse `argv`, call ``args.func(args)`` and map every outcome to an exit status."""
    args: argparse.Namespace | None = None
    try:
        args = parser.parse_args(argv)
        func = getattr(args, "func", None)
        if func is None:
            parser.print_help(sys.stderr)
            return EXIT_INPUT
        return int(func(args) or 0)
    except CliError as exc:
        _say(_prefix(prog, args), f"error: {exc}")
        return exc.code
    except KeyboardInterrupt:
        # From here on the process only exits: a late or repeated SIGINT (worker threads of a
        # compiled kernel may still be winding down) must not kill it with a signal status
        # instead of the documented 130.
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        # a newline first: a progress bar may be mid-line
        _say(_prefix(prog, args), "interrupted (Ctrl-C); no output file was written or changed", lead="\n")
        if argv is None:
            # Run as the program (console script, python -m): leave now. Through the interpreter's
            # normal shutdown a Ctrl-C that landed in compiled code (numba's parallel kernels) made
            # the process kill itself with SIGINT after this point in 4 of 8 tries (status -2, not
            # 130); nothing is left to write, every output is atomic and was not committed.
            _flush_std()
            os._exit(EXIT_INTERRUPTED)
        return EXIT_INTERRUPTED
    except BrokenPipeError:
        # the reader of stdout went away (`| head`): stop quietly, as Unix tools do
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return EXIT_FAILED
