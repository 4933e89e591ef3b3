"""Write one drive's decoded series as a partition of the Parquet dataset (see dataset.py).

Why streaming: rows arrive chunk by chunk; they are buffered up to one row group (65,536 rows)
and written, so memory stays bounded whatever the drive's length. The partition folder is
built under a hidden temporary name and renamed into place at close (atomic on POSIX): a
reader, a killed run or a concurrent worker never leaves half a drive. If the drive appeared
meanwhile (another worker, another run), the new copy is dropped: :class:`PartitionExists`.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from fs_ecu.logs.decode.dataset import META_KEY, PART_FILE, SUMMARY_FILE, TMP_PREFIX
from fs_ecu.logs.decode.writers import SeriesWriter
from fs_ecu.model.errors import FsEcuError

__all__ = ["ParquetPartitionWriter", "PartitionExists", "arrow_schema", "ROW_GROUP_ROWS", "DATASET_COLUMNS"]

ROW_GROUP_ROWS = 1 << 16
# every partition has these columns, so the dataset is one table (pandas, Dask and DuckDB need no schema merging);
# a column a profile does not produce is NaN (the Toyota extras in an fs_ecu drive, ages in a 1 Hz drive CSV)
DATASET_COLUMNS = ("t", "gap", "rel_speed", "ego_speed", "lead_valid", "ego_valid", "lead_source",
                   "lead_age", "ego_age", "n_rejected", "wheel_speed", "lead_lat")


class PartitionExists(FsEcuError, FileExistsError):
    """The drive's partition was already complete when this one was about to be published."""


def _arrow_type(col: str) -> Any:
    import pyarrow as pa

    if col in ("lead_valid", "ego_valid"):
        return pa.bool_()
    if col == "lead_source":
        return pa.int16()
    if col == "n_rejected":
        return pa.int32()
    return pa.float64()


def arrow_schema(columns: tuple[str, ...]) -> Any:
    import pyarrow as pa

    return pa.schema([pa.field(c, _arrow_type(c), nullable=False) for c in columns])


class ParquetPartitionWriter(SeriesWriter):
    """Stream rows into ``<root>/drive=<id>/part-0.parquet``; `path` is that partition folder."""

    def __init__(self, path: str | Path, columns: tuple[str, ...]) -> None:
        import pyarrow.parquet as pq

        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if (self.path / PART_FILE).is_file():
            raise PartitionExists(f"{self.path}: this drive is already in the dataset")
        unknown = set(columns) - set(DATASET_COLUMNS)
        if unknown:
            raise ValueError(f"columns {sorted(unknown)} are not in the dataset schema {DATASET_COLUMNS}")
        self.columns = DATASET_COLUMNS
        self.rows = 0
        drive = self.path.name[len("drive="):]
        for stale in self.path.parent.glob(f"{TMP_PREFIX}{drive}-*"):   # a killed run's leftovers of this drive
            shutil.rmtree(stale, ignore_errors=True)
        self._dir = Path(tempfile.mkdtemp(prefix=f"{TMP_PREFIX}{drive}-", dir=self.path.parent))
        self.schema = arrow_schema(self.columns)
        self._writer = pq.ParquetWriter(self._dir / PART_FILE, self.schema, compression="zstd")
        self._pending: list[Mapping[str, np.ndarray]] = []
        self._pending_rows = 0

    def write(self, block: Mapping[str, np.ndarray]) -> None:
        n = len(block["t"])
        if n:
            self._pending.append(block)
            self._pending_rows += n
            self.rows += n
            if self._pending_rows >= ROW_GROUP_ROWS:
                self._flush()

    def _flush(self) -> None:
        import pyarrow as pa

        if not self._pending:
            return
        arrays = []
        n = self._pending_rows
        for c in self.columns:
            v = (np.concatenate([np.asarray(b[c]) for b in self._pending]) if c in self._pending[0]
                 else np.full(n, np.nan))
            arrays.append(pa.array(v.astype(bool) if c in ("lead_valid", "ego_valid") else v, _arrow_type(c)))
        self._writer.write_table(pa.Table.from_arrays(arrays, schema=self.schema))
        self._pending, self._pending_rows = [], 0

    def close(self, meta: Mapping[str, Any]) -> Path:
        self._flush()
        text = json.dumps(meta, sort_keys=True, default=str)
        self._writer.add_key_value_metadata({META_KEY: text})
        self._writer.close()
        (self._dir / SUMMARY_FILE).write_text(json.dumps(meta, indent=2, sort_keys=True, default=str) + "\n")
        for f in self._dir.iterdir():
            os.chmod(f, 0o644)
        os.chmod(self._dir, 0o755)
        try:
            os.rename(self._dir, self.path)     # atomic; refuses a non-empty existing partition
        except OSError:
            shutil.rmtree(self._dir, ignore_errors=True)
            if (self.path / PART_FILE).is_file():
                raise PartitionExists(f"{self.path}: this drive was published meanwhile; kept that one") from None
            raise
        return self.path

    def abort(self) -> None:
        try:
            self._writer.close()
        finally:
            shutil.rmtree(self._dir, ignore_errors=True)
