"""A whole CAN log through panda's safety code: what panda would have blocked, rejected and allowed.

A log is python-can frames in time order. Each frame's **bus** is panda's bus number: the frame's
``channel`` when it is one (an int, or a string of digits: ASC and BLF channels read back as
ints), 0 when it has none, or what `bus_of` says (a mapping of channel names, or a function of the
frame). Each frame's **direction**: by default a frame with ``is_rx`` False is one the ECU sent
(panda's TX hook judges it), every other one came from the car (panda's RX hook, which also runs
the relay check). A log whose frames do not record their direction takes ``is_tx=tx_ids({...})``:
the IDs the ECU sends. Error and remote frames reach no hook and are counted as skipped.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Callable, Collection, Iterable, Iterator, Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import can

from hil.panda_safety.safety import PandaSafety, PandaSafetyError

__all__ = ["FrameVerdict", "LogJudge", "LogVerdict", "bus_by_channel", "judge_log", "tx_ids", "verdicts"]

BusOf = Callable[[can.Message], int]
IsTx = Callable[[can.Message], bool]
MAX_EXAMPLES = 10


@dataclass(frozen=True)
class FrameVerdict:
    """panda's verdict on one frame: `ok` is TX sent / RX valid; the flags are panda's after the frame."""

    t: float
    bus: int
    addr: int
    tx: bool
    ok: bool
    controls_allowed: bool
    relay_malfunction: bool
    cruise_engaged: bool


@dataclass
class LogVerdict:
    """panda's judgement of a log (times are the log's, in s)."""

    mode: str
    param: int
    rx_frames: int = 0
    tx_frames: int = 0
    skipped: int = 0                                          # error / remote frames
    blocked: dict[int, int] = field(default_factory=dict)     # TX blocked, by arbitration ID
    invalid_rx: dict[int, int] = field(default_factory=dict)  # RX the checks found invalid, by ID
    relay_malfunction: bool = False
    relay_malfunction_at: float | None = None
    relay_malfunction_frame: tuple[int, int] | None = None    # (bus, ID) of the car's frame that set it
    engaged_at: float | None = None                           # first frame after which controls were allowed
    tx_after_engaged: int = 0
    tx_allowed_after_engaged: int = 0                         # ... of them sent with controls allowed
    tx_while_cruise: int = 0                                  # TX frames while panda saw the cruise engaged
    tx_allowed_while_cruise: int = 0
    ticks: int = 0
    rx_checks_valid_from: float | None = None                 # the first tick with every RX check valid
    rx_checks_invalid_ticks: int = 0                          # ticks after that one with panda's flag set
    first_blocked: list[tuple[float, int, int, str]] = field(default_factory=list)  # (t, bus, ID, hex)
    first_invalid_rx: list[tuple[float, int, int, str]] = field(default_factory=list)

    @property
    def blocked_total(self) -> int:
        return sum(self.blocked.values())

    @property
    def invalid_rx_total(self) -> int:
        return sum(self.invalid_rx.values())

    @property
    def controls_allowed_share(self) -> float | None:
        """Of the TX frames from the first engagement on, the share sent with controls allowed."""
        return self.tx_allowed_after_engaged / self.tx_after_engaged if self.tx_after_engaged else None

    @property
    def controls_allowed_while_cruise_share(self) -> float | None:
        """Of the TX frames sent while the car's cruise was engaged, the share with controls allowed."""
        return self.tx_allowed_while_cruise / self.tx_while_cruise if self.tx_while_cruise else None

    def as_dict(self) -> dict[str, Any]:
        """Plain JSON types; IDs as hex strings."""
        d = asdict(self)
        d["blocked"] = {f"0x{k:03X}": v for k, v in sorted(self.blocked.items())}
        d["invalid_rx"] = {f"0x{k:03X}": v for k, v in sorted(self.invalid_rx.items())}
        for key in ("first_blocked", "first_invalid_rx"):
            d[key] = [[t, bus, f"0x{addr:03X}", data] for t, bus, addr, data in d[key]]
        if self.relay_malfunction_frame is not None:
            bus, addr = self.relay_malfunction_frame
            d["relay_malfunction_frame"] = [bus, f"0x{addr:03X}"]
        d.update(blocked_total=self.blocked_total, invalid_rx_total=self.invalid_rx_total,
                 controls_allowed_share=self.controls_allowed_share,
                 controls_allowed_while_cruise_share=self.controls_allowed_while_cruise_share)
        return d


def tx_ids(ids: Collection[int]) -> IsTx:
    """Direction by ID, for logs that do not record it: these IDs are the ECU's, the rest the car's."""
    ours = frozenset(ids)
    return lambda msg: msg.arbitration_id in ours


def bus_by_channel(channels: Mapping[Any, int]) -> BusOf:
    """panda's bus of each frame from its channel name (e.g. {'can0': 0, 'can1': 1})."""
    def bus(msg: can.Message) -> int:
        try:
            return channels[msg.channel]
        except KeyError:
            raise PandaSafetyError(f"frame at {msg.timestamp:.6f} s on channel {msg.channel!r}, which the "
                                   f"bus map ({sorted(map(str, channels))}) does not name",
                                   source="panda safety") from None
    return bus


def _channel_bus(msg: can.Message) -> int:
    ch = msg.channel
    if ch is None:
        return 0
    if isinstance(ch, int):
        return ch
    if isinstance(ch, str) and ch.strip().isdigit():
        return int(ch)
    raise PandaSafetyError(f"frame at {msg.timestamp:.6f} s on channel {ch!r}: which panda bus that is needs "
                           "bus_of (e.g. bus_by_channel({...}))", source="panda safety")


