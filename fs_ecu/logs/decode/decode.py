"""Decode one log: reader -> profile checks/decode -> assembler -> writer, chunk by chunk."""

from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from fs_ecu import __version__
from fs_ecu.logs.decode.assemble import AssemblyParams, SeriesAssembler
from fs_ecu.logs.decode.lead import LeadSelectorParams
from fs_ecu.logs.decode.profiles import get_profile
from fs_ecu.vehicles import default_log_profile
from fs_ecu.logs.decode.frames import LogFormatError
from fs_ecu.logs.decode.readers import DEFAULT_BLOCK_BYTES, DEFAULT_CHUNK_FRAMES, FrameReader
from fs_ecu.logs.formats import is_drive_csv
from fs_ecu.logs.decode.writers import load_series, open_writer

__all__ = ["DecodeResult", "decode_log", "output_name"]


@dataclass
class DecodeResult:
    source: str
    meta: dict[str, Any]
    output: str | None = None
    series: dict[str, np.ndarray] | None = field(default=None, repr=False)


def output_name(log: str | Path, fmt: str) -> str:
    """'drive.log.gz' -> 'drive.<fmt>' (all suffixes of known log types dropped)."""
    name = Path(log).name
    for suf in (".gz", ".log", ".asc", ".blf", ".csv", ".trc", ".mf4", ".db"):
        if name.lower().endswith(suf):
            name = name[: -len(suf)]
    return f"{name}.{fmt}"


def decode_log(
    path: str | Path,
    out: str | Path | None = None,
    *,
    profile: str | None = None,
    fmt: str | None = None,
    rate_hz: float = 20.0,
    lead_params: LeadSelectorParams | None = None,
    block_bytes: int = DEFAULT_BLOCK_BYTES,
    chunk_frames: int = DEFAULT_CHUNK_FRAMES,
    keep: bool | None = None,
    progress: Callable[[int, float], None] | None = None,
    extra_meta: dict[str, Any] | None = None,
) -> DecodeResult:
    """Decode `path`. With `out`, stream rows to that file; `keep` (default: no `out`) also returns them."""
    path = Path(path)
    keep = (out is None) if keep is None else keep
    t_start = time.perf_counter()
    if is_drive_csv(path):
        return _from_drive_csv(path, out, fmt, keep, extra_meta or {})
    prof = get_profile(default_log_profile() if profile is None else profile)
    asm = SeriesAssembler(prof, AssemblyParams(rate_hz=rate_hz), lead_params)
    # the reader parses the payloads of the profile's frames only (the others are counted)
    reader = FrameReader(path, block_bytes=block_bytes, chunk_frames=chunk_frames, keep_ids=prof.ids)
    writer = open_writer(out, asm.columns, fmt) if out is not None else None
    kept: list[dict[str, np.ndarray]] = []
    t_first = t_last = None

    def sink(block: dict[str, np.ndarray] | None) -> None:
        if block is None:
            return
        if writer is not None:
            writer.write(block)
        if keep:
            kept.append(block)

    try:
        for chunk in reader:
            span = chunk.time_range()
            if span is None:        # an empty chunk (no frame read): nothing to feed
                continue
            tmin, tmax = span
            t_first = tmin if t_first is None else min(t_first, tmin)
            t_last = tmax if t_last is None else max(t_last, tmax)
            sink(asm.feed(prof.decode_chunk(chunk), tmin, tmax))
            if progress is not None:
                progress(reader.frames_read, time.perf_counter() - t_start)
        sink(asm.finish())
    except BaseException:
        if writer is not None:
            writer.abort()
        raise
    if reader.frames_read == 0 or (not prof.accepted and not prof.rejected):
        if writer is not None:
            writer.abort()
        if reader.frames_read == 0:
            raise LogFormatError(str(path), "no CAN frames in this log")
        raise LogFormatError(str(path), f"none of its {reader.frames_read} frames has an ID of the {prof.name} "
                                        f"profile ({prof.dbc.name}): wrong --profile? (--profile auto detects it)")
    elapsed = time.perf_counter() - t_start
    warnings = []
    if prof.rejected and sum(prof.rejected.values()) > sum(prof.accepted.values()):
        warnings.append(f"more frames rejected ({sum(prof.rejected.values())}) than accepted: wrong --profile?")
    libpanda = reader.libpanda
    unparsed = libpanda.bad_rows if libpanda is not None else 0
    if libpanda is not None and unparsed:
        warnings.append(f"{unparsed} row(s) could not be parsed and were skipped: "
                        + "; ".join(libpanda.bad_examples))
    meta: dict[str, Any] = {
        "source": str(path), "profile": prof.name, "dbc": prof.dbc.name, "dbc_sha256": _sha256(prof),
        "fs_ecu_version": __version__,
        "frames": reader.frames_read, "t_first": t_first, "t_last": t_last,
        "decode_seconds": round(elapsed, 4),
        "frames_per_second": round(reader.frames_read / elapsed) if elapsed > 0 else None,
        "channels": reader.channel_names, "unparsed_rows": unparsed,
        **prof.stats(), **asm.meta(), "warnings": warnings, **(extra_meta or {}),
    }
    output = None
    if writer is not None:
        output = str(writer.close(meta))
    series = None
    if keep:
        series = {c: np.concatenate([b[c] for b in kept]) if kept else np.zeros(0) for c in asm.columns}
    return DecodeResult(str(path), meta, output, series)


def _sha256(prof: Any) -> str:
    """The layouts' content hash: which signal definitions produced a decoded series.

    A shipped DBC file is hashed as it is; layouts generated from opendbc (the Toyota profiles)
    have no file, so their generated DBC text is hashed.
    """
    path = Path(prof.dbc)
    data = path.read_bytes() if path.is_file() else prof.db.as_dbc_string().encode("utf-8")
    return hashlib.sha256(data).hexdigest()


def _from_drive_csv(path: Path, out: str | Path | None, fmt: str | None, keep: bool,
                    extra_meta: dict[str, Any]) -> DecodeResult:
    cols, meta = load_series(path)
    if cols["t"].size == 0:
        raise LogFormatError(str(path), "a drive CSV with a header but no data rows")
    columns = ("t", "gap", "rel_speed", "ego_speed", "lead_valid", "ego_valid", "lead_source", "n_rejected")
    series = {c: cols[c] for c in columns}
    meta = {**meta, "fs_ecu_version": __version__, "frames": 0, "rows": int(series["t"].size), "columns": list(columns),
            "rejected": {}, "rejected_total": 0, **extra_meta}
    output = None
    if out is not None:
        w = open_writer(out, columns, fmt)
        w.write(series)
        output = str(w.close(meta))
    return DecodeResult(str(path), meta, output, series if keep else None)
