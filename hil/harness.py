"""The closed loop: recorded lead -> emulated sensors -> CAN -> ECU -> CAN -> plant.

The ECU is the real, unchanged :class:`fs_ecu.ecu.node.EcuNode`; the harness only
plays the vehicle side of the bus (RADAR_LEAD and EGO_SPEED out, CRUISE_CMD
and ECU_STATUS in).

Modes
-----
* **lockstep** (default): a simulated clock of integer ticks (``dt``, 10 ms).
  Each tick: the sensor frames due are encoded and sent, the ECU is serviced
  at the tick's time (``EcuNode.service(now)``), the harness drains the
  commands, then the plant steps. Nothing reads the wall clock and the noise
  generator is seeded, so the same inputs give bit-identical traces.
* **real time**: the same tick loop paced by the wall clock; the ECU runs its
  own real-time loop (``EcuNode.run``) in a thread, or is a separate process
  (``fs-ecu run``) on any python-can interface.

Buses: python-can ``virtual`` in-process by default (a private channel name
per run); any python-can interface with the ECU as a separate process.

While the ECU is not engaged (INIT, FAIL_SAFE) the driver has authority, as
the DBC says: the recorded driver drives (``disengaged='driver'``: its speed,
pulled to its position), or the vehicle follows the fail-safe ramp of
SPEED_CMD (``'ramp'``). Open-loop recordings (see docs/hil.md): without a radar target the vehicle is
capped to drive where the recorded car drove (``free_road='human'``; the cap
only ever lowers SPEED_CMD), and a recorded target that enters where our ego
already is (at or behind its bumper, or with no room to cut in) is deferred
until it has that room (``acquire='defer'``); both are counted.

Frame accounting: every frame one side sent is either accepted or counted as
rejected by the other side's codec; ``frames['lost']`` is what is left and
must be 0 in-process. With an external ECU its own counts are not visible;
frames lost on the way to the harness show as counter jumps (rejected
``counter``).
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Callable

import can
import numpy as np

from fs_ecu.model.config import EcuConfig, load_config
from fs_ecu.ecu.guard import load_guard_table
from fs_ecu.ecu.node import EcuNode
from fs_ecu.compiled import accelerator as compiled_accelerator
from fs_ecu.can.merged_bus import MergedBus
from fs_ecu.vehicles import DEFAULT_VEHICLE, get_vehicle, make_interface, vehicle_names
from fs_ecu.logs.drive import Drive
from fs_ecu.model.actuator import ActuatorParams, ActuatorState, delay_steps
from fs_ecu.model.certificate import assumption_mismatches, set_aside_note
from fs_ecu.model.table import SafetyTable

from .lead import LeadTrajectory, ego_position
from .plant import Plant
from .sensors import RadarModel, SpeedSensorModel
from .vehicle_side import BusPair, FsVehicleSide, PeriodError, sensor_periods
from .vehicles import hil_vehicle
from fs_ecu.model.errors import FsEcuError

__all__ = ["ReplayOptions", "ReplayResult", "EcuSetup", "resolve_ecu", "run_replay", "ReplayLoop", "HarnessError",
           "certificate_note", "sensor_note", "actuator_note"]

TRACE_FIELDS = ("t", "x", "v", "a", "v_cmd", "v_applied", "engaged", "guard_state", "ecu_state", "fault",
                "region", "guard_value", "present", "visible", "gap", "lead_v", "segment", "collision")


class HarnessError(FsEcuError, ValueError):
    """Bad replay options (the message names the option)."""


@dataclass(frozen=True)
class ReplayOptions:
    dt: float = 0.01                     # s, tick of the simulated clock and plant step
    radar: RadarModel = field(default_factory=RadarModel)
    speed: SpeedSensorModel = field(default_factory=SpeedSensorModel)
    seed: int = 0                        # noise and corruption generator
    corrupt_prob: float = 0.0            # probability that a sensor frame gets one bit flipped
    realtime: bool = False
    interface: str | None = None         # None: python-can virtual, in-process ECU
    channel: str | None = None
    radar_channel: str | None = None     # a vehicle whose radar has its own bus: that bus's channel (None: a private one)
    external_ecu: bool = False           # the ECU is another process on (interface, channel)
    stop_on_collision: bool = False
    disengaged: str = "driver"           # ECU not engaged: the recorded 'driver' drives, or the vehicle follows the 'ramp'
    driver_tau: float = 0.1              # s, the lag of the car under the driver's own feet (not the ECU's velocity loop)
    free_road: str = "human"             # no radar target: 'human' caps the speed to drive where the recorded car did
    sync_s: float = 5.0                  # time constant of that pull back to the recorded car's position
    acquire: str = "defer"               # a new target entering at/behind the ego: 'defer' it, or 'collide'
    cut_in_headway_s: float = 0.5        # room a car needs to cut in: cut_in_gap_m + this * ego speed (the
                                         # recording's own cut-ins: 0.44-1.5 s)
    cut_in_gap_m: float = 2.0
    log_path: str | None = None          # record the bus (python-can Logger, format by suffix)
    progress: Callable[[float, float], None] | None = None   # (sim time, end time)
    bus_hook: Callable[[str, can.BusABC], can.BusABC] | None = None  # ('sensors'|'ecu', bus) -> bus: fault injection (hil.faults)
    vehicle: str = DEFAULT_VEHICLE       # whose bus: a name of fs_ecu.vehicles (its car side: hil.vehicles.NAME)
    lag_s: float | None = None           # the car's actuator lag tau_a (s; None: the vehicle's DEFAULT_LAG_S)
    dead_time_s: float = 0.0             # the car's actuator dead time theta (s, a whole number of dt)
    driver: Any = None                   # a vehicle with a simulated driver: its script (hil.vehicles.NAME)

    def plant_actuator(self) -> tuple[float, float] | None:
        """(tau_a, theta) of the simulated car's actuator; None: no actuator (a is the request)."""
        # unless told, each vehicle's car side says how its car answers (hil/vehicles/NAME: DEFAULT_LAG_S)
        lag = getattr(hil_vehicle(self.vehicle), "DEFAULT_LAG_S", None) if self.lag_s is None else self.lag_s
        if lag is None and self.dead_time_s == 0.0:
            return None
        return (0.0 if lag is None else float(lag), float(self.dead_time_s))

    def car_actuator(self) -> ActuatorParams:
        """The simulated car's actuator as the ECU's guard is told it (no actuator: the instant car,
        which a certificate behind a lag in [tau_lo > 0, ...] does not cover either)."""
        act = self.plant_actuator()
        return ActuatorParams() if act is None else ActuatorParams(act[0], act[0], act[1], where="--lag/--dead-time")

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and 0.0005 <= self.dt <= 0.1):
            raise HarnessError(f"dt must be in [0.0005, 0.1] s, got {self.dt!r}")
        if not (0.0 <= self.corrupt_prob <= 1.0):
            raise HarnessError(f"corrupt_prob must be in [0, 1], got {self.corrupt_prob!r}")
        if self.free_road not in ("human", "ecu"):
            raise HarnessError(f"free_road must be 'human' or 'ecu', got {self.free_road!r}")
        if not (math.isfinite(self.driver_tau) and 0.01 <= self.driver_tau <= 2.0):
            raise HarnessError(f"driver_tau must be in [0.01, 2] s, got {self.driver_tau!r}")
        if self.disengaged not in ("driver", "ramp"):
            raise HarnessError(f"disengaged must be 'driver' or 'ramp', got {self.disengaged!r}")
        if self.acquire not in ("defer", "collide"):
            raise HarnessError(f"acquire must be 'defer' or 'collide', got {self.acquire!r}")
        if not (self.sync_s > 0 and math.isfinite(self.sync_s)):
            raise HarnessError(f"sync_s must be > 0, got {self.sync_s!r}")
        if not (self.cut_in_headway_s >= 0 and self.cut_in_gap_m >= 0):
            raise HarnessError("cut_in_headway_s and cut_in_gap_m must be >= 0")
        if self.external_ecu and not self.realtime:
            raise HarnessError("an external ECU process runs on the wall clock: use realtime=True (--realtime)")
        if self.external_ecu and self.interface in (None, "virtual"):
            raise HarnessError("an external ECU needs a real python-can interface (the virtual bus is in-process only)")
        if self.vehicle not in vehicle_names():
            raise HarnessError(f"vehicle must be one of {list(vehicle_names())}, got {self.vehicle!r}")
        if self.lag_s is not None and not (math.isfinite(self.lag_s) and 0.0 <= self.lag_s <= 5.0):
            raise HarnessError(f"lag_s (--lag) must be in [0, 5] s, got {self.lag_s!r}")
        if not (math.isfinite(self.dead_time_s) and 0.0 <= self.dead_time_s <= 1.0):
            raise HarnessError(f"dead_time_s (--dead-time) must be in [0, 1] s, got {self.dead_time_s!r}")
        try:
            delay_steps(self.dead_time_s, self.dt)
        except ValueError as exc:
            raise HarnessError(f"dead_time_s (--dead-time): {exc} (--dt {self.dt:g})") from None
        if self.interface not in (None, "virtual") and not self.realtime:
            raise HarnessError("lockstep mode runs on python-can's virtual bus only; use --realtime "
                               f"with --interface {self.interface}")