def _is_tx(msg: can.Message) -> bool:
    return not msg.is_rx


class LogJudge(can.Listener):
    """panda's verdicts frame by frame, as the frames come (a python-can Listener, so it can sit on a bus).

    `clock()`: the time of a frame when its timestamp is another clock's (the HIL's simulated time
    while an external ECU stamps its frames with its wall clock); default: the frame's timestamp.
    `verdict` holds the counts so far; :meth:`finish` runs the ticks up to the end of a run.
    """

    def __init__(self, safety: PandaSafety, *, bus_of: BusOf | Mapping[Any, int] | None = None,
                 is_tx: IsTx | None = None, clock: Callable[[], float] | None = None,
                 on_tick: Callable[[float], None] | None = None) -> None:
        self.safety = safety
        self._bus: BusOf = (bus_by_channel(bus_of) if isinstance(bus_of, Mapping) else bus_of) or _channel_bus
        self._is_tx = is_tx or _is_tx
        self._clock = clock
        self._on_tick = on_tick
        self.verdict = LogVerdict(mode=safety.config.mode_name, param=safety.config.param)
        self._blocked: Counter[int] = Counter()
        self._invalid: Counter[int] = Counter()

    def on_message_received(self, msg: can.Message) -> None:
        self.judge(msg)

    def judge(self, msg: can.Message) -> FrameVerdict | None:
        """panda's verdict on `msg` (counted in `verdict`); None for an error or remote frame."""
        out, safety = self.verdict, self.safety
        if msg.is_error_frame or msg.is_remote_frame:
            out.skipped += 1
            return None
        t = float(self._clock() if self._clock is not None else msg.timestamp)
        safety.advance(t, self._tick)
        bus = self._bus(msg)
        tx = self._is_tx(msg)
        ok = safety.tx(msg, bus) if tx else safety.rx(msg, bus)
        v = FrameVerdict(t=t, bus=bus, addr=msg.arbitration_id, tx=tx, ok=ok, controls_allowed=safety.controls_allowed,
                         relay_malfunction=safety.relay_malfunction, cruise_engaged=safety.cruise_engaged)
        self._count(msg, v)
        return v

    def finish(self, t: float) -> LogVerdict:
        """The run ends at `t`: the ticks up to it run (a check that fell silent at the end lags)."""
        self.safety.advance(t, self._tick)
        return self.verdict

    def _tick(self, t: float) -> None:
        out = self.verdict
        out.ticks += 1
        if out.rx_checks_valid_from is None:
            if self.safety.rx_checks_valid:
                out.rx_checks_valid_from = t
        elif self.safety.rx_checks_invalid:
            out.rx_checks_invalid_ticks += 1
        if self._on_tick is not None:
            self._on_tick(t)

    def _count(self, msg: can.Message, v: FrameVerdict) -> None:
        out = self.verdict
        if v.tx:
            out.tx_frames += 1
            if not v.ok:
                self._blocked[v.addr] += 1
                out.blocked = dict(self._blocked)
                if len(out.first_blocked) < MAX_EXAMPLES:
                    out.first_blocked.append((v.t, v.bus, v.addr, bytes(msg.data).hex()))
            if out.engaged_at is not None:
                out.tx_after_engaged += 1
                out.tx_allowed_after_engaged += v.controls_allowed
            if v.cruise_engaged:
                out.tx_while_cruise += 1
                out.tx_allowed_while_cruise += v.controls_allowed
        else:
            out.rx_frames += 1
            if not v.ok:
                self._invalid[v.addr] += 1
                out.invalid_rx = dict(self._invalid)
                if len(out.first_invalid_rx) < MAX_EXAMPLES:
                    out.first_invalid_rx.append((v.t, v.bus, v.addr, bytes(msg.data).hex()))
            if v.relay_malfunction and not out.relay_malfunction:
                out.relay_malfunction, out.relay_malfunction_at = True, v.t
                out.relay_malfunction_frame = (v.bus, v.addr)
        if out.engaged_at is None and v.controls_allowed:
            out.engaged_at = v.t


def verdicts(frames: Iterable[can.Message], safety: PandaSafety, *,
             bus_of: BusOf | Mapping[Any, int] | None = None, is_tx: IsTx | None = None,
             on_tick: Callable[[float], None] | None = None) -> Iterator[tuple[can.Message, FrameVerdict]]:
    """Each frame of a log through `safety` with panda's verdict; error and remote frames are passed over.

    The clock follows the frames' timestamps (:meth:`PandaSafety.advance`); `on_tick(t)` hears of each
    1 Hz tick.
    """
    judge = LogJudge(safety, bus_of=bus_of, is_tx=is_tx, on_tick=on_tick)
    for msg in frames:
        v = judge.judge(msg)
        if v is not None:
            yield msg, v


def judge_log(frames: Iterable[can.Message], safety: PandaSafety, *,
              bus_of: BusOf | Mapping[Any, int] | None = None, is_tx: IsTx | None = None) -> LogVerdict:
    """Count panda's verdicts over a log (see the module's docstring for buses and directions).

    `safety` is a fresh panda (e.g. ``PandaSafety.for_platform('TOYOTA_RAV4_TSS2')``); it is left in
    its state after the last frame.
    """
    judge = LogJudge(safety, bus_of=bus_of, is_tx=is_tx)
    for msg in frames:
        judge.judge(msg)
    return judge.verdict
