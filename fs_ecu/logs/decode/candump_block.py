"""Parse a block of candump ``-L`` lines that share one layout up to ``#``, eight bytes at a time.

Why: a 2 M-frame log must parse in a fraction of a second. When every line of a block has the
first line's timestamp width, channel-name width and ID width (the normal case; only the
payload length varies), each field sits at a fixed offset from its line start. The buffer is
viewed as overlapping little-endian 64-bit words (stride 1 byte), so one fancy index gathers
8 characters of every line at once, and SWAR arithmetic (SIMD within a register) turns 8 ASCII
digits or hex digits into their value in a dozen whole-column numpy operations, validity
checks included. Only the frames whose IDs the caller keeps get their payload parsed.

:func:`parse_uniform_block` returns None for any block it cannot parse exactly (CR line ends,
remote or FD frames, blank lines, varying widths ...); the reader then uses its general paths.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from fs_ecu.logs.decode.frames import FrameChunk

__all__ = ["parse_uniform_block", "hex_word", "digit_word", "CAN_ERR_FLAG"]

CAN_ERR_FLAG = 0x20000000
_U = np.uint64
_ONES = 0x0101010101010101
_HIGH = _U(0x8080808080808080)
_ZEROS = _U(0x3030303030303030)                       # eight '0' characters
_MASK = np.array([(1 << (8 * k)) - 1 for k in range(9)], np.uint64)   # the low k bytes
_2_53 = 1 << 53
_NIB = np.full(256, 255, np.uint8)                                    # hex digit -> value
for _i, _c in enumerate(b"0123456789abcdef"):
    _NIB[_c] = _NIB[bytes([_c]).upper()[0]] = _i
_HEXPAIR = np.full(1 << 16, -1, np.int16)                              # two hex digits (little-endian u16) -> byte
_ok = np.flatnonzero(_NIB < 16)
_HEXPAIR[(_ok[:, None] | (_ok[None, :] << 8)).ravel()] = ((_NIB[_ok][:, None] << 4) | _NIB[_ok][None, :]).ravel()
_MARKER = np.zeros(256, bool)
_MARKER[list(b"RTrt")] = True                                          # candump's direction markers


def _words(padded: np.ndarray) -> np.ndarray:
    """Every 8-byte window of `padded` as a little-endian uint64 (stride 1: a view, no copy)."""
    return np.ndarray((padded.size - 7,), np.dtype("<u8"), padded, 0, (1,))


def _fill_left(x: np.ndarray, k: int) -> np.ndarray:
    """The k characters at the low end of each word, moved up and led by '0's (8 characters in all)."""
    if k == 8:
        return x
    s = _U(8 * (8 - k))
    return (x << s) | (_ZEROS >> _U(8 * k))


def digit_word(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(value, valid) of 8 ASCII decimal digits per word, the first character in the low byte."""
    valid = ((x & _U(0xF0F0F0F0F0F0F0F0)) == _ZEROS) & (((x + _U(0x0606060606060606)) & _U(0xF0F0F0F0F0F0F0F0)) == _ZEROS)
    v = x & _U(0x0F0F0F0F0F0F0F0F)
    v = (v * _U(10) + (v >> _U(8))) & _U(0x00FF00FF00FF00FF)
    v = (v * _U(100) + (v >> _U(16))) & _U(0x0000FFFF0000FFFF)
    v = (v * _U(10000) + (v >> _U(32))) & _U(0xFFFFFFFF)
    return v, valid


