"""The closed loop on the RAV4's buses: a simulated driver and PCM, ACC_CONTROL through a lagged plant.

:func:`make_toyota_loop` gives the :class:`hil.harness.ReplayLoop` with the car's side swapped:

* **the car's frames** (:class:`hil.vehicles.toyota_rav4_tss2.carside.ToyotaVehicleSide`): WHEEL_SPEEDS, SPEED,
  STEER_TORQUE_SENSOR, PCM_CRUISE(_2), BRAKE_MODULE at their rates on the powertrain bus (panda's
  bus 0), the radar's 16 track slots at 20 Hz on the radar's own bus (bus 1): the lead in lane (when the radar sees it) among clutter (two cars in the next lanes, a
  guard-rail return, and a car beyond the lead in lane);
* **the driver** (:class:`DriverScript`, played by :class:`DriverPcm`): cruise main on from the start, engages at
  ``engage_at`` s (CRUISE_STATE 8, CRUISE_ACTIVE 1); presses gas over ``gas`` intervals (GAS_RELEASED
  0: the driver drives; cruise stays on), brakes at ``brake`` instants (BRAKE_PRESSED for
  ``brake_s``, cruise cancelled) or switches cruise off at ``cancel``; after a cancel of any kind
  (also the ECU's CANCEL_REQ) engages again ``reengage_s`` later;
* **the set speed** (PCM_CRUISE_2.SET_SPEED, km/h): 0 until cruise is first engaged, as the car
  sends it; from then ``set_speed_kph`` (kept over a cancel: the driver resumes). Default: the
  recording's top speed rounded up to the next 5 km/h, the speed a driver who drove that drive
  would set, which never caps below what the recorded car drove (so the replay's figures do not
  depend on a set speed the recording does not know);
* **the PCM**: CRUISE_STATE 7 (standstill) once stopped under cruise until ACC_CONTROL says
  RELEASE_STANDSTILL; ACC_FAULTED never;
* **the plant** (:class:`hil.plant.Plant`): while cruise is active and the driver's feet are off, the
  ego's acceleration follows ACCEL_CMD through the vehicle model's actuator (``lag_s``, default
  0.3 s, and ``dead_time_s``: the car does not take ACCEL_CMD instantly); otherwise the recorded
  human drives, as in the fs_ecu HIL.
  Without a visible target the recorded car's speed caps the command (``free_road='human'``:
  the recording is open loop, so the ego must not run ahead of where its leads were recorded).

Every frame of both buses and both directions also goes through panda's own Toyota safety code
(:class:`hil.panda_safety.LogJudge`, on the loop's clock, set up as openpilot sets it up for the
platform); its verdict is ``ReplayResult.frames['panda']`` (``available: false`` and why, where the
C cannot be built).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import can
import numpy as np

from fs_ecu.model.vehicle import ego_accel

from fs_ecu.vehicles.toyota_rav4_tss2.values import OPENDBC_PLATFORM
from hil.vehicles.toyota_rav4_tss2.carside import BUS_NAMES, RADAR_BUS, ToyotaVehicleSide

__all__ = ["DriverScript", "DriverPcm", "AccControlRx", "RadarScene", "make_toyota_loop", "default_set_speed_kph"]

KPH = 3.6


def default_set_speed_kph(ego_speed: np.ndarray) -> float:
    """The recording's top speed rounded up to the next 5 km/h (at least 5): the HIL driver's set speed."""
    top = float(np.max(ego_speed)) * KPH if np.size(ego_speed) else 0.0
    return float(min(max(5.0 * math.ceil(top / 5.0 - 1e-9), 5.0), 254.0))


@dataclass(frozen=True)
class DriverScript:
    engage_at: float = 3.0                                   # s after the start
    gas: tuple[tuple[float, float], ...] = ()                # (t0, t1) s after the start
    brake: tuple[float, ...] = ()
    cancel: tuple[float, ...] = ()
    brake_s: float = 1.0
    reengage_s: float = 3.0
    set_speed_kph: float | None = None                       # the driver's set speed; None: see default_set_speed_kph

    def __post_init__(self) -> None:
        # times are seconds after the start of the drive: a negative or NaN one would never happen
        times = [("engage_at", self.engage_at)] + [("brake", t) for t in self.brake] + \
            [("cancel", t) for t in self.cancel] + [("gas", t) for iv in self.gas for t in iv]
        for what, t in times:
            if not (math.isfinite(t) and t >= 0):
                raise ValueError(f"driver {what} time must be >= 0 s (after the start), got {t!r}")
        sp = self.set_speed_kph
        # SET_SPEED is 8 bits of whole km/h; 0 means "not set" on the car
        if sp is not None and not (1.0 <= sp <= 254.0):
            raise ValueError(f"set speed must be in [1, 254] km/h, got {sp!r}")

    def gas_at(self, t: float) -> bool:
        return any(a <= t < b for a, b in self.gas)


class _Tee(can.Listener):
    def __init__(self, *listeners: can.Listener | None) -> None:
        self.listeners = [x for x in listeners if x is not None]

    def on_message_received(self, msg: can.Message) -> None:
        for x in self.listeners:
            x.on_message_received(msg)


class DriverPcm:
    """The driver's script and the PCM's cruise state it drives: engage, brake, cancel, re-engage,
    the standstill state, the set speed PCM_CRUISE_2 reports. Times are the loop's (log) times."""

    def __init__(self, script: DriverScript, t0: float, set_kph: float, events: list[dict[str, Any]]) -> None:
        self.script, self.t0, self.set_kph, self.events = script, t0, set_kph, events
        self.engage_t = t0 + script.engage_at
        self.pcm_set_kph = 0.0      # what PCM_CRUISE_2 says: 0 until cruise is first engaged
        self.cruise_active = False
        self.cruise_state = 0
        self.brake_until = -math.inf
        self.brakes = sorted(t0 + b for b in script.brake)
        self.cancels = sorted(t0 + c for c in script.cancel)

    def gas(self, t: float) -> bool:
        return self.script.gas_at(t - self.t0)

    def braking(self, t: float) -> bool:
        return t < self.brake_until

    def step(self, t: float, v: float, accel_cmd: float, release_standstill: int) -> None:
        """The tick's driver actions and PCM state (v: the ego's speed; the rest: the last ACC_CONTROL)."""
        if t >= self.engage_t and not self.cruise_active and t >= self.brake_until:
            self.cruise_active, self.cruise_state = True, 8
            self.pcm_set_kph = self.set_kph
            self.events.append({"t": t, "event": "cruise_engaged"})
        while self.brakes and t >= self.brakes[0]:
            self.brakes.pop(0)
            self.brake_until = t + self.script.brake_s
            self.cancel(t, "driver_brake")
        while self.cancels and t >= self.cancels[0]:
            self.cancels.pop(0)
            self.cancel(t, "driver_cancel")
        if self.cruise_active:
            if v <= 0.01 and accel_cmd <= 0.0 and self.cruise_state == 8:
                self.cruise_state = 7
            elif self.cruise_state == 7 and release_standstill:
                self.cruise_state = 8

    def cancel(self, t: float, why: str) -> None:
        """Cruise off (the event when it was on); the driver engages again reengage_s after the brake."""
        if self.cruise_active:
            self.events.append({"t": t, "event": why})
        self.cruise_active, self.cruise_state = False, 0
        self.engage_t = max(t, self.brake_until) + self.script.reengage_s

    def signals(self, name: str, t: float, kph: float) -> dict[str, Any]:
        """The signals of the car's frame `name` at t (kph: the ego's speed)."""
        if name == "WHEEL_SPEEDS":
            return dict.fromkeys(("WHEEL_SPEED_FR", "WHEEL_SPEED_FL", "WHEEL_SPEED_RR", "WHEEL_SPEED_RL"), kph)
        if name == "SPEED":
            return {"SPEED": kph}
        if name == "PCM_CRUISE":
            return {"CRUISE_ACTIVE": int(self.cruise_active), "GAS_RELEASED": int(not self.gas(t)),
                    "CRUISE_STATE": self.cruise_state}
        if name == "PCM_CRUISE_2":
            return {"MAIN_ON": 1, "ACC_FAULTED": 0, "SET_SPEED": self.pcm_set_kph}
        if name == "BRAKE_MODULE":
            return {"BRAKE_PRESSED": int(self.braking(t))}
        return {"STEER_ANGLE_INITIALIZING": 0}   # STEER_TORQUE_SENSOR: hands off, angle initialised


