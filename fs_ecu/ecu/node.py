"""EcuNode: the thin bus shell around the core (:class:`fs_ecu.ecu.controls.Controls`).

The node owns no protocol state: frames go to the vehicle interface (one receive state per
input: counter, last valid time, invalid flag, timeout), the interface's CarState goes to the
core, and the core's CarControl goes back to the interface's outputs (one transmit channel per
output, whose counter advances only on a successful send).

Two ways to drive it:

* lockstep (HIL, tests): call :meth:`EcuNode.service` with a simulated `now`;
  it drains every frame available right now, feeds them to the core stamped
  `now` (never the wall clock or ``msg.timestamp``: lockstep must be
  deterministic) and sends every frame due at `now`;
* real time: :meth:`EcuNode.run` on ``time.monotonic()``, receiving frames
  while it waits for the next deadline.

Transmit schedule: t_k = t0 + k * period for CRUISE_CMD (ecu.cmd_rate_hz) and
ECU_STATUS (ecu.status_rate_hz), t0 = the first service. A service later than
``late_tolerance`` periods past t_k counts as a late cycle (LATE_CYCLE fault);
slots missed entirely count as skipped and are not sent in a burst. A failing
``bus.send`` is caught and counted as a tx error (TX_ERROR fault); it never
stops the loop, and the frame's alive counter is not consumed (a frame that
never left must not look like a lost frame to the receiver). The node transmits
only the interface's outputs (its ``command`` outputs each command cycle, its ``status``
outputs at the status rate; an output whose ``every`` is a period in seconds goes on its own
schedule with the last CarControl, e.g. a car's lane-keeping keep-alive frames: frames the car
needs, so a late or skipped slot of theirs is neither a late cycle nor a fault). The node knows
no vehicle: its interface comes from ``fs_ecu.vehicles`` (``make_interface(name, config)``).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field, replace
from typing import Any, Mapping

import can

from fs_ecu.can.codec import EncodeError
from fs_ecu.ecu.controls import Controls, TargetLaw
from fs_ecu.ecu.guard import FROM_CONFIG, DecisionAccelerator
from fs_ecu.ecu.interface import CarControl, Output, VehicleInterface
from fs_ecu.ecu.states import Fault
from fs_ecu.model.actuator import ActuatorParams
from fs_ecu.model.config import EcuConfig
from fs_ecu.model.table import SafetyTable

__all__ = ["EcuNode", "NodeStats"]

_EPS = 1e-9
_LOG_ERROR = int(Fault.LOG_ERROR)


@dataclass
class NodeStats:
    """Counters of the shell, plus the codec's and the core's (live references)."""

    codec: Any
    core: Any
    cmd_sent: int = 0
    status_sent: int = 0
    late_cycles: int = 0
    skipped_cycles: int = 0
    tx_errors: int = 0
    rx_errors: int = 0
    log_errors: int = 0
    encode_errors: int = 0
    max_lateness_s: float = 0.0
    tx_error_log: list = field(default_factory=list)  # last few tx error messages

    @property
    def transitions(self) -> Any:
        return self.core.transitions

    @property
    def overrides(self) -> int:
        return int(self.core.overrides)

    def as_dict(self) -> dict[str, Any]:
        return {
            "cmd_sent": self.cmd_sent,
            "status_sent": self.status_sent,
            "late_cycles": self.late_cycles,
            "skipped_cycles": self.skipped_cycles,
            "max_lateness_ms": round(self.max_lateness_s * 1e3, 3),
            "tx_errors": self.tx_errors,
            "rx_errors": self.rx_errors,
            "log_errors": self.log_errors,
            "encode_errors": self.encode_errors,
            "codec": self.codec.as_dict(),
            "core": self.core.as_dict(),
        }


class _Schedule:
    __slots__ = ("period", "next", "k", "t0")

    def __init__(self, period: float) -> None:
        self.period = period
        self.t0: float | None = None
        self.k = 0
        self.next = math.inf

    def start(self, t0: float) -> None:
        self.t0, self.k, self.next = t0, 0, t0


class EcuNode:
    """ECU on a python-can bus: receive, step the core, transmit on schedule.

    `interface` is the vehicle's side of the bus (``fs_ecu.vehicles.make_interface``).
    """

    def __init__(self, bus: can.BusABC, config: EcuConfig, table: SafetyTable | None = None, *,
                 allow_unverified: bool = False, log: can.Listener | None = None,
                 late_tolerance: float = 0.1, fallback_table: SafetyTable | str | None = FROM_CONFIG,
                 interface: VehicleInterface, target: TargetLaw | None = None,
                 car_actuator: ActuatorParams | None = None, accelerator: DecisionAccelerator | None = None) -> None:
        self.bus = bus
        self.config = config
        self.log = log
        self.controls = Controls(config, table, allow_unverified=allow_unverified, fallback_table=fallback_table,
                                 target=target, car_actuator=car_actuator, accelerator=accelerator)
        self.interface = interface
        outputs = self.interface.outputs
        self._cmd_outputs = tuple(o for o in outputs if o.every == "command")
        self._status_outputs = tuple(o for o in outputs if o.every == "status")
        # outputs with a period of their own (a car's keep-alive frames), each on its own schedule
        self._periodic = tuple((o, _Schedule(float(o.every))) for o in outputs if not isinstance(o.every, str))
        self._channels = {o.channel.name: o.channel for o in outputs}
        self._sent = self.interface.stats.sent   # live Counter, by message name
        self._cmd = _Schedule(1.0 / config.ecu.cmd_rate_hz)
        self._status = _Schedule(1.0 / config.ecu.status_rate_hz)
        self.late_tolerance = float(late_tolerance)
        self._stats = NodeStats(codec=self.interface.stats, core=self.controls.stats)
        self._shut = False
        self._time_offset = 0.0  # added to `now` for frame timestamps (run(): wall-clock epoch)
        self._log_dirty = False  # frames written to the log since its last flush
        self._fault_window = 0   # core fault bits of the command cycles since the last status went out

    # ------------------------------------------------------------ properties
    @property
    def codec(self) -> Any:
        """The interface's codec (frame statistics: ``node.codec.stats``)."""
        return self.interface.codec  # type: ignore[attr-defined]  # every shipped interface has a codec; the protocol does not require one

    @property
    def stats(self) -> NodeStats:
        return self._stats

    def can_filters(self) -> list[dict[str, Any]]:
        """Receive filters for the interface's input IDs (kernel-side on SocketCAN)."""
        return self.interface.can_filters()

    def next_deadline(self) -> float:
        """The next time a frame is due (inf before the first service)."""
        nxt = min(self._cmd.next, self._status.next)
        for _out, sched in self._periodic:
            if sched.next < nxt:
                nxt = sched.next
        return nxt

    # -------------------------------------------------------------- receive
    def handle(self, msg: can.Message, now: float) -> None:
        """Process one received frame at time `now`."""
        self.interface.receive(msg, now)
        if self.log is not None:
            self._log(msg, now, True)

    def _log(self, msg: can.Message, now: float, is_rx: bool) -> None:
        # Log frames stamped with the node's own time so RX and TX share one timebase.
        try:
            self.log.on_message_received(can.Message(  # type: ignore[union-attr]  # _log runs only when self.log is set
                timestamp=now + self._time_offset, arbitration_id=msg.arbitration_id,
                is_extended_id=msg.is_extended_id, is_remote_frame=msg.is_remote_frame,
                is_error_frame=msg.is_error_frame, is_fd=msg.is_fd, dlc=msg.dlc,
                data=msg.data, channel=msg.channel, is_rx=is_rx, check=False,
            ))
            self._log_dirty = True
        except Exception:  # a failing log must not stop the ECU, but it must be visible on the bus
            self._stats.log_errors += 1
            self._fault_window |= _LOG_ERROR

    def _flush_log(self) -> None:
        # python-can's file writers buffer (8 KiB+) and flush only on stop(): a killed
        # process (SIGKILL, power loss) would lose the whole recent log. Flushing once per
        # service keeps text logs complete up to the last cycle before the kill.
        self._log_dirty = False
        flush = getattr(getattr(self.log, "file", None), "flush", None)
        if flush is not None:
            try:
                flush()
            except Exception:
                self._stats.log_errors += 1
                self._fault_window |= _LOG_ERROR

    def drain(self, now: float) -> int:
        """Receive every frame available right now; returns how many."""
        n = 0
        recv = self.bus.recv
        while True:
            try:
                msg = recv(timeout=0)
            except (can.CanError, OSError, ValueError):
                self._stats.rx_errors += 1
                break
            if msg is None:
                break
            self.handle(msg, now)
            n += 1
        return n

    # ------------------------------------------------------------- transmit
    def _send(self, name: str, signals: Mapping[str, float], now: float) -> bool:
        # The alive counter advances only when a frame actually left: a frame that failed to
        # send never reached the bus, so the receiver must not see a jump (TxChannel.commit).
        channel = self._channels[name]
        try:
            msg = channel.frame(signals, now + self._time_offset)
        except EncodeError as exc:  # cannot happen for the core's outputs; never crash if it does
            self._stats.encode_errors += 1
            if len(self._stats.tx_error_log) < 10:
                self._stats.tx_error_log.append(f"{name}: {exc}")
            self.controls.note_tx_error()
            return False
        try:
            self.bus.send(msg)
        except (can.CanError, OSError) as exc:
            st = self._stats
            st.tx_errors += 1
            if len(st.tx_error_log) < 10:
                st.tx_error_log.append(f"{name}: {exc}")
            self.controls.note_tx_error()
            return False
        channel.commit()
        self._sent[name] += 1
        if self.log is not None:
            self._log(msg, now, False)
        return True

    def _send_outputs(self, outputs: tuple[Output, ...], cc: CarControl, now: float) -> bool:
        ok = True
        for out in outputs:
            ok = self._send(out.channel.name, out.signals(cc), now) and ok
        return ok

    def _status_control(self) -> CarControl:
        # the status carries every fault of the command cycles since the last one, also one
        # that has cleared again (the status is slower than the command: 10 vs 20..100 Hz)
        cc = self.controls.report()
        window = self._fault_window
        if window & ~cc.faults:
            cc = replace(cc, faults=cc.faults | window)
        return cc

    def _due(self, sched: _Schedule, now: float) -> bool:
        if now + _EPS < sched.next:
            return False
        lateness = now - sched.next
        period = sched.period
        if lateness > self.late_tolerance * period:
            self._stats.late_cycles += 1
            self.controls.note_late_cycle()
        if lateness > self._stats.max_lateness_s:
            self._stats.max_lateness_s = lateness
        # advance to the first slot strictly after now; whole missed slots are skipped
        k_now = int((now + _EPS - sched.t0) / period)  # type: ignore[operator]  # t0 is set by start() before any slot is due
        skipped = k_now - sched.k
        if skipped > 0:
            self._stats.skipped_cycles += skipped
        sched.k = max(k_now, sched.k) + 1
        sched.next = sched.t0 + sched.k * period  # type: ignore[operator]  # t0 is set by start() before any slot is due
        return True

    def service(self, now: float) -> None:
        """Drain the bus, feed the core at `now`, send every frame due at `now`."""
        if not math.isfinite(now):
            raise ValueError(f"EcuNode.service: now must be a finite time in seconds, got {now!r}")
        if self._shut:
            return
        if self._cmd.t0 is None:
            self._cmd.start(now)
            self._status.start(now)
            for _out, sched in self._periodic:
                sched.start(now)
        self.drain(now)
        controls = self.controls
        if self._due(self._cmd, now):
            cc = controls.step(self.interface.car_state(now), now)
            self._fault_window |= controls.faults
            if self._send_outputs(self._cmd_outputs, cc, now):
                self._stats.cmd_sent += 1
        for out, sched in self._periodic:
            if now + _EPS >= sched.next:
                sched.k = max(int((now + _EPS - sched.t0) / sched.period), sched.k) + 1  # type: ignore[operator]  # t0 is set by start() before any slot is due
                sched.next = sched.t0 + sched.k * sched.period  # type: ignore[operator]  # t0 is set by start() before any slot is due
                self._send(out.channel.name, out.signals(controls.last), now)
        if self._due(self._status, now):
            # a vehicle without a status frame still starts a new fault window each status period
            if self._send_outputs(self._status_outputs, self._status_control(), now):
                self._stats.status_sent += len(self._status_outputs) > 0
                controls.clear_latched()
                self._fault_window = 0
        if self._log_dirty:
            self._flush_log()

    # ------------------------------------------------------------ real time
    def run(self, stop: threading.Event | None = None, duration: float | None = None) -> int:
        """Real-time loop on time.monotonic() until `stop` is set (or `duration` s); returns 0."""
        stop = stop or threading.Event()
        mono = time.monotonic
        self._time_offset = time.time() - mono()
        start = mono()
        end = start + duration if duration is not None else math.inf
        recv = self.bus.recv
        try:
            self.service(start)
            while not stop.is_set():
                now = mono()
                if now >= end:
                    break
                deadline = self.next_deadline()
                wait = min(deadline, end) - now
                if wait > 0.0:
                    try:
                        msg = recv(timeout=min(wait, 0.1))
                    except (can.CanError, OSError, ValueError):
                        self._stats.rx_errors += 1
                        stop.wait(min(wait, 0.01))
                        continue
                    if msg is not None:
                        self.handle(msg, mono())
                    continue
                self.service(now)
        finally:
            self.shutdown(mono())
        return 0

    def shutdown(self, now: float | None = None) -> None:
        """Final disengaged CRUISE_CMD and ECU_STATUS(SHUTDOWN); stop the log. Idempotent."""
        if self._shut:
            return
        self._shut = True
        controls = self.controls
        if now is None:
            now = controls._last_step if controls._last_step is not None else 0.0
        cc = controls.shutdown(now)
        if self._send_outputs(self._cmd_outputs, cc, now):
            self._stats.cmd_sent += 1
        if self._status_outputs and self._send_outputs(self._status_outputs, controls.report(), now):
            self._stats.status_sent += 1
        if self.log is not None:
            try:
                self.log.stop()
            except Exception:
                pass
