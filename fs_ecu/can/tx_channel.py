"""Transmit channel of one output message: its compiled packer and its alive counter.

Why the counter advances only in :meth:`TxChannel.commit`: a frame that was packed but never
left (``bus.send`` raised, the driver queue was full) did not reach any receiver, so it must not
consume a counter value; otherwise the receiver would see a jump where nothing was lost. The
sender calls :meth:`frame`, sends, and calls :meth:`commit` only once the send succeeded.
"""

from __future__ import annotations

from typing import Any, Mapping

import can

from fs_ecu.can.frame import SentFrame
from fs_ecu.can.packer import FramePacker
from fs_ecu.can.rx_state import COUNTER_MODULO

__all__ = ["TxChannel"]


class TxChannel:
    """One output ID: ``frame(signals, t)`` packs with the current counter, ``commit()`` advances it."""

    __slots__ = ("name", "frame_id", "packer", "counter", "sent")

    def __init__(self, msg: Any) -> None:
        self.packer = FramePacker(msg)
        self.name: str = self.packer.name
        self.frame_id: int = self.packer.frame_id
        self.counter = 0
        self.sent = 0

    def frame(self, signals: Mapping[str, float], timestamp: float = 0.0) -> can.Message:
        """The frame to send now (EncodeError if a signal is missing or outside its DBC range)."""
        data = self.packer.pack(signals, self.counter)
        return SentFrame(timestamp=timestamp, arbitration_id=self.frame_id, data=data,
                         is_extended_id=False, check=False)

    def commit(self) -> None:
        """The frame from :meth:`frame` went out: the next one carries the next counter."""
        self.counter = (self.counter + 1) % COUNTER_MODULO
        self.sent += 1
