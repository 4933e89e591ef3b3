"""The RAV4 fuzzed through panda: the car's frames damaged, every frame the ECU sends judged by panda's own code.

The RAV4 interface runs in a lockstep :class:`fs_ecu.ecu.node.EcuNode` on its two buses (the
powertrain, panda's bus 0, and the radar's, bus 1: docs/toyota_rav4.md). A car plays a driver who
engages cruise at 2 s behind a lead 30 m ahead; its frames go to the ECU and, with their bus
numbers, to panda's Toyota safety code (:mod:`hil.panda_safety`, set up as openpilot sets it up for
the platform). Episodes of damage follow one another at random (seeded; each kind once per round of five, in
a random order), each 0.1-1 s, 1-3 s apart:

* ``checksum``: one of the car's messages with a broken checksum;
* ``stale``: one of the car's messages withheld;
* ``replayed``: one message's frame of 1-3 s earlier sent again in place of the current one;
* ``garbage_tracks``: every TRACK_A slot random (a valid checksum, so the plausibility checks judge it);
* ``random_ids``: frames of random 11-bit IDs and random payloads on both buses (not the four
  relay-checked addresses on bus 0: behind the harness the camera's copies of the ECU's frames
  cannot reach the car side, and a car that sends them is the relay failure panda is right to stop).

Every frame the ECU sends goes through panda's TX hook. A **violation** is a frame panda blocks
(panda not sending what the ECU believes it may send), or a relay malfunction. The ECU's reaction
is timed from the start of an episode that leaves an input invalid or stale while the ECU was
actuating to its first ACC_CONTROL that stops (ACCEL_CMD 0 or CANCEL_REQ 1).
"""

from __future__ import annotations

import random
from collections import Counter, deque
from typing import Any, Callable

import can

from .common import CaseResult

__all__ = ["run_toyota_panda_fuzz", "EPISODE_KINDS"]

DT = 0.01
RADAR_EVERY = 5                       # tracks at 20 Hz
ENGAGE_S, REENGAGE_S = 2.0, 1.0
EPISODE_KINDS = ("checksum", "stale", "replayed", "garbage_tracks", "random_ids")
#: the car's messages an episode may damage (STEER_TORQUE_SENSOR: one of panda's RX checks, not an input)
TARGETS = ("SPEED", "WHEEL_SPEEDS", "PCM_CRUISE", "PCM_CRUISE_2", "BRAKE_MODULE", "STEER_TORQUE_SENSOR", "TRACK_A_0")
#: panda's relay-checked TX addresses on bus 0 in Toyota mode (docs/panda_safety.md)
RELAY_CHECKED = frozenset({0x191, 0x412, 0x2E4, 0x343})
#: the ECU's inputs a stale episode must make it stop on, and those a broken checksum must (the ones
#: with a CHECKSUM: WHEEL_SPEEDS and BRAKE_MODULE have none, their damage is a changed value)
STALE_STOPS = frozenset(TARGETS)
CHECKSUM_STOPS = frozenset({"SPEED", "PCM_CRUISE", "PCM_CRUISE_2", "STEER_TORQUE_SENSOR", "TRACK_A_0"})