def hex_word(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(4 bytes, valid) of 8 ASCII hex digits per word: byte i of the result is characters 2i, 2i+1."""
    low = x & ~_HIGH
    ascii_ = (x & _HIGH) == _U(0)
    digit = ((low + _U(0x50 * _ONES)) & ~(low + _U(0x46 * _ONES))) & _HIGH         # '0'..'9'
    y = low | _U(0x2020202020202020)
    letter = ((y + _U(0x1F * _ONES)) & ~(y + _U(0x19 * _ONES))) & _HIGH            # 'a'..'f', 'A'..'F'
    valid = ascii_ & ((digit | letter) == _HIGH)
    nib = (x & _U(0x0F0F0F0F0F0F0F0F)) + ((x >> _U(6)) & _U(_ONES)) * _U(9)
    v = ((nib << _U(4)) | (nib >> _U(8))) & _U(0x00FF00FF00FF00FF)
    v = (v | (v >> _U(8))) & _U(0x0000FFFF0000FFFF)
    v = (v | (v >> _U(16))) & _U(0xFFFFFFFF)
    return v, valid


def _ids(x: np.ndarray, width: int) -> np.ndarray | None:
    """Frame IDs from the words holding their 3 or 8 hex digits; None if one is not hex."""
    if width == 3:               # 11-bit IDs: a table of hex-digit pairs and one of single digits
        pair = _HEXPAIR[(x & _U(0xFFFF)).astype(np.uint16)]
        nib = _NIB[((x >> _U(16)) & _U(0xFF)).astype(np.uint8)]
        if pair.min() < 0 or nib.max() > 15:
            return None
        return (pair.astype(np.uint32) << np.uint32(4)) | nib
    val, ok = hex_word(_fill_left(x, width))
    return val.astype(np.uint32).byteswap() if ok.all() else None


def _plan(fields: list[tuple[int, int]], checks: list[tuple[int, int]]) -> tuple[list[int], list[int]]:
    """Where to gather words: one per field (pos, length), placed to cover as many fixed characters
    (pos, char) as it can, plus words at the fixed characters no field word covers."""
    def covered(o: int) -> int:
        return sum(o <= p < o + 8 for p, _ in checks)

    offs = [max(range(fs, max(0, fs + k - 8) - 1, -1), key=covered) for fs, k in fields]
    extra: list[int] = []
    for p, _ in sorted(checks):
        if not any(o <= p < o + 8 for o in offs + extra):
            extra.append(p)
    return offs, extra


def _split(fs: int, k: int) -> list[tuple[int, int]]:
    """A run of k digits as fields of at most 8, most significant first."""
    return [(fs, k)] if k <= 8 else [(fs, k - 8), (fs + k - 8, 8)]


def _layout(first: bytes) -> tuple[int, int, int, int, bool] | None:
    """(timestamp width, channel width, ID width, dot position, direction marker) of the first line."""
    parts = first.split(b" ")
    if len(parts) not in (3, 4) or not parts[0].startswith(b"(") or not parts[0].endswith(b")"):
        return None
    if len(parts) == 4 and parts[3] not in (b"R", b"T", b"r", b"t"):
        return None
    wt, wc = len(parts[0]), len(parts[1])
    wi = parts[2].find(b"#")
    dot = parts[0].find(b".")
    if wi not in (3, 8) or not (2 <= dot <= wt - 2) or not (1 <= wc <= 8) or dot - 1 > 16 or wt - 2 - dot > 16:
        return None
    return wt, wc, wi, dot, len(parts) == 4


def _channel_codes(key: np.ndarray, wc: int, code: Callable[[str], int]) -> np.ndarray | None:
    """Channel codes from each line's name bytes (as an integer key); None if a name holds white space."""
    codes = np.empty(key.size, np.int16)
    todo = np.ones(key.size, bool)
    while True:                      # one pass per distinct channel (a log has one or a few)
        left = np.flatnonzero(todo)
        if not left.size:
            return codes
        k = key[left[0]]
        name = int(k).to_bytes(8, "little")[:wc]
        if any(c in name for c in b" \t\r\n\0"):
            return None
        hit = todo & (key == k)
        codes[hit] = code(name.decode("ascii", "replace"))
        todo &= ~hit


def parse_uniform_block(body: bytes, code: Callable[[str], int],
                        keep: np.ndarray | None = None) -> FrameChunk | None:
    """Parse `body` (whole lines, ending in '\\n') or return None if its lines do not share a layout.

    `code(name)` gives a channel name's integer code. `keep`, a sorted array of frame IDs, keeps only
    those frames in the chunk (its ``n_read`` and ``t_range`` still count and span every line).
    """
    first_nl = body.find(b"\n")
    lay = _layout(body[:first_nl])
    if lay is None:
        return None
    wt, wc, wi, dot, marker = lay
    sp2 = wt + 1 + wc
    hashpos = sp2 + 1 + wi
    buf = np.frombuffer(body, np.uint8)
    nl = np.flatnonzero(buf == 10)
    n = nl.size
    starts = np.empty(n, np.int64)
    starts[0] = 0
    starts[1:] = nl[:-1] + 1
    ends = nl
    if marker:
        if not (np.all(buf[ends - 2] == 32) and _MARKER[buf[ends - 1]].all()):
            return None
        ends = ends - 2
    ndig = ends - starts - (hashpos + 1)
    if ndig.min() < 0 or ndig.max() > 16 or np.any(ndig & 1):
        return None
    padded = np.frombuffer(body + bytes(16), np.uint8)
    words = _words(padded)
    # one gather of 8 characters per field; the fixed characters ride along in those words
    ni, nf = dot - 1, wt - 2 - dot
    int_f, frac_f = _split(1, ni), _split(dot + 1, nf)
    fields = int_f + frac_f + [(sp2 + 1, wi), (wt + 1, wc)]
    checks = [(0, 40), (dot, 46), (wt - 1, 41), (wt, 32), (sp2, 32), (hashpos, 35)]   # ( . ) space space #
    offs, extra = _plan(fields, checks)
    gathered = {o: words[starts + o] for o in set(offs + extra)}
    for o, w in gathered.items():
        mask = exp = 0
        for pos, ch in checks:
            if o <= pos < o + 8:
                mask |= 0xFF << (8 * (pos - o))
                exp |= ch << (8 * (pos - o))
        if mask and not np.all((w & _U(mask)) == _U(exp)):
            return None
    raw = [gathered[o] >> _U(8 * (fs - o)) if fs > o else gathered[o] for (fs, _), o in zip(fields, offs)]
    # timestamps: integer and fraction digits as exact integers, then one correctly rounded division
    parts = []
    for x, (_, k) in zip(raw, int_f + frac_f):
        v, ok = digit_word(_fill_left(x, k))
        if not ok.all():
            return None
        parts.append((v, k))
    ip = parts[0][0] if len(int_f) == 1 else parts[0][0] * _U(10 ** 8) + parts[1][0]
    fparts = parts[len(int_f):]
    fp = fparts[0][0] if len(fparts) == 1 else fparts[0][0] * _U(10 ** 8) + fparts[1][0]
    scaled = ip * _U(10 ** nf) + fp
    if ip.max() < _2_53 // 10 ** nf and scaled.max() < _2_53:
        ts = scaled.astype(np.float64) / float(10 ** nf)
    else:
        ts = ip.astype(np.float64) + fp.astype(np.float64) / float(10 ** nf)
    ids = _ids(raw[-2], wi)
    if ids is None:
        return None
    codes = _channel_codes(raw[-1] & _MASK[wc], wc, code)
    if codes is None:
        return None
    # which frames to keep, then their payloads (two words of 8 hex digits; digits past the DLC -> '0')
    if keep is not None:
        if wi == 3:                      # 11-bit IDs: one lookup in a 4096-entry table
            lut = np.zeros(1 << 12, bool)
            lut[keep[keep < (1 << 12)]] = True
            sel = np.flatnonzero(lut[ids])
        else:
            sel = np.flatnonzero(np.isin(ids & np.uint32(0x1FFFFFFF), keep))
        starts_k, ndig_k = starts[sel], ndig[sel]
    else:
        sel, starts_k, ndig_k = None, starts, ndig
    at = starts_k + (hashpos + 1)
    halves = []
    for h in range(2):
        m = _MASK[np.clip(ndig_k - 8 * h, 0, 8)]
        x = (words[at + 8 * h] & m) | (_ZEROS & ~m)
        val, ok = hex_word(x)
        if not ok.all():
            return None
        halves.append(val)
    data = (halves[0] | (halves[1] << _U(32))).view(np.uint8).reshape(-1, 8)
    k = data.shape[0]
    ids_k = ids if sel is None else ids[sel]
    ext = np.full(k, wi == 8)
    err = ext & ((ids_k & np.uint32(CAN_ERR_FLAG)) != 0)
    z = np.zeros(k, bool)
    return FrameChunk(ts if sel is None else ts[sel], ids_k & np.uint32(0x1FFFFFFF), (ndig_k // 2).astype(np.int16),
                      data, ext & ~err, z, err, z.copy(), codes if sel is None else codes[sel],
                      t_range=(float(ts.min()), float(ts.max())), n_read=n)
