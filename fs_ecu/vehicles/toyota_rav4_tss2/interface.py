"""The Toyota RAV4 TSS2 behind a comma.ai panda in Toyota safety mode: the study's car.

In: SPEED (0x0B4), WHEEL_SPEEDS (0x0AA), PCM_CRUISE (0x1D2), PCM_CRUISE_2 (0x1D3),
BRAKE_MODULE (0x226), STEER_TORQUE_SENSOR (0x260, one of panda's RX checks) and the radar's
TRACK_A_0..15 (0x180-0x18F, on the radar's own bus), checked and held by
:class:`fs_ecu.vehicles.toyota_rav4_tss2.carstate.ToyotaReceiver`. Out: ACC_CONTROL (0x343) every command
cycle (33.3 Hz, as openpilot), its content decided by :class:`ToyotaAccel`; STEERING_LKA
(0x2E4, 100 Hz, no steering request, rolling counter), STEERING_LTA (0x191, 50 Hz, no request) and
LKAS_HUD (0x412, 5 Hz): openpilot's frames and rates (docs/toyota_rav4.md), which the camera
no longer sends once the harness cuts it off: without them the car raises an LKAS fault.
Layouts are opendbc 0.3.1's (:mod:`fs_ecu.can.opendbc_dbc`); nothing here knows a bit position.

The core sees a CarState like any vehicle's: ego = SPEED (fresh only with WHEEL_SPEEDS fresh
and plausible), radar = every track slot fresh and none invalid, the lead by the log decoder's
selector. The car's own states (cruise, pedals, ACC fault) gate the actuation here, not in the
core: the core may be engaged while the driver has not handed over, and then ACCEL_CMD is 0.
The driver's set speed (PCM_CRUISE_2.SET_SPEED, while cruise is engaged) goes to the core as
``CarState.set_speed``, which caps the speed command (:meth:`ToyotaReceiver.set_speed_cap`).
"""

from __future__ import annotations

import math
from typing import Any

import can

from fs_ecu.can.codec import CodecStats
from fs_ecu.ecu.accel_estimate import SpeedSlope
from fs_ecu.ecu.interface import CarControl, CarState, Output, VehicleInterface
from fs_ecu.ecu.states import EcuState, Inhibit
from fs_ecu.model.config import ConfigError, EcuConfig
from fs_ecu.vehicles import Vehicle
from fs_ecu.vehicles.toyota_rav4_tss2.carcontroller import PANDA_ACCEL_MIN, AccelLimits, ToyotaAccel
from fs_ecu.vehicles.toyota_rav4_tss2.carstate import ToyotaReceiver
from fs_ecu.vehicles.toyota_rav4_tss2.txchannel import ToyotaTxChannel
from fs_ecu.can.opendbc_dbc import load_opendbc
from fs_ecu.vehicles.toyota_rav4_tss2.values import (ACC, CMD_PERIOD_S, DEFAULT_PROFILE, HUD, HUD_PERIOD_S,
                                                     HUD_SIGNALS, KPH, LKA, LKA_PERIOD_S, LKA_SIGNALS,
                                                     LOW_SPEED_LEAD_MPS, LTA, LTA_PERIOD_S, LTA_SIGNALS, PT_DBC)

__all__ = ["ToyotaRav4Tss2Interface", "VEHICLE", "ACC", "LKA", "HUD", "LKA_PERIOD_S", "HUD_PERIOD_S"]

_FAIL_SAFE, _ACTIVE = EcuState.FAIL_SAFE, EcuState.ACTIVE
#: the core's reasons for not engaging that no amount of settling clears by itself
_CANNOT_ENGAGE = frozenset({Inhibit.OUTSIDE_SAFE_SET, Inhibit.UNVERIFIED, Inhibit.NO_TABLE, Inhibit.INPUTS,
                            Inhibit.SHUTDOWN})


