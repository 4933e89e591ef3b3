"""What an input file is, told from its first line, so a wrong file gets a message about files.

Why: handed a CSV of the wrong kind, python-can or numpy fail with their own internals
("not enough values to unpack"); this names what was expected and what was found.
"""

from __future__ import annotations

from pathlib import Path

from fs_ecu.logs.decode.frames import LogFormatError
from fs_ecu.logs.decode.readers import DRIVE_CSV_COLUMNS, _first_line, _open_binary, _suffixes

__all__ = ["csv_kind", "check_input", "CAN_CSV_HEADER", "SERIES_CSV_COLUMNS"]

CAN_CSV_HEADER = ("timestamp", "arbitration_id", "extended", "remote", "error", "dlc", "data")  # python-can
SERIES_CSV_COLUMNS = ("t", "gap", "rel_speed", "ego_speed", "lead_valid")                  # fs-ecu decode

_EXPECTED = {
    "drive": f"a drive CSV (header {','.join(DRIVE_CSV_COLUMNS)},...)",
    "can": f"a python-can CSV log (header {','.join(CAN_CSV_HEADER)})",
    "series": f"a decoded series CSV from fs-ecu decode (header {','.join(SERIES_CSV_COLUMNS)},...)",
}


def csv_kind(path: str | Path) -> tuple[str, str]:
    """('drive' | 'can' | 'series' | 'empty' | 'other', first line) of a CSV file."""
    line = _first_line(Path(path)).decode("utf-8", "replace")
    head = [c.strip() for c in line.split(",")]
    if not line:
        return "empty", line
    if tuple(head[:2]) == DRIVE_CSV_COLUMNS[:2]:
        return "drive", line
    if tuple(head) == CAN_CSV_HEADER:
        return "can", line
    if set(SERIES_CSV_COLUMNS) <= set(head):
        return "series", line
    return "other", line


def check_input(path: str | Path, accept: tuple[str, ...]) -> None:
    """Refuse a missing or empty file, or a CSV of a kind not in `accept`, with what was found."""
    p = Path(path)
    if not p.is_file():
        raise LogFormatError(str(p), "no such file" if not p.exists() else "not a file")
    expected = " or ".join(_EXPECTED[k] for k in accept if k in _EXPECTED)
    if p.stat().st_size == 0:
        raise LogFormatError(str(p), f"the file is empty; expected {expected or 'a CAN log'}")
    if ".csv" not in _suffixes(p)[-2:]:
        return
    kind, line = csv_kind(p)
    if kind == "empty":
        raise LogFormatError(str(p), f"the file holds only blank lines; expected {expected}")
    if kind not in accept:
        found = f"{_EXPECTED[kind].split(' (')[0]}" if kind in _EXPECTED else f"a CSV with header {line[:80]!r}"
        raise LogFormatError(str(p), f"expected {expected}; found {found}")
    if not _has_data_row(p):
        raise LogFormatError(str(p), f"{_EXPECTED[kind].split(' (')[0]} with a header but no data rows")


def _has_data_row(path: Path) -> bool:
    """A non-blank line after the header."""
    with _open_binary(path) as fh:
        seen = 0
        for raw in fh:
            if raw.strip():
                seen += 1
                if seen == 2:
                    return True
    return False