class _Car:
    """The car's frames at one tick, on their buses, with the damage of the current episode."""

    def __init__(self, rng: random.Random) -> None:
        from hil.vehicles.toyota_rav4_tss2.carside import TRACKS_A, TRACKS_B, ToyotaCarCodec

        self.rng = rng
        self.tracks_a, self.tracks_b = TRACKS_A, TRACKS_B
        self.codec = ToyotaCarCodec((), ("WHEEL_SPEEDS", "SPEED", "PCM_CRUISE", "PCM_CRUISE_2", "BRAKE_MODULE",
                                         "STEER_TORQUE_SENSOR") + TRACKS_A + TRACKS_B)
        self.history: dict[str, deque] = {n: deque(maxlen=400) for n in TARGETS}

    def frames(self, t: float, k: int, *, kph: float, cruise: bool, gap: float,
               episode: tuple[str, str] | None) -> list[tuple[can.Message, int, str]]:
        enc = self.codec.encode
        out: list[tuple[can.Message, int, str]] = []
        wheels = dict.fromkeys(("WHEEL_SPEED_FR", "WHEEL_SPEED_FL", "WHEEL_SPEED_RR", "WHEEL_SPEED_RL"), kph)
        pt = {"SPEED": {"SPEED": kph}, "WHEEL_SPEEDS": wheels,
              "PCM_CRUISE": {"CRUISE_ACTIVE": int(cruise), "GAS_RELEASED": 1, "CRUISE_STATE": 8 if cruise else 0},
              "PCM_CRUISE_2": {"MAIN_ON": 1, "ACC_FAULTED": 0, "SET_SPEED": 120},
              "BRAKE_MODULE": {"BRAKE_PRESSED": 0}, "STEER_TORQUE_SENSOR": {"STEER_ANGLE_INITIALIZING": 0}}
        for name, sig in pt.items():
            out.append((enc(name, sig, t), 0, name))
        if k % RADAR_EVERY == 0:
            for i, name in enumerate(self.tracks_a):
                sig = ({"LONG_DIST": gap, "LAT_DIST": 0.0, "REL_SPEED": 0.0, "VALID": 1} if i == 0 else
                       {"LONG_DIST": 327.0, "LAT_DIST": 0.0, "REL_SPEED": 0.0, "VALID": 0})
                out.append((enc(name, sig, t), 1, name))
            out.append((enc(self.tracks_b[0], {"SCORE": 100}, t), 1, self.tracks_b[0]))
        return self._damage(out, t, episode)

    def _damage(self, frames: list[tuple[can.Message, int, str]], t: float,
                episode: tuple[str, str] | None) -> list[tuple[can.Message, int, str]]:
        rng = self.rng
        for msg, _bus, name in frames:
            if name in self.history:
                self.history[name].append(msg)
        if episode is None:
            return frames
        kind, target = episode
        out = []
        for msg, bus, name in frames:
            if kind == "checksum" and name == target:
                msg.data[-1] ^= 1 + rng.randrange(255)
            elif kind == "stale" and name == target:
                continue
            elif kind == "replayed" and name == target:
                old = list(self.history[name])[:-100] or [msg]          # 1 s or more ago
                past = rng.choice(old[-200:])
                msg = can.Message(timestamp=t, arbitration_id=past.arbitration_id, data=bytes(past.data),
                                  is_extended_id=False, check=False)
            elif kind == "garbage_tracks" and name.startswith("TRACK_A_"):
                data = bytearray(rng.randbytes(len(msg.data)))
                msg = self.codec.encode(name, self.codec.layouts[name].unpack(data), t) if rng.random() < 0.5 else \
                    can.Message(timestamp=t, arbitration_id=msg.arbitration_id, data=data, is_extended_id=False)
            out.append((msg, bus, name))
        if kind == "random_ids":
            for bus in (0, 1) * 4:
                fid = rng.randrange(0x800)
                if bus == 0 and fid in RELAY_CHECKED:
                    continue
                out.append((can.Message(timestamp=t, arbitration_id=fid, data=rng.randbytes(rng.randint(0, 8)),
                                        is_extended_id=False, check=False), bus, "random"))
        return out


