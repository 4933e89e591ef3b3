"""Two python-can buses read as one: the car's powertrain bus and a radar on its own bus.

Why: on some TSS2 cars the radar's tracks arrive on a second CAN channel, while the node
(:class:`fs_ecu.ecu.node.EcuNode`) reads one bus. Frames from both are returned in arrival
order as far as polling can tell (each bus is drained without blocking first, then the wait
alternates in slices of ``slice_s``); every send goes to the primary (car) bus, which is the
only one the ECU transmits on. Received frames keep their own ``channel``; one that arrives
without (python-can's udp_multicast carries none) gets the channel of the bus it came from when
`channels` names them, so a log of the merged stream still knows each frame's bus.
"""

from __future__ import annotations

import time
from typing import Any

import can

__all__ = ["MergedBus"]


class MergedBus(can.BusABC):
    """recv from `primary` and `secondary`, send on `primary`; shutdown closes both."""

    def __init__(self, primary: can.BusABC, secondary: can.BusABC, slice_s: float = 0.001,
                 channels: tuple[Any, Any] | None = None, **kwargs: Any) -> None:
        self.primary, self.secondary = primary, secondary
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
            msg = bus.recv(timeout=0)
            if msg is not None:
                return self._tag(msg, bus), True
        if timeout == 0:
            return None, True
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            for bus in buses:
                wait = self.slice_s
                if deadline is not None:
                    wait = min(wait, max(deadline - time.monotonic(), 0.0))
                msg = bus.recv(timeout=wait)
                if msg is not None:
                    return self._tag(msg, bus), True
            if deadline is not None and time.monotonic() >= deadline:
                return None, True

    def _tag(self, msg: can.Message, bus: can.BusABC) -> can.Message:
        if msg.channel is None and self._channel_of:
            msg.channel = self._channel_of[id(bus)]
        return msg

    def shutdown(self) -> None:
        try:
            self.primary.shutdown()
            self.secondary.shutdown()
        finally:
            super().shutdown()
