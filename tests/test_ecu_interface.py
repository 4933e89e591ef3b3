"""The typed boundary: CarState from frames, CarControl to frames, and a second vehicle behind it.

The second vehicle is a toy with its own DBC (other IDs, other signal names, an acceleration
command instead of a speed command, no status frame): the unchanged core and node drive it,
which is what adding the RAV4 interface will need.
"""

from __future__ import annotations

import math
import uuid

import can
import cantools
import pytest

from fs_ecu.can.codec import FsCodec
from fs_ecu.can.tx_channel import TxChannel
from fs_ecu.ecu.controls import Controls
from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.interface import CarControl, CarState, CodecInterface, Output
from fs_ecu.ecu.node import EcuNode
from fs_ecu.ecu.states import EcuState, Fault, Inhibit
from fs_ecu.vehicles import make_interface, vehicle_names
from fs_ecu.vehicles.fs_ecu.interface import FsEcuInterface
from fs_ecu.model.vehicle import ego_accel

from ecu_helpers import DT, Harness, config_with, vbus

_E2E = ''' SG_ COUNTER : 48|4@1+ (1,0) [0|15] "" {rx}
 SG_ CHECKSUM : 56|8@1+ (1,0) [0|255] "" {rx}
'''
TOY_DBC = f'''VERSION ""

NS_ :

BS_:

BU_: CAR ECU

BO_ 832 CAR_SPEED: 8 CAR
 SG_ V : 0|16@1+ (0.01,0) [0|70] "m/s" ECU
{_E2E.format(rx="ECU")}
BO_ 833 CAR_LEAD: 8 CAR
 SG_ D_REL : 0|16@1+ (0.01,0) [0|300] "m" ECU
 SG_ V_REL : 16|16@1- (0.01,0) [-50|50] "m/s" ECU
 SG_ STATUS : 32|1@1+ (1,0) [0|1] "" ECU
{_E2E.format(rx="ECU")}
BO_ 835 ACC_CMD: 8 ECU
 SG_ ACCEL : 0|16@1- (0.001,0) [-10|10] "m/s^2" CAR
 SG_ ACTIVE : 16|1@1+ (1,0) [0|1] "" CAR
{_E2E.format(rx="CAR")}
'''


def toy_db() -> cantools.database.can.Database:
    return cantools.database.load_string(TOY_DBC, strict=True)


class ToyInterface(CodecInterface):
    """A second vehicle in 30 lines: acceleration out, only while engaged."""

    name = "toy"

    def __init__(self, config) -> None:
        ecu = config.ecu
        self.codec = FsCodec(toy_db(), rx=("CAR_SPEED", "CAR_LEAD"), tx=("ACC_CMD",),
                             max_delta_counter=ecu.max_delta_counter,
                             timeouts={"CAR_SPEED": ecu.stale_periods * ecu.ego_period_s,
                                       "CAR_LEAD": ecu.stale_periods * ecu.radar_period_s})
        states = {s.name: s for s in self.codec.rx_states.values()}
        self.speed_state, self.lead_state = states["CAR_SPEED"], states["CAR_LEAD"]
        self.outputs = (Output(TxChannel(self.codec.db.get_message_by_name("ACC_CMD")), self.acc, "command"),)
        self.v, self.lead, self.d, self.vr = 0.0, False, math.inf, 0.0

    def apply_signals(self, name: str, sig) -> None:
        if name == "CAR_SPEED":
            self.v = sig["V"]
        else:
            self.lead = sig["STATUS"] >= 0.5
            self.d, self.vr = (sig["D_REL"], sig["V_REL"]) if self.lead else (math.inf, 0.0)

    def car_state(self, now: float) -> CarState:
        s, ld = self.speed_state, self.lead_state
        return CarState(self.v, self.lead, self.d, self.vr, s.fresh(now), not s.invalid, ld.fresh(now),
                        not ld.invalid, s.rejected + ld.rejected, cruise_available=True)

    def acc(self, cc: CarControl) -> dict:
        return {"ACCEL": cc.accel_cmd if cc.engaged else 0.0, "ACTIVE": 1 if cc.engaged else 0}


def test_a_second_vehicle_runs_on_the_unchanged_core_and_node() -> None:
    cfg = config_with()
    ch = f"toy-{uuid.uuid4().hex}-bus"
    ecu_bus, car_bus = vbus(ch), vbus(ch)
    iface = ToyInterface(cfg)
    node = EcuNode(ecu_bus, cfg, None, allow_unverified=True, interface=iface)
    car = FsCodec(toy_db(), rx=("ACC_CMD",), tx=("CAR_SPEED", "CAR_LEAD"))
    fs = FsCodec(rx=(), tx=("EGO_SPEED", "RADAR_LEAD"))
    got = []
    try:
        for k in range(101):
            t = k * DT
            if k % 2 == 0:
                car_bus.send(car.encode("CAR_SPEED", {"V": 10.0}))
                car_bus.send(fs.encode("EGO_SPEED", {"SPEED": 60.0 if k > 50 else 10.0}))  # not this car's
            if k % 5 == 0:
                car_bus.send(car.encode("CAR_LEAD", {"D_REL": 15.0, "V_REL": -1.0, "STATUS": 1}))
            node.service(t)
            while (m := car_bus.recv(timeout=0)) is not None:
                res = car.receive(m)
                assert res is not None and res[0] == "ACC_CMD", m
                got.append((t, res[1], node.controls.last))
    finally:
        node.shutdown(1.01)
        ecu_bus.shutdown()
        car_bus.shutdown()
    assert got and got[-1][1]["ACTIVE"] == 1
    for _, sig, cc in got:
        want = ego_accel(cc.speed_cmd, 10.0, cfg.vehicle) if cc.engaged else 0.0
        assert sig["ACCEL"] == pytest.approx(want, abs=0.0006)
    assert any(sig["ACCEL"] < -0.1 for _, sig, _ in got)           # closing on a lead at 15 m: braking
    assert iface.stats.unknown_ids > 0 and iface.stats.rejected_total == 0
    assert node.can_filters() == [{"can_id": fid, "can_mask": 0x7FF, "extended": False} for fid in (832, 833)]


