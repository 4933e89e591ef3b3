"""The car's codec on our DBC: the ECU's compiled packer on the car's transmit path.

The car sends EGO_SPEED at 50 Hz and RADAR_LEAD at 20 Hz, 70 % of the frames of a replay.
cantools' strict ``Message.encode`` and python-can's virtual bus (it deep-copies every frame
for every receiver) were most of a replay's time on them. Two things change that cost and
nothing on the bus:

* :class:`CarCodec` packs with :class:`fs_ecu.can.packer.FramePacker`, the ECU's own transmit
  packer (compiled from the same cantools messages, byte-for-byte equal to cantools' encode).
  Counters (+1 mod 16 per frame of an ID) and CRC are as :class:`fs_ecu.can.codec.FsCodec`
  sets them, and receiving is FsCodec's. A set of signals the packer would not take as the
  DBC's (a value out of range, NaN, a missing or an unknown signal, a value that is not a
  number) goes to cantools' strict encode as before, so it is refused the same way.
* The frame is FsCodec's, a :class:`fs_ecu.can.frame.SentFrame` as the ECU's: a ``can.Message``
  whose deep copy (the virtual bus makes one per receiver) is a plain ``can.Message`` of the same
  fields, made in one call. Receivers see exactly the frames they saw.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping

from fs_ecu.can.codec import FsCodec
from fs_ecu.can.packer import FramePacker

__all__ = ["CarCodec"]


class CarCodec(FsCodec):
    """:class:`FsCodec` whose transmit frames come from the ECU's compiled :class:`FramePacker`."""

    def __init__(self, rx: Iterable[str], tx: Iterable[str], **kwargs: Any) -> None:
        super().__init__(rx=rx, tx=tx, **kwargs)
        # name -> (packer, its number of signals): the messages whose layout the packer supports
        self._packers: dict[str, tuple[FramePacker, int]] = {}
        for name, spec in self.tx_specs.items():
            try:
                packer = FramePacker(spec.msg)
            except ValueError:
                continue
            self._packers[name] = (packer, len(packer.fields))

    def encode_data(self, name: str, signals: Mapping[str, float], counter: int) -> bytearray:
        got = self._packers.get(name)
        # the packer gets exactly its signals (as many, none missing: it checks), each a number
        # as cantools wants it; any other set, or a value it refuses, is cantools' to encode or refuse
        if got is not None and len(signals) == got[1]:
            for value in signals.values():
                if not isinstance(value, (int, float)):
                    break
            else:
                try:
                    return got[0].pack(signals, counter)
                except (ValueError, TypeError):
                    pass        # out of range, NaN, missing: cantools raises its own EncodeError below
        return super().encode_data(name, signals, counter)