class AccControlRx:
    """ACC_CONTROL as the car hears it: the last command and requests, and the frames' timing."""

    def __init__(self) -> None:
        self.accel_cmd = 0.0
        self.cancel_req = 0
        self.release_standstill = 1
        self.frames = 0
        self.nonzero = 0
        self.first_t: float | None = None
        self.last_t: float | None = None
        self.max_gap = 0.0

    def receive(self, t: float, sig: dict[str, Any]) -> bool:
        """Take one frame (t: the ECU's clock in real time, the tick's in lockstep); True on a new CANCEL_REQ."""
        self.frames += 1
        if self.last_t is not None and t - self.last_t > self.max_gap:
            self.max_gap = t - self.last_t
        if self.first_t is None:
            self.first_t = t
        self.last_t = t
        self.accel_cmd = sig["ACCEL_CMD"]
        if self.accel_cmd != 0.0:
            self.nonzero += 1
        self.release_standstill = int(sig["RELEASE_STANDSTILL"])
        rising = sig["CANCEL_REQ"] >= 0.5 and not self.cancel_req
        self.cancel_req = int(sig["CANCEL_REQ"])
        return bool(rising)

    def report(self) -> dict[str, Any]:
        """Frames, largest gap and rate (ReplayResult.frames['acc_control'])."""
        span = (self.last_t or 0.0) - (self.first_t or 0.0)
        return {"frames": self.frames, "max_gap_ms": round(self.max_gap * 1e3, 3),
                "rate_hz": round((self.frames - 1) / span, 3) if span > 0 else None}


