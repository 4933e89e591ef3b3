"""Compiled big-endian (Motorola) layout of one DBC message: pack and unpack with integer shifts.

Why not ``cantools.Message.encode``: it costs 20-40 us per frame in generic bookkeeping, and
the Toyota interface sends ~140 frames/s and parses ~600. The layout still comes from the DBC
(opendbc's, through cantools): each signal's MSB start bit (DBC ``@0`` numbering) becomes a
shift in the frame read as one big-endian integer, ``shift = 8*(len-1-start//8) + start%8 - (n-1)``.
The tests check these frames byte for byte against cantools' own ``encode``.
"""

from __future__ import annotations

from typing import Any, Mapping

from fs_ecu.can.codec import EncodeError

__all__ = ["MotorolaLayout"]


class MotorolaLayout:
    """``pack(values) -> bytearray`` (raw 0 for absent signals) and ``unpack(data) -> dict``."""

    __slots__ = ("name", "frame_id", "length", "fields", "index", "has_checksum", "_pack_fields")

    def __init__(self, msg: Any) -> None:
        self.name: str = msg.name
        self.frame_id: int = int(msg.frame_id)
        self.length: int = int(msg.length)
        fields = []
        self.has_checksum = False
        for s in msg.signals:
            # a little-endian signal inside one byte has the same bits either way (opendbc's 1-bit flags)
            one_byte_le = s.byte_order == "little_endian" and s.start % 8 + s.length <= 8
            if (s.byte_order != "big_endian" and not one_byte_le) or s.is_multiplexer or s.multiplexer_ids \
                    or s.is_float:
                raise ValueError(f"{msg.name}.{s.name}: MotorolaLayout supports big-endian integer signals only")
            if one_byte_le:
                shift = 8 * (self.length - 1 - s.start // 8) + s.start % 8
            else:
                shift = 8 * (self.length - 1 - s.start // 8) + s.start % 8 - (s.length - 1)
            if shift < 0:
                raise ValueError(f"{msg.name}.{s.name}: does not fit the frame")
            if s.name == "CHECKSUM":
                if shift != 0 or s.length != 8:
                    raise ValueError(f"{msg.name}: CHECKSUM must be the last byte")
                self.has_checksum = True
                continue
            fields.append((s.name, shift, (1 << s.length) - 1, bool(s.is_signed), s.length,
                           float(s.scale), float(s.offset)))
        self.fields = tuple(fields)
        self.index = {f[0]: f for f in fields}
        # pack() runs per sent frame (ACC_CONTROL at 33 Hz): the raw range of each field precomputed
        self._pack_fields = tuple((name, shift, mask, -(1 << (bits - 1)) if signed else 0,
                                   (1 << (bits - 1)) - 1 if signed else mask, bits, scale, offset)
                                  for name, shift, mask, signed, bits, scale, offset in fields)

    def raw(self, name: str, value: float) -> int:
        """The raw integer of `value` for signal `name`, rounded; ValueError if it does not fit."""
        _, _, mask, signed, bits, scale, offset = self.index[name]
        r = int(round((value - offset) / scale))
        lo, hi = (-(1 << (bits - 1)), (1 << (bits - 1)) - 1) if signed else (0, mask)
        if not lo <= r <= hi:
            raise EncodeError(f"{self.name}.{name} = {value!r} does not fit {bits} bits", self.name, name)
        return r

    def pack(self, values: Mapping[str, float]) -> bytearray:
        """The frame bytes; the CHECKSUM byte (if any) is left 0 for the caller's checksum."""
        acc = 0
        get = values.get
        for name, shift, mask, lo, hi, bits, scale, offset in self._pack_fields:
            v = get(name)
            if v is None:
                continue
            r = int(round((v - offset) / scale))
            if not lo <= r <= hi:
                raise EncodeError(f"{self.name}.{name} = {v!r} does not fit {bits} bits", self.name, name)
            acc |= (r & mask) << shift
        return bytearray(acc.to_bytes(self.length, "big"))

    def unpack(self, data: bytes | bytearray) -> dict[str, float]:
        """Physical values of every signal (CHECKSUM excluded)."""
        acc = int.from_bytes(data, "big")
        out = {}
        for name, shift, mask, signed, bits, scale, offset in self.fields:
            r = (acc >> shift) & mask
            if signed and r >> (bits - 1):
                r -= 1 << bits
            out[name] = r * scale + offset
        return out

    def extractor(self, names: tuple[str, ...]) -> tuple[tuple[int, int, bool, int, float, float], ...]:
        """The fields of `names` only, in that order, for :meth:`values` (a receive path reads a few)."""
        return tuple(self.index[n][1:] for n in names)

    @staticmethod
    def values(fields: tuple[tuple[int, int, bool, int, float, float], ...], data: bytes | bytearray) -> list[float]:
        """Physical values of the fields from :meth:`extractor`."""
        acc = int.from_bytes(data, "big")
        out = []
        for shift, mask, signed, bits, scale, offset in fields:
            r = (acc >> shift) & mask
            if signed and r >> (bits - 1):
                r -= 1 << bits
            out.append(r * scale + offset)
        return out

    def getter(self, name: str) -> tuple[int, int, bool, int, float, float]:
        """(shift, mask, signed, bits, scale, offset) of one signal, for a hand-inlined hot path."""
        _, shift, mask, signed, bits, scale, offset = self.index[name]
        return shift, mask, signed, bits, scale, offset
