"""Checks of output paths before a command starts work, shared by the three CLIs.

Why: a command that finds out at the end that it cannot write has wasted the run (or, for a
recording, destroyed the old file). The rules (README, "Bad input"):

* an output's folder must exist; it is never created (exit 2 otherwise);
* a file output is not an existing folder, a folder output is not an existing file;
* a recording (``--log``) that exists is never overwritten unless asked: ``--overwrite``
  replaces it, ``--log-append`` adds to it (python-can's ``append=True``);
* an output folder is replaced as a whole, so it may only hold what an earlier run wrote.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Callable, Iterable

from fs_ecu.cli_runner import UsageError

__all__ = ["check_parent_folder", "check_output_file", "check_figure_file", "check_output_folder", "check_log_file", "APPENDABLE_LOGS",
           "FIGURE_SUFFIXES"]

# formats fs_ecu.plots.save_figure writes (matplotlib's, by suffix)
FIGURE_SUFFIXES = (".png", ".pdf", ".svg", ".jpg", ".jpeg")

# python-can writers that take append=True (the others would truncate: refused with --log-append)
APPENDABLE_LOGS = (".blf", ".csv", ".log", ".txt", ".db")


def check_parent_folder(path: Path, flag: str) -> None:
    parent = path.parent
    if not parent.is_dir():
        raise UsageError(f"{flag} {path}: folder {parent} does not exist (output folders are not created)")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise UsageError(f"{flag} {path}: folder {parent} is not writable")


def check_output_file(path: str | Path, flag: str, suffixes: Iterable[str] | None = None) -> Path:
    """A file the command will write: its folder exists and is writable, it is not a folder."""
    p = Path(path)
    if p.is_dir():
        raise UsageError(f"{flag} {p}: is a folder; expected a file name")
    if suffixes is not None:
        allowed = tuple(suffixes)
        if p.suffix.lower() not in allowed:
            raise UsageError(f"{flag} {p}: expected a {'/'.join(allowed)} file, got "
                             f"{repr(p.suffix) if p.suffix else 'no suffix'}")
    check_parent_folder(p, flag)
    return p


def check_figure_file(path: str | Path, flag: str) -> Path:
    """A figure to write: a known image suffix, in an existing folder."""
    return check_output_file(path, flag, FIGURE_SUFFIXES)


def check_output_folder(path: str | Path, flag: str, ours: Callable[[str], bool]) -> Path:
    """A folder the command replaces as a whole: new, empty, or holding only names `ours` accepts."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise UsageError(f"{flag} {p}: is a file; expected a folder")
    if p.is_dir():
        foreign = sorted(n for n in os.listdir(p) if not ours(n))
        if foreign:
            more = f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
            raise UsageError(f"{flag} {p}: the folder holds files an earlier run did not write "
                             f"({', '.join(foreign[:3])}{more}); it would be replaced as a whole: "
                             f"choose a new or empty folder")
    check_parent_folder(p, flag)
    return p


def _writer_suffix(path: Path) -> str:
    suffixes = [s.lower() for s in path.suffixes]
    if suffixes[-1:] == [".gz"]:
        suffixes = suffixes[:-1]
    return suffixes[-1] if suffixes else ""


def check_log_file(path: str | Path, *, overwrite: bool = False, append: bool = False,
                   flag: str = "--log", can_append: bool = True) -> dict[str, Any]:
    """Validate a python-can recording target; returns the extra ``can.Logger`` keywords."""
    from can.io.logger import MESSAGE_WRITERS

    p = Path(path)
    suffix = _writer_suffix(p)
    if suffix not in MESSAGE_WRITERS:
        raise UsageError(f"{flag} {p}: python-can has no writer for {suffix or 'a file without suffix'!r}; "
                         f"use one of {' '.join(sorted(MESSAGE_WRITERS))}")
    check_output_file(p, flag)
    if overwrite and append:
        raise UsageError("--overwrite and --log-append exclude each other")
    if append:
        if suffix not in APPENDABLE_LOGS or p.suffix.lower() == ".gz":
            raise UsageError(f"{flag} {p}: python-can cannot append to {suffix} files; "
                             f"appendable: {' '.join(APPENDABLE_LOGS)}")
        return {"append": True}
    if p.exists() and not overwrite:
        how = "--log-append adds to it, --overwrite replaces it" if can_append else "--overwrite replaces it"
        raise UsageError(f"{flag} {p}: the file exists ({p.stat().st_size} bytes) and is never overwritten "
                         f"by default; {how}")
    return {}
