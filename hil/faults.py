"""Fault injection for the HIL loop: a python-can bus wrapper that breaks the bus on schedule.

:class:`FaultInjector` holds a list of :class:`Fault` windows; its
:meth:`FaultInjector.hook` is the ``ReplayOptions.bus_hook`` of
:func:`hil.harness.run_replay`, which wraps the harness's sensor-side bus
(frames to the ECU) and the ECU's own bus in :class:`FaultyBus`. Time is the
frame's timestamp, which the lockstep harness and the ECU set to the simulated
clock, so an injected run stays deterministic (the random choices come from a
seeded generator).

Faults (``Fault.kind``), on the sensor side unless noted:

* ``radar_dropout`` / ``ego_dropout``: no RADAR_LEAD / EGO_SPEED frames at all;
* ``frozen_counter``: the sender's alive counter stops (CRC still correct);
* ``repeat``: frames are sent twice; ``replay``: an old frame (>= 0.5 s) is
  re-sent before the current one;
* ``crc``: one random bit of the frame flipped (CRC-8 catches every single-bit
  error), at ``rate``;
* ``delay``: frames arrive ``delay_s`` late; ``burst``: frames are held for
  the whole window and arrive together at its end;
* ``cut_in``: RADAR_LEAD reports a target at ``gap_m`` (3 m) closing at
  ``rel_mps`` (a car cutting in), re-encoded with a valid counter and CRC;
* ``send_error`` (ECU side): the ECU's ``bus.send`` raises
  ``can.CanOperationError`` at ``rate`` (1.0: for the whole window).

:class:`FaultStats` counts what was done, so frame accounting still closes:
harness-sent = delivered + dropped + still held - extra.
"""

from __future__ import annotations

import math
import random
from collections import deque
from dataclasses import dataclass
from typing import Callable, Sequence

import can

from fs_ecu.can.codec import FsCodec
from fs_ecu.can.crc import frame_crc
from fs_ecu.model.errors import FsEcuError

__all__ = ["Fault", "FaultStats", "FaultInjector", "FaultyBus", "KINDS", "FaultError"]

KINDS = ("radar_dropout", "ego_dropout", "frozen_counter", "repeat", "replay", "crc", "delay", "burst",
         "cut_in", "send_error")
_IDS = {"RADAR_LEAD": 0x0D0, "EGO_SPEED": 0x0C0}


class FaultError(FsEcuError, ValueError):
    """An invalid fault specification (the message names the field)."""


@dataclass(frozen=True)
class Fault:
    kind: str
    t0: float
    t1: float
    rate: float = 1.0                 # share of frames affected inside [t0, t1)
    target: str = "RADAR_LEAD"        # RADAR_LEAD | EGO_SPEED | any (frozen_counter, repeat, replay, crc, delay, burst)
    delay_s: float = 0.1              # delay
    gap_m: float = 3.0                # cut_in
    rel_mps: float = -2.0             # cut_in: lead minus ego

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise FaultError(f"fault kind must be one of {KINDS}, got {self.kind!r}")
        if not (math.isfinite(self.t0) and math.isfinite(self.t1) and self.t0 < self.t1):
            raise FaultError(f"fault {self.kind}: need finite t0 < t1, got [{self.t0}, {self.t1})")
        if not 0.0 < self.rate <= 1.0:
            raise FaultError(f"fault {self.kind}: rate must be in (0, 1], got {self.rate!r}")
        if self.target not in ("RADAR_LEAD", "EGO_SPEED", "any"):
            raise FaultError(f"fault {self.kind}: target must be RADAR_LEAD, EGO_SPEED or any, got {self.target!r}")
        if not (math.isfinite(self.delay_s) and self.delay_s >= 0):
            raise FaultError(f"fault {self.kind}: delay_s must be >= 0, got {self.delay_s!r}")
        if not (0.0 <= self.gap_m <= 300.0 and -50.0 <= self.rel_mps <= 50.0):
            raise FaultError(f"fault {self.kind}: gap_m/rel_mps outside the RADAR_LEAD ranges")

    def active(self, t: float) -> bool:
        return self.t0 <= t < self.t1

    def applies(self, name: str) -> bool:
        if self.kind == "radar_dropout" or self.kind == "cut_in":
            return name == "RADAR_LEAD"
        if self.kind == "ego_dropout":
            return name == "EGO_SPEED"
        return self.target == "any" or self.target == name