def test_fs_ecu_interface_car_state_from_frames_and_frames_from_car_control() -> None:
    cfg = config_with()
    iface = FsEcuInterface(cfg)
    car = FsCodec(rx=(), tx=("EGO_SPEED", "RADAR_LEAD"))
    assert iface.receive(car.encode("EGO_SPEED", {"SPEED": 12.34}), 1.0) is True
    assert iface.receive(car.encode("RADAR_LEAD", {"LEAD_GAP": 25.5, "LEAD_REL_SPEED": -1.25,
                                                   "LEAD_VALID": 1}), 1.0) is True
    assert iface.receive(can.Message(arbitration_id=0x123, data=b"\x00"), 1.0) is None
    cs = iface.car_state(1.0)
    assert (cs.ego_speed, cs.lead_valid, cs.lead_gap, cs.lead_rel_speed) == (12.34, True, 25.5, -1.25)
    assert cs.ego_fresh and cs.ego_valid and cs.radar_fresh and cs.radar_valid and cs.frames_rejected == 0
    assert cs.cruise_enabled is None and cs.gas_pressed is None and cs.brake_pressed is None
    # freshness per input, from its own receive state and timeout (3 periods)
    cs = iface.car_state(1.0 + 3 * 0.02 + 0.001)
    assert not cs.ego_fresh and cs.radar_fresh
    # a rejected frame: that input invalid, counted
    bad = car.encode("RADAR_LEAD", {"LEAD_GAP": 1.0, "LEAD_REL_SPEED": 0.0, "LEAD_VALID": 1})
    bad.data[7] ^= 1
    assert iface.receive(bad, 1.01) is False
    cs = iface.car_state(1.01)
    assert not cs.radar_valid and cs.ego_valid and cs.frames_rejected == 1
    # CarControl -> frames: byte-identical to the codec's cantools encoding
    cc = CarControl(12.5, -1.0, True, 2, GuardState.OVERRIDE, EcuState.ACTIVE, int(Fault.GUARD_OVERRIDE),
                    Inhibit.NONE, 1e9, 0xBEEF)
    ref = FsCodec()
    for out in iface.outputs:
        sig = out.signals(cc)
        assert out.channel.frame(sig).data == ref.encode_data(out.channel.name, sig, 0)
    assert iface.status_signals(cc)["GUARD_VALUE"] == 327.67 and cc.fault_flags is Fault.GUARD_OVERRIDE
    assert make_interface("fs_ecu", cfg).name == "fs_ecu" and set(vehicle_names()) == {"fs_ecu", "toyota_rav4_tss2"}
    with pytest.raises(ValueError, match="no vehicle interface"):
        make_interface("rav4", cfg)


def test_tx_channel_counter_advances_only_on_commit() -> None:
    ch = TxChannel(FsCodec().db.get_message_by_name("CRUISE_CMD"))
    sig = {"SPEED_CMD": 1.0, "ENGAGED": 0, "REGION": 0, "GUARD_STATE": 0}
    assert [ch.frame(sig).data[6] & 0xF for _ in range(3)] == [0, 0, 0]   # packed, never sent
    for _ in range(17):
        ch.commit()
    assert ch.frame(sig).data[6] & 0xF == 1 and ch.sent == 17


def test_core_accel_command_is_the_vehicle_models() -> None:
    cfg = config_with(reengage_cycles=1)
    core = Controls(cfg, allow_unverified=True)
    cs = CarState(10.0, True, 12.0, -2.0, True, True, True, True)
    cc = core.step(cs, 0.0)
    assert cc.engaged and cc.state is EcuState.ACTIVE and cc.inhibit is Inhibit.NONE
    a = (cc.speed_cmd - 10.0) / cfg.vehicle.tau
    assert cc.accel_cmd == pytest.approx(min(max(a, cfg.vehicle.u_min), cfg.vehicle.u_max))
    # an invalid input: disengaged next cycle, the fault named
    cc = core.step(CarState(10.0, True, 12.0, -2.0, True, True, True, False, frames_rejected=1), 0.05)
    assert not cc.engaged and cc.faults & Fault.RADAR_INVALID and cc.faults & Fault.FRAME_REJECTED
    assert cc.guard_state is GuardState.DISABLED and cc.inhibit is Inhibit.INPUTS


def test_harness_node_exposes_the_interface_and_the_core() -> None:
    with Harness(config_with()) as h:
        h.drive(0.6)
        assert isinstance(h.node.interface, FsEcuInterface)
        assert h.node.stats.core is h.node.controls.stats
        assert not hasattr(h.node, "core")                        # one core: the node's Controls
