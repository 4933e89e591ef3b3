"""Two python-can buses read as one: the car's powertrain bus and a radar on its own bus.

Why: on some TSS2 cars the radar's tracks arrive on a second CAN channel, while the node
(:class:`fs_ecu.ecu.node.EcuNode`) reads one bus. Frames from both are returned in arrival
order as far as polling can tell (each bus is drained without blocking first, then the wait
alternates in slices of ``slice_s``); every send goes to the primary (car) bus, which is the
only one the ECU transmits on. Received frames keep their own ``channel``; one that arrives
without (python-can's udp_multicast carries none) gets the channel of the bus it came from when
`channels` names them, so a log of the merged stream still knows each frame's bus.

`secondary_ids` (the IDs the secondary bus carries, e.g. the radar's tracks) keeps each frame to
its own bus: a frame of those IDs on the primary, or of any other on the secondary, is dropped and
counted (:attr:`MergedBus.wrong_bus`). Why: the ECU must take a frame only from the bus it belongs
on, as panda does (a PCM_CRUISE on the radar's bus is not the car's cruise), and two python-can
buses that leak into each other (udp_multicast groups on one port) must not double the frames.
"""

from __future__ import annotations

import time
from collections.abc import Collection
from typing import Any

import can

__all__ = ["MergedBus"]


class MergedBus(can.BusABC):
    """recv from `primary` and `secondary`, send on `primary`; shutdown closes both."""

    def __init__(self, primary: can.BusABC, secondary: can.BusABC, slice_s: float = 0.001,
                 channels: tuple[Any, Any] | None = None, secondary_ids: Collection[int] | None = None,
                 **kwargs: Any) -> None:
        self.primary, self.secondary = primary, secondary
        self._secondary_ids = frozenset(secondary_ids) if secondary_ids is not None else None
        self.wrong_bus = 0
        self._channel_of = {id(primary): channels[0], id(secondary): channels[1]} if channels else {}
        self.slice_s = float(slice_s)
        self._turn = 0
        super().__init__(channel=f"{primary.channel_info}+{secondary.channel_info}", **kwargs)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.primary.send(msg, timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        buses = (self.primary, self.secondary) if self._turn == 0 else (self.secondary, self.primary)
        self._turn ^= 1
        for bus in buses:
            while (msg := bus.recv(timeout=0)) is not None:
                if (msg := self._tag(msg, bus)) is not None:
                    return msg, True
        if timeout == 0:
            return None, True
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            for bus in buses:
                wait = self.slice_s
                if deadline is not None:
                    wait = min(wait, max(deadline - time.monotonic(), 0.0))
                msg = bus.recv(timeout=wait)
                if msg is not None and (msg := self._tag(msg, bus)) is not None:
                    return msg, True
            if deadline is not None and time.monotonic() >= deadline:
                return None, True

    def _tag(self, msg: can.Message, bus: can.BusABC) -> can.Message | None:
        ids = self._secondary_ids
        if ids is not None and (msg.arbitration_id in ids) is not (bus is self.secondary):
            self.wrong_bus += 1
            return None
        if msg.channel is None and self._channel_of:
            msg.channel = self._channel_of[id(bus)]
        return msg

    def shutdown(self) -> None:
        try:
            self.primary.shutdown()
            self.secondary.shutdown()
        finally:
            super().shutdown()
