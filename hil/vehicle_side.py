"""The vehicle's side of the ECU's bus: the one place that plays the car.

Everything that stands in for the car (the HIL replay, ``fs-ecu demo``, the tests, the ECU
benchmark, the fuzzer and the soak) sends the ECU its inputs and collects its outputs through a
:class:`VehicleSide`: the car's codec (counters and CRC on what it sends, every check on what it
receives), frame accounting of both directions, and :class:`BusPair` for the two endpoints of an
in-process bus. Why one: each used to write this again, with its own literals for IDs and ranges.

:class:`VehicleSide` is the interface, :class:`FsVehicleSide` the fs_ecu DBC (EGO_SPEED /
RADAR_LEAD in, CRUISE_CMD / ECU_STATUS out). A second vehicle (other frames, other signals)
is another subclass: it names its codec's messages and maps ego speed and lead to them in
:meth:`VehicleSide.send_ego` / :meth:`VehicleSide.send_radar`.
"""

from __future__ import annotations

import time
import uuid
from dataclasses import dataclass
from typing import Any, Callable

import can

from fs_ecu.can.codec import CodecStats, FsCodec, Reject
from fs_ecu.model.config import EcuConfig
from fs_ecu.model.errors import FsEcuError

from .car_codec import CarCodec

__all__ = ["VehicleSide", "FsVehicleSide", "BusPair", "virtual_channel", "sensor_periods", "PeriodError"]


class PeriodError(FsEcuError, ValueError):
    """A rate that is not a whole number of simulation ticks (the message names the config key)."""


def virtual_channel(prefix: str) -> str:
    """A private virtual-bus channel name; no trailing digits (python-can's BLF writer reads them as a number)."""
    return f"{prefix}-{uuid.uuid4().hex}-bus"


@dataclass
class BusPair:
    """The ECU's and the car's endpoints of one bus (``ecu`` is None when the ECU is another process)."""

    car: can.BusABC
    ecu: can.BusABC | None
    channel: str

    @classmethod
    def open(cls, interface: str = "virtual", channel: str | None = None, *, prefix: str = "fs-hil",
             with_ecu: bool = True, preserve_timestamps: bool = False,
             hook: Callable[[str, can.BusABC], can.BusABC] | None = None) -> "BusPair":
        """Open both endpoints; `hook` ('sensors' | 'ecu', bus) -> bus may wrap them (fault injection)."""
        channel = channel or virtual_channel(prefix)
        kwargs: dict[str, Any] = {"interface": interface, "channel": channel}
        if interface == "virtual":
            kwargs.update(receive_own_messages=False, preserve_timestamps=preserve_timestamps)
        car = can.Bus(**kwargs)
        if hook is not None:
            car = hook("sensors", car)
        ecu = None
        if with_ecu:
            try:
                ecu = can.Bus(**kwargs)
            except BaseException:
                car.shutdown()
                raise
            if hook is not None:
                ecu = hook("ecu", ecu)
        return cls(car, ecu, channel)

    def shutdown(self) -> None:
        for bus in (self.car, self.ecu):
            if bus is not None:
                bus.shutdown()

    def __enter__(self) -> "BusPair":
        return self

    def __exit__(self, *exc: object) -> None:
        self.shutdown()


def sensor_periods(config: EcuConfig, dt: float) -> tuple[int, int]:
    """(EGO_SPEED, RADAR_LEAD) periods in ticks of `dt`; every ECU rate must be a whole number of ticks."""
    out = []
    for name, period in (("ecu.ego_period_s", config.ecu.ego_period_s), ("ecu.radar_period_s", config.ecu.radar_period_s)):
        n = period / dt
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise PeriodError(f"{name} = {period} s is not a whole number of ticks of dt = {dt} s; choose another dt")
        out.append(int(round(n)))
    for name, hz in (("ecu.cmd_rate_hz", config.ecu.cmd_rate_hz), ("ecu.status_rate_hz", config.ecu.status_rate_hz)):
        n = 1.0 / hz / dt
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise PeriodError(f"{name} = {hz} Hz: its period is not a whole number of ticks of dt = {dt} s; "
                              "choose another dt (e.g. 0.001)")
    return out[0], out[1]


