"""The one runner of the three CLIs (fs-ecu, fs-hil, fs-reach): the same exit codes, one-line errors.

Why one place: every command must fail the same way, whatever goes wrong.

* bad input the user can fix (argument, path, config, table, data file): :class:`UsageError`,
  ``prog command: error: ...`` on stderr, exit 2; so is any other project error that is a
  ``ValueError`` (a config, table or log the command did not map itself);
* a failure at run time (the CAN bus, the disk): :class:`RunFailure`, one line, exit 1; so is an
  ``OSError`` a command let through (a full disk: ``error: No space left on device: FILE``);
* Ctrl-C (SIGINT): ``prog command: interrupted (Ctrl-C); ...``, exit 130;
* SIGTERM (``kill``, a supervisor, a CI timeout) is handled like Ctrl-C, the same clean-up, one
  line ``terminated (SIGTERM); ...``, and exit 143 (128 + 15, what a shell reports for a TERM);
* none of these prints a traceback. A closed stdout (``| head``) ends quietly with exit 1.

Commands validate everything before they start any work (see :mod:`fs_ecu.cli_paths`), and
write files atomically (:mod:`fs_ecu.model.atomic`), so a failure or Ctrl-C changes no output.
A command that keeps work on purpose (a resumable sweep) says so by raising :class:`Interrupted`.
Syntax errors stay argparse's (usage line + error line, exit 2).
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import threading
from contextlib import contextmanager
from types import FrameType
from typing import Iterator, Sequence

from fs_ecu.model.errors import FsEcuError

__all__ = ["CliError", "UsageError", "RunFailure", "Interrupted", "Terminated", "run_cli", "add_version",
           "EXIT_OK", "EXIT_FAILED", "EXIT_INPUT", "EXIT_INTERRUPTED", "EXIT_TERMINATED", "one_line"]

EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143

NOTHING_CHANGED = "no output file was written or changed"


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


class Interrupted(KeyboardInterrupt):
    """Ctrl-C or SIGTERM, re-raised by a command with what it did keep (`note`) instead of the default line."""

    def __init__(self, note: str, terminated: bool = False) -> None:
        super().__init__(note)
        self.note, self.terminated = note, terminated


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised where the program is, so every Ctrl-C clean-up (atomic writes, workers) runs for it too."""


def _on_sigterm(signum: int, frame: FrameType | None) -> None:
    raise Terminated()


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM raises :class:`Terminated` while the command runs (only the main thread may set handlers)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def add_version(parser: argparse.ArgumentParser) -> None:
    """``--version``: the package's version, the same for the three programs (one install)."""
    from fs_ecu import __version__
    parser.add_argument("--version", action="version", version=f"{parser.prog} {__version__}")


def _os_error_text(exc: OSError) -> str:
    text = exc.strerror or str(exc)
    return f"{text}: {exc.filename}" if exc.filename else text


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
        with _sigterm_as_interrupt():
            args = parser.parse_args(argv)
            func = getattr(args, "func", None)
            if func is None:
                parser.print_help(sys.stderr)
                return EXIT_INPUT
            return int(func(args) or 0)
    except CliError as exc:
        _say(_prefix(prog, args), f"error: {exc}")
        return exc.code
    except KeyboardInterrupt as exc:
        # From here on the process only exits: a late or repeated SIGINT/SIGTERM (worker threads of a
        # compiled kernel may still be winding down) must not kill it with a signal status
        # instead of the documented 130 / 143.
        main_thread = threading.current_thread() is threading.main_thread()
        if main_thread:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            term = signal.signal(signal.SIGTERM, signal.SIG_IGN)
        terminated = isinstance(exc, Terminated) or (isinstance(exc, Interrupted) and exc.terminated)
        what = "terminated (SIGTERM)" if terminated else "interrupted (Ctrl-C)"
        note = exc.note if isinstance(exc, Interrupted) else NOTHING_CHANGED
        # a newline first: a progress bar may be mid-line
        _say(_prefix(prog, args), f"{what}; {note}", lead="\n")
        code = EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
        if argv is None:
            # Run as the program (console script, python -m): leave now. Through the interpreter's
            # normal shutdown a Ctrl-C that landed in compiled code (numba's parallel kernels) made
            # the process kill itself with SIGINT after this point in 4 of 8 tries (status -2, not
            # 130); nothing is left to write, every output is atomic and was not committed.
            _flush_std()
            os._exit(code)
        if main_thread:   # called in-process (tests): the caller's SIGTERM handling goes on
            signal.signal(signal.SIGTERM, term)
        return code
    except BrokenPipeError:
        # the reader of stdout went away (`| head`): stop quietly, as Unix tools do
        try:
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, sys.stdout.fileno())
        except (OSError, ValueError):
            pass
        return EXIT_FAILED
    except OSError as exc:
        # the disk or the system failed under a command (ENOSPC, EIO, ...): a run-time failure;
        # the atomic writers have removed their temp files, the old outputs stand
        _say(_prefix(prog, args), f"error: {_os_error_text(exc)}")
        return EXIT_FAILED
    except FsEcuError as exc:
        # a project error a command did not map: a ValueError one is bad input, the others a failure
        _say(_prefix(prog, args), f"error: {exc}")
        return EXIT_INPUT if isinstance(exc, ValueError) else EXIT_FAILED
