"""`fs-hil play LOG`: put a recorded CAN log back on a bus with its original timing.

python-can reads the log (.asc, .blf, .csv, .log, .trc, ...) and
:class:`can.MessageSync` paces it by the recorded timestamps. ``speed`` > 1
plays faster (timestamps divided by the factor); ``speed = 0`` sends as fast
as the bus takes frames. Use it to drive the ECU, or any other tool, with
recorded traffic.
"""

from __future__ import annotations

import time
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterable, Iterator

import can

from fs_ecu.logs.formats import can_log_messages

__all__ = ["PlayStats", "play_log", "scaled"]


@dataclass
class PlayStats:
    sent: int = 0
    errors: int = 0
    skipped: int = 0          # error / remote frames and frames filtered out by ID
    wall_s: float = 0.0
    log_span_s: float = 0.0


def scaled(messages: Iterable[can.Message], speed: float) -> Iterator[can.Message]:
    """Timestamps compressed by `speed` around the first one (MessageSync then plays faster)."""
    t0 = None
    for msg in messages:
        if t0 is None:
            t0 = msg.timestamp
        if speed != 1.0:
            msg.timestamp = t0 + (msg.timestamp - t0) / speed
        yield msg


def play_log(path: str | Path, bus: can.BusABC, *, speed: float = 1.0, ids: set[int] | None = None,
             limit: int | None = None, skip_gaps_s: float = 60.0,
             on_progress: Callable[[int], None] | None = None) -> PlayStats:
    """Send the frames of `path` on `bus`; returns counts. Send errors are counted, not raised."""
    if not Path(path).is_file():
        raise FileNotFoundError(f"no such CAN log: {path}")
    if speed < 0:
        raise ValueError(f"speed must be >= 0, got {speed}")
    stats = PlayStats()
    first = last = None
    start = time.perf_counter()
    with closing(can_log_messages(path)) as frames:   # a corrupt log: LogFormatError (a ValueError)

        def filtered() -> Iterator[can.Message]:
            for msg in frames:
                if msg.is_error_frame or (ids is not None and msg.arbitration_id not in ids):
                    stats.skipped += 1
                    continue
                yield msg
        source: Iterable[can.Message] = filtered()
        if speed > 0:
            source = can.MessageSync(scaled(source, speed), timestamps=True, skip=skip_gaps_s)
        for msg in source:
            if first is None:
                first = msg.timestamp
            last = msg.timestamp
            out = can.Message(arbitration_id=msg.arbitration_id, data=msg.data, is_extended_id=msg.is_extended_id,
                              is_remote_frame=msg.is_remote_frame, is_fd=msg.is_fd, dlc=msg.dlc,
                              bitrate_switch=msg.bitrate_switch, timestamp=msg.timestamp, check=False)
            try:
                bus.send(out)
                stats.sent += 1
            except (can.CanError, OSError):
                stats.errors += 1
            if on_progress is not None and stats.sent % 10000 == 0:
                on_progress(stats.sent)
            if limit is not None and stats.sent + stats.errors >= limit:
                break
    stats.wall_s = time.perf_counter() - start
    if first is not None and last is not None:
        stats.log_span_s = (last - first) * (speed if speed > 0 else 1.0)
    return stats
