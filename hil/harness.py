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
import uuid
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Callable

import can
import numpy as np

from fs_ecu.can.codec import FsCodec, Reject
from fs_ecu.model.config import EcuConfig, load_config
from fs_ecu.ecu.guard import load_guard_table
from fs_ecu.ecu.node import EcuNode
from fs_ecu.logs.drive import Drive
from fs_ecu.model.table import SafetyTable

from .lead import LeadTrajectory, ego_position
from .plant import Plant
from .sensors import RadarModel, SpeedSensorModel

__all__ = ["ReplayOptions", "ReplayResult", "EcuSetup", "resolve_ecu", "run_replay", "HarnessError"]

TRACE_FIELDS = ("t", "x", "v", "a", "v_cmd", "v_applied", "engaged", "guard_state", "ecu_state", "fault",
                "present", "visible", "gap", "lead_v", "segment", "collision")


class HarnessError(ValueError):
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
    external_ecu: bool = False           # the ECU is another process on (interface, channel)
    stop_on_collision: bool = False
    disengaged: str = "driver"           # ECU not engaged: the recorded 'driver' drives, or the vehicle follows the 'ramp'
    free_road: str = "human"             # no radar target: 'human' caps the speed to drive where the recorded car did
    sync_s: float = 5.0                  # time constant of that pull back to the recorded car's position
    acquire: str = "defer"               # a new target entering at/behind the ego: 'defer' it, or 'collide'
    cut_in_headway_s: float = 0.5        # room a car needs to cut in: cut_in_gap_m + this * ego speed (the
                                         # recording's own cut-ins: 0.44-1.5 s)
    cut_in_gap_m: float = 2.0
    log_path: str | None = None          # record the bus (python-can Logger, format by suffix)
    progress: Callable[[float, float], None] | None = None   # (sim time, end time)
    bus_hook: Callable[[str, can.BusABC], can.BusABC] | None = None  # ('sensors'|'ecu', bus) -> bus: fault injection (hil.faults)

    def __post_init__(self) -> None:
        if not (math.isfinite(self.dt) and 0.0005 <= self.dt <= 0.1):
            raise HarnessError(f"dt must be in [0.0005, 0.1] s, got {self.dt!r}")
        if not (0.0 <= self.corrupt_prob <= 1.0):
            raise HarnessError(f"corrupt_prob must be in [0, 1], got {self.corrupt_prob!r}")
        if self.free_road not in ("human", "ecu"):
            raise HarnessError(f"free_road must be 'human' or 'ecu', got {self.free_road!r}")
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
        note = f"guard table {table.source} (id 0x{table.table_id:04X})"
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


def _periods(config: EcuConfig, dt: float) -> tuple[int, int]:
    out = []
    for name, period in (("ecu.ego_period_s", config.ecu.ego_period_s), ("ecu.radar_period_s", config.ecu.radar_period_s)):
        n = period / dt
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise HarnessError(f"{name} = {period} s is not a whole number of ticks of dt = {dt} s; choose another dt")
        out.append(int(round(n)))
    for name, hz in (("ecu.cmd_rate_hz", config.ecu.cmd_rate_hz), ("ecu.status_rate_hz", config.ecu.status_rate_hz)):
        n = 1.0 / hz / dt
        if abs(n - round(n)) > 1e-6 or round(n) < 1:
            raise HarnessError(f"{name} = {hz} Hz: its period is not a whole number of ticks of dt = {dt} s; "
                               "choose another dt (e.g. 0.001)")
    return out[0], out[1]


class _Counting:
    """Frame bookkeeping of the harness endpoint."""

    def __init__(self) -> None:
        self.sent: dict[str, int] = {"EGO_SPEED": 0, "RADAR_LEAD": 0}
        self.corrupted = 0
        self.tx_errors = 0


