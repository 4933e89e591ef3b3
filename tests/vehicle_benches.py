"""Every vehicle behind one test API, for the contract tests (tests/test_ecu_contract.py).

A :class:`VehicleBench` is the real EcuNode with the vehicle's real interface
(``fs_ecu.vehicles.make_interface``) on python-can's virtual bus, fed real frames by that
vehicle's car (:class:`FsCar`: our DBC, CRC and counter; :class:`Rav4Car`: opendbc's layouts, the
Toyota checksum). The car turns physical inputs (gap, relative speed, ego speed; None silences an
input, an infinite gap is a radar that sees no target) into the frames due at each 10 ms tick, and lists frames the interface must reject with a
given reason (or accept). The bench records the CarControl of every command cycle and every frame
the ECU sent, so a contract reads the same things whatever the vehicle.

:data:`CARS` is the one list of vehicles here; a new vehicle adds its car (and the test
``test_every_vehicle_has_a_contract_car`` fails until it does).
"""

from __future__ import annotations

import math
from typing import Any, Iterator

import can

from fs_ecu.can.codec import Reject
from fs_ecu.can.crc import frame_crc
from fs_ecu.ecu.interface import CarControl, CarState
from fs_ecu.ecu.node import EcuNode
from fs_ecu.model.config import EcuConfig
from fs_ecu.model.table import SafetyTable
from fs_ecu.vehicles import make_interface
from hil.vehicle_side import FsVehicleSide, virtual_channel

DT = 0.01    # bench tick (s)
#: a rejection case: (label, frame, the reason it is rejected for; None: it must be accepted)
Case = tuple[str, can.Message, "Reject | None"]


class FsCar:
    """Our DBC's car: EGO_SPEED every 2 ticks (50 Hz), RADAR_LEAD every 5 (20 Hz), through FsVehicleSide."""

    #: the vehicle's profiles (its command rate and layouts fit each of them)
    PROFILES = ("paper", "original_distance", "original_headway", "paper_literal")
    #: the input silenced by each name of the stale-input contract
    SILENT = ("radar", "ego")

    def __init__(self, bus: can.BusABC) -> None:
        self.side = FsVehicleSide(bus)

    def frames(self, k: int, t: float, gap: float | None, rel: float, ego: float | None) -> list[can.Message]:
        out = []
        if ego is not None and k % 2 == 0:
            out.append(self.side.ego_frame(ego, t))
        if gap is not None and k % 5 == 0:   # gap inf: the radar sees no target
            out.append(self.side.radar_frame(0.0, 0.0, 0, t) if gap == math.inf else
                       self.side.radar_frame(gap, rel, 1, t))
        return out

    def cases(self, t: float) -> Iterator[Case]:
        """Raw values one LSB either side of every DBC limit of every input signal; a wrong DLC, an extended ID."""
        codec = self.side.codec
        db = codec.db
        for message, signal in (("EGO_SPEED", "SPEED"), ("RADAR_LEAD", "LEAD_GAP"), ("RADAR_LEAD", "LEAD_REL_SPEED")):
            msg = db.get_message_by_name(message)
            sig = msg.get_signal_by_name(signal)
            raw_lo = round((sig.minimum - sig.offset) / sig.scale)
            raw_hi = round((sig.maximum - sig.offset) / sig.scale)
            fits = range(-(1 << (sig.length - 1)), 1 << (sig.length - 1)) if sig.is_signed else range(1 << sig.length)
            phys = {"SPEED": 10.0} if message == "EGO_SPEED" else {"LEAD_GAP": 30.0, "LEAD_REL_SPEED": 0.0,
                                                                     "LEAD_VALID": 1}
            base = {n: round((v - msg.get_signal_by_name(n).offset) / msg.get_signal_by_name(n).scale)
                    for n, v in phys.items()}
            for raw in (raw_lo - 1, raw_lo, raw_lo + 1, raw_hi - 1, raw_hi, raw_hi + 1):
                if raw not in fits:
                    continue
                genuine = codec.encode(message, phys, t)   # not sent: it only takes the stream's next counter
                data = bytearray(msg.encode({**base, signal: raw, "COUNTER": genuine.data[6] & 0x0F, "CHECKSUM": 0},
                                            scaling=False, strict=False, padding=False))
                data[7] = frame_crc(msg.frame_id, data[:7])
                yield (f"{signal}={raw}", can.Message(arbitration_id=msg.frame_id, data=data, is_extended_id=False),
                       None if raw_lo <= raw <= raw_hi else Reject.RANGE)
        good = codec.encode("EGO_SPEED", {"SPEED": 10.0}, t)
        yield ("dlc", can.Message(arbitration_id=good.arbitration_id, data=good.data[:7], is_extended_id=False),
               Reject.DLC)
        yield ("extended", can.Message(arbitration_id=good.arbitration_id, data=good.data, is_extended_id=True),
               Reject.FRAME_TYPE)


