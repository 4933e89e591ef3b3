"""Vectorized signal extraction from cantools signal definitions.

Every frame's (up to 8) data bytes are read as one 64-bit integer, once in
big-endian and once in little-endian order; each signal is then one shift and
one mask over the whole column of frames of that ID. The shift is derived from
cantools' own ``start``/``length``/``byte_order`` (nothing hand-coded per
signal), so any Intel or Motorola, signed or unsigned, scaled integer signal of
a classic-CAN DBC message is supported.

Why not cantools per frame: ``decode_message`` costs microseconds per frame in
Python; this costs a few numpy operations per *message ID and chunk*.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np
from fs_ecu.model.errors import FsEcuError

__all__ = ["SignalLayout", "MessageLayout", "LayoutError", "as_u64"]


class LayoutError(FsEcuError, ValueError):
    """A DBC signal this decoder cannot extract (float, multiplexed, > 64 bits...)."""


@dataclass(frozen=True)
class SignalLayout:
    name: str
    shift: int          # right shift of the 64-bit word (big- or little-endian word)
    mask: int           # (1 << length) - 1
    length: int
    big_endian: bool
    signed: bool
    scale: float
    offset: float
    minimum: float | None
    maximum: float | None

    @classmethod
    def from_cantools(cls, sig: Any, message_length: int) -> "SignalLayout":
        if getattr(sig, "is_float", False):
            raise LayoutError(f"signal {sig.name}: IEEE float signals are not supported")
        if getattr(sig, "multiplexer_ids", None) or getattr(sig, "is_multiplexer", False):
            raise LayoutError(f"signal {sig.name}: multiplexed signals are not supported")
        if message_length > 8:
            raise LayoutError(f"signal {sig.name}: messages longer than 8 bytes are not supported")
        start, length = int(sig.start), int(sig.length)
        if not 1 <= length <= 64:
            raise LayoutError(f"signal {sig.name}: length {length} outside 1..64")
        if sig.byte_order == "little_endian":
            # Intel: bit `start` of the little-endian word is the LSB.
            shift, big = start, False
            last = start + length - 1
            if last > 63:
                raise LayoutError(f"signal {sig.name}: bits {start}..{last} exceed 64")
        elif sig.byte_order == "big_endian":
            # Motorola: `start` is the MSB in DBC sawtooth numbering (byte*8 + bit,
            # bit 7 = MSB of the byte). Its index counted from the MSB of byte 0 is
            # byte*8 + 7 - bit; the LSB is length-1 positions further.
            msb_linear = (start // 8) * 8 + (7 - start % 8)
            lsb_linear = msb_linear + length - 1
            if lsb_linear > 63:
                raise LayoutError(f"signal {sig.name}: Motorola signal runs past byte 7")
            shift, big = 63 - lsb_linear, True
        else:  # pragma: no cover - cantools only has the two orders
            raise LayoutError(f"signal {sig.name}: unknown byte order {sig.byte_order!r}")
        return cls(
            name=sig.name, shift=shift, mask=(1 << length) - 1, length=length, big_endian=big,
            signed=bool(sig.is_signed), scale=float(sig.scale), offset=float(sig.offset),
            minimum=None if sig.minimum is None else float(sig.minimum),
            maximum=None if sig.maximum is None else float(sig.maximum),
        )

    def raw(self, word_be: np.ndarray, word_le: np.ndarray) -> np.ndarray:
        """Raw integer values (int64; two's complement applied when signed)."""
        word = word_be if self.big_endian else word_le
        raw = (word >> np.uint64(self.shift)) & np.uint64(self.mask)
        if self.signed:
            out = raw.astype(np.int64)
            if self.length < 64:
                sign = np.int64(1 << (self.length - 1))
                out = np.where(out >= sign, out - np.int64(1 << self.length), out)
            return out
        if self.length == 64:
            return raw  # uint64 (cannot be represented in int64)
        return raw.astype(np.int64)

    def physical(self, word_be: np.ndarray, word_le: np.ndarray) -> np.ndarray:
        return self.raw(word_be, word_le) * self.scale + self.offset

    def in_range(self, values: np.ndarray) -> np.ndarray:
        """True where the physical value lies inside the DBC [minimum|maximum]."""
        ok = np.ones(values.shape, bool)
        # a tiny tolerance: scale*raw+offset in float may miss the bound by an ulp
        if self.minimum is not None:
            ok &= values >= self.minimum - 1e-9 * max(1.0, abs(self.minimum))
        if self.maximum is not None:
            ok &= values <= self.maximum + 1e-9 * max(1.0, abs(self.maximum))
        return ok


@dataclass(frozen=True)
class MessageLayout:
    name: str
    frame_id: int
    length: int
    signals: Mapping[str, SignalLayout]

    @classmethod
    def from_cantools(cls, msg: Any, only: tuple[str, ...] | None = None) -> "MessageLayout":
        sigs = {}
        for s in msg.signals:
            if only is not None and s.name not in only:
                continue
            sigs[s.name] = SignalLayout.from_cantools(s, msg.length)
        if only is not None:
            missing = set(only) - set(sigs)
            if missing:
                raise LayoutError(f"message {msg.name} has no signals {sorted(missing)}")
        return cls(msg.name, int(msg.frame_id), int(msg.length), sigs)

    def decode(self, data: np.ndarray) -> dict[str, np.ndarray]:
        """Physical values of every signal for a (N, 8) uint8 block of frames."""
        be, le = as_u64(data)
        return {name: s.physical(be, le) for name, s in self.signals.items()}


def as_u64(data: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(big-endian word, little-endian word) per row of a (N, 8) uint8 array."""
    block = np.ascontiguousarray(data, dtype=np.uint8)
    if block.ndim != 2 or block.shape[1] != 8:
        raise ValueError(f"data must be (N, 8) uint8, got {block.shape}")
    be = block.view(">u8").reshape(-1).astype(np.uint64)
    le = block.view("<u8").reshape(-1).astype(np.uint64)
    return be, le
