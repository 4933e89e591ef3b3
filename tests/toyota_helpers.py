"""Shared helpers of the tests/test_toyota_*.py files: the layouts the RAV4 interface uses, car frames."""

from __future__ import annotations

import hashlib
import json

import can

from fs_ecu.can.opendbc_dbc import merged_database
from fs_ecu.vehicles.toyota_rav4_tss2.values import PT_DBC, RADAR_DBC
from fs_ecu.can.motorola import MotorolaLayout
from fs_ecu.vehicles.toyota_rav4_tss2.checksum import toyota_checksum

USED = ("ACC_CONTROL", "STEERING_LKA", "LKAS_HUD", "SPEED", "WHEEL_SPEEDS", "PCM_CRUISE", "PCM_CRUISE_2",
        "BRAKE_MODULE", "STEER_TORQUE_SENSOR") + tuple(f"TRACK_A_{i}" for i in range(16)) + ("TRACK_B_0",)


def layout_digest(names: tuple[str, ...] = USED) -> str:
    """sha256 over every used message's ID, length and signal layout (start, length, order, sign, scale, offset)."""
    db = merged_database(PT_DBC, RADAR_DBC)
    rows = []
    for name in names:
        m = db.get_message_by_name(name)
        rows.append([name, m.frame_id, m.length, sorted(
            [s.name, s.start, s.length, s.byte_order, bool(s.is_signed), float(s.scale), float(s.offset)]
            for s in m.signals)])
    return hashlib.sha256(json.dumps(rows, sort_keys=True).encode()).hexdigest()


class Car:
    """Builds checked car frames for the interface's receive tests."""

    def __init__(self) -> None:
        db = merged_database(PT_DBC, RADAR_DBC)
        self.layouts = {n: MotorolaLayout(db.get_message_by_name(n)) for n in USED}
        self.layouts_by_id = {lay.frame_id: n for n, lay in self.layouts.items()}

    def frame(self, name: str, t: float = 0.0, bad_checksum: bool = False, **signals: float) -> can.Message:
        lay = self.layouts[name]
        data = lay.pack(signals)
        if lay.has_checksum:
            data[-1] = toyota_checksum(lay.frame_id, data) ^ (0x01 if bad_checksum else 0)
        return can.Message(timestamp=t, arbitration_id=lay.frame_id, data=data, is_extended_id=False)

    def cycle(self, t: float, *, kph: float = 36.0, cruise: int = 1, gas: int = 0, brake: int = 0, state: int = 8,
              lead: tuple[float, float, float] | None = (30.0, 0.0, 0.0), faulted: int = 0,
              set_kph: float = 100.0) -> list[can.Message]:
        """One of every input frame at `t` (all 16 track slots, the lead in slot 0; SET_SPEED `set_kph`)."""
        out = [self.frame("SPEED", t, SPEED=kph),
               self.frame("WHEEL_SPEEDS", t, WHEEL_SPEED_FR=kph, WHEEL_SPEED_FL=kph, WHEEL_SPEED_RR=kph,
                          WHEEL_SPEED_RL=kph),
               self.frame("PCM_CRUISE", t, CRUISE_ACTIVE=cruise, GAS_RELEASED=1 - gas, CRUISE_STATE=state),
               self.frame("PCM_CRUISE_2", t, MAIN_ON=1, ACC_FAULTED=faulted, SET_SPEED=set_kph),
               self.frame("BRAKE_MODULE", t, BRAKE_PRESSED=brake), self.frame("STEER_TORQUE_SENSOR", t)]
        for i in range(16):
            if i == 0 and lead is not None:
                d, lat, rel = lead
                out.append(self.frame("TRACK_A_0", t, LONG_DIST=d, LAT_DIST=lat, REL_SPEED=rel, VALID=1))
            else:
                out.append(self.frame(f"TRACK_A_{i}", t, LONG_DIST=327.0, VALID=0))
        return out


class Rig:
    """The RAV4 interface in a lockstep EcuNode on a virtual bus; every frame also through panda's own code
    (:class:`panda_helpers.PandaFeed`: the tracks on the radar's bus, the rest on bus 0)."""

    def __init__(self, allow_unverified: bool = True, table=None) -> None:
        from fs_ecu.ecu.node import EcuNode
        from fs_ecu.vehicles.toyota_rav4_tss2.interface import ToyotaRav4Tss2Interface
        from fs_ecu.model.config import load_config
        from panda_helpers import PandaFeed
        from hil.vehicle_side import virtual_channel

        self.config = load_config("toyota_rav4_tss2")
        ch = virtual_channel("toyota-test")
        self.car_bus = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
        self.ecu_bus = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
        self.itf = ToyotaRav4Tss2Interface(self.config)
        self.node = EcuNode(self.ecu_bus, self.config, table, allow_unverified=allow_unverified, interface=self.itf)
        self.car = Car()
        self.panda = PandaFeed()
        self.acc: list[tuple[float, dict[str, float]]] = []
        self.t = 0.0

    def tick(self, skip: tuple[str, ...] = (), extra: list[can.Message] = (), **state) -> None:
        """One 10 ms tick: every input frame (but `skip`), `extra`, the ECU serviced, its frames read."""
        t = round(self.t, 6)
        frames = [m for m in self.car.cycle(t, **state) if self.car.layouts_by_id.get(m.arbitration_id) not in skip]
        for msg in frames + list(extra):
            self.car_bus.send(msg)
            self.panda.rx(msg)
        self.node.service(t)
        while (msg := self.car_bus.recv(timeout=0)) is not None:
            msg.timestamp = t
            self.panda.tx(msg)
            if msg.arbitration_id == 0x343:
                self.acc.append((t, self.car.layouts["ACC_CONTROL"].unpack(msg.data)))
        self.t += 0.01

    def run(self, seconds: float, **state) -> list[tuple[float, dict[str, float]]]:
        n0 = len(self.acc)
        for _ in range(int(round(seconds / 0.01))):
            self.tick(**state)
        return self.acc[n0:]

    def close(self) -> None:
        self.car_bus.shutdown()
        self.ecu_bus.shutdown()