class RadarScene:
    """The radar's 16 slots' content: the lead in lane (when seen) among seeded clutter."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng([seed, 7])
        self.clutter = [(35.0, 3.6, -2.0), (60.0, -3.7, 1.0), (18.0, 5.5, 0.0)]   # (dist, lat, rel) seeds

    def tracks(self, visible: bool, gap: float, rel: float) -> list[tuple[float, float, float]]:
        """(dist, lat, rel) per track: two cars in the next lanes, a guard-rail return, then the lead
        and a car beyond it in lane when the lead is visible."""
        rng = self.rng
        out = []
        for i, (d, lat, r) in enumerate(self.clutter):
            d = d + r * 0.05 + float(rng.normal(0.0, 0.05))
            if d < 5.0 or d > 150.0:
                d = 80.0 if d < 5.0 else 10.0
            self.clutter[i] = (d, lat, r)
            out.append((round(d, 2), lat + float(rng.normal(0.0, 0.05)), r))
        if visible:
            out.insert(0, (gap, float(rng.normal(0.0, 0.1)), rel))
            out.append((gap + 25.0, 0.3, rel))   # a car beyond the lead, in lane
        return out


def _panda_judge(clock: Any) -> tuple[Any, str | None]:
    """panda's own Toyota safety code on the loop's frames (hil.panda_safety), or why it cannot run here."""
    from hil.panda_safety import LogJudge, PandaSafety, PandaSafetyUnavailable
    try:
        return LogJudge(PandaSafety.for_platform(OPENDBC_PLATFORM), clock=clock), None
    except PandaSafetyUnavailable as exc:
        return None, str(exc)


def _panda_report(judge: Any, note: str | None, t_end: float) -> dict[str, Any]:
    """panda's figures of the run: blocked TX, invalid RX, RX checks, relay, controls allowed."""
    if judge is None:
        return {"available": False, "note": note}
    v = judge.finish(t_end).as_dict()
    return {"available": True, **v}


def _car_accel(pcm: DriverPcm, acc: AccControlRx, cap_free: bool, visible: bool, driver: float, plant: Any) -> float:
    """The ego's acceleration under cruise: ACCEL_CMD (0 at standstill), capped by the recorded
    driver's on an open-loop free road (free_road='human', as in the fs_ecu HIL; it only lowers)."""
    a = 0.0 if pcm.cruise_state == 7 else acc.accel_cmd
    if cap_free and not visible:
        cap = ego_accel(driver, plant.v, plant.params)
        if cap < a:
            a = cap
    return a


def _setup_record(script: DriverScript, set_kph: float, plant: Any) -> dict[str, Any]:
    """What ReplayResult.setup says of the car: its lag and the driver's script."""
    return {"vehicle": "toyota_rav4_tss2", "lag_s": plant.actuator.tau_a if plant.actuator else 0.0,
            "driver": {"engage_at": script.engage_at, "gas": list(script.gas), "brake": list(script.brake),
                       "cancel": list(script.cancel), "set_speed_kph": set_kph}}


