"""What a data file is, told from its name and first line: the one sniffer of fs_ecu.logs, hil and offline_reach.

Why one: the decoder, the overlay, the HIL and data-fractions all take "a drive CSV, a decoded series or a
CAN log"; each used to guess on its own, and a file one of them took was refused by another. This module
imports nothing of the decoder, so the drive reader (:mod:`fs_ecu.logs.drive`) and the decoder's readers
both build on it without an import cycle.
"""

from __future__ import annotations

import gzip
from pathlib import Path
from typing import IO, Any, Generator, cast

from fs_ecu.model.errors import FsEcuError

__all__ = ["LogFormatError", "can_log_messages", "csv_kind", "is_drive_csv", "is_csv", "first_line", "open_binary", "open_text",
           "suffixes", "DRIVE_CSV_COLUMNS", "CAN_CSV_HEADER", "SERIES_CSV_COLUMNS", "KIND_NAMES",
           "LIBPANDA_CSV_HEADER"]

DRIVE_CSV_COLUMNS = ("t_s", "ego_speed_mps", "lead_gap_m", "rel_speed_mps")                  # ../shared/data
CAN_CSV_HEADER = ("timestamp", "arbitration_id", "extended", "remote", "error", "dlc", "data")  # python-can
SERIES_CSV_COLUMNS = ("t", "gap", "rel_speed", "ego_speed", "lead_valid")                  # fs-ecu decode
LIBPANDA_CSV_HEADER = ("Time", "Bus", "MessageID", "Message", "MessageLength")              # the study's logger

KIND_NAMES = {
    "drive": f"a drive CSV (header {','.join(DRIVE_CSV_COLUMNS)},...)",
    "can": f"a python-can CSV log (header {','.join(CAN_CSV_HEADER)})",
    "libpanda": f"a libpanda CAN CSV (header {','.join(LIBPANDA_CSV_HEADER)})",
    "series": f"a decoded series CSV from fs-ecu decode (header {','.join(SERIES_CSV_COLUMNS)},...)",
}


class LogFormatError(FsEcuError, ValueError):
    """A log or data file that cannot be read: names the file, and the line where known."""

    def __init__(self, source: str, reason: str, line: int | None = None) -> None:
        self.line = line
        where = f"{source}:{line}" if line is not None else source
        super().__init__(reason, source=source, message=f"{where}: {reason}")


def can_log_messages(path: str | Path) -> Generator[Any, None, None]:
    """The frames of a CAN log, read by python-can's ``can.LogReader`` (imported here, lazily).

    Why here: python-can's readers fail on a corrupt or foreign file with their own internals
    (``BLFParseError``, ``struct.error``, ``zlib.error``, ``UnicodeDecodeError``, ...), raised when the
    reader opens or at any frame; this is the one place that turns all of them into a
    :class:`LogFormatError` naming the file. Errors of the caller's own loop body are not caught.
    """
    import can

    src = str(path)
    try:
        reader = can.LogReader(src)
    except (ValueError, OSError, ImportError, NotImplementedError) as exc:   # no reader for the suffix, ...
        raise LogFormatError(src, f"python-can cannot read this file: {exc}") from None
    except Exception as exc:  # the reader checks the file's header when it opens
        raise LogFormatError(src, f"not a readable CAN log ({type(exc).__name__}: {exc})") from None
    try:
        it = iter(reader)
        while True:
            try:
                msg = next(it)
            except StopIteration:
                return
            except Exception as exc:  # a corrupt body: python-can raises many types
                raise LogFormatError(src, f"not a readable CAN log ({type(exc).__name__}: {exc})") from None
            yield msg
    finally:
        stop = getattr(reader, "stop", None)
        if stop is not None:
            try:
                stop()
            except Exception:  # closing a reader of a corrupt file: nothing left to save
                pass


def suffixes(path: Path) -> list[str]:
    return [s.lower() for s in path.suffixes]


def open_binary(path: Path) -> IO[bytes]:
    """The file's bytes, gunzipped for a ``.gz`` name."""
    if suffixes(path)[-1:] == [".gz"]:
        return cast(IO[bytes], gzip.open(path, "rb"))   # a binary file object; typeshed's GzipFile is not an IO[bytes]
    return open(path, "rb")


def open_text(path: Path) -> IO[str]:
    """The file as UTF-8 text for the csv module, gunzipped for a ``.gz`` name."""
    if suffixes(path)[-1:] == [".gz"]:
        return gzip.open(path, "rt", newline="", encoding="utf-8")
    return open(path, newline="", encoding="utf-8")


def first_line(path: Path) -> bytes:
    """The first non-blank line, stripped (b'' for a file of blank lines)."""
    try:
        with open_binary(path) as fh:
            for raw in fh:
                line = raw.strip()
                if line:
                    return line
    except (OSError, EOFError) as exc:
        raise LogFormatError(str(path), f"cannot read: {exc}") from None
    return b""


def is_csv(path: Path) -> bool:
    """A ``.csv`` or ``.csv.gz`` name."""
    return ".csv" in suffixes(path)[-2:]


def csv_kind(path: str | Path) -> tuple[str, str]:
    """('drive' | 'can' | 'series' | 'empty' | 'other', first line) of a CSV file."""
    line = first_line(Path(path)).decode("utf-8", "replace")
    head = [c.strip() for c in line.split(",")]
    if not line:
        return "empty", line
    if tuple(head[:2]) == DRIVE_CSV_COLUMNS[:2]:
        return "drive", line
    if tuple(head) == CAN_CSV_HEADER:
        return "can", line
    if tuple(head[:5]) == LIBPANDA_CSV_HEADER:
        return "libpanda", line
    if set(SERIES_CSV_COLUMNS) <= set(head):
        return "series", line
    return "other", line


def is_drive_csv(path: str | Path) -> bool:
    """The shared/data drive format: a CSV whose header starts with t_s,ego_speed_mps."""
    p = Path(path)
    return is_csv(p) and csv_kind(p)[0] == "drive"
