"""The one way benchmarks write their figures into docs: the text between two markers, nothing else."""

from __future__ import annotations

import datetime
import os
from pathlib import Path

__all__ = ["write_block", "run_stamp"]


def run_stamp() -> str:
    """(date, cores, load average): what a figure was measured on."""
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return f"{datetime.date.today().isoformat()}, {os.cpu_count()} cores, load average {load:.1f}"


def write_block(doc: Path, begin: str, end: str, body: str) -> bool:
    """Replace what stands between `begin` and `end` in `doc` with `body` (markers kept); False, and the
    file untouched, when the markers are missing."""
    text = doc.read_text(encoding="utf-8")
    a, b = text.find(begin), text.find(end)
    if a < 0 or b < a:
        print(f"warning: {doc.name} has no {begin} ... {end} markers; not changed")
        return False
    doc.write_text(text[:a] + f"{begin}\n{body}\n{end}" + text[b + len(end):], encoding="utf-8")
    print(f"wrote {doc.name}")
    return True