class VehicleSide:
    """The car on one bus endpoint: sends the ECU's inputs, receives its outputs, counts both.

    `log` (a python-can Listener) gets every frame sent and received; `corrupt(msg) -> bool` may
    damage a frame before it is sent (True: it did; counted); `on_tx_error(t, exc)` hears of a send
    the bus refused (counted, the frame is lost). Subclasses set :attr:`TX`, :attr:`RX` and map the
    physical inputs to their frames.
    """

    TX: tuple[str, ...] = ()
    RX: tuple[str, ...] = ()

    def __init__(self, bus: can.BusABC, *, log: can.Listener | None = None,
                 corrupt: Callable[[can.Message], bool] | None = None,
                 on_tx_error: Callable[[float, Exception], None] | None = None) -> None:
        self.bus = bus
        self.codec = self.make_codec()
        self.sent: dict[str, int] = {name: 0 for name in self.TX}
        self.corrupted = 0
        self.tx_errors = 0
        self._log = log.on_message_received if log is not None else None
        self._corrupt = corrupt
        self._on_tx_error = on_tx_error
        self._encode = self.codec.encode
        self._receive = self.codec.receive

    def make_codec(self) -> FsCodec:
        return CarCodec(rx=self.RX, tx=self.TX)

    # ----------------------------------------------------------------- inputs to the ECU
    def frame(self, name: str, signals: dict[str, float], t: float) -> can.Message:
        """The next frame of `name` (counter advanced, CRC set), not sent."""
        return self._encode(name, signals, t)

    def send(self, name: str, signals: dict[str, float], t: float) -> can.Message | None:
        """Encode and send one frame; None if the bus refused it (counted, `on_tx_error` told)."""
        msg = self._encode(name, signals, t)
        if self._corrupt is not None and self._corrupt(msg):
            self.corrupted += 1
        if not self._put(self.bus, name, msg, t):
            return None
        if self._log is not None:
            self._log(msg)
        return msg

    def _put(self, bus: can.BusABC, name: str, msg: can.Message, t: float) -> bool:
        """Send one encoded frame of `name` on `bus`, counting it; False (counted, `on_tx_error` told)
        if the bus refused it. Every car side's send goes through here, whichever bus it uses."""
        try:
            bus.send(msg)
        except (can.CanError, OSError) as exc:
            self.tx_errors += 1
            if self._on_tx_error is not None:
                self._on_tx_error(t, exc)
            return False
        self.sent[name] += 1
        return True

    def send_raw(self, msg: can.Message) -> None:
        """A frame as it is (fuzzing, malformed input): not encoded, not counted as the car's."""
        self.bus.send(msg)
        if self._log is not None:
            self._log(msg)

    def send_ego(self, speed: float, t: float) -> can.Message | None:
        raise NotImplementedError

    def send_radar(self, gap: float, rel: float, valid: int, t: float) -> can.Message | None:
        raise NotImplementedError

    # --------------------------------------------------------------- outputs of the ECU
    def recv(self) -> tuple[str, dict[str, float]] | None:
        """The next ECU frame the car's codec accepts; None once the bus is empty (rejects are counted)."""
        recv, log, receive = self.bus.recv, self._log, self._receive
        while True:
            msg = recv(timeout=0)
            if msg is None:
                return None
            if log is not None:
                log(msg)
            got = receive(msg)
            if got is not None:
                return got

    def recv_frame(self, timeout: float = 0.0) -> tuple[can.Message, tuple[str, dict[str, float]] | None] | None:
        """The next frame with its decoding (None: rejected); None when nothing came within `timeout`."""
        msg = self.bus.recv(timeout=timeout)
        if msg is None:
            return None
        if self._log is not None:
            self._log(msg)
        return msg, self._receive(msg)

    def drain(self, timeout: float = 0.0, until: float | None = None) -> int:
        """Receive (and account) everything in flight; the number of frames.

        `until` (time.monotonic()): stop then even if frames keep coming. An external ECU never
        falls silent (it keeps sending its 33-100 Hz frames after the drive), so a drain that
        waits for a quiet `timeout` would never return.
        """
        n = 0
        while (until is None or time.monotonic() < until) and self.recv_frame(timeout) is not None:
            n += 1
        return n

    # ---------------------------------------------------------------------- accounting
    def accounting(self, ecu_codec: CodecStats | None = None) -> dict[str, Any]:
        """sent = accepted + rejected in both directions; 'lost' is the remainder (must be 0).

        `ecu_codec`: the ECU's codec counts when it runs in this process; without them the
        frames towards the ECU cannot be accounted ('lost' None) and counter jumps stand in.
        """
        stats = self.codec.stats
        to_ecu_sent = sum(self.sent.values())
        from_ecu_acc = sum(stats.accepted.values())
        # frames on IDs the car does not receive (its own echoed back by some interfaces, other
        # nodes on a real bus) are not the ECU's: counted apart, not as rejected
        from_ecu_rej = stats.rejected_total
        out: dict[str, Any] = {
            "to_ecu": {"sent": dict(self.sent), "sent_total": to_ecu_sent, "corrupted": self.corrupted,
                       "tx_errors": self.tx_errors},
            "from_ecu": {"accepted": dict(stats.accepted), "accepted_total": from_ecu_acc,
                         "rejected": {r.value: n for r, n in stats.rejected.items() if r is not Reject.UNKNOWN_ID},
                         "rejected_total": from_ecu_rej, "foreign_frames": stats.unknown_ids},
        }
        if ecu_codec is None:
            out.update(sent=to_ecu_sent, received=from_ecu_acc, rejected=from_ecu_rej, lost=None)
            out["from_ecu"]["counter_jumps"] = stats.rejected.get(Reject.COUNTER, 0)
            return out
        acc = sum(ecu_codec.accepted.values())
        rej = sum(ecu_codec.rejected.values())
        out["to_ecu"].update(accepted_total=acc, rejected_total=rej,
                             rejected={r.value: n for r, n in ecu_codec.rejected.items()},
                             lost=to_ecu_sent - acc - rej)
        ecu_sent = sum(ecu_codec.sent.values())
        out["from_ecu"].update(sent=dict(ecu_codec.sent), sent_total=ecu_sent,
                               lost=ecu_sent - from_ecu_acc - from_ecu_rej)
        out["sent"] = to_ecu_sent + ecu_sent
        out["received"] = acc + from_ecu_acc
        out["rejected"] = rej + from_ecu_rej
        out["lost"] = out["sent"] - out["received"] - out["rejected"]
        return out