def run_replay(drive: Drive, setup: EcuSetup, options: ReplayOptions | None = None, *,
               lead: LeadTrajectory | None = None, label: str | None = None) -> ReplayResult:
    """Replay `drive` in closed loop against an EcuNode configured by `setup`."""
    opt = options or ReplayOptions()
    config = setup.config
    n_ego, n_radar = _periods(config, opt.dt)
    lead = lead or LeadTrajectory(drive)
    dt = opt.dt
    t0 = float(drive.t[0])
    n_ticks = int(math.floor((float(drive.t[-1]) - t0) / dt + 1e-9)) + 1
    ticks_t = t0 + dt * np.arange(n_ticks)
    present, seen, lead_pos, lead_spd, seg = lead.sample(ticks_t)
    # The driver commands the recorded speed one lag time constant ahead: through the plant's lag
    # a = (v_cmd - v)/tau that reproduces the recorded speed (a ramp exactly), not a copy tau late,
    # which would leave the replayed driver ~v*tau closer to the lead than the real one was.
    human_v = np.interp(ticks_t + config.vehicle.tau, drive.t, drive.ego_speed)
    human_x = np.interp(ticks_t, drive.t, ego_position(drive))
    x0 = float(ego_position(drive)[0])
    plant = Plant(config.vehicle, x=x0, v=float(drive.ego_speed[0]))

    # no trailing digits: python-can log writers (BLF) turn them into a 16-bit channel number
    channel = opt.channel or f"fs-hil-{uuid.uuid4().hex}-bus"
    interface = opt.interface or "virtual"
    bus_kwargs: dict[str, Any] = {"interface": interface, "channel": channel}
    if interface == "virtual":
        bus_kwargs["preserve_timestamps"] = True
    hil_bus = can.Bus(**bus_kwargs)
    if opt.bus_hook is not None:
        hil_bus = opt.bus_hook("sensors", hil_bus)
    ecu_bus = None
    node: EcuNode | None = None
    logger = None
    try:
        logger = can.Logger(opt.log_path) if opt.log_path else None
        if not opt.external_ecu:
            ecu_bus = can.Bus(**bus_kwargs)
            if opt.bus_hook is not None:
                ecu_bus = opt.bus_hook("ecu", ecu_bus)
            node = EcuNode(ecu_bus, config, setup.table, allow_unverified=setup.allow_unverified)
        result = _loop(drive, setup, opt, label or config.name, hil_bus, node, plant, ticks_t,
                       present, seen, lead_pos, lead_spd, seg, human_v, human_x, n_ego, n_radar, logger)
    finally:
        if logger is not None:
            logger.stop()
        hil_bus.shutdown()
        if ecu_bus is not None:
            ecu_bus.shutdown()
    return result