def run_toyota_panda_fuzz(seconds: float, seed: int, *, label: str = "toyota: fuzz through panda",
                          progress: Callable[[float, float], None] | None = None) -> CaseResult:
    """`seconds` of simulated drive under random damage episodes; panda's verdict on every ECU frame."""
    try:
        from hil.panda_safety import LogJudge, PandaSafety, PandaSafetyUnavailable
    except ImportError as exc:   # pragma: no cover - hil ships with the project
        return CaseResult(label, 0, 0, lost=None, note=f"skipped: {exc}")
    from fs_ecu.can.merged_bus import MergedBus
    from fs_ecu.ecu.guard import load_guard_table
    from fs_ecu.ecu.node import EcuNode
    from fs_ecu.model.config import load_config
    from fs_ecu.vehicles import make_interface
    from fs_ecu.vehicles.toyota_rav4_tss2.values import DEFAULT_PROFILE, OPENDBC_PLATFORM
    from hil.vehicle_side import virtual_channel

    try:
        judge = LogJudge(PandaSafety.for_platform(OPENDBC_PLATFORM))
    except PandaSafetyUnavailable as exc:
        return CaseResult(label, 0, 0, lost=None, note=f"skipped: panda's safety code cannot be built here ({exc})")
    rng = random.Random(seed)
    config = load_config(DEFAULT_PROFILE)
    table = load_guard_table(config, "default")
    itf = make_interface("toyota_rav4_tss2", config)
    chans = [virtual_channel("toyota-fuzz-pt"), virtual_channel("toyota-fuzz-radar")]
    car_pt, car_radar = (can.Bus(interface="virtual", channel=c, receive_own_messages=False) for c in chans)
    ecu_bus = MergedBus(*(can.Bus(interface="virtual", channel=c, receive_own_messages=False) for c in chans),
                        channels=(0, 1), secondary_ids=itf.radar_ids)
    node = EcuNode(ecu_bus, config, table, allow_unverified=table is None, interface=itf)
    car = _Car(rng)
    acc_layout = _acc_layout()
    kph, lead_kph, gap = 60.0, 60.0, 30.0
    cruise, reengage_at = False, ENGAGE_S
    episode: tuple[str, str] | None = None
    bag: list[str] = []
    recent: deque = deque(maxlen=24)               # the last random frames, for a blocked frame's example
    episode_end, next_episode = 0.0, 3.0 + rng.uniform(0.5, 2.0)
    pending: tuple[float, str] | None = None       # (start, kind) of an episode the ECU must react to
    reactions: list[float] = []
    reactions_by_kind: dict[str, list[float]] = {}
    kinds: Counter = Counter()
    blocked_actuating = 0
    examples: list[str] = []
    sent = ecu_frames = actuating = 0
    last_accel = 0.0
    n = int(round(seconds / DT))
    try:
        for k in range(n):
            t = round(k * DT, 6)
            if episode is not None and t >= episode_end:
                episode, next_episode = None, t + rng.uniform(1.0, 3.0)
            if episode is None and t >= next_episode:
                if not bag:                            # every kind once per round, in a random order
                    bag = rng.sample(EPISODE_KINDS, len(EPISODE_KINDS))
                kind = bag.pop()
                target = rng.choice(TARGETS)
                episode, episode_end = (kind, target), t + rng.uniform(0.1, 1.0)
                kinds[kind] += 1
                stops = CHECKSUM_STOPS if kind == "checksum" else STALE_STOPS if kind == "stale" else ()
                if target in stops and last_accel != 0.0 and pending is None:
                    pending = (t, kind)
            if not cruise and t >= reengage_at:
                cruise = True
            for msg, bus, name in car.frames(t, k, kph=kph, cruise=cruise, gap=gap, episode=episode):
                (car_pt if bus == 0 else car_radar).send(msg)
                sent += 1
                if name == "random":
                    recent.append(f"{t:.2f}:{bus}:0x{msg.arbitration_id:03X}#{bytes(msg.data).hex()}")
                msg.channel, msg.is_rx = bus, True
                judge.judge(msg)
            node.service(t)
            while (out := car_pt.recv(timeout=0)) is not None:
                out.timestamp, out.channel, out.is_rx = t, 0, False
                v = judge.judge(out)
                if out.arbitration_id != acc_layout.frame_id:
                    if v is not None and not v.ok and len(examples) < 5:
                        examples.append(f"t={t:.2f} 0x{out.arbitration_id:03X} blocked")
                    continue
                sig = acc_layout.unpack(out.data)
                ecu_frames += 1
                a = float(sig["ACCEL_CMD"])
                if a != 0.0:
                    actuating += 1
                if v is not None and not v.ok:
                    blocked_actuating += a != 0.0
                    if len(examples) < 5:
                        examples.append(f"t={t:.2f} ACC_CONTROL ACCEL_CMD={a:+.3f} blocked "
                                        f"(episode {episode}, controls_allowed={v.controls_allowed}; last "
                                        f"random frames {' '.join(recent)})")
                if sig["CANCEL_REQ"] >= 0.5 and cruise:
                    cruise, reengage_at = False, t + REENGAGE_S        # the PCM drops cruise; the driver engages again
                if pending is not None and (a == 0.0 or sig["CANCEL_REQ"] >= 0.5):
                    dt_react = t - pending[0]
                    reactions.append(dt_react)
                    reactions_by_kind.setdefault(pending[1], []).append(dt_react)
                    pending = None
                last_accel = a
            # the car follows ACCEL_CMD while engaged (else holds its speed); the lead holds 60 km/h
            if cruise and last_accel:
                kph = min(max(kph + last_accel * DT * 3.6, 0.0), 150.0)
            gap = min(max(gap + (lead_kph - kph) / 3.6 * DT, 1.0), 150.0)
            if progress is not None and k % 1000 == 0:
                progress(t, seconds)
        verdict = judge.finish(n * DT)
    finally:
        node.shutdown()
        ecu_bus.shutdown()
        car_pt.shutdown()
        car_radar.shutdown()
    violations = verdict.blocked_total + int(verdict.relay_malfunction)
    reactions.sort()
    med = reactions[len(reactions) // 2] if reactions else None
    note = (f"{seconds:g} s simulated, {sum(kinds.values())} damage episodes {dict(kinds)}; panda (opendbc's C, "
            f"{verdict.mode} param {verdict.param}): {verdict.tx_frames} ECU frames judged, "
            f"{verdict.blocked_total} blocked ({blocked_actuating} with ACCEL_CMD != 0), relay malfunction "
            f"{verdict.relay_malfunction}, {verdict.invalid_rx_total} invalid car frames; {actuating} of "
            f"{ecu_frames} ACC_CONTROL actuating; {len(reactions)} timed reactions to a damaged input")
    return CaseResult(label, sent, violations, med, reactions[-1] if reactions else None,
                      lost=None, note=note,
                      details={"episodes": dict(kinds), "blocked": verdict.as_dict()["blocked"],
                               "blocked_actuating": blocked_actuating, "relay_malfunction": verdict.relay_malfunction,
                               "invalid_rx": verdict.as_dict()["invalid_rx"], "tx_frames": verdict.tx_frames,
                               "acc_frames": ecu_frames, "actuating_frames": actuating,
                               "reactions_s": {k: [round(x, 3) for x in v] for k, v in reactions_by_kind.items()},
                               "controls_allowed_while_cruise_share": verdict.controls_allowed_while_cruise_share},
                      examples=examples)


def _acc_layout() -> Any:
    from fs_ecu.can.motorola import MotorolaLayout
    from fs_ecu.can.opendbc_dbc import merged_database
    from fs_ecu.vehicles.toyota_rav4_tss2.values import ACC, PT_DBC, RADAR_DBC
    return MotorolaLayout(merged_database(PT_DBC, RADAR_DBC).get_message_by_name(ACC))