@dataclass
class FaultStats:
    dropped: int = 0          # never delivered
    extra: int = 0            # delivered in addition (repeats, replays)
    corrupted: int = 0        # one bit flipped
    rewritten: int = 0        # frozen counter, cut-in (valid CRC)
    delayed: int = 0          # delivered late (delay, burst)
    send_errors: int = 0      # ECU-side sends refused
    held: int = 0             # still held at the end (not delivered)

    def as_dict(self) -> dict[str, int]:
        return dict(self.__dict__)


class FaultInjector:
    """Applies :class:`Fault` windows to the frames of a HIL run."""

    def __init__(self, faults: Sequence[Fault], seed: int = 0,
                 observer: Callable[[str, can.Message, bool, float], None] | None = None) -> None:
        """`observer(side, frame, delivered, now)` sees every frame that reaches the bus (sensor
        side; `now` is the delivery time, later than the frame's own timestamp when it was delayed)
        and every frame the ECU tried to send (delivered False when the send was refused)."""
        self.observer = observer
        self.faults = tuple(faults)
        self.rng = random.Random(seed)
        self.stats = FaultStats()
        self._names = {v: k for k, v in _IDS.items()}
        self._codec = FsCodec(rx=(), tx=("RADAR_LEAD", "EGO_SPEED"))
        self._frozen: dict[int, int] = {}
        self._history: dict[int, deque] = {fid: deque(maxlen=200) for fid in _IDS.values()}
        self._pending: list[tuple[float, int, can.Message]] = []   # (release time, order, frame)
        self._order = 0
        self.buses: dict[str, FaultyBus] = {}
        self.events: list[tuple[float, str]] = []   # (time, kind) of every frame a fault changed or refused

    def hook(self, side: str, bus: can.BusABC) -> can.BusABC:
        """``ReplayOptions.bus_hook``: wrap the sensor-side and the ECU bus."""
        wrapped = FaultyBus(bus, self, side)
        self.buses[side] = wrapped
        return wrapped

    # ------------------------------------------------------------ sensor side
    def sensor_frames(self, msg: can.Message) -> list[can.Message]:
        """The frames to put on the bus when the harness sends `msg` (at msg.timestamp)."""
        t = float(msg.timestamp)
        out = self._release(t)
        name = self._names.get(msg.arbitration_id)
        if name is None:
            return out + [msg]
        fid = msg.arbitration_id
        active = [f for f in self.faults if f.kind != "send_error" and f.active(t) and f.applies(name)]
        if not any(f.kind == "frozen_counter" for f in active):
            self._frozen.pop(fid, None)
        frames = [msg]
        for f in active:
            k = f.kind
            if k in ("radar_dropout", "ego_dropout"):
                self.stats.dropped += len(frames)
                self.events.append((t, k))
                return out
            if k == "frozen_counter":
                frozen = self._frozen.setdefault(fid, msg.data[6] & 0x0F)
                frames = [self._rewrite(m, counter=frozen) for m in frames]
            elif k == "cut_in":
                frames = [self._cut_in(m, f) for m in frames]
            elif k == "crc" and self.rng.random() < f.rate:
                frames = [self._flip(m) for m in frames]
            elif k == "repeat" and self.rng.random() < f.rate:
                frames = frames + [self._copy(frames[-1])]
                self.stats.extra += 1
            elif k == "replay" and self.rng.random() < f.rate:
                old = [m for m in self._history[fid] if m.timestamp <= t - 0.5]
                if old:
                    frames = [self._copy(self.rng.choice(old))] + frames
                    self.stats.extra += 1
                else:
                    continue
            else:
                if k not in ("frozen_counter", "cut_in", "delay", "burst"):
                    continue
            self.events.append((t, k))
        for m in frames:
            self._history[fid].append(m)
        hold = [f for f in active if f.kind in ("delay", "burst")]
        if hold:
            release = max(f.t1 if f.kind == "burst" else t + f.delay_s for f in hold)
            for m in frames:
                self._order += 1
                self._pending.append((release, self._order, m))
            self.stats.delayed += len(frames)
            return out
        return out + frames

    def _release(self, t: float) -> list[can.Message]:
        if not self._pending:
            return []
        due = sorted(p for p in self._pending if p[0] <= t + 1e-9)
        if due:
            self._pending = [p for p in self._pending if p[0] > t + 1e-9]
        return [m for _, _, m in due]

    def finish(self) -> None:
        """End of run: frames still held count as held (not delivered)."""
        self.stats.held = len(self._pending)

    @staticmethod
    def _copy(msg: can.Message) -> can.Message:
        return can.Message(timestamp=msg.timestamp, arbitration_id=msg.arbitration_id, data=bytearray(msg.data),
                           is_extended_id=msg.is_extended_id, check=False)

    def _rewrite(self, msg: can.Message, counter: int) -> can.Message:
        d = bytearray(msg.data)
        d[6] = (d[6] & 0xF0) | (counter & 0x0F)
        d[7] = frame_crc(msg.arbitration_id, d[:7])
        self.stats.rewritten += 1
        return can.Message(timestamp=msg.timestamp, arbitration_id=msg.arbitration_id, data=d,
                           is_extended_id=False, check=False)

    def _cut_in(self, msg: can.Message, f: Fault) -> can.Message:
        data = self._codec.encode_data("RADAR_LEAD", {"LEAD_GAP": f.gap_m, "LEAD_REL_SPEED": f.rel_mps,
                                                      "LEAD_VALID": 1}, msg.data[6] & 0x0F)
        self.stats.rewritten += 1
        return can.Message(timestamp=msg.timestamp, arbitration_id=msg.arbitration_id, data=data,
                           is_extended_id=False, check=False)

    def _flip(self, msg: can.Message) -> can.Message:
        d = bytearray(msg.data)
        bit = self.rng.randrange(8 * len(d))
        d[bit // 8] ^= 1 << (bit % 8)
        self.stats.corrupted += 1
        return can.Message(timestamp=msg.timestamp, arbitration_id=msg.arbitration_id, data=d,
                           is_extended_id=False, check=False)

    # --------------------------------------------------------------- ECU side
    def send_fails(self, t: float) -> bool:
        for f in self.faults:
            if f.kind == "send_error" and f.active(t) and (f.rate >= 1.0 or self.rng.random() < f.rate):
                return True
        return False


class FaultyBus(can.BusABC):
    """A bus that passes every call to `inner`, with the injector's faults on send."""

    def __init__(self, inner: can.BusABC, injector: FaultInjector, side: str) -> None:
        if side not in ("sensors", "ecu"):
            raise FaultError(f"side must be 'sensors' or 'ecu', got {side!r}")
        self.inner = inner
        self.injector = injector
        self.side = side
        self.channel_info = f"faulty({getattr(inner, 'channel_info', '?')})"
        # BusABC takes the channel but keeps nothing of it; the wrapped bus's, or None when it has none
        super().__init__(channel=getattr(inner, "channel", None))  # type: ignore[arg-type]  # None: see above

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        inj = self.injector
        if self.side == "ecu":
            if inj.send_fails(float(msg.timestamp)):
                inj.stats.send_errors += 1
                inj.events.append((float(msg.timestamp), "send_error"))
                if inj.observer is not None:
                    inj.observer("ecu", msg, False, float(msg.timestamp))
                raise can.CanOperationError("injected fault: bus.send refused (bus-off / tx buffer full)")
            self.inner.send(msg, timeout)
            if inj.observer is not None:
                inj.observer("ecu", msg, True, float(msg.timestamp))
            return
        now = float(msg.timestamp)
        for m in inj.sensor_frames(msg):
            self.inner.send(m, timeout)
            if inj.observer is not None:
                inj.observer("sensors", m, True, now)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        return self.inner.recv(timeout), True

    def shutdown(self) -> None:
        if self.side == "sensors":
            self.injector.finish()
        try:
            self.inner.shutdown()
        finally:
            super().shutdown()
