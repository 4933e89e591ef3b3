"""The car's codec on our DBC: the ECU's compiled packer on the car's transmit path.

The car sends EGO_SPEED at 50 Hz and RADAR_LEAD at 20 Hz, 70 % of the frames of a replay.
cantools' strict ``Message.encode`` and python-can's virtual bus (it deep-copies every frame
for every receiver) were most of a replay's time on them. Two things change that cost and
nothing on the bus:

* :class:`CarCodec` packs with :class:`fs_ecu.can.packer.FramePacker`, the ECU's own transmit
  packer (compiled from the same cantools messages, byte-for-byte equal to cantools' encode).
  Counters, CRC and every check of :class:`fs_ecu.can.codec.FsCodec` stay its own; a set of
  signals the packer would not take as the DBC's (a value out of range, NaN, a missing or an
  unknown signal) goes to cantools' strict encode as before, so it is refused the same way.
* The frame's data is a :class:`FrameBytes`: a bytearray whose deep copy (the virtual bus
  makes one per receiver) is a plain bytearray of the same bytes, made without the generic
  ``copy.deepcopy`` reduce protocol. Receivers see exactly the frames they saw.
"""

from __future__ import annotations

from typing import Any, Iterable, Mapping

from fs_ecu.can.codec import FsCodec
from fs_ecu.can.packer import FramePacker

__all__ = ["CarCodec", "FrameBytes"]

_E2E = frozenset(("COUNTER", "CHECKSUM"))


class FrameBytes(bytearray):
    """Frame data whose deep copy is a plain bytearray of its bytes (what every receiver gets)."""

    __slots__ = ()

    def __deepcopy__(self, memo: dict[int, Any] | None) -> bytearray:
        return bytearray(self)


class CarCodec(FsCodec):
    """:class:`FsCodec` whose transmit bytes come from the ECU's compiled :class:`FramePacker`."""

    def __init__(self, rx: Iterable[str], tx: Iterable[str], **kwargs: Any) -> None:
        super().__init__(rx=rx, tx=tx, **kwargs)
        # (packer, the names it packs): only messages whose layout the packer supports
        self._packers: dict[str, tuple[FramePacker, frozenset[str]]] = {}
        for name, spec in self.tx_specs.items():
            try:
                packer = FramePacker(spec.msg)
            except ValueError:
                continue
            self._packers[name] = (packer, frozenset(f[0] for f in packer.fields))

    def encode_data(self, name: str, signals: Mapping[str, float], counter: int) -> bytearray:
        got = self._packers.get(name)
        # the packer takes exactly its signals as numbers (COUNTER / CHECKSUM are set here, as
        # FsCodec does); any other set, or a value it refuses, is cantools' to encode or refuse
        if got is not None and signals.keys() - got[1] <= _E2E and all(
                isinstance(v, (int, float)) for v in signals.values()):
            try:
                return FrameBytes(got[0].pack(signals, counter))
            except (ValueError, TypeError):
                pass        # out of range, NaN, missing: cantools raises its own EncodeError below
        return FrameBytes(super().encode_data(name, signals, counter))