@dataclass(frozen=True)
class EcuSetup:
    """What the ECU runs with: config, table (or None) and whether that is allowed."""

    config: EcuConfig
    table: SafetyTable | None
    allow_unverified: bool
    table_note: str

    @property
    def label(self) -> str:
        return self.config.name


def certificate_note(config: EcuConfig, table: SafetyTable | None) -> tuple[str, bool]:
    """(what the ECU's guard will do with the table's certificate, whether that is a warning).

    The guard uses a certificate only for a loop its assumptions cover (another --cmd-rate is another
    sampled system): a replay that loses it must say so, not look certified.
    """
    cert = table.certificate() if table is not None else None
    if cert is None:
        return "no certificate", False
    mismatches = assumption_mismatches(cert, config)
    return (set_aside_note(mismatches), True) if mismatches else ("certificate used", False)


def sensor_note(opt: "ReplayOptions", table: SafetyTable | None) -> str | None:
    """What the replay's sensor models do to the certificate's error bounds (None: nothing to say).

    The ECU cannot see that its inputs are noisier than certified, so the replay says it: Gaussian
    noise is unbounded, and quantisation errs by up to half a step.
    """
    cert = table.certificate() if table is not None else None
    if cert is None:
        return None
    r, sp = opt.radar, opt.speed
    over = []
    if r.gap_noise or r.rel_noise or sp.noise:
        over.append("Gaussian sensor noise is unbounded")
    for what, half_step, bound, unit in (("gap", r.gap_quant / 2, cert.n_g, "m"),
                                          ("rel speed", r.rel_quant / 2, cert.n_r, "m/s"),
                                          ("ego speed", sp.quant / 2, cert.n_e, "m/s")):
        if half_step > bound:
            over.append(f"{what} quantisation errs by up to {half_step:g} {unit} > certified {bound:g} {unit}")
    if not over:
        return None
    return ("the replay's sensors exceed the certificate's error bounds (" + "; ".join(over) +
            "): the ECU still uses it, but its claim does not cover this replay")