class ToyotaRav4Tss2Interface(VehicleInterface):
    """RAV4 TSS2 frames <-> CarState / CarControl (panda Toyota safety mode on the car side)."""

    name = "toyota_rav4_tss2"

    def __init__(self, config: EcuConfig) -> None:
        period = 1.0 / config.ecu.cmd_rate_hz
        if abs(period - CMD_PERIOD_S) > 0.05 * CMD_PERIOD_S:
            raise ConfigError(config.source, "ecu.cmd_rate_hz",
                              f"ACC_CONTROL goes every 30 ms on this car (33.3 Hz), got {config.ecu.cmd_rate_hz:g} Hz")
        try:
            self.accel = ToyotaAccel(AccelLimits(config.vehicle.u_min, config.vehicle.u_max))
        except ValueError as exc:   # name the bound that is out (u_min first; the profile has u_min < 0)
            key = "vehicle.u_min" if config.vehicle.u_min < PANDA_ACCEL_MIN else "vehicle.u_max"
            raise ConfigError(config.source, key, str(exc)) from None
        self.rx = ToyotaReceiver(config)
        db = self.rx.db
        # the transmitted layouts from the powertrain DBC alone: in the merged one the radar's
        # TRACK_B_1 takes 0x191 (another bus, the same ID as STEERING_LTA)
        pt = load_opendbc(PT_DBC)
        self._acc, self._lka, self._lta, self._hud = (ToyotaTxChannel(pt.get_message_by_name(n))
                                                      for n in (ACC, LKA, LTA, HUD))
        self.outputs = (
            Output(self._acc, self.command_signals, "command"),   # type: ignore[arg-type]  # ToyotaTxChannel has TxChannel's interface, not its class
            Output(self._lka, lambda _cc: LKA_SIGNALS, LKA_PERIOD_S),   # type: ignore[arg-type]  # ToyotaTxChannel has TxChannel's interface, not its class
            Output(self._lta, lambda _cc: LTA_SIGNALS, LTA_PERIOD_S),   # type: ignore[arg-type]  # ToyotaTxChannel has TxChannel's interface, not its class
            Output(self._hud, self.hud_signals, HUD_PERIOD_S),   # type: ignore[arg-type]  # ToyotaTxChannel has TxChannel's interface, not its class
        )
        #: every ID of the radar's bus (its tracks): taken from that bus only (fs_ecu.can.merged_bus)
        self.radar_ids = frozenset(m.frame_id for m in db.messages if m.name.startswith(("TRACK_A_", "TRACK_B_")))
        self._stats = self.rx.stats
        self.receive = self.rx.receive   # type: ignore[method-assign]  # bound once: it runs per frame
        self._now = 0.0
        self._last_cmd: float | None = None
        self._lead_valid = False
        # the measured acceleration: SPEED's slope (0.01 km/h resolution; ACCEL_X carries grade and bias)
        self._accel_est = SpeedSlope()

    # ------------------------------------------------------------- receive
    @property
    def stats(self) -> CodecStats:
        return self._stats

    @property
    def codec(self) -> ToyotaReceiver:
        """The receive side (``.stats``, ``.db``), under the name the node and the HIL use for it."""
        return self.rx

    @property
    def rx_ids(self) -> tuple[int, ...]:
        return tuple(self.rx.layouts)

    def receive(self, msg: can.Message, now: float) -> bool | None:
        return self.rx.receive(msg, now)

    def car_state(self, now: float) -> CarState:
        rx = self.rx
        self._now = now
        pt_fresh, pt_valid = rx.powertrain_ok(now)
        radar_fresh, radar_valid = rx.radar_ok(now)
        speed, wheels = rx.by_name["SPEED"], rx.by_name["WHEEL_SPEEDS"]
        ego_fresh = speed.fresh(now) and wheels.fresh(now)
        ego_valid = not speed.invalid and not wheels.invalid
        self._inputs_ok = pt_fresh and pt_valid and radar_fresh and radar_valid
        if rx.panda_checked_rejects != self._checked_rejects:   # panda latched it: so does the fault
            self._checked_rejects = rx.panda_checked_rejects
            self._inputs_ok = self._checked_ok = False
        lead_valid, gap, rel = rx.select_lead(now) if radar_fresh else (False, math.inf, 0.0)
        self._lead_valid = lead_valid
        ego = rx.speed_kph * KPH
        # a stale PCM_CRUISE is a fault (inputs, below: it cancels), not a driver's disengagement
        self.accel.observe(rx.cruise_active, rx.brake_pressed, ego > 0.0)
        t_speed = speed.last_valid_t
        accel = self._accel_est.update(t_speed, ego) if t_speed is not None else None
        return CarState(ego, lead_valid, gap, rel, ego_fresh, ego_valid, radar_fresh, radar_valid, rx.rejected,
                        rx.main_on, rx.cruise_active, not rx.gas_released, rx.brake_pressed, rx.set_speed_cap(),
                        accel)

    # ------------------------------------------------------------ transmit
    def fault_reason(self, cc: CarControl) -> str | None:
        """Why the driver's hand-over must be cancelled now (None: no fault).

        "cannot_engage": the driver engaged cruise but the core will not engage from here (outside
        the safe set, off the grid, no table). ACCEL_CMD 0 under an engaged PCM is not the driver
        driving: it asks for zero acceleration, i.e. holding the speed, which behind a braking lead
        is worse than either policy (HIL: engaging cruise 1.2 m behind a braking lead collided so).
        Cancelling hands the car back to the driver. Settling (every condition holds, counting the
        re-engage cycles: 0.5 s inside the safe set with the hysteresis) is not cancelled.
        """
        if not self._inputs_ok or not self._checked_ok:
            self._checked_ok = True
            return "inputs"
        if self.rx.acc_faulted:
            return "acc_faulted"
        if cc.state is _FAIL_SAFE:
            return "fail_safe"
        if cc.state is not _ACTIVE and cc.inhibit in _CANNOT_ENGAGE:
            return "cannot_engage"
        return None

    def command_signals(self, cc: CarControl) -> dict[str, Any]:
        """ACC_CONTROL for this command cycle (see :mod:`fs_ecu.vehicles.toyota_rav4_tss2.carcontroller`)."""
        now, rx = self._now, self.rx
        dt = 0.0 if self._last_cmd is None else now - self._last_cmd
        self._last_cmd = now
        a, permit, release, cancel = self.accel.command(
            cc, now, dt, cruise_state=rx.cruise_state, gas_released=rx.gas_released, brake_pressed=rx.brake_pressed,
            acc_faulted=rx.acc_faulted, inputs_ok=self._inputs_ok, fault_reason=self.fault_reason(cc))
        if cancel:
            self._beep = True
        # MINI_CAR: a lead, or below 12 m/s always (openpilot: "so ACC can be engaged" at low speed)
        lead = self._lead_valid or rx.speed_kph * KPH < LOW_SPEED_LEAD_MPS
        return {"ACCEL_CMD": a, "PERMIT_BRAKING": permit, "RELEASE_STANDSTILL": release, "CANCEL_REQ": cancel,
                "ACC_TYPE": 1, "ALLOW_LONG_PRESS": 1, "MINI_CAR": 1 if lead else 0, "DISTANCE": 0}

    def hud_signals(self, cc: CarControl) -> dict[str, Any]:
        """LKAS_HUD: openpilot's static values, BARRIERS while the driver's hand-over holds (panda's
        controls_allowed, mirrored: openpilot's "enabled", which a gas press does not end), TWO_BEEPS
        if we cancelled the PCM's cruise since the last LKAS_HUD (a forced cancel makes the car's
        fault sound; the two beeps are the good one)."""
        beep, self._beep = self._beep or self.accel.cancelling, False
        return {**HUD_SIGNALS, "BARRIERS": 1 if self.accel.allowed else 0, "TWO_BEEPS": 1 if beep else 0}

    _inputs_ok = False
    _beep = False                 # a CANCEL_REQ went out since the last LKAS_HUD
    _checked_rejects = 0
    _checked_ok = True    # False: a frame of panda's RX checks was rejected since the last command cycle


VEHICLE = Vehicle(ToyotaRav4Tss2Interface.name, ToyotaRav4Tss2Interface, DEFAULT_PROFILE, radar_bus=True,
                  summary="ACC_CONTROL through a panda in Toyota safety mode (docs/toyota_rav4.md); needs opendbc")
