"""Precompiled frame unpacker for the ECU's receive path: the mirror of :mod:`fs_ecu.can.packer`.

cantools' ``Message.decode`` spends most of its ~5 us per frame in generic bookkeeping (the
decode options, the multiplexer walk, bitstruct's format dictionary, one conversion call per
signal). The ECU decodes two fixed-layout inputs every cycle, so :class:`FrameUnpacker` compiles
each DBC message once into a tuple of (name, bit position, mask, sign bit, scale, offset) taken
from cantools' own signal objects and unpacks with one ``int.from_bytes`` and integer shifts.
The values are cantools' to the bit: ``raw * scale + offset`` with the conversion's own scale and
offset (an identity conversion gives the raw integer, as cantools does), and the tests compare
with :meth:`cantools.database.can.Message.decode` on every raw value of every signal and on
random payloads; value names are not decoded (``decode_choices=False``, as the codec asks of
cantools). Only little-endian, non-multiplexed integer signals are supported (all of ``dbc/fs_ecu.dbc``); anything else is refused at construction, so a DBC that
needs cantools' general decoder cannot be run through this one by mistake.
"""

from __future__ import annotations

from typing import Any

from cantools.database.conversion import BaseConversion, IdentityConversion

__all__ = ["FrameUnpacker"]


class FrameUnpacker:
    """``unpack(data)``: the signals of one frame of `msg` as cantools decodes them (``decode_choices=False``)."""

    __slots__ = ("fields",)

    def __init__(self, msg: Any) -> None:
        fields = []
        for s in msg.signals:
            if s.byte_order != "little_endian" or s.is_multiplexer or s.multiplexer_ids or s.is_float:
                raise ValueError(f"{msg.name}.{s.name}: FrameUnpacker supports little-endian integer signals only")
            # without choices: the conversion cantools' decode_choices=False applies (a signal with
            # value names decodes to its number through the same scale and offset); for an integer
            # signal that is the identity or a linear conversion
            conv = BaseConversion.factory(scale=s.conversion.scale, offset=s.conversion.offset)
            if isinstance(conv, IdentityConversion):
                scale, offset = None, None            # cantools returns the raw integer itself
            else:
                scale, offset = conv.scale, conv.offset
            sign = 1 << (s.length - 1) if s.is_signed else 0
            fields.append((s.name, s.start, (1 << s.length) - 1, sign, scale, offset))
        self.fields = tuple(fields)

    def unpack(self, data: bytes | bytearray) -> dict[str, float]:
        """The physical values of every signal of a frame of exactly ``length`` bytes (the caller checks)."""
        acc = int.from_bytes(data, "little")
        out: dict[str, float] = {}
        for name, start, mask, sign, scale, offset in self.fields:
            raw = (acc >> start) & mask
            if raw & sign:
                raw -= sign << 1
            out[name] = raw if scale is None else raw * scale + offset
        return out