def actuator_note(opt: "ReplayOptions", config: EcuConfig) -> str | None:
    """What the replay's car does to the profile's actuator assumption (None: it is inside it).

    The tables and certificates hold for the profile's ``vehicle.actuator`` interval (no block: no
    lag, no dead time); a replay whose car answers more slowly (the RAV4's default 0.3 s lag) is
    outside them. The replay says so before it starts, and tells the ECU in its own process (the
    car's actuator): its guard sets the certificate aside, so every cycle carries OUTSIDE_CERTIFIED.
    """
    car, claim = opt.car_actuator(), config.vehicle.actuator_interval
    if claim.covers(car):
        return None
    told = ("an ECU in another process is not told: its status does not show it" if opt.external_ecu else
            "the ECU is told: it sets the certificate aside and every cycle carries FAULT OUTSIDE_CERTIFIED")
    return (f"the replay's car (actuator lag {car.tau_hi:g} s, dead time {car.dead_time_max:g} s) is outside the profile's "
            f"vehicle.actuator ({claim.describe()}): its table and certificate do not cover this replay; {told}")


def resolve_ecu(profile: str | EcuConfig, table_spec: str | None = "default", *,
                allow_unverified: bool | None = None, cmd_rate_hz: float | None = None) -> EcuSetup:
    """Load a profile and its guard table the way ``fs-ecu run`` does.

    ``table_spec='default'`` picks up the table shipped for the profile
    (``fs_ecu/tables/<profile>.npz``) once it exists. Without a table the ECU
    would never engage, so unless `allow_unverified` is False explicitly, the
    run proceeds with the guard DISABLED and the note says so.
    """
    config = load_config(profile) if isinstance(profile, str) else profile
    if cmd_rate_hz is not None:
        config = replace(config, ecu=replace(config.ecu, cmd_rate_hz=float(cmd_rate_hz)))
    table = load_guard_table(config, table_spec)
    if table is not None:
        note = f"guard table {table.source} (id 0x{table.table_id:04X}); {certificate_note(config, table)[0]}"
        allow = bool(allow_unverified)
    else:
        why = "no table requested" if str(table_spec).lower() in ("none", "null", "") else \
            f"no table shipped for profile {config.name!r} (fs_ecu/tables/{config.name}.npz)"
        if allow_unverified is False:
            note = f"{why}; unverified engagement not allowed: the ECU will not engage"
            allow = False
        else:
            note = f"{why}: guard DISABLED (--allow-unverified)"
            allow = True
    return EcuSetup(config, table, allow, note)