class Rav4Car:
    """The RAV4 TSS2's car: every input frame each tick (all 16 track slots, the lead in slot 0, in lane)."""

    PROFILES = ("toyota_rav4_tss2",)
    SILENT = ("radar", "ego")
    _SILENCED = {"radar": tuple(f"TRACK_A_{i}" for i in range(16)), "ego": ("SPEED", "WHEEL_SPEEDS")}

    def __init__(self, bus: can.BusABC) -> None:
        from toyota_helpers import Car
        self.car = Car()

    def frames(self, k: int, t: float, gap: float | None, rel: float, ego: float | None) -> list[can.Message]:
        skip = set()
        if gap is None:
            skip |= set(self._SILENCED["radar"])
        if ego is None:
            skip |= set(self._SILENCED["ego"])
        kph = 3.6 * (ego if ego is not None else 0.0)
        lead = (gap, 0.0, rel) if gap is not None and gap != math.inf else None   # inf: no target
        frames = self.car.cycle(t, kph=kph, lead=lead)
        return [m for m in frames if self.car.layouts_by_id[m.arbitration_id] not in skip]

    def cases(self, t: float) -> Iterator[Case]:
        car = self.car
        yield "speed", car.frame("SPEED", t, SPEED=36.0), None
        yield "checksum", car.frame("SPEED", t, bad_checksum=True, SPEED=36.0), Reject.CHECKSUM
        good = car.frame("SPEED", t, SPEED=36.0)
        yield ("dlc", can.Message(arbitration_id=good.arbitration_id, data=good.data[:-1], is_extended_id=False),
               Reject.DLC)
        yield ("extended", can.Message(arbitration_id=good.arbitration_id, data=good.data, is_extended_id=True),
               Reject.FRAME_TYPE)
        yield "track", car.frame("TRACK_A_3", t, LONG_DIST=40.0, REL_SPEED=-1.0, VALID=1), None
        damaged = car.frame("TRACK_A_0", t, LONG_DIST=30.0, VALID=1)
        damaged.data[2] ^= 0x5A                        # random damage: the checksum catches it
        yield "track_damaged", damaged, Reject.CHECKSUM
        yield "track_too_close", car.frame("TRACK_A_3", t, LONG_DIST=0.2, VALID=1), Reject.RANGE   # inside the bumper
        yield "track_too_fast", car.frame("TRACK_A_3", t, LONG_DIST=40.0, REL_SPEED=-51.0, VALID=1), Reject.RANGE
        yield ("wheels_disagree", car.frame("WHEEL_SPEEDS", t, WHEEL_SPEED_FR=60.0, WHEEL_SPEED_FL=60.0,
                                            WHEEL_SPEED_RR=60.0, WHEEL_SPEED_RL=60.0), Reject.RANGE)


#: vehicle name -> its car (the tests' one list of vehicles)
CARS: dict[str, type] = {"fs_ecu": FsCar, "toyota_rav4_tss2": Rav4Car}


class VehicleBench:
    """One vehicle's interface in a lockstep EcuNode, its car on the other end of a virtual bus."""

    def __init__(self, vehicle: str, config: EcuConfig, table: SafetyTable | None, allow_unverified: bool) -> None:
        ch = virtual_channel("contract")
        self.car_bus = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
        self.ecu_bus = can.Bus(interface="virtual", channel=ch, receive_own_messages=False)
        self.config = config
        self.interface = make_interface(vehicle, config)
        self.node = EcuNode(self.ecu_bus, config, table, allow_unverified=allow_unverified, interface=self.interface)
        self.car = CARS[vehicle](self.car_bus)
        self.cycles: list[tuple[float, CarControl]] = []   # every command cycle's CarControl
        self.raw_out: list[can.Message] = []               # every frame the ECU sent
        self.t = 0.0
        self.k = 0

    @property
    def stats(self) -> Any:
        return self.interface.stats

    def send(self, msg: can.Message) -> None:
        self.car_bus.send(msg)

    def service(self, t: float) -> None:
        self.t = t
        n = self.node.controls.stats.cycles
        self.node.service(t)
        if self.node.controls.stats.cycles != n:
            self.cycles.append((t, self.node.controls.last))
        while (msg := self.car_bus.recv(timeout=0)) is not None:
            self.raw_out.append(msg)

    def drive(self, t_end: float, gap: float | None = 30.0, rel: float = 0.0, ego: float | None = 10.0,
              extra: Any = None) -> None:
        """Ticks of DT up to `t_end` with constant inputs (None: that input is silent); `extra(k)`: more frames."""
        k_end = int(round(t_end / DT))
        for k in range(self.k, k_end + 1):
            t = round(k * DT, 6)
            for msg in self.car.frames(k, t, gap, rel, ego) + (list(extra(k)) if extra else []):
                self.send(msg)
            self.service(t)
        self.k = max(self.k, k_end + 1)

    def engaged(self) -> list[bool]:
        return [cc.engaged for _t, cc in self.cycles]

    def car_state(self) -> CarState:
        """What the interface reports now (the inputs as received: quantised to the layouts)."""
        return self.interface.car_state(self.t)

    def close(self) -> None:
        self.node.shutdown(self.t + 0.001)
        for b in (self.ecu_bus, self.car_bus):
            b.shutdown()

    def __enter__(self) -> "VehicleBench":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()
