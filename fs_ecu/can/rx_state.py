"""Receive state of one input message: alive counter, last valid time, invalid flag, timeout.

One object per received ID holds everything the receive side remembers about it (the shape of
opendbc's ``MessageState``), so no other part keeps a counter or a timestamp of its own: the
codec checks a frame against it, the vehicle interface reads freshness and validity from it,
and a stale input forgets its counter here, not in the node.

The counter rule is AUTOSAR E2E's (profile 1/2 "check"): with ``delta = (counter - last) mod 16``

* no last counter (first frame, or the input had gone stale): INITIAL, accepted, syncs;
* ``delta == 1``: OK;
* ``1 < delta <= max_delta_counter``: OK_SOME_LOST, accepted; ``delta - 1`` frames were lost
  and are counted as such (the default 2 tolerates one lost frame);
* ``delta == 0``: REPEATED, rejected (a frozen transmitter or a replayed frame);
* otherwise: WRONG_SEQUENCE, rejected.

Every frame that reaches the counter check re-syncs it, so one glitch costs one frame, not the
stream. A frame that fails its checksum never gets here: corrupt bytes carry no counter.
"""

from __future__ import annotations

import math
from enum import IntEnum

__all__ = ["CounterStatus", "MessageState", "COUNTER_MODULO", "MAX_DELTA_COUNTER_DEFAULT"]

COUNTER_MODULO = 16                 # the DBC's COUNTER is 4 bits
MAX_DELTA_COUNTER_DEFAULT = 2       # one lost frame is "OK, data lost"
_EPS = 1e-9                         # float slack on time comparisons (simulated clocks accumulate rounding)


class CounterStatus(IntEnum):
    """Outcome of one counter check (AUTOSAR E2E's status names)."""

    INITIAL = 0
    OK = 1
    OK_SOME_LOST = 2
    REPEATED = 3
    WRONG_SEQUENCE = 4

    @property
    def accepted(self) -> bool:
        return self <= CounterStatus.OK_SOME_LOST


# the members bound once: an enum attribute lookup costs ~0.1 us, on every received frame
_INITIAL, _OK, _OK_SOME_LOST, _REPEATED, _WRONG_SEQUENCE = (
    CounterStatus.INITIAL, CounterStatus.OK, CounterStatus.OK_SOME_LOST, CounterStatus.REPEATED,
    CounterStatus.WRONG_SEQUENCE)


class MessageState:
    """What the receive side knows about one input ID (plain attributes: it runs per frame)."""

    __slots__ = ("name", "frame_id", "timeout_s", "max_delta_counter", "counter", "last_valid_t", "invalid",
                 "lost", "rejected")

    def __init__(self, name: str, frame_id: int, timeout_s: float = math.inf,
                 max_delta_counter: int = MAX_DELTA_COUNTER_DEFAULT) -> None:
        if not 1 <= int(max_delta_counter) < COUNTER_MODULO - 1:
            raise ValueError(f"max_delta_counter must be in 1..{COUNTER_MODULO - 2}, got {max_delta_counter!r}")
        if not timeout_s > 0:
            raise ValueError(f"timeout_s must be > 0, got {timeout_s!r}")
        self.name = name
        self.frame_id = frame_id
        self.timeout_s = float(timeout_s)
        self.max_delta_counter = int(max_delta_counter)
        self.counter: int | None = None       # last counter seen (None: not synced)
        self.last_valid_t: float | None = None  # receive time of the last accepted frame
        self.invalid = False                  # the newest frame on this ID was rejected
        self.lost = 0                         # frames the counter says were lost (accepted jumps)
        self.rejected = 0                     # frames on this ID rejected, any reason

    def fresh(self, now: float) -> bool:
        """A valid frame arrived within the timeout (``now`` in the same timebase)."""
        last = self.last_valid_t
        return last is not None and now - last <= self.timeout_s + _EPS

    def check_counter(self, counter: int, now: float | None = None) -> CounterStatus:
        """Check `counter` against the last one and store it; `now` given: a stale input re-syncs."""
        last = self.counter
        if now is not None and last is not None:
            last_t = self.last_valid_t   # self.fresh(now), inlined: this runs for every frame
            if last_t is None or now - last_t > self.timeout_s + _EPS:
                last = None
        self.counter = counter
        if last is None:
            return _INITIAL
        delta = (counter - last) % COUNTER_MODULO
        if delta == 1:
            return _OK
        if delta == 0:
            return _REPEATED
        if delta <= self.max_delta_counter:
            self.lost += delta - 1
            return _OK_SOME_LOST
        return _WRONG_SEQUENCE

    def accept(self, now: float | None) -> None:
        """A frame on this ID passed every check (`now` None: a receiver without a clock)."""
        if now is not None:
            self.last_valid_t = now
        self.invalid = False

    def reject(self) -> None:
        """A frame on this ID was rejected: the input is invalid until the next good frame."""
        self.invalid = True
        self.rejected += 1

    def reset(self) -> None:
        """Forget the counter (the next frame syncs)."""
        self.counter = None
