"""EcuNode: the thin bus shell around :class:`fs_ecu.ecu.core.EcuCore`.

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
never left must not look like a lost frame to the receiver). The node
transmits only CRUISE_CMD and ECU_STATUS.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import can

from fs_ecu.can.codec import EncodeError, FsCodec
from fs_ecu.model.config import EcuConfig
from fs_ecu.ecu.core import EcuCore, Fault
from fs_ecu.ecu.guard import FROM_CONFIG
from fs_ecu.can.packer import FramePacker
from fs_ecu.model.table import SafetyTable

__all__ = ["EcuNode", "NodeStats", "rx_filters", "CMD", "STATUS"]

CMD = "CRUISE_CMD"
STATUS = "ECU_STATUS"
_EPS = 1e-9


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


def rx_filters(codec: FsCodec | None = None) -> list[dict[str, Any]]:
    """python-can ``can_filters`` for the ECU's input IDs (standard frames only)."""
    codec = codec or FsCodec()
    return [{"can_id": fid, "can_mask": 0x7FF, "extended": False} for fid in codec.rx_specs]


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
    """ECU on a python-can bus: receive, step the core, transmit on schedule."""

    def __init__(self, bus: can.BusABC, config: EcuConfig, table: SafetyTable | None = None, *,
                 allow_unverified: bool = False, log: can.Listener | None = None,
                 late_tolerance: float = 0.1, fallback_table: SafetyTable | str | None = FROM_CONFIG) -> None:
        self.bus = bus
        self.config = config
        self.log = log
        self.codec = FsCodec()
        self._core = EcuCore(config, table, allow_unverified=allow_unverified, fallback_table=fallback_table)
        smax = self.codec.tx_specs[CMD].msg.get_signal_by_name("SPEED_CMD").maximum
        if self._core.r > smax:
            raise ValueError(f"controller.r = {self._core.r} m/s exceeds the CRUISE_CMD.SPEED_CMD range (<= {smax})")
        self._rx_names = {fid: spec.name for fid, spec in self.codec.rx_specs.items()}
        self._tx_ids = {name: spec.frame_id for name, spec in self.codec.tx_specs.items()}
        self._tx_counter = {name: 0 for name in self._tx_ids}
        self._packers = {name: FramePacker(spec.msg) for name, spec in self.codec.tx_specs.items()}
        self._cmd = _Schedule(1.0 / config.ecu.cmd_rate_hz)
        self._status = _Schedule(1.0 / config.ecu.status_rate_hz)
        self.late_tolerance = float(late_tolerance)
        self._stats = NodeStats(codec=self.codec.stats, core=self._core.stats)
        self._shut = False
        self._time_offset = 0.0  # added to `now` for frame timestamps (run(): wall-clock epoch)
        self._log_dirty = False  # frames written to the log since its last flush
        self._fault_window = 0   # core fault bits of the command cycles since the last ECU_STATUS went out

    # ------------------------------------------------------------ properties
    @property
    def core(self) -> EcuCore:
        return self._core

    @property
    def stats(self) -> NodeStats:
        return self._stats

    @property
    def rx_ids(self) -> tuple[int, ...]:
        return tuple(self._rx_names)

    def can_filters(self) -> list[dict[str, Any]]:
        """Receive filters for our two input IDs (kernel-side on SocketCAN)."""
        return rx_filters(self.codec)

    def next_deadline(self) -> float:
        """The next time a frame is due (inf before the first service)."""
        return min(self._cmd.next, self._status.next)

    # -------------------------------------------------------------- receive
    def handle(self, msg: can.Message, now: float) -> None:
        """Process one received frame at time `now`."""
        fid = getattr(msg, "arbitration_id", None)
        name = self._rx_names.get(fid)  # type: ignore[arg-type]
        core = self._core
        if name is not None and not core.is_fresh(name, now):
            self.codec.reset_counter(fid)  # after staleness the next frame re-syncs
        res = self.codec.receive(msg)
        if res is not None:
            core.feed(res[0], res[1], now)
        elif name is not None:
            core.reject(name, now)
        if self.log is not None:
            self._log(msg, now, True)

    def _log(self, msg: can.Message, now: float, is_rx: bool) -> None:
        # Log frames stamped with the node's own time so RX and TX share one timebase.
        try:
            self.log.on_message_received(can.Message(  # type: ignore[union-attr]
                timestamp=now + self._time_offset, arbitration_id=msg.arbitration_id,
                is_extended_id=msg.is_extended_id, is_remote_frame=msg.is_remote_frame,
                is_error_frame=msg.is_error_frame, is_fd=msg.is_fd, dlc=msg.dlc,
                data=msg.data, channel=msg.channel, is_rx=is_rx, check=False,
            ))
            self._log_dirty = True
        except Exception:  # a failing log must not stop the ECU, but it must be visible on the bus
            self._stats.log_errors += 1
            self._fault_window |= Fault.LOG_ERROR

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
                self._fault_window |= Fault.LOG_ERROR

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
    def _send(self, name: str, signals: dict[str, float], now: float) -> bool:
        # The alive counter advances only when a frame actually left: a frame that
        # failed to send never reached the bus, so the receiver must not see a jump.
        counter = self._tx_counter[name]
        try:
            data = self._packers[name].pack(signals, counter)
        except EncodeError as exc:  # cannot happen for the core's outputs; never crash if it does
            self._stats.encode_errors += 1
            if len(self._stats.tx_error_log) < 10:
                self._stats.tx_error_log.append(f"{name}: {exc}")
            self._core.note_tx_error()
            return False
        msg = can.Message(timestamp=now + self._time_offset, arbitration_id=self._tx_ids[name],
                          data=data, is_extended_id=False, check=False)
        try:
            self.bus.send(msg)
        except (can.CanError, OSError) as exc:
            st = self._stats
            st.tx_errors += 1
            if len(st.tx_error_log) < 10:
                st.tx_error_log.append(f"{name}: {exc}")
            self._core.note_tx_error()
            return False
        self._tx_counter[name] = (counter + 1) & 0x0F
        self.codec.stats.sent[name] += 1
        if self.log is not None:
            self._log(msg, now, False)
        return True

    def _due(self, sched: _Schedule, now: float) -> bool:
        if now + _EPS < sched.next:
            return False
        lateness = now - sched.next
        period = sched.period
        if lateness > self.late_tolerance * period:
            self._stats.late_cycles += 1
            self._core.note_late_cycle()
        if lateness > self._stats.max_lateness_s:
            self._stats.max_lateness_s = lateness
        # advance to the first slot strictly after now; whole missed slots are skipped
        k_now = int((now + _EPS - sched.t0) / period)  # type: ignore[operator]
        skipped = k_now - sched.k
        if skipped > 0:
            self._stats.skipped_cycles += skipped
        sched.k = max(k_now, sched.k) + 1
        sched.next = sched.t0 + sched.k * period  # type: ignore[operator]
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
        self.drain(now)
        if self._due(self._cmd, now):
            out = self._core.step(now)
            self._fault_window |= self._core.faults
            if self._send(CMD, out.command, now):
                self._stats.cmd_sent += 1
        if self._due(self._status, now):
            # FAULT carries every fault of the command cycles since the last ECU_STATUS, also one
            # that has cleared again (ECU_STATUS is slower than CRUISE_CMD: 10 vs 20..100 Hz)
            status = self._core.status()
            status["FAULT"] = int(status["FAULT"]) | self._fault_window
            if self._send(STATUS, status, now):
                self._stats.status_sent += 1
                self._core.clear_latched()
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
        if now is None:
            now = self._core._last_step if self._core._last_step is not None else 0.0
        out = self._core.shutdown(now)
        if self._send(CMD, out.command, now):
            self._stats.cmd_sent += 1
        if self._send(STATUS, self._core.status(), now):
            self._stats.status_sent += 1
        if self.log is not None:
            try:
                self.log.stop()
            except Exception:
                pass
