"""The typed boundary's rules, each pinned so a wrong line fails a test (benchmarks/mutation).

CarState's optional fields default to "this vehicle has no such signal", a CarControl's fault bits
read as flags, and a codec-checked interface answers accepted / rejected / not ours per frame, with
kernel filters for exactly its IDs (fs_ecu/ecu/interface.py).
"""

from __future__ import annotations

import math

import can
import pytest

from fs_ecu.can.codec import FsCodec
from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.interface import CarControl, CarState
from fs_ecu.ecu.states import EcuState, Fault, Inhibit
from fs_ecu.vehicles.fs_ecu.interface import FsEcuInterface
from fs_ecu.vehicles.fs_ecu.values import CMD, EGO, RADAR, STATUS

from ecu_helpers import config_with


def test_car_state_optional_fields_default_to_no_such_signal() -> None:
    cs = CarState(10.0, True, 20.0, -1.0, True, True, True, True)
    assert cs.frames_rejected == 0
    assert (cs.cruise_available, cs.cruise_enabled, cs.gas_pressed, cs.brake_pressed, cs.set_speed,
            cs.ego_accel) == (None, None, None, None, None, None)


def test_car_control_defaults_and_fault_flags() -> None:
    cc = CarControl(5.0, -1.0, True, 2, GuardState.NOMINAL, EcuState.ACTIVE,
                    int(Fault.RADAR_STALE | Fault.TX_ERROR), Inhibit.NONE)
    assert math.isnan(cc.guard_value) and cc.table_id == 0
    assert cc.fault_flags == Fault.RADAR_STALE | Fault.TX_ERROR and isinstance(cc.fault_flags, Fault)


def test_an_interface_answers_accepted_rejected_or_not_ours() -> None:
    iface = FsEcuInterface(config_with())
    car = FsCodec(rx=(), tx=("EGO_SPEED", "RADAR_LEAD"))
    ok = car.encode(EGO, {"SPEED": 12.5})
    assert iface.receive(ok, 1.0) is True and iface.car_state(1.0).ego_speed == 12.5
    bad = can.Message(arbitration_id=ok.arbitration_id, data=bytes(ok.data[:-1]) + bytes([ok.data[-1] ^ 0xFF]),
                      is_extended_id=False)
    assert iface.receive(bad, 1.01) is False
    assert iface.receive(can.Message(arbitration_id=0x7AB, data=b"\x00" * 8, is_extended_id=False), 1.02) is None
    assert iface.stats is iface.codec.stats and iface.stats.rejected_total == 1 and iface.stats.unknown_ids == 1
    assert iface.car_state(1.02).ego_speed == 12.5            # the rejected frame changed nothing


def test_an_interface_receives_and_filters_exactly_its_ids() -> None:
    iface = FsEcuInterface(config_with())
    ids = tuple(iface.codec.rx_states)
    assert iface.rx_ids == ids and len(ids) == 2
    assert iface.can_filters() == [{"can_id": fid, "can_mask": 0x7FF, "extended": False} for fid in ids]


def test_outputs_by_name() -> None:
    iface = FsEcuInterface(config_with())
    assert iface.output(CMD).channel.name == CMD and iface.output(STATUS).every == "status"
    with pytest.raises(KeyError, match=r"FsEcuInterface sends no 'RADAR_LEAD'"):
        iface.output(RADAR)


def test_something_that_is_not_a_frame_is_not_ours_and_never_raises() -> None:
    iface = FsEcuInterface(config_with())
    assert iface.receive(object(), 1.0) is None        # type: ignore[arg-type]  # a wrong type on purpose: the refusal is what is tested
    assert iface.car_state(1.0).frames_rejected == 0
