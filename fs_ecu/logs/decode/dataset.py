"""The decoded fleet as one Parquet dataset: its layout on disk, drive ids, and reading it back.

Why a dataset: 180 drives are one table to an analyst. The layout is the ecosystem's
(hive partitioning), so pandas, Dask, polars, DuckDB and pyarrow read it as it is:

    OUT/drive=<id>/part-0.parquet     typed columns (t, gap, rel_speed, ego_speed, ...)
    OUT/drive=<id>/_decode.json       the decode summary (readers skip names starting with _ or .)

A partition is written in a hidden folder beside it (``OUT/.tmp-drive=<id>-...``) and renamed
into place when complete, so a reader or a re-run sees a drive whole or not at all; a re-run
skips drives already present. The summary is also in the Parquet file's key-value metadata
(key ``fs_ecu.decode``): profile, DBC hash, fs-ecu version, rejected frames by reason.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["drive_id", "partition_dir", "is_dataset", "drives", "read_partition", "read_dataset",
           "META_KEY", "PART_FILE", "SUMMARY_FILE", "TMP_PREFIX"]

META_KEY = "fs_ecu.decode"
PART_FILE = "part-0.parquet"
SUMMARY_FILE = "_decode.json"
TMP_PREFIX = ".tmp-drive="
_LOG_SUFFIXES = (".gz", ".log", ".asc", ".blf", ".csv", ".trc", ".mf4", ".db", ".candump")
_BAD = re.compile(r"[^A-Za-z0-9_.\-]")


def drive_id(log: str | Path) -> str:
    """'rav4_2017_tssp_60s.candump.log' -> 'rav4_2017_tssp_60s' (log suffixes dropped, odd characters -> _)."""
    name = Path(log).name
    stripped = True
    while stripped:
        stripped = False
        for suf in _LOG_SUFFIXES:
            if name.lower().endswith(suf) and len(name) > len(suf):
                name, stripped = name[: -len(suf)], True
    return check_drive_id(_BAD.sub("_", name))


def check_drive_id(drive: str) -> str:
    """A drive id must be a plain folder-name fragment (it becomes ``drive=<id>``)."""
    if not drive or _BAD.search(drive) or drive.startswith(".") or drive in ("..",):
        raise ValueError(f"drive id {drive!r}: use letters, digits, '_', '-' and '.' (not first)")
    return drive


def partition_dir(root: str | Path, drive: str) -> Path:
    return Path(root) / f"drive={check_drive_id(drive)}"


def is_dataset(path: str | Path) -> bool:
    """A folder holding at least one ``drive=<id>/part-0.parquet``."""
    p = Path(path)
    return p.is_dir() and any(p.glob(f"drive=*/{PART_FILE}"))


def drives(root: str | Path) -> list[str]:
    """The drive ids present (complete partitions only), sorted."""
    return sorted(d.name[len("drive="):] for d in Path(root).glob("drive=*") if (d / PART_FILE).is_file())


def read_partition(root: str | Path, drive: str) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """(columns, decode summary) of one drive; the flags as int8, like the .csv/.npz loaders."""
    import pyarrow.parquet as pq

    path = partition_dir(root, drive) / PART_FILE
    table = pq.read_table(path)
    meta = json.loads((pq.read_metadata(path).metadata or {}).get(META_KEY.encode(), b"{}"))
    cols = {}
    for name in table.column_names:
        a = table.column(name).to_numpy()
        cols[name] = a.astype(np.int8) if a.dtype == bool else a
    return cols, meta


def read_dataset(root: str | Path) -> dict[str, tuple[dict[str, np.ndarray], dict[str, Any]]]:
    """Every drive of the dataset: {drive: (columns, summary)}."""
    found = drives(root)
    if not found:
        raise FileNotFoundError(f"{root}: not a decoded dataset (no drive=<id>/{PART_FILE})")
    return {d: read_partition(root, d) for d in found}
