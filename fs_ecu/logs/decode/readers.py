"""Log readers that yield :class:`FrameChunk` columns of bounded size.

* candump ``-L`` ``.log`` (and ``.log.gz``): a vectorized numpy parser (the
  common case, and the one that must keep up with tens of millions of frames).
  Lines are read in blocks of ``block_bytes``; a block is tokenized with
  ``bytes.split`` and its timestamp/ID/data columns are parsed as byte matrices.
  Blocks that are not uniform (blank lines, CAN FD, remote frames, mixed
  `` R``/`` T`` markers) fall back to a per-line parser for that block only.
* everything else python-can reads (``.asc``, ``.blf``, ``.csv``, ``.trc``,
  their ``.gz`` where python-can allows, ``.mf4`` with asammdf, ``.db``):
  ``can.LogReader``, batched into chunks of ``chunk_frames``.
* the 1 Hz drive CSV of ``shared/data`` (header ``t_s,ego_speed_mps,...``) is a
  time series, not frames: it is refused here (:mod:`fs_ecu.logs.drive` reads it).

Memory is O(chunk), never O(log).
"""

from __future__ import annotations

import gzip
import math
from pathlib import Path
from typing import TYPE_CHECKING, Iterator

import numpy as np

from fs_ecu.logs.decode.candump_block import CAN_ERR_FLAG, parse_uniform_block
from fs_ecu.logs.decode.frames import FrameChunk, LogFormatError
from fs_ecu.logs.formats import can_log_messages, csv_kind, is_csv, is_drive_csv, open_binary, suffixes

if TYPE_CHECKING:
    from fs_ecu.logs.decode.libpanda import LibpandaReader

__all__ = ["iter_chunks", "FrameReader", "is_candump", "DEFAULT_BLOCK_BYTES", "DEFAULT_CHUNK_FRAMES"]

DEFAULT_BLOCK_BYTES = 1 << 20        # ~25k candump lines: the parser's arrays stay in the CPU cache
DEFAULT_CHUNK_FRAMES = 100_000
MAX_DATA_BYTES = 64                  # a CAN FD frame's largest payload: no reader may hand out a longer one

_NIB = np.full(256, 255, np.uint8)
for _c in b"0123456789":
    _NIB[_c] = _c - 48
for _i, _c in enumerate(b"abcdef"):
    _NIB[_c] = 10 + _i
    _NIB[_c - 32] = 10 + _i
_DIG = np.full(256, 255, np.uint8)
for _c in b"0123456789":
    _DIG[_c] = _c - 48


def is_candump(path: Path) -> bool:
    suf = suffixes(path)
    if suf[-1:] == [".gz"]:
        suf = suf[:-1]
    return suf[-1:] == [".log"]


