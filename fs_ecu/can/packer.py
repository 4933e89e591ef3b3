"""Precompiled frame packer for the ECU's transmit path.

cantools' strict ``Message.encode`` spends ~20-40 us per frame in generic
bookkeeping (name lookups, choice tables, bitstruct). The ECU sends two
fixed-layout frames every cycle, so :class:`FramePacker` compiles each DBC
message once into a tuple of (bit position, mask, the conversion's own offset
and scale, physical range) and packs with integer shifts, converting with
cantools' own expression round((value - offset) / scale). The layout comes
from the DBC through cantools, never from hand-written offsets, and the tests
check byte-for-byte equality with :meth:`fs_ecu.can.codec.FsCodec.encode_data`.
Only little-endian, non-multiplexed integer signals are supported (all of
``dbc/fs_ecu.dbc``); anything else is refused at construction.
"""

from __future__ import annotations

from typing import Any, Mapping

from fs_ecu.can.codec import EncodeError
from fs_ecu.can.crc import frame_crc

__all__ = ["FramePacker"]


class FramePacker:
    __slots__ = ("name", "frame_id", "length", "fields", "counter_shift")

    def __init__(self, msg: Any) -> None:
        self.name: str = msg.name
        self.frame_id: int = msg.frame_id
        self.length: int = msg.length
        fields = []
        self.counter_shift = -1
        for s in msg.signals:
            if s.byte_order != "little_endian" or s.is_multiplexer or s.multiplexer_ids or s.is_float:
                raise ValueError(f"{msg.name}.{s.name}: FramePacker supports little-endian integer signals only")
            if s.name == "CHECKSUM":
                if s.start != 8 * (msg.length - 1) or s.length != 8:
                    raise ValueError(f"{msg.name}: CHECKSUM must be the last byte")
                continue
            if s.name == "COUNTER":
                self.counter_shift = s.start
                continue
            tol = abs(s.conversion.scale) * 1e-6
            lo = -float("inf") if s.minimum is None else s.minimum - tol
            hi = float("inf") if s.maximum is None else s.maximum + tol
            if s.is_signed:
                rmin, rmax = -(1 << (s.length - 1)), (1 << (s.length - 1)) - 1
            else:
                rmin, rmax = 0, (1 << s.length) - 1
            conv = s.conversion
            # cantools' numeric_scaled_to_raw, inlined: round((value - offset) / scale), its very
            # expression (an identity conversion's round(value) is the same number)
            fields.append((s.name, s.start, (1 << s.length) - 1, conv.offset, conv.scale, lo, hi, rmin, rmax))
        if self.counter_shift < 0:
            raise ValueError(f"{msg.name}: no COUNTER signal")
        self.fields = tuple(fields)

    def pack(self, signals: Mapping[str, float], counter: int) -> bytearray:
        """The frame bytes with COUNTER = counter & 0xF and the CRC in the last byte."""
        acc = (counter & 0x0F) << self.counter_shift
        for name, start, mask, offset, scale, lo, hi, rmin, rmax in self.fields:
            try:
                value = signals[name]
            except KeyError:
                raise EncodeError(f"{self.name}: missing signal {name}", self.name, name) from None
            if not (lo <= value <= hi):  # also NaN
                raise EncodeError(f"{self.name}.{name} = {value!r} outside [{lo:g}, {hi:g}]", self.name, name)
            raw = round((value - offset) / scale)
            if raw < rmin or raw > rmax:
                raise EncodeError(f"{self.name}.{name} raw {raw} does not fit", self.name, name)
            acc |= (raw & mask) << start
        data = bytearray(acc.to_bytes(self.length, "little"))
        data[-1] = frame_crc(self.frame_id, memoryview(data)[:-1])
        return data
