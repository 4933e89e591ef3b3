"""Streaming writers (CSV, .npz; Parquet partitions in parquet.py) of decoded time series, and a loader.

Both writers take row blocks as they come and keep O(block) memory: the CSV
appends text; the .npz writer spills each column to a raw temp file and at
close streams them into the zip (the .npy header needs the final length).
Output appears atomically (temp name + rename). Each output gets a JSON
sidecar ``<out>.json`` with the decode summary (counts, rejected frames by
reason, lead selection, ...); the .npz also embeds it as ``meta``.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
import zipfile
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from fs_ecu.logs.decode.assemble import INT_COLUMNS
from fs_ecu.logs.decode.frames import LogFormatError
from fs_ecu.logs.drive import DriveError, read_drive_csv
from fs_ecu.logs.formats import SERIES_CSV_COLUMNS, csv_kind, is_drive_csv
from fs_ecu.model.errors import FsEcuError

__all__ = ["SeriesWriter", "CsvSeriesWriter", "NpzSeriesWriter", "open_writer", "load_series",
           "FORMATS", "SeriesFormatError"]

FORMATS = ("csv", "npz", "parquet")


class SeriesFormatError(FsEcuError, ValueError):
    """A decoded series file that cannot be read back."""


def _dtype(col: str) -> np.dtype:
    if col in ("lead_valid", "ego_valid"):
        return np.dtype(np.int8)
    if col == "lead_source":
        return np.dtype(np.int16)
    if col == "n_rejected":
        return np.dtype(np.int32)
    return np.dtype(np.float64)


class SeriesWriter:
    def __init__(self, path: str | Path, columns: tuple[str, ...]) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.columns = tuple(columns)
        self.rows = 0

    def write(self, block: Mapping[str, np.ndarray]) -> None:
        raise NotImplementedError

    def close(self, meta: Mapping[str, Any]) -> Path:
        raise NotImplementedError

    def abort(self) -> None:
        pass

    def _write_sidecar(self, meta: Mapping[str, Any]) -> None:
        side = self.path.with_name(self.path.name + ".json")
        tmp = side.with_name(side.name + ".tmp")
        tmp.write_text(json.dumps(meta, indent=2, sort_keys=True, default=str) + "\n")
        os.replace(tmp, side)


class CsvSeriesWriter(SeriesWriter):
    def __init__(self, path: str | Path, columns: tuple[str, ...]) -> None:
        super().__init__(path, columns)
        fd, self._tmp = tempfile.mkstemp(prefix=f".{self.path.name}.", suffix=".tmp", dir=self.path.parent)
        self._fh = os.fdopen(fd, "w", newline="")
        self._fh.write(",".join(self.columns) + "\n")
        self._fmt = ",".join("%.6f" if c == "t" else "%d" if c in INT_COLUMNS else "%.6g" for c in self.columns)

    def write(self, block: Mapping[str, np.ndarray]) -> None:
        n = len(block["t"])
        if n:
            # the text np.savetxt writes, formatted from Python lists (about 4x faster than savetxt's row loop)
            cols = [np.asarray(block[c], np.int64 if c in INT_COLUMNS else float).tolist() for c in self.columns]
            fmt = self._fmt
            self._fh.write("\n".join([fmt % row for row in zip(*cols)]) + "\n")
            self.rows += n

    def close(self, meta: Mapping[str, Any]) -> Path:
        self._fh.close()
        os.chmod(self._tmp, 0o644)  # mkstemp makes 0600; outputs are ordinary user files
        os.replace(self._tmp, self.path)
        self._write_sidecar(meta)
        return self.path

    def abort(self) -> None:
        self._fh.close()
        Path(self._tmp).unlink(missing_ok=True)


class NpzSeriesWriter(SeriesWriter):
    def __init__(self, path: str | Path, columns: tuple[str, ...]) -> None:
        super().__init__(path, columns)
        self._dir = tempfile.mkdtemp(prefix=f".{self.path.name}.", dir=self.path.parent)
        self._files = {c: open(os.path.join(self._dir, c), "wb") for c in self.columns}

    def write(self, block: Mapping[str, np.ndarray]) -> None:
        for c in self.columns:
            np.ascontiguousarray(block[c], dtype=_dtype(c)).tofile(self._files[c])
        self.rows += len(block["t"])

    def close(self, meta: Mapping[str, Any]) -> Path:
        for fh in self._files.values():
            fh.close()
        tmp_zip = os.path.join(self._dir, "out.npz")
        with zipfile.ZipFile(tmp_zip, "w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as zf:
            for c in self.columns:
                dt = _dtype(c)
                with zf.open(f"{c}.npy", "w", force_zip64=True) as out, open(os.path.join(self._dir, c), "rb") as src:
                    np.lib.format.write_array_header_1_0(
                        out, {"descr": np.lib.format.dtype_to_descr(dt), "fortran_order": False, "shape": (self.rows,)})
                    shutil.copyfileobj(src, out, 1 << 20)
            with zf.open("meta.npy", "w") as out:
                np.lib.format.write_array(out, np.array(json.dumps(meta, sort_keys=True, default=str)))
        os.chmod(tmp_zip, 0o644)
        os.replace(tmp_zip, self.path)
        shutil.rmtree(self._dir, ignore_errors=True)
        self._write_sidecar(meta)
        return self.path

    def abort(self) -> None:
        for fh in self._files.values():
            fh.close()
        shutil.rmtree(self._dir, ignore_errors=True)


def open_writer(path: str | Path, columns: tuple[str, ...], fmt: str | None = None) -> SeriesWriter:
    fmt = fmt or Path(path).suffix.lstrip(".").lower()
    if fmt == "csv":
        return CsvSeriesWriter(path, columns)
    if fmt == "npz":
        return NpzSeriesWriter(path, columns)
    if fmt == "parquet":                  # `path` is the drive's partition folder of the dataset
        from fs_ecu.logs.decode.parquet import ParquetPartitionWriter

        return ParquetPartitionWriter(path, columns)
    raise SeriesFormatError(f"{path}: output format must be one of {FORMATS} (by suffix or --format), got {fmt!r}")


def load_series(path: str | Path) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Load a decoded series (our .csv/.npz) or a shared/data drive CSV -> (columns, meta)."""
    path = Path(path)
    if not path.is_file():
        raise SeriesFormatError(f"{path}: no such file")
    meta: dict[str, Any] = {}
    side = path.with_name(path.name + ".json")
    if path.suffix.lower() == ".npz":
        try:
            with np.load(path, allow_pickle=False) as z:
                cols = {k: np.array(z[k]) for k in z.files if k != "meta"}
                if "meta" in z.files:
                    meta = json.loads(str(z["meta"]))
        except Exception as exc:
            raise SeriesFormatError(f"{path}: not a readable decoded .npz: {exc}") from None
    elif is_drive_csv(path):
        try:
            drive = read_drive_csv(path)
        except DriveError as exc:
            raise LogFormatError(exc.source, exc.reason) from None
        gap, rel, ego = drive.gap, drive.rel_speed, drive.ego_speed
        lead = drive.has_lead
        cols = {"t": drive.t, "gap": gap, "rel_speed": rel, "ego_speed": ego,
                "lead_valid": lead.astype(np.int8), "ego_valid": np.isfinite(ego).astype(np.int8),
                "lead_source": np.where(lead, 0, -1).astype(np.int16),
                "n_rejected": np.zeros(gap.size, np.int32)}
        meta = {"profile": "drive_csv", "source": str(path), "lead_source_names": ["drive_csv"]}
    elif path.suffix.lower() == ".csv":
        kind, line = csv_kind(path)
        header = [c.strip() for c in line.split(",")]
        if kind != "series":
            need = set(SERIES_CSV_COLUMNS)
            raise SeriesFormatError(f"{path}: not a decoded series or drive CSV (header lacks {sorted(need - set(header))})")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
        cols = {c: (data[:, i].astype(_dtype(c)) if c in INT_COLUMNS else data[:, i]) for i, c in enumerate(header)}
    else:
        raise SeriesFormatError(f"{path}: expected a decoded .csv/.npz or a drive CSV")
    if not meta and side.is_file():
        meta = json.loads(side.read_text())
    for c in ("t", "gap", "rel_speed", "ego_speed", "lead_valid"):
        if c not in cols:
            raise SeriesFormatError(f"{path}: missing column {c!r}")
    return cols, meta