@dataclass
class ReplayResult:
    label: str
    drive: str
    setup: dict[str, Any]
    trace: dict[str, np.ndarray]
    frames: dict[str, Any]
    ecu_stats: dict[str, Any]
    events: list[dict[str, Any]]
    wall_s: float
    sim_s: float


def run_replay(drive: Drive, setup: EcuSetup, options: ReplayOptions | None = None, *,
               lead: LeadTrajectory | None = None, label: str | None = None, target: Any = None,
               loop_base: type | None = None) -> ReplayResult:
    """Replay `drive` in closed loop against an EcuNode configured by `setup`.

    `target` replaces the FollowerStopper's target in the ECU (:data:`fs_ecu.ecu.controls.TargetLaw`);
    `loop_base` is the :class:`ReplayLoop` subclass the vehicle's loop is built on (the maneuvers'
    ends the run when its program is done).
    """
    opt = options or ReplayOptions()
    try:
        periods = sensor_periods(setup.config, opt.dt)
    except PeriodError as exc:
        raise HarnessError(str(exc)) from None
    lead = lead or LeadTrajectory(drive)
    # a vehicle whose radar has a bus of its own (the RAV4 TSS2's tracks) gets a second pair: the
    # car side sends the tracks there, the in-process ECU reads both (fs_ecu.can.merged_bus)
    radar_bus = get_vehicle(opt.vehicle).radar_bus
    if radar_bus and opt.external_ecu and opt.radar_channel is None:
        raise HarnessError(f"--vehicle {opt.vehicle} has its radar on a bus of its own: an external ECU needs "
                           "--radar-channel (the channel its --radar-channel reads)")
    buses = BusPair.open(opt.interface or "virtual", opt.channel, prefix="fs-hil", with_ecu=not opt.external_ecu,
                         preserve_timestamps=True, hook=opt.bus_hook)
    radar = None
    logger = None
    ecu_bus: can.BusABC | None = None
    try:
        extra: dict[str, Any] = {}
        ecu_bus = buses.ecu
        interface = make_interface(opt.vehicle, setup.config) if ecu_bus is not None else None
        if radar_bus:
            radar = BusPair.open(opt.interface or "virtual", opt.radar_channel, prefix="fs-hil-radar",
                                 with_ecu=not opt.external_ecu, preserve_timestamps=True)
            extra["radar_bus"] = radar.car
            if ecu_bus is not None and radar.ecu is not None:
                ecu_bus = MergedBus(ecu_bus, radar.ecu, secondary_ids=getattr(interface, "radar_ids", None))
        logger = can.Logger(opt.log_path) if opt.log_path else None
        node = None
        loop_cls: type = hil_vehicle(opt.vehicle).make_loop(loop_base or ReplayLoop)
        if ecu_bus is not None and interface is not None:
            node = EcuNode(ecu_bus, setup.config, setup.table, allow_unverified=setup.allow_unverified,
                           interface=interface, target=target, car_actuator=opt.car_actuator(),
                           accelerator=compiled_accelerator("auto"))
        loop = loop_cls(drive, setup, opt, lead, buses.car, node, periods, logger, label or setup.config.name, **extra)
        return loop.run()
    finally:
        if logger is not None:
            logger.stop()
        if isinstance(ecu_bus, MergedBus):
            ecu_bus.shutdown()   # both ECU endpoints (each pair's shutdown below is then a no-op for them)
        buses.shutdown()
        if radar is not None:
            radar.shutdown()