def make_toyota_loop(base: type) -> type:
    """The ReplayLoop subclass for the RAV4 (a factory: hil.harness imports this module lazily)."""

    class _Loop(base):
        plant: Any          # the base loop's plant, replaced below by the lagged one
        def __init__(self, drive: Any, setup: Any, opt: Any, lead: Any, bus: can.BusABC, node: Any,
                     periods: tuple[int, int], logger: can.Listener | None, label: str, *,
                     radar_bus: can.BusABC | None = None) -> None:
            super().__init__(drive, setup, opt, lead, bus, node, periods, logger, label)
            self._t = 0.0
            self.panda, self.panda_note = _panda_judge(lambda: self._t)   # one timebase: the loop's
            self.side = ToyotaVehicleSide(bus, radar_bus=radar_bus, log=_Tee(logger, self.panda),
                                          on_tx_error=self._tx_error)
            self.script: DriverScript = opt.driver or DriverScript()
            self.t0 = float(self.ticks_t[0])
            sp = self.script.set_speed_kph
            self.set_kph = default_set_speed_kph(drive.ego_speed) if sp is None else float(round(sp))
            self.pcm = DriverPcm(self.script, self.t0, self.set_kph, self.events)
            self.acc = AccControlRx()
            self.radar = RadarScene(opt.seed)
            self.node_controls = node.controls if node is not None else None

        def send_sensors(self, k: int, t: float, v: float, visible: bool, gap: float) -> bool:
            """The driver's and PCM's tick, then the car's frames due and the radar's tracks."""
            self._t = t
            pcm, side = self.pcm, self.side
            pcm.step(t, v, self.acc.accel_cmd, self.acc.release_standstill)
            kph = v * KPH
            due = False
            for name in side.due(t):
                due = True
                side.send(name, pcm.signals(name, t, kph), t)
            if side.radar_due(t):
                due = True
                side.send_tracks(self.radar.tracks(visible, gap, self.spd_l[k] - v if visible else 0.0), t)
            return due

        def drain_commands(self, t: float) -> None:
            """Every ACC_CONTROL on the bus (an ECU's CANCEL_REQ cancels cruise), then the core's last cycle."""
            recv = self.side.recv
            while (got := recv()) is not None:
                name, sig = got
                if name == "ACC_CONTROL" and self.acc.receive(t, sig):
                    self.events.append({"t": t, "event": "cancel_req"})
                    self.pcm.cancel(t, "ecu_cancel")
            c = self.node_controls
            if c is not None:
                last = c.last
                self.guard_state, self.ecu_state = int(last.guard_state), int(last.state)
                self.fault, self.region, self.guard_value = last.faults, last.region, last.guard_value
                self.v_cmd = last.speed_cmd

        def drive(self, k: int, x: float, visible: bool) -> None:
            """Cruise with the driver's feet off: ACCEL_CMD through the lagged plant; else the recorded driver."""
            t = self.t0 + k * self.dt
            pcm = self.pcm
            driver = max(self.hv_l[k] + (self.hx_l[k] - x) * self.inv_sync, 0.0)
            if pcm.cruise_active and not (pcm.gas(t) or pcm.braking(t)):
                self.engaged = 1
                self.ever_engaged = True
                a = _car_accel(pcm, self.acc, self.cap_free, visible, driver, self.plant)
                self.plant.command_accel(a)
                self.v_applied = a
            else:
                self.engaged = 0
                self.plant.command(driver, by_driver=True)

        def _result(self, wall: float, sim_s: float) -> Any:
            res = super()._result(wall, sim_s)
            res.frames["panda"] = _panda_report(self.panda, self.panda_note, self.t0 + sim_s)
            res.frames["panda"].update(nonzero_accel_frames=self.acc.nonzero,   # ACC_CONTROL with ACCEL_CMD != 0
                                       t_first=self.t0)                       # the log time of the drive's start
            res.frames["buses"] = {str(n): name for n, name in BUS_NAMES.items()
                                   if n != RADAR_BUS or self.side.radar_bus_no == RADAR_BUS}
            res.frames["acc_control"] = self.acc.report()
            res.setup.update(_setup_record(self.script, self.set_kph, self.plant))
            if self.node is not None:
                itf = self.node.interface
                res.ecu_stats["toyota"] = {"zero_reasons": dict(itf.accel.zero_reasons),
                                           "faults": dict(itf.accel.faults), "cancels": itf.accel.cancels}
            return res

    return _Loop
