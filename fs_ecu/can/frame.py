"""The frames this project sends: a ``can.Message`` whose deep copy is made in one call.

python-can's ``virtual`` bus hands every receiver its own deep copy of each frame it sends, and
``can.Message.__deepcopy__`` copies its ``bytearray`` data through the generic ``copy.deepcopy``
protocol: on an in-process replay (the HIL, the tests, the benchmarks) that copy was a large share
of the time per frame. :class:`SentFrame` copies the same fields into a plain ``can.Message``
with ``bytearray(data)`` (what the deep copy of a bytearray is), so a receiver gets exactly the
frame it got before, with its own data. On a real interface the frame is written to the driver
and never copied; nothing else about it differs from ``can.Message``.
"""

from __future__ import annotations

from typing import Any

import can

__all__ = ["SentFrame"]

_Message = can.Message


class SentFrame(can.Message):
    """A frame we send: its deep copy is a plain ``can.Message`` with its own data."""

    __slots__ = ()

    def __deepcopy__(self, memo: dict[int, Any] | None) -> can.Message:
        # channel is a name or a number (immutable: its deep copy is itself)
        return _Message(timestamp=self.timestamp, arbitration_id=self.arbitration_id,
                        is_extended_id=self.is_extended_id, is_remote_frame=self.is_remote_frame,
                        is_error_frame=self.is_error_frame, channel=self.channel, dlc=self.dlc,
                        data=bytearray(self.data), is_fd=self.is_fd, is_rx=self.is_rx,
                        bitrate_switch=self.bitrate_switch, error_state_indicator=self.error_state_indicator)
