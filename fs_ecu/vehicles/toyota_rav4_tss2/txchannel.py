"""Transmit channel of one Toyota output: opendbc's layout, a rolling COUNTER where the layout has
one, the Toyota checksum in the last byte.

The same duck type as :class:`fs_ecu.can.tx_channel.TxChannel` (``frame`` / ``commit`` /
``counter`` / ``sent``), so :class:`fs_ecu.ecu.node.EcuNode` sends it unchanged. As there, the
counter advances only in :meth:`ToyotaTxChannel.commit`, once the frame left.
"""

from __future__ import annotations

from types import MappingProxyType
from typing import Any, Mapping

import can

from fs_ecu.can.motorola import MotorolaLayout
from fs_ecu.vehicles.toyota_rav4_tss2.checksum import toyota_checksum

__all__ = ["ToyotaTxChannel"]


class ToyotaTxChannel:
    """``frame(signals, t)`` packs (COUNTER from the channel, checksum set); ``commit()`` advances it."""

    __slots__ = ("name", "frame_id", "packer", "counter", "sent", "_counter_mod", "_length", "_cache_for", "_cache")

    def __init__(self, msg: Any) -> None:
        self.packer = MotorolaLayout(msg)
        self.name: str = self.packer.name
        self.frame_id: int = self.packer.frame_id
        self._length = self.packer.length
        cnt = self.packer.index.get("COUNTER")
        self._counter_mod = (cnt[2] + 1) if cnt is not None else 0
        self.counter = 0
        self.sent = 0
        # a constant signal set (STEERING_LKA, LKAS_HUD: one read-only mapping, reused) packs once
        # per counter value; another mapping drops the cache
        self._cache_for: object = None
        self._cache: dict[int, bytes] = {}

    def frame(self, signals: Mapping[str, float], timestamp: float = 0.0) -> can.Message:
        """The frame to send now (EncodeError if a signal does not fit its field).

        `signals` as a ``types.MappingProxyType`` (read-only, reused) is packed once per counter value.
        """
        if type(signals) is MappingProxyType:
            if signals is not self._cache_for:
                self._cache_for, self._cache = signals, {}
            data = self._cache.get(self.counter)
            if data is None:
                data = self._cache[self.counter] = bytes(self._pack(signals))
            return can.Message(timestamp=timestamp, arbitration_id=self.frame_id, data=data,
                               is_extended_id=False, check=False)
        return can.Message(timestamp=timestamp, arbitration_id=self.frame_id, data=self._pack(signals),
                           is_extended_id=False, check=False)

    def _pack(self, signals: Mapping[str, float]) -> bytearray:
        if self._counter_mod:
            signals = {**signals, "COUNTER": self.counter}
        data = self.packer.pack(signals)
        if self.packer.has_checksum:
            data[-1] = toyota_checksum(self.frame_id, data, self._length)
        return data

    def commit(self) -> None:
        """The frame went out: the next one carries the next counter."""
        if self._counter_mod:
            self.counter = (self.counter + 1) % self._counter_mod
        self.sent += 1