class _BitFlipper:
    """Flips one random bit of a share of the sensor frames (the ECU must reject each one)."""

    def __init__(self, prob: float, seed: int) -> None:
        self.prob = prob
        self.rng = np.random.default_rng([seed, 1])

    def __call__(self, msg: can.Message) -> bool:
        if self.rng.random() >= self.prob:
            return False
        bit = int(self.rng.integers(0, 56))
        msg.data[bit // 8] ^= 1 << (bit % 8)
        return True


class ReplayLoop:
    """One replay, tick by tick; each tick runs the named steps in this order:

    1. :meth:`target`: the recorded lead at this tick, acquired or deferred (see the module doc);
    2. :meth:`send_sensors`: the EGO_SPEED / RADAR_LEAD frames due, through the vehicle side;
    3. :meth:`service_ecu`: the in-process ECU, when a frame arrived or a transmission is due;
    4. :meth:`drain_commands`: CRUISE_CMD / ECU_STATUS from the bus, with their events;
    5. :meth:`drive`: who has authority (ECU or recorded driver) commands the plant;
    6. :meth:`record`: collisions and the trace; then the plant steps.

    Nothing in a step reads the wall clock (except pacing in real time), and the noise is
    seeded, so a lockstep replay is bit-identical run to run.
    """

    def __init__(self, drive: Drive, setup: EcuSetup, opt: ReplayOptions, lead: LeadTrajectory, bus: can.BusABC,
                 node: EcuNode | None, periods: tuple[int, int], logger: can.Listener | None, label: str) -> None:
        self.drive_rec, self.setup, self.opt, self.node, self.label = drive, setup, opt, node, label
        config = setup.config
        self.dt = dt = opt.dt
        self.n_ego, self.n_radar = periods
        t0 = float(drive.t[0])
        n_ticks = int(math.floor((float(drive.t[-1]) - t0) / dt + 1e-9)) + 1
        ticks_t = t0 + dt * np.arange(n_ticks)
        self.ticks_t = ticks_t
        present, seen, lead_pos, lead_spd, seg = lead.sample(ticks_t)
        # The driver drives the car directly, not through the ECU's velocity loop (the profile's tau):
        # its own car's response is a lag of opt.driver_tau. It commands the recorded speed one such
        # lag ahead, which reproduces the recorded speed (a ramp exactly), not a copy driver_tau late
        # that would leave the replayed driver ~v*driver_tau closer to the lead than the real one was.
        human_v = np.interp(ticks_t + opt.driver_tau, drive.t, drive.ego_speed)
        positions = ego_position(drive)
        human_x = np.interp(ticks_t, drive.t, positions)
        act = opt.plant_actuator()
        self.plant = Plant(config.vehicle, x=float(positions[0]), v=float(drive.ego_speed[0]),
                           driver=replace(config.vehicle, tau=opt.driver_tau),
                           actuator=None if act is None else ActuatorState(act[0], act[1], dt))
        # plain lists: indexing them per tick is cheaper than numpy scalars
        self.pres_l, self.seen_l, self.pos_l = present.tolist(), seen.tolist(), lead_pos.tolist()
        self.spd_l, self.seg_l, self.hv_l, self.hx_l = lead_spd.tolist(), seg.tolist(), human_v.tolist(), human_x.tolist()
        self.inv_sync = 1.0 / opt.sync_s
        self.defer, self.cap_free, self.ramp_off = opt.acquire == "defer", opt.free_road == "human", opt.disengaged == "ramp"
        self.events: list[dict[str, Any]] = []
        self.side = FsVehicleSide(bus, log=logger,
                                  corrupt=_BitFlipper(opt.corrupt_prob, opt.seed) if opt.corrupt_prob > 0 else None,
                                  on_tx_error=self._tx_error)
        noisy = bool(opt.radar.gap_noise or opt.radar.rel_noise or opt.speed.noise)
        self.noise_rng = np.random.default_rng(opt.seed) if noisy else None
        self.radar_silent = opt.radar.silent if opt.radar.dropouts else (lambda _t: False)
        # what the car last heard from the ECU
        self.v_cmd = math.nan
        self.v_applied = math.nan
        self.engaged = 0
        self.ever_engaged = False
        self.guard_state = self.ecu_state = self.region = -1
        self.fault = 0
        self.guard_value = math.nan
        # targets
        self.known: set[int] = set()       # vehicle ids met so far
        self.deferred: set[int] = set()    # met behind the ego, not (yet) in front of it
        self.in_collision = False
        self.prev_seg = -1
        self.rows: list[tuple] = []        # one per tick, in TRACE_FIELDS order (one append is the cheapest record)
        self.lockstep_node = node if (node is not None and not opt.realtime) else None
        self.next_deadline = node.next_deadline if node is not None else (lambda: math.inf)

    def _tx_error(self, t: float, exc: Exception) -> None:
        if self.side.tx_errors <= 3:
            self.events.append({"t": t, "event": "tx_error", "detail": str(exc)})

    # ------------------------------------------------------------------------------ steps
    def target(self, k: int, t: float, x: float, v: float) -> tuple[bool, float]:
        """(present, gap) of the recorded target at tick k, after acquisition / deferral."""
        if not self.pres_l[k]:
            return False, math.nan
        cur_seg = self.seg_l[k]
        lead_x = self.pos_l[k]
        gap = lead_x - x
        if cur_seg not in self.known:
            self.known.add(cur_seg)
            room = self.opt.cut_in_gap_m + self.opt.cut_in_headway_s * v
            if self.defer and (gap <= 0.0 or (gap < room and gap < lead_x - self.hx_l[k] - 0.5)):
                # the recorded target enters where the simulated ego (ahead of the recorded car)
                # already is: at or behind our bumper, or closer than any car would cut in. It
                # enters our lane once there is room (below).
                self.deferred.add(cur_seg)
                self.events.append({"t": t, "event": "target_behind_deferred", "gap_m": gap, "segment": cur_seg})
        if self.deferred and cur_seg in self.deferred:
            if gap >= self.opt.cut_in_gap_m + self.opt.cut_in_headway_s * v or gap >= lead_x - self.hx_l[k]:
                # it is ahead now, with room to cut in: from here on a target like any other
                self.deferred.discard(cur_seg)
                self.events.append({"t": t, "event": "deferred_target_cut_in", "gap_m": gap, "segment": cur_seg})
            else:
                return False, math.nan
        return True, gap

    def send_sensors(self, k: int, t: float, v: float, visible: bool, gap: float) -> bool:
        """The sensor frames due at tick k (EGO_SPEED first); True if any was sent."""
        due = False
        if k % self.n_ego == 0:
            self.side.send_ego(self.opt.speed.measure(v, self.noise_rng), t)
            due = True
        if k % self.n_radar == 0 and not self.radar_silent(t):
            g, r, valid = self.opt.radar.measure(visible, gap, self.spd_l[k] - v if visible else 0.0, self.noise_rng)
            self.side.send_radar(g, r, valid, t)
            due = True
        return due

    def service_ecu(self, t: float, due: bool) -> bool:
        """Service a lockstep ECU; True if its outputs must be drained.

        Only when a frame arrived or a transmission is due: an idle service would only drain an
        empty bus, so skipping it changes nothing. An ECU in a thread or process: always drain.
        """
        node = self.lockstep_node
        if node is None:
            return True
        if due or t + 1e-9 >= self.next_deadline():
            node.service(t)
            return True
        return False

    def drain_commands(self, t: float) -> None:
        """Every CRUISE_CMD / ECU_STATUS on the bus: the last values, and the events they mark."""
        recv = self.side.recv
        while (got := recv()) is not None:
            name, sig = got
            if name == "CRUISE_CMD":
                self.v_cmd = sig["SPEED_CMD"]
                self.engaged = engaged = int(sig["ENGAGED"])
                g = int(sig["GUARD_STATE"])
                if g == 1 and self.guard_state != 1:
                    self.events.append({"t": t, "event": "guard_override"})
                self.guard_state = g
                self.region = int(sig["REGION"])
                if engaged:
                    self.ever_engaged = True
                self.v_applied = float(self.v_cmd)
            else:
                st = int(sig["STATE"])
                if st == 2 and self.ecu_state != 2:
                    self.events.append({"t": t, "event": "fail_safe", "fault": int(sig["FAULT"])})
                elif st == 1 and self.ecu_state == 2:
                    self.events.append({"t": t, "event": "re_engaged"})
                self.ecu_state = st
                self.fault = int(sig["FAULT"])
                self.guard_value = sig["GUARD_VALUE"]

    def drive(self, k: int, x: float, visible: bool) -> None:
        """Command the plant: SPEED_CMD while engaged (capped on free road), else the recorded driver."""
        # the recorded driver: its speed (driver_tau ahead, see __init__), pulled to its position
        driver = self.hv_l[k] + (self.hx_l[k] - x) * self.inv_sync
        if driver < 0.0:
            driver = 0.0
        ramp_off = self.ramp_off
        if self.engaged or (ramp_off and self.ever_engaged):
            # the vehicle tracks SPEED_CMD; without a target the driver's set speed caps it
            cap = self.cap_free and not visible and self.v_applied > driver
            self.plant.command(driver if cap else self.v_applied)
        elif not ramp_off:
            self.plant.command(driver, by_driver=True)   # ECU disengaged (INIT, FAIL_SAFE): the driver has authority

    def record(self, k: int, t: float, x: float, v: float, pres: bool, visible: bool, gap: float) -> bool:
        """Collision bookkeeping and the trace row of tick k; True on a contact (gap <= 0)."""
        cur_seg = self.seg_l[k]
        hit = pres and gap <= 0.0
        if hit and not self.in_collision:
            self.events.append({"t": t, "event": "collision", "gap_m": gap, "ego_speed": v,
                                "closing_speed": v - self.spd_l[k], "at_acquisition": cur_seg != self.prev_seg,
                                "segment": cur_seg})
        self.in_collision = hit
        self.prev_seg = cur_seg if pres else -1
        plant = self.plant
        self.rows.append((t, x, v, plant.a, self.v_cmd, plant.v_cmd, self.engaged, self.guard_state, self.ecu_state,
                          self.fault, self.region, self.guard_value, pres, visible, gap,
                          self.spd_l[k] if pres else math.nan, cur_seg, hit))
        return hit

    # ------------------------------------------------------------------------------- run
    def run(self) -> ReplayResult:
        opt, dt, plant = self.opt, self.dt, self.plant
        target, send_sensors, service_ecu = self.target, self.send_sensors, self.service_ecu
        drain, drive, record = self.drain_commands, self.drive, self.record
        max_range = opt.radar.max_range
        seen_l = self.seen_l
        realtime = opt.realtime
        stop_event = threading.Event()
        ecu_thread = None
        wall0 = time.perf_counter()
        clock0 = time.monotonic() if realtime else 0.0
        if realtime and self.node is not None:
            ecu_thread = threading.Thread(target=self.node.run, args=(stop_event,), daemon=True, name="fs-ecu")
            ecu_thread.start()
        progress = opt.progress
        progress_every = max(1, int(round(10.0 / dt)))
        t_first, t_end = float(self.ticks_t[0]), float(self.ticks_t[-1])
        k_done = 0
        try:
            for k in range(self.ticks_t.size):
                t = t_first + k * dt
                if realtime:
                    wait = clock0 + (t - t_first) - time.monotonic()
                    if wait > 0:
                        time.sleep(wait)
                x, v = plant.x, plant.v
                pres, gap = target(k, t, x, v)
                visible = pres and seen_l[k] and gap <= max_range
                if service_ecu(t, send_sensors(k, t, v, visible, gap)):
                    drain(t)
                drive(k, x, visible)
                hit = record(k, t, x, v, pres, visible, gap)
                k_done = k + 1
                if hit and opt.stop_on_collision:
                    break
                plant.step(dt)
                if progress is not None and k % progress_every == 0:
                    progress(t, t_end)
        finally:
            if ecu_thread is not None:
                stop_event.set()
                ecu_thread.join(timeout=5.0)
        self._finish(t_first + (k_done - 1) * dt)
        return self._result(time.perf_counter() - wall0, (k_done - 1) * dt if k_done else 0.0)

    def _finish(self, t_last: float) -> None:
        """The ECU's shutdown frames and anything in flight, so the frame accounting closes."""
        node, realtime = self.node, self.opt.realtime
        if node is not None and not realtime:
            node.shutdown(t_last + self.dt)
        if realtime:
            self.side.drain(timeout=0.02, until=time.monotonic() + 0.2)
        else:
            self.side.drain()
        if node is not None:
            # nothing should be left; a real-time ECU thread may have stopped before reading the
            # harness's last frames: they are received here, so the accounting still closes
            node.drain(t_last + self.dt if not realtime else time.monotonic())

    def _result(self, wall: float, sim_s: float) -> ReplayResult:
        opt, setup, node = self.opt, self.setup, self.node
        columns = list(zip(*self.rows)) if self.rows else [()] * len(TRACE_FIELDS)
        trace = {k: np.asarray(vals) for k, vals in zip(TRACE_FIELDS, columns)}
        for key in ("v_cmd", "v_applied", "guard_value"):
            trace[key] = np.array([math.nan if a is None else a for a in trace[key].tolist()], dtype=float)
        return ReplayResult(
            label=self.label, drive=self.drive_rec.name,
            setup={"profile": setup.config.name, "controller": setup.config.controller.to_meta(),
                   "table": setup.table.source if setup.table is not None else None,
                   "table_note": setup.table_note, "allow_unverified": setup.allow_unverified,
                   "sensor_note": sensor_note(opt, setup.table),
                   "actuator_note": actuator_note(opt, setup.config),
                   "certificate": node.controls.guard.certificate_use if node is not None else None,
                   "cmd_rate_hz": setup.config.ecu.cmd_rate_hz,
                   "actuator": (None if (act := opt.plant_actuator()) is None
                                else {"lag_s": act[0], "dead_time_s": act[1]}),
                   "mode": "realtime" if opt.realtime else "lockstep",
                   "bus": opt.interface or "virtual", "external_ecu": opt.external_ecu,
                   "dt": opt.dt, "seed": opt.seed, "radar": asdict(opt.radar), "speed_sensor": asdict(opt.speed),
                   "corrupt_prob": opt.corrupt_prob, "free_road": opt.free_road, "sync_s": opt.sync_s,
                   "disengaged": opt.disengaged, "acquire": opt.acquire, "cut_in_headway_s": opt.cut_in_headway_s,
                   "cut_in_gap_m": opt.cut_in_gap_m},
            trace=trace, frames=self.side.accounting(node.codec.stats if node is not None else None),
            ecu_stats=node.stats.as_dict() if node is not None else {}, events=self.events,
            wall_s=wall, sim_s=sim_s,
        )