class FrameReader:
    """Iterate a CAN log as FrameChunks. ``channel_names[code]`` names the channels."""

    def __init__(self, path: str | Path, *, block_bytes: int = DEFAULT_BLOCK_BYTES,
                 chunk_frames: int = DEFAULT_CHUNK_FRAMES, keep_ids: np.ndarray | None = None) -> None:
        self.path = Path(path)
        if not self.path.is_file():
            raise LogFormatError(str(self.path), "no such log file")
        if is_drive_csv(self.path):
            raise LogFormatError(str(self.path), "this is a drive CSV (a time series), not a CAN log")
        self.block_bytes = int(block_bytes)
        self.chunk_frames = int(chunk_frames)
        # only these frame IDs come out (what a profile decodes); others are counted in frames_read
        self.keep_ids = None if keep_ids is None else np.unique(np.asarray(keep_ids, np.uint32))
        self.channel_names: list[str] = []
        self._channel_codes: dict[str, int] = {}
        self.frames_read = 0
        self.fast_blocks = 0      # fixed-layout byte-matrix path
        self.token_blocks = 0     # bytes.split path (uniform tokens, varying widths)
        self.slow_blocks = 0      # line by line
        self.libpanda: LibpandaReader | None = None      # the LibpandaReader of a libpanda CSV (its bad_rows), once iterated

    # ------------------------------------------------------------ channels
    def _code(self, name: str) -> int:
        code = self._channel_codes.get(name)
        if code is None:
            code = self._channel_codes[name] = len(self.channel_names)
            self.channel_names.append(name)
        return code

    def __iter__(self) -> Iterator[FrameChunk]:
        if is_csv(self.path) and csv_kind(self.path)[0] == "libpanda":
            from fs_ecu.logs.decode.libpanda import LibpandaReader
            self.libpanda = LibpandaReader(self.path, self.chunk_frames, self._code)
            it: Iterator[FrameChunk] = iter(self.libpanda)
        else:
            it = self._iter_candump() if is_candump(self.path) else self._iter_python_can()
        if self.keep_ids is None:
            for chunk in it:
                self.frames_read += chunk.frames_read
                if len(chunk):
                    yield chunk
            return
        # kept frames of several blocks go out together: fewer, larger decode steps. At most chunk_frames,
        # and at most about 4 blocks' worth of memory (28 bytes a frame), so memory still follows the block size
        merge = min(self.chunk_frames, max(1, 4 * self.block_bytes // 28))
        pending: list[FrameChunk] = []
        kept = 0
        for chunk in it:
            if chunk.n_read is None:
                chunk = chunk.keep_ids(self.keep_ids)
            self.frames_read += chunk.frames_read
            pending.append(chunk)
            kept += len(chunk)
            if kept >= merge:
                yield FrameChunk.concat(pending)
                pending, kept = [], 0
        if pending and sum(c.frames_read for c in pending):
            yield FrameChunk.concat(pending)

    # ------------------------------------------------------------- candump
    def _iter_candump(self) -> Iterator[FrameChunk]:
        line_no = 1
        rest = b""
        try:
            with open_binary(self.path) as fh:
                while True:
                    block = fh.read(self.block_bytes)
                    if not block:
                        break
                    block = rest + block
                    cut = block.rfind(b"\n")
                    if cut < 0:
                        rest = block
                        continue
                    rest = block[cut + 1:]
                    body = block[:cut + 1]
                    chunk = self._parse_block(body, line_no)
                    yield chunk
                    line_no += chunk.n_read if chunk.n_read is not None else body.count(b"\n")
        except (OSError, EOFError, gzip.BadGzipFile) as exc:
            raise LogFormatError(str(self.path), f"cannot read (truncated or corrupt?): {exc}") from None
        if rest.strip():
            yield self._parse_block(rest + b"\n", line_no)

    def _parse_block(self, body: bytes, line_no: int) -> FrameChunk:
        chunk = parse_uniform_block(body, self._code, self.keep_ids)
        if chunk is not None:
            self.fast_blocks += 1
            return chunk
        chunk = self._parse_fast(body)
        if chunk is not None:
            self.token_blocks += 1
            return chunk
        self.slow_blocks += 1
        return self._parse_slow(body, line_no)

    def _parse_fast(self, body: bytes) -> FrameChunk | None:
        n = body.count(b"\n")
        toks = body.split()
        if n == 0:
            return None
        if len(toks) == 3 * n:
            k = 3
        elif len(toks) == 4 * n:
            k = 4
            if not set(toks[3::4]) <= {b"R", b"T", b"r", b"t"}:
                return None
        else:
            return None
        ts = _parse_timestamps(toks[0::k])
        if ts is None:
            return None
        parsed = _parse_frames(toks[2::k])
        if parsed is None:
            return None
        fid, dlc, data, ext, err = parsed
        names, inv = np.unique(np.array(toks[1::k]), return_inverse=True)
        lut = np.array([self._code(x.decode("ascii", "replace")) for x in names], np.int16)
        z = np.zeros(n, bool)
        return FrameChunk(ts, fid, dlc, data, ext, z, err, z.copy(), lut[inv.reshape(-1)])

    def _parse_slow(self, body: bytes, line_no: int) -> FrameChunk:
        t, ids, dlcs, datas, ext, rem, err, fd, ch = [], [], [], [], [], [], [], [], []
        for i, raw in enumerate(body.split(b"\n")):
            line = raw.strip()
            if not line:
                continue
            parts = line.split()
            if len(parts) == 4 and parts[3] in (b"R", b"T", b"r", b"t"):
                parts = parts[:3]
            if len(parts) != 3 or not (parts[0].startswith(b"(") and parts[0].endswith(b")")) or b"#" not in parts[2]:
                raise LogFormatError(str(self.path), f"not a candump -L line: {line[:80]!r}", line_no + i)
            try:
                ts = float(parts[0][1:-1])
                if not math.isfinite(ts):   # float() takes 'inf', 'nan' and 1E999; a frame time must be a time
                    raise ValueError(f"time {parts[0][1:-1][:24]!r} is not finite")
                id_s, payload = parts[2].split(b"#", 1)
                can_id = int(id_s, 16)
                is_fd = payload[:1] == b"#"
                if is_fd:
                    payload = payload[2:]
                is_rem = payload[:1] in (b"R", b"r")
                if is_rem:
                    raw_data, n_bytes = b"", int(payload[1:] or b"0")
                else:
                    if len(payload) % 2:
                        raise ValueError("odd number of hex digits")
                    raw_data = bytes.fromhex(payload.decode("ascii"))
                    n_bytes = len(raw_data)
                if not 0 <= n_bytes <= MAX_DATA_BYTES:   # no CAN frame carries more (CAN FD: 64 bytes)
                    raise ValueError(f"{n_bytes} data bytes, not 0..{MAX_DATA_BYTES}")
            except ValueError as exc:
                raise LogFormatError(str(self.path), f"bad frame {parts[2][:40]!r}: {exc}", line_no + i) from None
            t.append(ts)
            is_err = bool(can_id & CAN_ERR_FLAG) and len(id_s) > 3
            ids.append(can_id & 0x1FFFFFFF)
            dlcs.append(n_bytes)
            datas.append(raw_data[:8].ljust(8, b"\0"))
            ext.append(len(id_s) > 3 and not is_err)
            rem.append(is_rem)
            err.append(is_err)
            fd.append(is_fd)
            ch.append(self._code(parts[1].decode("ascii", "replace")))
        data = np.frombuffer(b"".join(datas), np.uint8).reshape(-1, 8).copy()
        return FrameChunk(np.asarray(t, float), np.asarray(ids, np.uint32), np.asarray(dlcs, np.int16), data,
                          np.asarray(ext, bool), np.asarray(rem, bool), np.asarray(err, bool),
                          np.asarray(fd, bool), np.asarray(ch, np.int16))

    # ---------------------------------------------------------- python-can
    def _iter_python_can(self) -> Iterator[FrameChunk]:
        size = self.chunk_frames
        buf: list = []
        for msg in can_log_messages(self.path):   # python-can's errors of a corrupt file: LogFormatError
            buf.append(msg)
            if len(buf) >= size:
                yield self._from_messages(buf)
                buf = []
        if buf:
            yield self._from_messages(buf)

    def _from_messages(self, msgs: list) -> FrameChunk:
        n = len(msgs)
        for m in msgs:   # python-can's text readers take a damaged line's fields as they come
            length = m.dlc if m.is_remote_frame else len(m.data)
            if not (0 <= length <= MAX_DATA_BYTES and 0 <= m.arbitration_id < 1 << 29 and math.isfinite(m.timestamp)):
                raise LogFormatError(str(self.path), f"python-can read an impossible frame (ID 0x{m.arbitration_id:X}, "
                                                     f"length {length}, time {m.timestamp})")
        t = np.fromiter((m.timestamp for m in msgs), float, n)
        fid = np.fromiter((m.arbitration_id for m in msgs), np.uint32, n)
        dlc = np.fromiter((len(m.data) if not m.is_remote_frame else m.dlc for m in msgs), np.int16, n)
        data = np.frombuffer(b"".join(bytes(m.data[:8]).ljust(8, b"\0") for m in msgs), np.uint8).reshape(n, 8).copy()
        ext, rem, err, fd = (np.fromiter((getattr(m, a) for m in msgs), bool, n)
                             for a in ("is_extended_id", "is_remote_frame", "is_error_frame", "is_fd"))
        ch = np.fromiter((self._code(str(m.channel)) if m.channel is not None else self._code("") for m in msgs),
                         np.int16, n)
        return FrameChunk(t, fid, dlc, data, ext, rem, err, fd, ch)


def iter_chunks(path: str | Path, **kwargs) -> Iterator[FrameChunk]:
    return iter(FrameReader(path, **kwargs))


# ------------------------------------------------------------------ helpers
def _as_matrix(tokens: list[bytes]) -> np.ndarray:
    arr = np.array(tokens)
    return arr.view(np.uint8).reshape(len(tokens), arr.dtype.itemsize)


def _parse_timestamps(tokens: list[bytes]) -> np.ndarray | None:
    """'(123.456789)' tokens -> float64, exactly (integer and fraction parsed as int64)."""
    m = _as_matrix(tokens)
    n, w = m.shape
    length = (m != 0).sum(axis=1)
    rows = np.arange(n)
    if w < 3 or not (np.all(m[:, 0] == ord("(")) and np.all(m[rows, length - 1] == ord(")"))):
        return None
    is_dot = m == ord(".")
    ndots = is_dot.sum(axis=1)
    if not np.all(ndots <= 1):
        return None
    dot = np.where(ndots == 1, np.argmax(is_dot, axis=1), length - 1)
    d = _DIG[m].astype(np.int64)
    col = np.arange(w)[None, :]
    inner = (col >= 1) & (col < (length - 1)[:, None]) & (col != dot[:, None])
    if np.any(d[inner] == 255) or w > 40:
        return None
    int_exp = dot[:, None] - 1 - col                      # 10^k weights left of the dot
    frac_len = (length - 2 - dot).clip(min=0)
    frac_exp = (dot + frac_len)[:, None] - col            # digit weights of the fraction as an integer
    int_mask = inner & (col < dot[:, None])
    frac_mask = inner & (col > dot[:, None])
    if np.any(int_exp[int_mask] > 17) or np.any(frac_len > 17):
        return None
    pow10 = 10 ** np.arange(19, dtype=np.int64)
    ip = np.where(int_mask, d * pow10[np.clip(int_exp, 0, 18)], 0).sum(axis=1)
    fp = np.where(frac_mask, d * pow10[np.clip(frac_exp, 0, 18)], 0).sum(axis=1)
    return ip.astype(np.float64) + fp.astype(np.float64) / pow10[frac_len].astype(np.float64)


def _parse_frames(tokens: list[bytes]):
    """'ID#HEX' tokens (classic data frames only) -> id, dlc, data, extended, error; None if not uniform."""
    m = _as_matrix(tokens)
    n, w = m.shape
    if w > 8 + 1 + 16:
        return None                       # CAN FD or garbage: slow path
    rows = np.arange(n)
    length = (m != 0).sum(axis=1)
    is_hash = m == ord("#")
    if not np.all(is_hash.sum(axis=1) == 1):
        return None                       # FD ('##') or malformed
    hpos = np.argmax(is_hash, axis=1)
    ndig = length - hpos - 1
    if np.any((hpos != 3) & (hpos != 8)) or np.any(ndig % 2) or np.any(ndig > 16):
        return None                       # remote frames ('R'), odd digits...
    nib = _NIB[m]
    col = np.arange(w)[None, :]
    id_mask = col < hpos[:, None]
    data_mask = (col > hpos[:, None]) & (col < length[:, None])
    if np.any(nib[id_mask | data_mask] == 255):
        return None
    shift = np.clip(4 * (hpos[:, None] - 1 - col), 0, 60).astype(np.uint64)
    ids = np.where(id_mask, nib.astype(np.uint64) << shift, np.uint64(0)).sum(axis=1, dtype=np.uint64)
    data = np.zeros((n, 8), np.uint8)
    for k in range(8):
        hi = np.minimum(hpos + 1 + 2 * k, w - 1)
        lo = np.minimum(hpos + 2 + 2 * k, w - 1)
        byte = (nib[rows, hi].astype(np.uint16) << 4) | nib[rows, lo]
        data[:, k] = np.where(2 * k + 1 < ndig, byte, 0).astype(np.uint8)
    ext = hpos == 8
    err = ext & ((ids & CAN_ERR_FLAG) != 0)
    return ((ids & 0x1FFFFFFF).astype(np.uint32), (ndig // 2).astype(np.int16), data, ext & ~err, err)
