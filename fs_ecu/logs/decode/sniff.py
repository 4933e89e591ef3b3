"""Refuse an input file of the wrong kind before reading it, with what was expected and what was found.

Why: handed a CSV of the wrong kind, python-can or numpy fail with their own internals
("not enough values to unpack"); this names what was expected and what was found. What a
file is, is told by the one sniffer, :func:`fs_ecu.logs.formats.csv_kind`.
"""

from __future__ import annotations

from pathlib import Path

from fs_ecu.logs.formats import KIND_NAMES, LogFormatError, csv_kind, is_csv, open_binary

__all__ = ["check_input"]


def check_input(path: str | Path, accept: tuple[str, ...]) -> None:
    """Refuse a missing or empty file, or a CSV of a kind not in `accept`, with what was found."""
    p = Path(path)
    if not p.is_file():
        raise LogFormatError(str(p), "no such file" if not p.exists() else "not a file")
    expected = " or ".join(KIND_NAMES[k] for k in accept if k in KIND_NAMES)
    if p.stat().st_size == 0:
        raise LogFormatError(str(p), f"the file is empty; expected {expected or 'a CAN log'}")
    if not is_csv(p):
        return
    kind, line = csv_kind(p)
    if kind == "libpanda" and "can" in accept:
        kind = "can"   # a CAN log of another CSV dialect (fs_ecu.logs.decode.libpanda)
    if kind == "empty":
        raise LogFormatError(str(p), f"the file holds only blank lines; expected {expected}")
    if kind not in accept:
        found = f"{KIND_NAMES[kind].split(' (')[0]}" if kind in KIND_NAMES else f"a CSV with header {line[:80]!r}"
        raise LogFormatError(str(p), f"expected {expected}; found {found}")
    if not _has_data_row(p):
        raise LogFormatError(str(p), f"{KIND_NAMES[kind].split(' (')[0]} with a header but no data rows")


def _has_data_row(path: Path) -> bool:
    """A non-blank line after the header."""
    with open_binary(path) as fh:
        seen = 0
        for raw in fh:
            if raw.strip():
                seen += 1
                if seen == 2:
                    return True
    return False
