"""A re-implementation of panda's Toyota safety rules (opendbc ``safety/modes/toyota.h``), for tests.

What a panda in Toyota safety mode (openpilot longitudinal, no LTA, no SecOC, no alt-brake)
would do with the frames of a run, fed in bus order (:meth:`PandaToyota.on_message_received`,
so it also works as a python-can Listener):

* RX (car -> panda, bus 0): 0x0AA WHEEL_SPEEDS 83 Hz (no checksum; sets vehicle_moving),
  0x260 STEER_TORQUE_SENSOR 50 Hz (checksum), 0x1D2 PCM_CRUISE 33 Hz (checksum; CRUISE_ACTIVE
  bit 5, GAS_RELEASED bit 4), 0x226 BRAKE_MODULE 40 Hz (no checksum; BRAKE_PRESSED bit 37).
  A frame with a bad checksum, or a check that lags (no frame for max(10 periods, 1 s)) is an
  RX fault and clears controls_allowed.
* controls_allowed: set on the rising edge of CRUISE_ACTIVE, cleared when it is 0, on a brake
  press (rising edge, or while moving) and on any RX fault.
* TX (ECU -> car): only the whitelisted IDs at their lengths; ACC_CONTROL's ACCEL_CMD must be in
  [-3.5, 2.0] m/s^2 while controls are allowed and gas was not pressed, exactly 0 otherwise;
  STEERING_LKA with no steering request must carry torque 0 (we never steer).

Every blocked frame and every RX fault is counted by reason; a clean run has 0 of both.
"""

from __future__ import annotations

from collections import Counter
from typing import Any, Callable

import can

from fs_ecu.vehicles.toyota_rav4_tss2.checksum import checksum_ok

__all__ = ["PandaToyota", "TX_WHITELIST", "RX_CHECKS"]

#: (id -> length) openpilot-longitudinal Toyota TX messages on bus 0 that we may send
TX_WHITELIST = {0x343: 8, 0x2E4: 5, 0x412: 8, 0x191: 8, 0x1D2: 8}
#: id -> (frequency Hz, checksum checked)
RX_CHECKS = {0x0AA: (83.0, False), 0x260: (50.0, True), 0x1D2: (33.0, True), 0x226: (40.0, False)}
_OUR_TX = frozenset({0x343, 0x2E4, 0x412, 0x191})
MAX_MISSED_MSGS = 10
ACCEL_MIN_MM, ACCEL_MAX_MM = -3500, 2000


def _signed16(hi: int, lo: int) -> int:
    v = (hi << 8) | lo
    return v - 0x10000 if v & 0x8000 else v


class PandaToyota(can.Listener):
    """Frames in bus order -> panda's verdicts; `blocked` and `rx_faults` count by reason."""

    def __init__(self, clock: Callable[[], float] | None = None) -> None:
        # `clock`: the time of a frame, when its timestamp is another process's clock (an external
        # ECU stamps its frames with its own wall clock, the HIL's car with the simulated one)
        self._clock = clock
        self.controls_allowed = False
        self.cruise_engaged_prev = False
        self.gas_pressed = False
        self.gas_pressed_prev = False
        self.brake_pressed_prev = False
        self.vehicle_moving = False
        self.last_rx: dict[int, float] = {}
        self.blocked: Counter = Counter()
        self.rx_faults: Counter = Counter()
        self.tx_frames = 0
        self.rx_frames = 0
        self.nonzero_accel_frames = 0

    # --------------------------------------------------------------- the feed
    def on_message_received(self, msg: can.Message) -> None:
        """A frame of a log, direction by ID: ours (0x343, 0x2E4, 0x412, 0x191) are TX, the rest RX."""
        if msg.arbitration_id in _OUR_TX:
            self.tx(msg)
        else:
            self.rx(msg)

    def rx(self, msg: can.Message) -> None:
        fid, d = msg.arbitration_id, msg.data
        t = self._clock() if self._clock is not None else float(msg.timestamp)
        self.rx_frames += 1
        check = RX_CHECKS.get(fid)
        if check is None:
            return
        if len(d) != 8:
            self._rx_fault(f"0x{fid:03X} length")
            return
        if check[1] and not checksum_ok(fid, d):
            self._rx_fault(f"0x{fid:03X} checksum")
            return
        self._lag_check(t)
        self.last_rx[fid] = t
        self.gas_pressed_prev = self.gas_pressed
        if fid == 0x1D2:
            cruise = bool(d[0] & 0x20)
            self.gas_pressed = not (d[0] & 0x10)
            if cruise and not self.cruise_engaged_prev:
                self.controls_allowed = True
            if not cruise:
                self.controls_allowed = False
            self.cruise_engaged_prev = cruise
        elif fid == 0x226:
            brake = bool(d[4] & 0x20)
            if brake and (not self.brake_pressed_prev or self.vehicle_moving):
                self.controls_allowed = False
            self.brake_pressed_prev = brake
        elif fid == 0x0AA:
            speed = sum(((d[i] << 8) | d[i + 1]) - 6767 for i in range(0, 8, 2))
            self.vehicle_moving = speed != 0

    def tx(self, msg: can.Message) -> bool:
        """True if panda would send it on; counts the reason otherwise."""
        fid, d = msg.arbitration_id, msg.data
        self.tx_frames += 1
        self._lag_check(self._clock() if self._clock is not None else float(msg.timestamp))
        reason = None
        if TX_WHITELIST.get(fid) != len(d) or msg.is_extended_id:
            reason = f"0x{fid:03X} not whitelisted"
        elif fid == 0x343:
            accel = _signed16(d[0], d[1])
            allowed = self.controls_allowed and not self.gas_pressed_prev
            valid = allowed and ACCEL_MIN_MM <= accel <= ACCEL_MAX_MM
            if accel != 0:
                self.nonzero_accel_frames += 1
            if not (valid or accel == 0):
                reason = "accel_while_not_allowed" if not allowed else "accel_out_of_range"
        elif fid == 0x2E4:
            if (d[0] & 0x01) or _signed16(d[1], d[2]) != 0:
                reason = "steer_request"
        if reason is not None:
            self.blocked[reason] += 1
            return False
        return True

    # ------------------------------------------------------------------ checks
    def _rx_fault(self, reason: str) -> None:
        self.rx_faults[reason] += 1
        self.controls_allowed = False

    def _lag_check(self, t: float) -> None:
        for fid, (hz, _cs) in RX_CHECKS.items():
            last = self.last_rx.get(fid)
            if last is not None and t - last > max(MAX_MISSED_MSGS / hz, 1.0):
                self._rx_fault(f"0x{fid:03X} lagging")
                self.last_rx[fid] = t   # count a dropout once, not per frame

    def finish(self, t: float) -> None:
        """The end of the run at `t`: every check must have been seen and not lag."""
        for fid in RX_CHECKS:
            if fid not in self.last_rx:
                self._rx_fault(f"0x{fid:03X} never seen")
        self._lag_check(t)

    def report(self) -> dict[str, Any]:
        return {"tx_frames": self.tx_frames, "rx_frames": self.rx_frames, "blocked": dict(self.blocked),
                "blocked_total": int(sum(self.blocked.values())), "rx_faults": dict(self.rx_faults),
                "rx_faults_total": int(sum(self.rx_faults.values())),
                "nonzero_accel_frames": self.nonzero_accel_frames}
