"""DBC codec with end-to-end protection (alive counter + CRC-8/SAE-J1850).

Decoding follows cantools on the DBC in ``dbc/fs_ecu.dbc`` (through
:class:`fs_ecu.can.unpacker.FrameUnpacker`, compiled from cantools' messages and equal to its
decode; a layout it does not support decodes through cantools itself); before it, every
frame is checked for frame type, DLC, checksum and counter; after it, every
signal for NaN and its DBC range. The receive path (:meth:`FsCodec.receive`)
never raises: a rejected frame is counted by reason and dropped.

Each received ID has one :class:`fs_ecu.can.rx_state.MessageState` (``FsCodec.rx_states``):
its counter, the time of its last valid frame, its invalid flag and its timeout. The counter
rule is AUTOSAR E2E's: a jump of up to ``max_delta_counter`` (default 2: one frame lost) is
accepted and counted in ``stats.data_lost``; a repeat or a larger jump rejects the frame. Given
the receive time (``receive(msg, now)``), a stale input forgets its counter, so the first frame
after a dropout re-syncs.

Encoding sets ``COUNTER`` (+1 mod 16 per frame of that ID) and ``CHECKSUM``
(the last byte of the frame).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field
from enum import Enum
from functools import partial
from typing import Any, Callable, Iterable, Mapping

import can
import cantools

from fs_ecu.can.crc import frame_crc
from fs_ecu.can.dbc import load_dbc
from fs_ecu.can.frame import SentFrame
from fs_ecu.model.errors import FsEcuError
from fs_ecu.can.rx_state import MAX_DELTA_COUNTER_DEFAULT, CounterStatus, MessageState
from fs_ecu.can.unpacker import FrameUnpacker

__all__ = [
    "Reject",
    "FrameRejected",
    "EncodeError",
    "CodecStats",
    "FsCodec",
    "RX_MESSAGES",
    "TX_MESSAGES",
]

RX_MESSAGES = ("EGO_SPEED", "RADAR_LEAD")
TX_MESSAGES = ("CRUISE_CMD", "ECU_STATUS")
E2E_SIGNALS = ("COUNTER", "CHECKSUM")
_OK, _OK_SOME_LOST = CounterStatus.OK, CounterStatus.OK_SOME_LOST   # bound once (per-frame path)


class Reject(str, Enum):
    """Why a received frame was rejected (the order of the checks)."""

    UNKNOWN_ID = "unknown_id"      # not one of the IDs we receive (counted, not an error)
    FRAME_TYPE = "frame_type"      # extended ID, remote, error or CAN FD frame on one of our IDs
    DLC = "dlc"
    CHECKSUM = "checksum"
    COUNTER = "counter"            # repeated alive counter, or a jump beyond max_delta_counter
    DECODE = "decode"              # cantools could not decode
    NAN = "nan"
    RANGE = "range"                # a signal outside its DBC [min|max]


class FrameRejected(FsEcuError):
    """A received frame failed a check: `reason` is the :class:`Reject`, `source` the message."""

    def __init__(self, reason: Reject, detail: str = "", source: str = "") -> None:
        self.detail = detail
        super().__init__(reason, source=source, message=f"{reason.value}: {detail}" if detail else reason.value)


class EncodeError(FsEcuError, ValueError):
    """A transmit frame could not be encoded (a value outside its DBC range, NaN, ...)."""

    def __init__(self, reason: str, source: str = "", key: str = "") -> None:
        super().__init__(reason, source=source, key=key, message=reason)


@dataclass
class CodecStats:
    accepted: Counter = field(default_factory=Counter)   # by message name
    rejected: Counter = field(default_factory=Counter)   # by Reject
    sent: Counter = field(default_factory=Counter)       # by message name
    data_lost: Counter = field(default_factory=Counter)  # by message name: frames an accepted counter jump skipped

    @property
    def unknown_ids(self) -> int:
        return self.rejected[Reject.UNKNOWN_ID]

    @property
    def rejected_total(self) -> int:
        """Rejected frames on our own IDs (unknown IDs excluded)."""
        return sum(n for r, n in self.rejected.items() if r is not Reject.UNKNOWN_ID)

    def as_dict(self) -> dict[str, Any]:
        return {
            "accepted": dict(self.accepted),
            "rejected": {r.value: n for r, n in self.rejected.items()},
            "sent": dict(self.sent),
            "data_lost": dict(self.data_lost),
        }


def _cantools_decode(msg: Any, data: bytes | bytearray) -> dict[str, float]:
    return msg.decode(bytes(data), decode_choices=False)


class _MessageSpec:
    """Per-ID precomputed facts so the hot path does no lookups by name."""

    __slots__ = ("msg", "name", "frame_id", "length", "ranges", "counter_byte", "counter_shift", "decode")

    def __init__(self, msg: Any) -> None:
        self.msg = msg
        self.name: str = msg.name
        self.frame_id: int = msg.frame_id
        self.length: int = msg.length
        sig_names = {s.name for s in msg.signals}
        missing = set(E2E_SIGNALS) - sig_names
        if missing:
            raise ValueError(f"DBC message {msg.name} lacks E2E signals {sorted(missing)}")
        checksum = msg.get_signal_by_name("CHECKSUM")
        counter = msg.get_signal_by_name("COUNTER")
        if checksum.start != 8 * (msg.length - 1) or checksum.length != 8 or checksum.byte_order != "little_endian":
            raise ValueError(f"DBC message {msg.name}: CHECKSUM must be the whole last byte")
        if counter.length != 4 or counter.byte_order != "little_endian" or counter.start % 8 > 4:
            raise ValueError(f"DBC message {msg.name}: COUNTER must be 4 bits inside one byte")
        self.counter_byte = counter.start // 8
        self.counter_shift = counter.start % 8
        self.ranges = tuple(
            (s.name, float(s.minimum), float(s.maximum))
            for s in msg.signals
            if s.name not in E2E_SIGNALS and s.minimum is not None and s.maximum is not None
        )
        # the compiled unpacker where the layout allows it (every message of our DBC): cantools' values
        # at about half its cost; any other layout decodes through cantools itself
        try:
            self.decode: Callable[[bytes | bytearray], dict[str, float]] = FrameUnpacker(msg).unpack
        except ValueError:
            self.decode = partial(_cantools_decode, msg)


class FsCodec:
    """Encoder/decoder for the fs_ecu DBC with counter and CRC.

    One instance holds the receive state (:class:`MessageState`) of each RX ID and the
    transmit-side counter of each TX ID it encodes, so use one per bus endpoint. `timeouts`
    (s, by RX message name; default: never stale) and `max_delta_counter` set the receive
    states' rules.
    """

    def __init__(
        self,
        db: cantools.database.can.Database | None = None,
        rx: Iterable[str] = RX_MESSAGES,
        tx: Iterable[str] = TX_MESSAGES,
        *,
        max_delta_counter: int = MAX_DELTA_COUNTER_DEFAULT,
        timeouts: Mapping[str, float] | None = None,
    ) -> None:
        self.db = db or load_dbc()
        self.rx_specs = {s.frame_id: s for s in (_MessageSpec(self.db.get_message_by_name(n)) for n in rx)}
        self.tx_specs = {n: _MessageSpec(self.db.get_message_by_name(n)) for n in tx}
        timeouts = dict(timeouts or {})
        unknown = set(timeouts) - {s.name for s in self.rx_specs.values()}
        if unknown:
            raise ValueError(f"timeouts for messages this codec does not receive: {sorted(unknown)}")
        self.rx_states = {fid: MessageState(s.name, fid, timeouts.get(s.name, math.inf), max_delta_counter)
                          for fid, s in self.rx_specs.items()}
        self.stats = CodecStats()
        self._tx_counter: dict[str, int] = {n: 0 for n in self.tx_specs}

    # ----------------------------------------------------------------- receive
    def reset_counter(self, frame_id: int | None = None) -> None:
        """Forget the last counter (the next frame re-syncs); receive(msg, now) does it after staleness."""
        for fid, state in self.rx_states.items():
            if frame_id is None or fid == frame_id:
                state.reset()

    def check(self, frame_id: int, data: bytes | bytearray, *, is_extended: bool = False,
              is_remote: bool = False, is_error: bool = False, is_fd: bool = False,
              now: float | None = None) -> tuple[str, dict[str, float]]:
        """Validate and decode one frame; raise :class:`FrameRejected` with the reason.

        The counter check is stateful (see :mod:`fs_ecu.can.rx_state`): a rejected frame
        still re-syncs the counter, so one glitch costs one frame, not the stream; with `now`
        a stale input forgets its counter first.
        """
        spec = self.rx_specs.get(frame_id)
        if spec is None:
            raise FrameRejected(Reject.UNKNOWN_ID, f"0x{frame_id:X}")
        if is_extended or is_remote or is_error or is_fd:
            raise FrameRejected(Reject.FRAME_TYPE, spec.name)
        if len(data) != spec.length:
            raise FrameRejected(Reject.DLC, f"{spec.name}: {len(data)} != {spec.length}")
        if frame_crc(frame_id, data[:-1]) != data[-1]:
            raise FrameRejected(Reject.CHECKSUM, spec.name)
        counter = (data[spec.counter_byte] >> spec.counter_shift) & 0x0F
        state = self.rx_states[frame_id]
        last, lost = state.counter, state.lost
        status = state.check_counter(counter, now)
        if status > _OK:
            if status is _OK_SOME_LOST:
                self.stats.data_lost[spec.name] += state.lost - lost
            else:
                raise FrameRejected(Reject.COUNTER, f"{spec.name}: {last} -> {counter} ({status.name.lower()})")
        try:
            signals = spec.decode(data)
        except Exception as exc:  # cantools raises several types; none may escape
            raise FrameRejected(Reject.DECODE, f"{spec.name}: {exc}") from None
        for name, lo, hi in spec.ranges:
            value = signals[name]
            if value != value:
                raise FrameRejected(Reject.NAN, f"{spec.name}.{name}")
            if value < lo or value > hi:
                raise FrameRejected(Reject.RANGE, f"{spec.name}.{name}={value}")
        return spec.name, signals

    def receive(self, msg: can.Message, now: float | None = None) -> tuple[str, dict[str, float]] | None:
        """Check and decode a received frame at `now`; None if rejected. Never raises.

        The frame's receive state is updated: accepted -> last valid time `now`, valid;
        rejected on one of our IDs -> invalid. Without `now` nothing goes stale.
        """
        try:
            frame_id = msg.arbitration_id
            name, signals = self.check(
                frame_id, msg.data,
                is_extended=msg.is_extended_id, is_remote=msg.is_remote_frame,
                is_error=msg.is_error_frame, is_fd=msg.is_fd, now=now,
            )
        except FrameRejected as exc:
            self.stats.rejected[exc.reason] += 1
            state = self.rx_states.get(frame_id)
            if state is not None:
                state.reject()
            return None
        except Exception:  # defensive: malformed objects from exotic interfaces
            self.stats.rejected[Reject.DECODE] += 1
            return None
        self.rx_states[frame_id].accept(now)
        self.stats.accepted[name] += 1
        return name, signals

    # ---------------------------------------------------------------- transmit
    def encode_data(self, name: str, signals: Mapping[str, float], counter: int) -> bytearray:
        spec = self.tx_specs.get(name) or self._any_spec(name)
        values = dict(signals)
        for key, value in values.items():
            if isinstance(value, float) and not math.isfinite(value):
                raise EncodeError(f"{name}.{key} is {value}", name, key)
        values["COUNTER"] = counter & 0x0F
        values["CHECKSUM"] = 0
        try:
            data = bytearray(spec.msg.encode(values, scaling=True, padding=False, strict=True))
        except Exception as exc:
            raise EncodeError(f"{name}: {exc}", name) from None
        data[-1] = frame_crc(spec.frame_id, data[:-1])
        return data

    def encode(self, name: str, signals: Mapping[str, float], timestamp: float = 0.0) -> can.Message:
        """Encode a transmit frame with the next counter value and the CRC (a :class:`SentFrame`)."""
        counter = self._tx_counter.get(name, 0)
        data = self.encode_data(name, signals, counter)
        self._tx_counter[name] = (counter + 1) & 0x0F
        spec = self.tx_specs.get(name) or self._any_spec(name)
        return SentFrame(arbitration_id=spec.frame_id, data=data, is_extended_id=False, timestamp=timestamp)

    def _any_spec(self, name: str) -> _MessageSpec:
        """Encoding of a non-TX message (the HIL harness sends the RX ones)."""
        try:
            spec = _MessageSpec(self.db.get_message_by_name(name))
        except KeyError:
            raise EncodeError(f"no message {name!r} in the DBC", name) from None
        self.tx_specs[name] = spec
        self._tx_counter.setdefault(name, 0)
        return spec

    def frame_id(self, name: str) -> int:
        return int(self.db.get_message_by_name(name).frame_id)