def _loop(drive: Drive, setup: EcuSetup, opt: ReplayOptions, label: str, bus: can.BusABC,
          node: EcuNode | None, plant: Plant, ticks_t: np.ndarray, present: np.ndarray, seen: np.ndarray,
          lead_pos: np.ndarray, lead_spd: np.ndarray, seg: np.ndarray, human_v: np.ndarray, human_x: np.ndarray,
          n_ego: int, n_radar: int,
          logger: can.Listener | None) -> ReplayResult:
    dt = opt.dt
    n_ticks = ticks_t.size
    codec = FsCodec(rx=("CRUISE_CMD", "ECU_STATUS"), tx=("EGO_SPEED", "RADAR_LEAD"))
    counts = _Counting()
    rng = np.random.default_rng(opt.seed)
    noisy = bool(opt.radar.gap_noise or opt.radar.rel_noise or opt.speed.noise)
    noise_rng = rng if noisy else None
    corrupt_rng = np.random.default_rng([opt.seed, 1]) if opt.corrupt_prob > 0 else None
    radar, speed = opt.radar, opt.speed
    radar_silent = radar.silent if radar.dropouts else (lambda _t: False)

    # trace buffers (plain lists: appending floats is the cheapest per-tick record)
    tr: dict[str, list] = {k: [] for k in TRACE_FIELDS}
    rec_t, rec_x, rec_v, rec_a = tr["t"], tr["x"], tr["v"], tr["a"]
    rec_cmd, rec_eng, rec_guard, rec_state, rec_fault = tr["v_cmd"], tr["engaged"], tr["guard_state"], tr["ecu_state"], tr["fault"]
    rec_pres, rec_gap, rec_lv, rec_seg, rec_col = tr["present"], tr["gap"], tr["lead_v"], tr["segment"], tr["collision"]
    rec_app = tr["v_applied"]
    rec_vis = tr["visible"]
    events: list[dict[str, Any]] = []

    v_cmd = math.nan
    engaged = 0
    guard_state = -1
    ecu_state = -1
    fault = 0
    ever_engaged = False
    in_collision = False
    prev_seg = -1

    pres_l = present.tolist()
    seen_l = seen.tolist()
    pos_l = lead_pos.tolist()
    spd_l = lead_spd.tolist()
    seg_l = seg.tolist()
    hv_l = human_v.tolist()
    hx_l = human_x.tolist()
    cap_free = opt.free_road == "human"
    ramp_off = opt.disengaged == "ramp"
    inv_sync = 1.0 / opt.sync_s
    defer = opt.acquire == "defer"
    cut_gap, cut_hw = opt.cut_in_gap_m, opt.cut_in_headway_s
    known: set[int] = set()       # vehicle ids met so far
    deferred: set[int] = set()    # met behind the ego, not (yet) in front of it
    max_range = radar.max_range
    v_applied = math.nan
    encode = codec.encode
    send = bus.send
    recv = bus.recv
    receive = codec.receive
    log_rx = logger.on_message_received if logger is not None else None

    def tx(name: str, signals: dict[str, float], t_now: float) -> None:
        msg = encode(name, signals, t_now)
        if corrupt_rng is not None and corrupt_rng.random() < opt.corrupt_prob:
            bit = int(corrupt_rng.integers(0, 56))
            msg.data[bit // 8] ^= 1 << (bit % 8)
            counts.corrupted += 1
        try:
            send(msg)
        except (can.CanError, OSError) as exc:
            counts.tx_errors += 1
            if counts.tx_errors <= 3:
                events.append({"t": t_now, "event": "tx_error", "detail": str(exc)})
            return
        counts.sent[name] += 1
        if log_rx is not None:
            log_rx(msg)

    realtime = opt.realtime
    lockstep_node = node if (node is not None and not realtime) else None
    next_deadline = node.next_deadline if node is not None else (lambda: math.inf)
    stop_event = threading.Event()
    ecu_thread = None
    wall0 = time.perf_counter()
    clock0 = 0.0
    if realtime:
        clock0 = time.monotonic()
        if node is not None:
            ecu_thread = threading.Thread(target=node.run, args=(stop_event,), daemon=True, name="fs-ecu")
            ecu_thread.start()
    progress = opt.progress
    progress_every = max(1, int(round(10.0 / dt)))
    t_first = float(ticks_t[0])
    t_end = float(ticks_t[-1])
    k_done = 0
    try:
        for k in range(n_ticks):
            t = t_first + k * dt
            if realtime:
                wait = clock0 + (t - t_first) - time.monotonic()
                if wait > 0:
                    time.sleep(wait)
            x, v = plant.x, plant.v
            pres = pres_l[k]
            cur_seg = seg_l[k]
            gap = pos_l[k] - x if pres else math.nan
            if pres:
                if cur_seg not in known:
                    known.add(cur_seg)
                    room = cut_gap + cut_hw * v
                    if defer and (gap <= 0.0 or (gap < room and gap < pos_l[k] - hx_l[k] - 0.5)):
                        # the recorded target enters where the simulated ego (ahead of the recorded
                        # car) already is: at or behind our bumper, or closer than any car would cut
                        # in. It enters our lane once there is room (below).
                        deferred.add(cur_seg)
                        events.append({"t": t, "event": "target_behind_deferred", "gap_m": gap, "segment": cur_seg})
                if cur_seg in deferred:
                    if gap >= cut_gap + cut_hw * v or gap >= pos_l[k] - hx_l[k]:
                        # it is ahead now, with room to cut in: from here on a target like any other
                        deferred.discard(cur_seg)
                        events.append({"t": t, "event": "deferred_target_cut_in", "gap_m": gap, "segment": cur_seg})
                    else:
                        pres = False
                        gap = math.nan
            visible = pres and seen_l[k] and gap <= max_range
            due = False
            if k % n_ego == 0:
                tx("EGO_SPEED", speed.signals(v, noise_rng), t)
                due = True
            if k % n_radar == 0 and not radar_silent(t):
                tx("RADAR_LEAD", radar.signals(visible, gap, spd_l[k] - v if visible else 0.0, noise_rng), t)
                due = True
            if lockstep_node is not None:
                # service only when a frame arrived or a transmission is due: an idle service
                # would only drain an empty bus, so skipping it changes nothing
                if due or t + 1e-9 >= next_deadline():
                    lockstep_node.service(t)
                    due = True
            else:
                due = True
            while due:
                msg = recv(timeout=0)
                if msg is None:
                    break
                if log_rx is not None:
                    log_rx(msg)
                got = receive(msg)
                if got is None:
                    continue
                name, sig = got
                if name == "CRUISE_CMD":
                    v_cmd = sig["SPEED_CMD"]
                    engaged = int(sig["ENGAGED"])
                    g = int(sig["GUARD_STATE"])
                    if g == 1 and guard_state != 1:
                        events.append({"t": t, "event": "guard_override"})
                    guard_state = g
                    if engaged:
                        ever_engaged = True
                    v_applied = float(v_cmd)
                else:
                    st = int(sig["STATE"])
                    if st == 2 and ecu_state != 2:
                        events.append({"t": t, "event": "fail_safe", "fault": int(sig["FAULT"])})
                    elif st == 1 and ecu_state == 2:
                        events.append({"t": t, "event": "re_engaged"})
                    ecu_state = st
                    fault = int(sig["FAULT"])
            # the recorded driver: its speed (tau ahead, see run_replay), pulled to its position
            driver = hv_l[k] + (hx_l[k] - x) * inv_sync
            if driver < 0.0:
                driver = 0.0
            if engaged or (ramp_off and ever_engaged):
                # the vehicle tracks SPEED_CMD; without a target the driver's set speed caps it
                plant.command(driver if (cap_free and not visible and v_applied > driver) else v_applied)
            elif not ramp_off:
                plant.command(driver)   # ECU disengaged (INIT, FAIL_SAFE): the driver has authority
            # collision bookkeeping: a target at or behind the bumper
            hit = pres and gap <= 0.0
            if hit and not in_collision:
                acq = cur_seg != prev_seg
                events.append({"t": t, "event": "collision", "gap_m": gap, "ego_speed": v,
                               "closing_speed": v - spd_l[k], "at_acquisition": acq, "segment": cur_seg})
            in_collision = hit
            prev_seg = cur_seg if pres else -1
            rec_t.append(t); rec_x.append(x); rec_v.append(v); rec_a.append(plant.a); rec_app.append(plant.v_cmd)
            rec_cmd.append(v_cmd); rec_eng.append(engaged); rec_guard.append(guard_state)
            rec_state.append(ecu_state); rec_fault.append(fault)
            rec_pres.append(pres); rec_vis.append(visible); rec_gap.append(gap); rec_lv.append(spd_l[k] if pres else math.nan)
            rec_seg.append(cur_seg); rec_col.append(hit)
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
    t_last = t_first + (k_done - 1) * dt
    if node is not None and not realtime:
        node.shutdown(t_last + dt)
    # the last frames (the ECU's shutdown frames, anything in flight)
    deadline = time.monotonic() + (0.2 if realtime else 0.0)
    while True:
        msg = recv(timeout=0 if not realtime else 0.02)
        if msg is None:
            if time.monotonic() >= deadline:
                break
            continue
        if log_rx is not None:
            log_rx(msg)
        codec.receive(msg)
    if node is not None:
        # nothing should be left; a real-time ECU thread may have stopped before reading the
        # harness's last frames: they are received here, so the accounting still closes
        node.drain(t_last + dt if not realtime else time.monotonic())
    wall = time.perf_counter() - wall0

    trace = {k: np.asarray(vals) for k, vals in tr.items()}
    trace["v_cmd"] = trace["v_cmd"].astype(float)
    trace["v_applied"] = np.array([math.nan if a is None else a for a in tr["v_applied"]], dtype=float)
    frames = _frame_accounting(counts, codec, node)
    ecu_stats = node.stats.as_dict() if node is not None else {}
    return ReplayResult(
        label=label, drive=drive.name,
        setup={"profile": setup.config.name, "controller": setup.config.controller.to_meta(),
               "table": setup.table.source if setup.table is not None else None,
               "table_note": setup.table_note, "allow_unverified": setup.allow_unverified,
               "cmd_rate_hz": setup.config.ecu.cmd_rate_hz,
               "mode": "realtime" if opt.realtime else "lockstep",
               "bus": opt.interface or "virtual", "external_ecu": opt.external_ecu,
               "dt": dt, "seed": opt.seed, "radar": asdict(opt.radar), "speed_sensor": asdict(opt.speed),
               "corrupt_prob": opt.corrupt_prob, "free_road": opt.free_road, "sync_s": opt.sync_s, "disengaged": opt.disengaged,
               "acquire": opt.acquire, "cut_in_headway_s": opt.cut_in_headway_s, "cut_in_gap_m": opt.cut_in_gap_m},
        trace=trace, frames=frames, ecu_stats=ecu_stats, events=events,
        wall_s=wall, sim_s=(k_done - 1) * dt if k_done else 0.0,
    )


def _frame_accounting(counts: _Counting, hil_codec: FsCodec, node: EcuNode | None) -> dict[str, Any]:
    """sent = accepted + rejected in both directions; 'lost' is the remainder (must be 0)."""
    to_ecu_sent = sum(counts.sent.values())
    from_ecu_acc = sum(hil_codec.stats.accepted.values())
    # frames on IDs the harness does not receive (its own echoed back by some interfaces, other
    # nodes on a real bus) are not the ECU's: counted apart, not as rejected
    from_ecu_rej = hil_codec.stats.rejected_total
    out: dict[str, Any] = {
        "to_ecu": {"sent": dict(counts.sent), "sent_total": to_ecu_sent, "corrupted": counts.corrupted,
                   "tx_errors": counts.tx_errors},
        "from_ecu": {"accepted": dict(hil_codec.stats.accepted), "accepted_total": from_ecu_acc,
                     "rejected": {r.value: n for r, n in hil_codec.stats.rejected.items() if r is not Reject.UNKNOWN_ID},
                     "rejected_total": from_ecu_rej, "foreign_frames": hil_codec.stats.unknown_ids},
    }
    if node is not None:
        ecu_codec = node.codec.stats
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
    else:
        out["sent"] = to_ecu_sent
        out["received"] = from_ecu_acc
        out["rejected"] = from_ecu_rej
        out["lost"] = None  # not observable with the ECU in another process
        out["from_ecu"]["counter_jumps"] = hil_codec.stats.rejected.get(Reject.COUNTER, 0)
    return out