class FsVehicleSide(VehicleSide):
    """The fs_ecu DBC's car: EGO_SPEED (50 Hz) and RADAR_LEAD (20 Hz) out, CRUISE_CMD and ECU_STATUS in.

    Values go out as given (the sensor models in :mod:`hil.sensors` quantise and clamp them to
    the DBC's ranges; a test may send an out-of-range value on purpose).
    """

    TX = ("EGO_SPEED", "RADAR_LEAD")
    RX = ("CRUISE_CMD", "ECU_STATUS")

    def __init__(self, bus: can.BusABC, **kwargs: Any) -> None:
        super().__init__(bus, **kwargs)
        self.cmd_id = self.codec.frame_id("CRUISE_CMD")
        self.status_id = self.codec.frame_id("ECU_STATUS")

    def ego_frame(self, speed: float, t: float) -> can.Message:
        return self.frame("EGO_SPEED", {"SPEED": speed}, t)

    def radar_frame(self, gap: float, rel: float, valid: int, t: float) -> can.Message:
        return self.frame("RADAR_LEAD", {"LEAD_GAP": gap, "LEAD_REL_SPEED": rel, "LEAD_VALID": valid}, t)

    def send_ego(self, speed: float, t: float) -> can.Message | None:
        return self.send("EGO_SPEED", {"SPEED": speed}, t)

    def send_radar(self, gap: float, rel: float, valid: int, t: float) -> can.Message | None:
        return self.send("RADAR_LEAD", {"LEAD_GAP": gap, "LEAD_REL_SPEED": rel, "LEAD_VALID": valid}, t)
