"""libpanda's CSV (the study's on-car raw-CAN logger): ``Time,Bus,MessageID,Message,MessageLength``.

MessageID is decimal, Message the payload in hex, Time whole seconds. Real exports are messy
(``../shared/data/README.md``): a spreadsheet drops the payload's leading zero bytes
(``71053062`` is ``0000000071053062``) and can turn a payload into a float (``5.90E+90``). So:

* a payload shorter than MessageLength bytes is left-padded with zero bytes (the checksum then
  decides whether that was right: a Toyota frame whose padding was wrong fails it);
* a row that cannot be parsed is skipped and counted (:attr:`LibpandaReader.bad_rows`, the first
  few kept in :attr:`LibpandaReader.bad_examples`), never an exception;
* Time has a resolution of 1 s: the frames of one second are spread evenly over it, in log
  order, so a series resampled at 10 Hz still sees them in sequence (documented, not recovered).

Bus becomes the frame's channel (``bus0``, ``bus1``, ...).
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Iterator

import numpy as np

from fs_ecu.logs.decode.frames import FrameChunk, LogFormatError
from fs_ecu.logs.formats import open_binary

__all__ = ["LIBPANDA_HEADER", "LibpandaReader", "is_libpanda_header"]

LIBPANDA_HEADER = ("Time", "Bus", "MessageID", "Message", "MessageLength")


def is_libpanda_header(cells: list[str] | tuple[str, ...]) -> bool:
    return tuple(c.strip() for c in cells[:5]) == LIBPANDA_HEADER


class LibpandaReader:
    """Iterate a libpanda CSV as FrameChunks of up to `chunk_frames` rows."""

    def __init__(self, path: str | Path, chunk_frames: int = 100_000, channel_code=None) -> None:
        self.path = Path(path)
        self.chunk_frames = int(chunk_frames)
        self._code = channel_code or (lambda name: 0)
        self.rows = 0
        self.bad_rows = 0
        self.bad_examples: list[str] = []

    def _bad(self, line_no: int, row: list[str], why: str) -> None:
        self.bad_rows += 1
        if len(self.bad_examples) < 5:
            self.bad_examples.append(f"line {line_no}: {','.join(row)!r}: {why}")

    def _parse(self, reader: Iterator[list[str]]) -> Iterator[tuple[int, int, int, int, bytes]]:
        header = next(reader, None)
        if header is None or not is_libpanda_header(header):
            raise LogFormatError(str(self.path), f"not a libpanda CSV (header {','.join(LIBPANDA_HEADER)})")
        for line_no, row in enumerate(reader, start=2):
            if not row or not "".join(row).strip():
                continue
            self.rows += 1
            try:
                t, bus, fid, hexdata, n = row[0], int(row[1]), int(row[2]), row[3].strip(), int(row[4])
                sec = int(float(t))
                if not 0 <= n <= 8 or not 0 <= fid < (1 << 29):
                    raise ValueError(f"length {n} / id {fid} out of range")
                if len(hexdata) % 2:
                    hexdata = "0" + hexdata
                data = bytes.fromhex(hexdata)
                if len(data) > n:
                    raise ValueError(f"{len(data)} payload bytes for length {n}")
            except (ValueError, IndexError, OverflowError) as exc:   # OverflowError: int(float('inf'))
                self._bad(line_no, row, str(exc))
                continue
            yield sec, bus, fid, n, data.rjust(n, b"\0")

    def __iter__(self) -> Iterator[FrameChunk]:
        try:
            with open_binary(self.path) as fh:
                reader = csv.reader(io.TextIOWrapper(fh, encoding="utf-8", errors="replace", newline=""))
                rows: list[tuple[int, int, int, int, bytes]] = []
                for rec in self._parse(reader):
                    # a second's frames are only complete once the next second starts
                    if len(rows) >= self.chunk_frames and rec[0] != rows[-1][0]:
                        yield self._chunk(rows)
                        rows = []
                    rows.append(rec)
                if rows:
                    yield self._chunk(rows)
        except OSError as exc:
            raise LogFormatError(str(self.path), f"cannot read: {exc}") from None

    def _chunk(self, rows: list[tuple[int, int, int, int, bytes]]) -> FrameChunk:
        n = len(rows)
        sec = np.fromiter((r[0] for r in rows), np.float64, n)
        # spread the frames of each whole second evenly over it, in order
        starts = np.flatnonzero(np.r_[True, sec[1:] != sec[:-1]])
        counts = np.diff(np.r_[starts, n])
        rank = np.arange(n) - np.repeat(starts, counts)
        t = sec + rank / np.repeat(counts, counts)
        fid = np.fromiter((r[2] for r in rows), np.uint32, n)
        dlc = np.fromiter((r[3] for r in rows), np.int16, n)
        data = np.frombuffer(b"".join(r[4].ljust(8, b"\0") for r in rows), np.uint8).reshape(n, 8).copy()
        ch = np.fromiter((self._code(f"bus{r[1]}") for r in rows), np.int16, n)
        z = np.zeros(n, bool)
        return FrameChunk(t, fid, dlc, data, fid > 0x7FF, z, z.copy(), z.copy(), ch)
