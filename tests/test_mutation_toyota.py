"""The Toyota checksum's rules pinned for mutation testing (benchmarks/mutation): sum, length, last byte."""

from __future__ import annotations

import math
from types import MappingProxyType

import can
import numpy as np
import pytest

from fs_ecu.can.codec import Reject
from fs_ecu.can.opendbc_dbc import merged_database
from fs_ecu.model.config import ConfigError, load_config
from fs_ecu.model.lead_selection import NO_TARGET_M, LeadSelectorParams
from fs_ecu.vehicles.toyota_rav4_tss2 import maneuvers
from fs_ecu.vehicles.toyota_rav4_tss2.carstate import ToyotaReceiver
from fs_ecu.vehicles.toyota_rav4_tss2.interface import ToyotaRav4Tss2Interface
from fs_ecu.vehicles.toyota_rav4_tss2.logprofiles import LOG_PROFILES, checksum_vectorized
from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.interface import CarControl, CarState
from fs_ecu.ecu.states import EcuState, Inhibit
from fs_ecu.vehicles.toyota_rav4_tss2.carcontroller import (ACTUATING_GUARD_STATES, GUARD_ACTUATION, PANDA_ACCEL_MAX,
                                                             PANDA_ACCEL_MIN, AccelLimits, ToyotaAccel)
from fs_ecu.vehicles.toyota_rav4_tss2.checksum import checksum_ok, toyota_checksum, with_checksum
from fs_ecu.vehicles.toyota_rav4_tss2.txchannel import ToyotaTxChannel
from fs_ecu.vehicles.toyota_rav4_tss2.values import PT_DBC, RADAR_DBC

from toyota_helpers import Car

SPEED = bytes.fromhex("000000001D0B7A5E")   # ID 0x0B4: 0xB4 + 0x00 + 8 + 0x1D + 0x0B + 0x7A = 0x15E -> 0x5E


def test_the_checksum_is_the_byte_sum_of_id_length_and_data() -> None:
    assert toyota_checksum(0x0B4, SPEED) == 0x5E
    assert toyota_checksum(0x2E4, bytes(5)) == (0xE4 + 0x02 + 5) & 0xFF
    assert checksum_ok(0x0B4, SPEED)
    assert not checksum_ok(0x0B4, SPEED[:7] + b"\x5F")


def test_an_explicit_length_sets_both_the_sum_and_the_bytes_counted() -> None:
    data = bytes([1, 2, 3, 4, 5, 6, 7, 8])
    assert toyota_checksum(0x100, data, 5) == (0x00 + 0x01 + 5 + 1 + 2 + 3 + 4) & 0xFF
    assert toyota_checksum(0x100, data) == (0x01 + 8 + sum(data[:7])) & 0xFF


def test_an_empty_frame_never_passes_and_a_one_byte_frame_carries_only_the_base() -> None:
    assert checksum_ok(0x0B4, b"") is False
    assert checksum_ok(0x0B4, bytes([(0xB4 + 1) & 0xFF])) is True
    assert checksum_ok(0x0B4, bytes([0xB4])) is False


def test_with_checksum_writes_the_last_byte_in_place() -> None:
    frame = bytearray(SPEED[:7] + b"\x00")
    out = with_checksum(0x0B4, frame)
    assert out is frame and bytes(frame) == SPEED


# ------------------------------------------------------------------------------------------ transmit

def _channel(name: str) -> ToyotaTxChannel:
    return ToyotaTxChannel(merged_database(PT_DBC, RADAR_DBC).get_message_by_name(name))


def _counter(ch: ToyotaTxChannel, data: bytes) -> int:
    return int(merged_database(PT_DBC, RADAR_DBC).get_message_by_name(ch.name).decode(bytes(data))["COUNTER"])


def test_a_channel_sends_standard_frames_of_its_message_with_the_time_given() -> None:
    ch = _channel("STEERING_LKA")
    assert (ch.name, ch.frame_id, ch.counter, ch.sent) == ("STEERING_LKA", 0x2E4, 0, 0)
    for signals in ({"STEER_REQUEST": 0}, MappingProxyType({"STEER_REQUEST": 0})):
        msg = ch.frame(signals, 1.5)
        assert (msg.arbitration_id, msg.is_extended_id, msg.timestamp, len(msg.data)) == (0x2E4, False, 1.5, 5)
        assert checksum_ok(0x2E4, bytes(msg.data))
    assert ch.frame({"STEER_REQUEST": 0}).timestamp == 0.0


def test_the_counter_advances_on_commit_only_and_wraps_at_its_field() -> None:
    ch = _channel("STEERING_LKA")
    const = MappingProxyType({"STEER_REQUEST": 0})
    first = ch.frame(const)
    assert ch.frame(const).data == first.data                  # a constant signal set: packed once per counter
    assert _counter(ch, first.data) == 0 and _counter(ch, ch.frame({"STEER_REQUEST": 0}).data) == 0
    ch.commit()
    assert (ch.counter, ch.sent) == (1, 1)
    assert _counter(ch, ch.frame(const).data) == 1 and _counter(ch, ch.frame({"STEER_REQUEST": 0}).data) == 1
    for _ in range(63):
        ch.commit()
    assert (ch.counter, ch.sent) == (0, 64)                    # a 6-bit counter wraps after 63
    other = MappingProxyType({"STEER_REQUEST": 1})                # another constant set: its own frames
    assert ch.frame(other).data != ch.frame(const).data


def test_a_message_without_a_counter_keeps_counter_zero() -> None:
    ch = _channel("ACC_CONTROL")
    ch.commit()
    ch.commit()
    assert (ch.counter, ch.sent) == (0, 2)
    assert checksum_ok(0x343, bytes(ch.frame({"ACCEL_CMD": 0.5}).data))


# ------------------------------------------------------------------------------------------ ACC_CONTROL's rules
def _accel(**lim: float) -> ToyotaAccel:
    a = ToyotaAccel(AccelLimits(**lim))
    a.observe(cruise_active=True, brake_pressed=False, moving=True)
    return a


def _cc(req: float, engaged: bool = True, state: EcuState = EcuState.ACTIVE,
        guard: GuardState = GuardState.NOMINAL) -> CarControl:
    return CarControl(0.0, req, engaged, 2, guard, state, 0, Inhibit.NONE)


def _cmd(a: ToyotaAccel, req: float, dt: float = 0.03, cruise_state: int = 8, gas_released: bool = True,
         brake_pressed: bool = False, acc_faulted: bool = False, inputs_ok: bool = True,
         fault_reason: str | None = None, **cc) -> tuple[float, int, int, int]:
    return a.command(_cc(req, **cc), 0.0, dt, cruise_state=cruise_state, gas_released=gas_released,
                     brake_pressed=brake_pressed, acc_faulted=acc_faulted, inputs_ok=inputs_ok,
                     fault_reason=fault_reason)


def test_accel_limits_must_lie_within_pandas() -> None:
    AccelLimits(u_min=-3.5, u_max=2.0)
    for u_min, u_max in ((-3.6, 1.5), (-3.0, 2.1), (0.0, 1.5), (-3.0, 0.0)):
        with pytest.raises(ValueError, match=rf"^ACCEL_CMD bounds \[{u_min}, {u_max}\] must lie within panda's "
                                             r"\[-3\.5, 2\.0\] m/s\^2$"):
            AccelLimits(u_min=u_min, u_max=u_max)
    lim = AccelLimits()
    assert (lim.u_min, lim.u_max, lim.rise_jerk, lim.permit_on, lim.permit_off) == (-3.0, 1.5, 4.0, 0.2, 0.3)


def test_controls_allowed_follows_pandas_edges() -> None:
    a = ToyotaAccel(AccelLimits())
    assert not a.allowed and (a.accel, a.permit_braking, a.cancelling, a.cancels) == (0.0, 1, False, 0)
    a.observe(cruise_active=True, brake_pressed=False, moving=True)
    assert a.allowed                                            # the rising edge
    a.observe(cruise_active=True, brake_pressed=True, moving=True)
    assert not a.allowed                                        # a brake press while moving
    a.observe(cruise_active=True, brake_pressed=False, moving=True)
    assert not a.allowed                                        # no new edge: stays off
    a.observe(cruise_active=False, brake_pressed=False, moving=True)
    a.observe(cruise_active=True, brake_pressed=True, moving=False)
    assert not a.allowed                                        # a new press at standstill ends it too
    a.observe(cruise_active=False, brake_pressed=False, moving=False)
    a.observe(cruise_active=True, brake_pressed=False, moving=False)
    a.observe(cruise_active=True, brake_pressed=True, moving=False)
    assert not a.allowed
    a.observe(cruise_active=False, brake_pressed=True, moving=False)
    a.observe(cruise_active=True, brake_pressed=True, moving=False)
    assert a.allowed                                            # a held pedal at standstill: not a new press
    a.observe(cruise_active=True, brake_pressed=True, moving=True)
    assert not a.allowed                                        # held while moving ends it


def test_each_zero_reason_in_its_order() -> None:
    cases = [({"cruise_state": 7}, "cruise_state"), ({"gas_released": False}, "gas"), ({"brake_pressed": True}, "brake"),
             ({"acc_faulted": True}, "acc_faulted"), ({"inputs_ok": False}, "inputs"), ({"engaged": False}, "not_engaged"),
             ({"state": EcuState.FAIL_SAFE}, "not_engaged"), ({"guard": GuardState.UNVERIFIED}, "guard")]
    for kw, reason in cases:
        a = _accel()
        assert _cmd(a, 1.0, **kw)[0] == 0.0 and a.zero_reasons == {reason: 1}, kw
    a = ToyotaAccel(AccelLimits())
    assert _cmd(a, 1.0)[0] == 0.0 and a.zero_reasons == {"not_allowed": 1}
    a = _accel()
    assert _cmd(a, 1.0, cruise_state=7, gas_released=False)[0] == 0.0 and a.zero_reasons == {"cruise_state": 1}
    for g in (GuardState.NOMINAL, GuardState.OVERRIDE, GuardState.OUTSIDE_FS, GuardState.NO_LEAD, GuardState.DISABLED):
        assert _cmd(_accel(), -1.0, guard=g)[0] == -1.0, g


def test_a_fault_after_the_hand_over_cancels_until_the_cruise_drops() -> None:
    a = _accel()
    assert _cmd(a, -1.0) == (-1.0, 1, 1, 0)
    assert _cmd(a, -1.0, fault_reason="inputs") == (0.0, 1, 1, 1)
    assert (a.cancels, a.faults, a.cancelling, a.allowed) == (1, {"inputs": 1}, True, False)
    assert _cmd(a, -1.0, fault_reason="inputs") == (0.0, 1, 1, 1)
    assert a.cancels == 1 and a.zero_reasons == {"cancel": 2}
    a.observe(cruise_active=True, brake_pressed=False, moving=True)
    assert a.cancelling
    a.observe(cruise_active=False, brake_pressed=False, moving=True)
    assert not a.cancelling and _cmd(a, -1.0)[3] == 0
    b = ToyotaAccel(AccelLimits())
    assert _cmd(b, -1.0, fault_reason="inputs") == (0.0, 1, 1, 0) and b.cancels == 0   # not handed over: no cancel


def test_the_request_rises_by_the_jerk_limit_and_falls_at_once() -> None:
    a = _accel()
    assert _cmd(a, 1.5)[0] == 0.12                               # 4 m/s^3 x 30 ms
    assert _cmd(a, 1.5)[0] == 0.24
    assert _cmd(a, 1.5, dt=0.0)[0] == 0.24 and _cmd(a, 1.5, dt=-0.03)[0] == 0.24
    assert _cmd(a, -2.5)[0] == -2.5 and a.accel == -2.5
    assert _cmd(a, -9.0)[0] == -3.0                              # the profile's u_min
    assert _cmd(a, math.nan)[0] == -2.88                         # NaN: a request of 0, reached at the jerk limit


def test_pandas_bounds_are_the_last_line() -> None:
    a = _accel(u_min=-3.5, u_max=2.0, rise_jerk=1000.0)
    assert _cmd(a, 5.0)[0] == 2.0 and _cmd(a, -9.0)[0] == -3.5


def test_accel_cmd_is_rounded_to_its_resolution() -> None:
    a = _accel()
    assert _cmd(a, -1.23456)[0] == -1.235 and a.accel == -1.235


def test_permit_braking_has_hysteresis() -> None:
    a = _accel(rise_jerk=1000.0)
    assert _cmd(a, 0.25)[1] == 1                                 # between the thresholds: unchanged (1)
    assert _cmd(a, 0.3)[1] == 1                                  # at permit_off: unchanged
    assert _cmd(a, 0.31)[1] == 0
    assert _cmd(a, 0.25)[1] == 0 and _cmd(a, 0.2)[1] == 0        # at permit_on: unchanged
    assert _cmd(a, 0.19)[1] == 1


def test_release_standstill_is_zero_at_standstill_without_a_pull_away() -> None:
    a = _accel()
    assert _cmd(a, 0.0, cruise_state=7)[2] == 0 and _cmd(a, -1.0, cruise_state=7)[2] == 0
    assert _cmd(a, 0.5, cruise_state=7)[2] == 1 and _cmd(a, 0.0, cruise_state=8)[2] == 1
    assert _cmd(a, math.nan, cruise_state=7)[2] == 0


def test_the_guard_table_classifies_every_state() -> None:
    assert set(GUARD_ACTUATION) == set(GuardState)
    assert ACTUATING_GUARD_STATES == frozenset(GuardState) - {GuardState.UNVERIFIED}
    assert (PANDA_ACCEL_MIN, PANDA_ACCEL_MAX) == (-3.5, 2.0)


def test_a_brake_press_in_the_first_frame_is_a_new_press() -> None:
    a = ToyotaAccel(AccelLimits())
    a.observe(cruise_active=True, brake_pressed=True, moving=False)
    assert not a.allowed


def test_every_cancel_and_its_fault_are_counted() -> None:
    a = _accel()
    for _ in range(2):
        _cmd(a, -1.0, fault_reason="inputs")
        a.observe(cruise_active=False, brake_pressed=False, moving=True)
        a.observe(cruise_active=True, brake_pressed=False, moving=True)
    assert a.cancels == 2 and a.faults == {"inputs": 2}


# ------------------------------------------------------------------------------------------ identify and decode
def test_identify_reads_speed_in_km_h_and_the_held_accel_cmd() -> None:
    assert maneuvers.MESSAGES == ("ACC_CONTROL", "SPEED", "PCM_CRUISE")
    assert maneuvers.database().get_message_by_name("ACC_CONTROL").frame_id == 0x343
    t = np.array([0.0, 0.1])
    assert maneuvers.response({}) is None and maneuvers.response({"SPEED": {"t": t[:1], "SPEED": t[:1]}}) is None
    got_t, got_v = maneuvers.response({"SPEED": {"t": t, "SPEED": np.array([36.0, 72.0])}})
    assert got_t is t and got_v.tolist() == pytest.approx([10.0, 20.0])
    assert maneuvers.request_on_grid({}, t, t, None) is None
    assert maneuvers.request_on_grid({"ACC_CONTROL": {"t": t[:0], "ACCEL_CMD": t[:0]}}, t, t, None) is None
    acc = {"t": np.array([0.05, 0.15]), "ACCEL_CMD": np.array([-1.0, 0.5])}
    grid = np.array([0.0, 0.05, 0.1, 0.15, 0.2])
    a, engaged = maneuvers.request_on_grid({"ACC_CONTROL": acc}, grid, grid, None)
    assert a.tolist() == [0.0, -1.0, -1.0, 0.5, 0.5] and engaged.tolist() == [False, True, True, True, True]
    pcm = {"t": np.array([0.0, 0.1, 0.12]), "CRUISE_ACTIVE": np.array([1.0, 1.0, 0.0]),
           "GAS_RELEASED": np.array([1.0, 0.0, 1.0]), "CRUISE_STATE": np.array([8.0, 7.0, 8.0])}
    a, engaged = maneuvers.request_on_grid({"ACC_CONTROL": acc, "PCM_CRUISE": pcm}, grid, grid, None)
    assert a.tolist() == [0.0, -1.0, 0.0, 0.5, 0.5]              # standstill (CRUISE_STATE 7) at 0.1: 0
    assert engaged.tolist() == [False, True, False, False, False]  # gas pressed at 0.1, cruise off from 0.12
    a2, e2 = maneuvers.request_on_grid({"ACC_CONTROL": acc, "PCM_CRUISE": {k: v[:0] for k, v in pcm.items()}},
                                       grid, grid, None)
    assert a2.tolist() == [0.0, -1.0, -1.0, 0.5, 0.5] and e2.tolist() == [False, True, True, True, True]


def test_the_vectorized_checksum_is_the_frames_own() -> None:
    rows = np.array([list(SPEED), [0xFF] * 7 + [0]], dtype=np.uint8)
    got = checksum_vectorized(0x0B4, rows, 8)
    assert got.dtype == np.uint8 and got.tolist() == [0x5E, toyota_checksum(0x0B4, bytes([0xFF] * 7 + [0]))]
    assert checksum_vectorized(0x2E4, np.array([[1, 2, 3, 4, 0]], dtype=np.uint8), 5).tolist() == \
        [toyota_checksum(0x2E4, bytes([1, 2, 3, 4, 0]))]
    assert [p.name for p in LOG_PROFILES] == ["toyota_rav4_tss2", "toyota_rav4_tssp"]


# ------------------------------------------------------------------------------------------ the receive side
def _rx() -> ToyotaReceiver:
    return ToyotaReceiver(load_config("toyota_rav4_tss2"))


def test_each_rejection_has_its_reason_and_marks_its_input() -> None:
    car, rx = Car(), _rx()
    good = car.frame("STEER_TORQUE_SENSOR")
    assert rx.receive(good, 1.0) is True and rx.stats.accepted["STEER_TORQUE_SENSOR"] == 1
    st = rx.by_name["STEER_TORQUE_SENSOR"]
    assert (st.last_valid_t, st.invalid) == (1.0, False)
    ext = can.Message(arbitration_id=good.arbitration_id, data=good.data, is_extended_id=True)
    short = can.Message(arbitration_id=good.arbitration_id, data=bytes(good.data[:-1]), is_extended_id=False)
    bad = car.frame("STEER_TORQUE_SENSOR", bad_checksum=True)
    for msg, reason in ((ext, Reject.FRAME_TYPE), (short, Reject.DLC), (bad, Reject.CHECKSUM)):
        assert rx.receive(msg, 1.1) is False and rx.stats.rejected[reason] == 1, reason
    assert st.invalid and st.rejected == 3 and rx.panda_checked_rejects == 3
    assert rx.rejected == 3 and st.last_valid_t == 1.0
    assert rx.receive(car.frame("SPEED", bad_checksum=True, SPEED=10.0), 1.2) is False
    assert rx.panda_checked_rejects == 3                         # SPEED is not one of panda's RX checks
    assert rx.receive(car.frame("BRAKE_MODULE", BRAKE_PRESSED=1), 1.2) is True and rx.brake_pressed
    assert rx.receive(can.Message(arbitration_id=0x7FF, data=b"", is_extended_id=False), 1.2) is None
    assert rx.stats.rejected[Reject.UNKNOWN_ID] == 1


def test_a_track_that_says_valid_must_be_a_possible_object() -> None:
    car, rx = Car(), _rx()
    assert rx.receive(car.frame("TRACK_A_3", LONG_DIST=0.4, REL_SPEED=0.0, VALID=1), 1.0) is False
    assert rx.receive(car.frame("TRACK_A_3", LONG_DIST=20.0, REL_SPEED=-51.0, VALID=1), 1.0) is False
    assert rx.stats.rejected[Reject.RANGE] == 2 and rx.panda_checked_rejects == 0
    assert rx.receive(car.frame("TRACK_A_3", LONG_DIST=0.52, LAT_DIST=1.0, REL_SPEED=-50.0, VALID=1), 1.0) is True
    assert (rx.track_dist[3], rx.track_lat[3], rx.track_rel[3], rx.track_valid[3]) == \
        (pytest.approx(0.52), 1.0, -50.0, True)
    assert rx.receive(car.frame("TRACK_A_3", LONG_DIST=0.2, REL_SPEED=-51.0, VALID=0), 1.0) is True
    assert rx.track_valid[3] is False and rx.track_dist[3] == NO_TARGET_M     # not a target: no range check


def test_wheel_speeds_must_agree_with_a_fresh_speed() -> None:
    car, rx = Car(), _rx()
    w = {f"WHEEL_SPEED_{k}": 90.0 for k in ("FR", "FL", "RR", "RL")}
    assert rx.receive(car.frame("WHEEL_SPEEDS", **w), 1.0) is True          # no SPEED yet: nothing to compare
    assert rx.receive(car.frame("SPEED", SPEED=50.0), 1.0) is True and rx.speed_kph == 50.0
    assert rx.receive(car.frame("WHEEL_SPEEDS", **w), 1.0) is False and rx.stats.rejected[Reject.RANGE] == 1
    ok = {f"WHEEL_SPEED_{k}": 54.4 for k in ("FR", "FL", "RR", "RL")}     # within 2 km/h + 5 % of 50
    assert rx.receive(car.frame("WHEEL_SPEEDS", **ok), 1.0) is True
    late = 1.0 + rx.by_name["SPEED"].timeout_s + 0.01                         # SPEED stale: not compared
    assert rx.receive(car.frame("WHEEL_SPEEDS", **w), late) is True


def test_the_cruise_values_and_the_set_speed_cap() -> None:
    car, rx = Car(), _rx()
    assert rx.set_speed_cap() is None
    rx.receive(car.frame("PCM_CRUISE", CRUISE_ACTIVE=1, GAS_RELEASED=0, CRUISE_STATE=8), 1.0)
    rx.receive(car.frame("PCM_CRUISE_2", MAIN_ON=1, ACC_FAULTED=1, SET_SPEED=72.0), 1.0)
    assert (rx.cruise_active, rx.gas_released, rx.cruise_state, rx.main_on, rx.acc_faulted) == (True, False, 8, True, True)
    assert rx.set_speed_cap() == pytest.approx(20.0)
    rx.receive(car.frame("PCM_CRUISE_2", MAIN_ON=1, ACC_FAULTED=0, SET_SPEED=0.0), 1.1)
    assert rx.set_speed_cap() is None
    rx.receive(car.frame("PCM_CRUISE_2", MAIN_ON=0, ACC_FAULTED=0, SET_SPEED=72.0), 1.2)
    rx.receive(car.frame("PCM_CRUISE", CRUISE_ACTIVE=0, GAS_RELEASED=1, CRUISE_STATE=0), 1.2)
    assert rx.set_speed_cap() is None and not rx.main_on and rx.gas_released


def test_freshness_and_validity_over_a_group_of_inputs() -> None:
    car, rx = Car(), _rx()
    assert rx.powertrain_ok(0.0) == (False, True) and rx.radar_ok(0.0) == (False, True)
    for m in car.cycle(0.0):
        assert rx.receive(m, 0.0) is True, m
    assert rx.powertrain_ok(0.0) == (True, True) and rx.radar_ok(0.0) == (True, True)
    edge = min(st.timeout_s for st in rx.powertrain)
    assert rx.powertrain_ok(edge + 1e-9)[0] and not rx.powertrain_ok(edge + 1e-6)[0]
    rx.receive(car.frame("TRACK_A_5", bad_checksum=True, LONG_DIST=327.0, VALID=0), 0.0)
    assert rx.radar_ok(0.0) == (True, False)
    fr = rx.freshness(0.5)
    assert fr["SPEED"] == {"age_s": 0.5, "invalid": False} and fr["TRACK_A_5"]["invalid"] is True


# ------------------------------------------------------------------------------------------ the interface
def _rav4() -> tuple[Car, ToyotaRav4Tss2Interface]:
    return Car(), ToyotaRav4Tss2Interface(load_config("toyota_rav4_tss2"))


def _feed(car: Car, iface: ToyotaRav4Tss2Interface, t: float, **kw: object) -> None:
    for m in car.cycle(t, **kw):   # type: ignore[arg-type]  # the cycle's keyword values
        iface.receive(m, t)


def _ctl(req: float, state: EcuState = EcuState.ACTIVE, inhibit: Inhibit = Inhibit.NONE) -> CarControl:
    return CarControl(0.0, req, state is EcuState.ACTIVE, 2, GuardState.NOMINAL, state, 0, inhibit)


def test_acc_control_carries_the_request_and_its_fixed_fields() -> None:
    car, iface = _rav4()
    _feed(car, iface, 1.0)
    iface.car_state(1.0)
    sig = iface.command_signals(_ctl(-1.0))
    assert sig == {"ACCEL_CMD": -1.0, "PERMIT_BRAKING": 1, "RELEASE_STANDSTILL": 1, "CANCEL_REQ": 0, "ACC_TYPE": 1,
                   "ALLOW_LONG_PRESS": 1, "MINI_CAR": 1, "DISTANCE": 0}


def test_the_first_command_has_no_rise_budget_and_later_ones_their_own_step() -> None:
    car, iface = _rav4()
    _feed(car, iface, 1.0)
    iface.car_state(1.0)
    assert iface.command_signals(_ctl(1.0))["ACCEL_CMD"] == 0.0
    _feed(car, iface, 1.03)
    iface.car_state(1.03)
    assert iface.command_signals(_ctl(1.0))["ACCEL_CMD"] == pytest.approx(0.12)


def test_mini_car_is_a_lead_or_a_low_speed() -> None:
    car, iface = _rav4()
    _feed(car, iface, 1.0, kph=50.0, lead=None)
    iface.car_state(1.0)
    assert iface.command_signals(_ctl(0.0))["MINI_CAR"] == 0          # 13.9 m/s, no lead
    _feed(car, iface, 1.05, kph=36.0, lead=None)
    iface.car_state(1.05)
    assert iface.command_signals(_ctl(0.0))["MINI_CAR"] == 1          # 10 m/s: below 12 m/s
    _feed(car, iface, 1.10, kph=50.0)
    iface.car_state(1.10)
    assert iface.command_signals(_ctl(0.0))["MINI_CAR"] == 1          # a lead


def test_the_fault_reasons() -> None:
    car, iface = _rav4()
    _feed(car, iface, 1.0)
    iface.car_state(1.0)
    assert iface.fault_reason(_ctl(0.0)) is None
    assert iface.fault_reason(_ctl(0.0, EcuState.FAIL_SAFE, Inhibit.INPUTS)) == "fail_safe"
    assert iface.fault_reason(_ctl(0.0, EcuState.INIT, Inhibit.OUTSIDE_SAFE_SET)) == "cannot_engage"
    assert iface.fault_reason(_ctl(0.0, EcuState.INIT, Inhibit.SETTLING)) is None
    _feed(car, iface, 1.05, faulted=1)
    iface.car_state(1.05)
    assert iface.fault_reason(_ctl(0.0)) == "acc_faulted"


def test_a_rejected_panda_checked_frame_is_one_inputs_fault() -> None:
    car, iface = _rav4()
    _feed(car, iface, 1.0)
    iface.receive(car.frame("STEER_TORQUE_SENSOR", 1.0, bad_checksum=True), 1.0)
    _feed(car, iface, 1.01)                       # a good frame follows before the cycle: panda has latched
    iface.car_state(1.01)
    assert iface.fault_reason(_ctl(0.0)) == "inputs"
    _feed(car, iface, 1.02)
    iface.car_state(1.02)
    assert iface.fault_reason(_ctl(0.0)) is None


def test_the_hud_shows_the_hand_over_and_beeps_once_after_a_cancel() -> None:
    car, iface = _rav4()
    hud = iface.hud_signals(_ctl(0.0))
    assert hud["BARRIERS"] == 0 and hud["TWO_BEEPS"] == 0 and hud["LKAS_STATUS"] == 1
    _feed(car, iface, 1.0)
    iface.car_state(1.0)
    assert iface.hud_signals(_ctl(0.0))["BARRIERS"] == 1
    assert iface.command_signals(_ctl(0.0, EcuState.FAIL_SAFE, Inhibit.INPUTS))["CANCEL_REQ"] == 1
    _feed(car, iface, 1.03, cruise=0)            # the PCM drops cruise before the next LKAS_HUD
    iface.car_state(1.03)
    hud = iface.hud_signals(_ctl(0.0))
    assert hud["TWO_BEEPS"] == 1 and hud["BARRIERS"] == 0
    assert iface.hud_signals(_ctl(0.0))["TWO_BEEPS"] == 0


# ------------------------------------------------------------------------------------------ receive: edges
def _wheels(*kph: float) -> dict[str, float]:
    return dict(zip((f"WHEEL_SPEED_{k}" for k in ("FR", "FL", "RR", "RL")), kph))


def test_each_frame_type_flag_alone_is_a_frame_type_reject() -> None:
    car, rx = Car(), _rx()
    good = car.frame("SPEED", SPEED=50.0)
    remote = can.Message(arbitration_id=good.arbitration_id, is_remote_frame=True, dlc=8, is_extended_id=False)
    error = can.Message(arbitration_id=good.arbitration_id, data=good.data, is_error_frame=True, is_extended_id=False)
    fd = can.Message(arbitration_id=good.arbitration_id, data=good.data, is_fd=True, is_extended_id=False)
    for n, msg in enumerate((remote, error, fd), 1):
        assert rx.receive(msg, 1.0) is False and rx.stats.rejected[Reject.FRAME_TYPE] == n, msg
    assert rx.stats.rejected_total == 3 and rx.speed_kph == 0.0 and rx.by_name["SPEED"].last_valid_t is None


def test_the_dlc_and_the_data_length_must_both_match_the_layout() -> None:
    car, rx = Car(), _rx()
    good = car.frame("SPEED", SPEED=50.0)
    long_data = can.Message(arbitration_id=good.arbitration_id, data=good.data, dlc=7, is_extended_id=False)
    short_data = can.Message(arbitration_id=good.arbitration_id, data=good.data[:7], dlc=8, is_extended_id=False)
    assert rx.receive(long_data, 1.0) is False and rx.receive(short_data, 1.0) is False
    assert rx.stats.rejected[Reject.DLC] == 2 and rx.speed_kph == 0.0


def test_frames_are_counted_each_time() -> None:
    car, rx = Car(), _rx()
    unknown = can.Message(arbitration_id=0x7FF, data=bytes(8), is_extended_id=False)
    assert rx.receive(unknown, 1.0) is None and rx.receive(unknown, 1.1) is None
    assert rx.stats.rejected[Reject.UNKNOWN_ID] == 2
    for t in (1.0, 1.1):
        assert rx.receive(car.frame("SPEED", SPEED=50.0), t) is True
    assert rx.stats.accepted["SPEED"] == 2


def test_every_input_state_carries_its_frame_id() -> None:
    rx = _rx()
    assert rx.by_name["SPEED"].frame_id == 0x0B4 and rx.by_name["TRACK_A_15"].frame_id == 0x18F
    assert all(st.frame_id == fid for fid, st in rx.states.items()) and len(rx.states) == 22


def test_the_wheel_mean_weighs_all_four_wheels() -> None:
    car, rx = Car(), _rx()
    rx.receive(car.frame("SPEED", SPEED=50.0), 1.0)
    # mean 50: replacing any one wheel by its neighbour moves the mean by 5 km/h, past the 4.5 km/h tolerance
    assert rx.receive(car.frame("WHEEL_SPEEDS", **_wheels(20.0, 40.0, 60.0, 80.0)), 1.0) is True
    assert rx.stats.rejected[Reject.RANGE] == 0


def test_a_wheel_mean_exactly_at_the_tolerance_is_accepted() -> None:
    car, rx = Car(), _rx()
    rx.receive(car.frame("SPEED", SPEED=0.0), 1.0)               # tolerance at 0 km/h: exactly 2 km/h
    assert rx.receive(car.frame("WHEEL_SPEEDS", **_wheels(2.0, 2.0, 2.0, 2.0)), 1.0) is True
    assert rx.receive(car.frame("WHEEL_SPEEDS", **_wheels(2.01, 2.01, 2.01, 2.01)), 1.0) is False


def test_wheel_speeds_are_compared_up_to_the_last_fresh_instant_of_speed() -> None:
    car, rx = Car(), _rx()
    rx.receive(car.frame("SPEED", SPEED=50.0), 0.0)
    edge = rx.by_name["SPEED"].timeout_s + 1e-9                 # SPEED still fresh (age <= timeout + slack)
    assert rx.receive(car.frame("WHEEL_SPEEDS", **_wheels(90.0, 90.0, 90.0, 90.0)), edge) is False
    assert rx.receive(car.frame("WHEEL_SPEEDS", **_wheels(90.0, 90.0, 90.0, 90.0)),
                      math.nextafter(edge, math.inf)) is True   # stale: nothing to compare against


def test_a_valid_track_at_the_no_target_distance_is_no_target() -> None:
    car, rx = Car(), _rx()
    assert rx.receive(car.frame("TRACK_A_2", LONG_DIST=NO_TARGET_M, LAT_DIST=0.0, REL_SPEED=0.0, VALID=1), 1.0)
    assert rx.track_valid[2] is False and rx.track_dist[2] == NO_TARGET_M
    assert rx.select_lead(1.0) == (False, math.inf, 0.0)


def test_main_on_and_acc_faulted_are_their_own_bits() -> None:
    car, rx = Car(), _rx()
    rx.receive(car.frame("PCM_CRUISE_2", MAIN_ON=1, ACC_FAULTED=0, SET_SPEED=50.0), 1.0)
    assert (rx.main_on, rx.acc_faulted) == (True, False)
    rx.receive(car.frame("PCM_CRUISE_2", MAIN_ON=0, ACC_FAULTED=1, SET_SPEED=50.0), 1.1)
    assert (rx.main_on, rx.acc_faulted) == (False, True)


def test_the_set_speed_cap_from_one_km_h_and_not_before_pcm_cruise_2() -> None:
    car, rx = Car(), _rx()
    rx.receive(car.frame("PCM_CRUISE", CRUISE_ACTIVE=1, GAS_RELEASED=1, CRUISE_STATE=8), 1.0)
    assert rx.cruise_active and rx.set_speed_cap() is None      # engaged, no PCM_CRUISE_2 yet: no cap
    rx.receive(car.frame("PCM_CRUISE_2", MAIN_ON=1, ACC_FAULTED=0, SET_SPEED=1.0), 1.0)
    assert rx.set_speed_cap() == pytest.approx(1.0 / 3.6)


def test_freshness_reports_the_age_of_the_last_valid_frame() -> None:
    car, rx = Car(), _rx()
    rx.receive(car.frame("SPEED", SPEED=50.0), 0.25)
    fr = rx.freshness(1.0)
    assert fr["SPEED"] == {"age_s": 0.75, "invalid": False}
    assert fr["WHEEL_SPEEDS"] == {"age_s": None, "invalid": False} and len(fr) == 22


# ------------------------------------------------------------------------------------------ receive: the lead
def _track(car: Car, slot: int, dist: float, lat: float = 0.0, rel: float = 0.0, valid: int = 1) -> can.Message:
    return car.frame(f"TRACK_A_{slot}", LONG_DIST=dist, LAT_DIST=lat, REL_SPEED=rel, VALID=valid)


def test_no_lead_before_any_track_frame() -> None:
    assert _rx().select_lead(0.0) == (False, math.inf, 0.0)


def test_the_lead_is_the_selectors_pick_among_fresh_valid_tracks() -> None:
    car, rx = Car(), _rx()
    rx.receive(_track(car, 0, 30.0, rel=-1.0), 0.0)
    assert rx.select_lead(0.0) == (True, 30.0, -1.0)
    rx.receive(_track(car, 0, 30.0, valid=0), 0.05)
    assert rx.select_lead(0.05) == (False, math.inf, 0.0)       # the track says not valid: no lead, rel 0


def test_a_stale_track_is_not_usable_even_if_its_last_frame_said_valid() -> None:
    car, rx = Car(), _rx()
    rx.receive(_track(car, 0, 30.0), 0.0)
    edge = rx.tracks[0].timeout_s + 1e-9                        # still fresh at exactly the slack's end
    rx.receive(_track(car, 1, 0.0, valid=0), edge)              # a new scan, slot 0 not in it
    assert rx.select_lead(edge) == (True, 30.0, 0.0)
    late = math.nextafter(edge, math.inf)
    rx.receive(_track(car, 1, 0.0, valid=0), late)
    assert rx.select_lead(late) == (False, math.inf, 0.0)


def test_the_selector_steps_once_per_radar_scan() -> None:
    car, rx = Car(), _rx()
    rx.receive(_track(car, 0, 30.0), 0.0)
    assert rx.select_lead(0.0) == (True, 30.0, 0.0)
    rx.receive(_track(car, 1, 20.0), 0.05)                      # a nearer in-lane track: a challenger, 1 scan
    # command cycles between scans repeat the scan's result: the challenge counts scans (3), not calls
    assert [rx.select_lead(t) for t in (0.05, 0.06, 0.07, 0.08)] == [(True, 30.0, 0.0)] * 4
    assert rx.selector.switches == 1


def test_the_receiver_takes_the_lead_selection_parameters() -> None:
    car = Car()
    narrow = ToyotaReceiver(load_config("toyota_rav4_tss2"), LeadSelectorParams(entry_lat_m=0.5, exit_lat_m=0.5))
    default = _rx()
    for rx in (narrow, default):
        rx.receive(_track(car, 0, 30.0, lat=1.0), 0.0)
    assert default.select_lead(0.0) == (True, 30.0, 0.0)
    assert narrow.select_lead(0.0) == (False, math.inf, 0.0)   # 1 m off-centre is outside a 0.5 m lane


# ------------------------------------------------------------------------------------------ interface: CarState
def test_a_fresh_interface_reports_no_input_yet() -> None:
    _car, iface = _rav4()
    assert iface.car_state(0.0) == CarState(0.0, False, math.inf, 0.0, False, True, False, True, 0, False, False,
                                            False, False, None, None)


def test_the_car_state_while_driving_behind_a_lead() -> None:
    car, iface = _rav4()
    _feed(car, iface, 0.0, kph=36.0, gas=1, set_kph=72.0, lead=(30.0, 0.5, -1.0))
    cs = iface.car_state(0.0)
    assert cs.ego_accel is None                                  # one SPEED sample: no slope yet
    _feed(car, iface, 0.05, kph=37.8, gas=1, set_kph=72.0, lead=(30.0, 0.5, -1.0))
    cs = iface.car_state(0.05)
    assert (cs.ego_speed, cs.lead_gap, cs.lead_rel_speed, cs.set_speed, cs.ego_accel) == \
        pytest.approx((10.5, 30.0, -1.0, 20.0, 10.0))
    assert (cs.lead_valid, cs.ego_fresh, cs.ego_valid, cs.radar_fresh, cs.radar_valid, cs.frames_rejected,
            cs.cruise_available, cs.cruise_enabled, cs.gas_pressed, cs.brake_pressed) == \
        (True, True, True, True, True, 0, True, True, True, False)


def test_ego_needs_both_speed_and_wheel_speeds() -> None:
    car, iface = _rav4()
    _feed(car, iface, 0.0)
    iface.receive(car.frame("SPEED", SPEED=36.0), 0.05)          # WHEEL_SPEEDS (36 ms timeout) now stale
    cs = iface.car_state(0.05)
    assert (cs.ego_fresh, cs.ego_valid) == (False, True)
    _feed(car, iface, 0.1)
    iface.receive(car.frame("SPEED", bad_checksum=True, SPEED=36.0), 0.1)
    cs = iface.car_state(0.1)
    assert (cs.ego_fresh, cs.ego_valid, cs.frames_rejected) == (True, False, 1)


def test_no_lead_from_a_radar_that_is_not_fresh_as_a_whole() -> None:
    car, iface = _rav4()
    _feed(car, iface, 0.0)
    late = 0.2                                                  # past the tracks' 0.15 s timeout
    for m in car.cycle(late)[:7]:                                # the powertrain frames and TRACK_A_0 (the lead)
        iface.receive(m, late)
    cs = iface.car_state(late)
    assert (cs.radar_fresh, cs.radar_valid, cs.lead_valid, cs.lead_gap, cs.lead_rel_speed) == \
        (False, True, False, math.inf, 0.0)
    assert iface.command_signals(_ctl(0.0))["MINI_CAR"] == 1      # 10 m/s: below 12 m/s anyway
    _feed(car, iface, 0.25, lead=None)
    cs = iface.car_state(0.25)
    assert (cs.radar_fresh, cs.lead_valid, cs.lead_gap, cs.lead_rel_speed) == (True, False, math.inf, 0.0)


def _hand_over_with_the_brake_held(kph: float) -> tuple[Car, ToyotaRav4Tss2Interface]:
    car, iface = _rav4()
    _feed(car, iface, 1.0, kph=kph, cruise=0, brake=1, lead=None)
    iface.car_state(1.0)
    _feed(car, iface, 1.03, kph=kph, cruise=1, brake=1, lead=None)
    cs = iface.car_state(1.03)
    assert cs.brake_pressed is True and cs.cruise_enabled is True
    return car, iface


def test_a_held_brake_ends_the_hand_over_only_while_moving() -> None:
    _car, still = _hand_over_with_the_brake_held(0.0)
    assert still.hud_signals(_ctl(0.0))["BARRIERS"] == 1         # standstill: a held pedal is not a new press
    _car, rolling = _hand_over_with_the_brake_held(1.8)        # 0.5 m/s: moving
    assert rolling.hud_signals(_ctl(0.0))["BARRIERS"] == 0


def test_a_held_brake_at_standstill_keeps_accel_cmd_zero() -> None:
    car, iface = _hand_over_with_the_brake_held(0.0)
    assert iface.command_signals(_ctl(1.0))["ACCEL_CMD"] == 0.0
    _feed(car, iface, 1.06, kph=0.0, cruise=1, brake=1, lead=None)
    iface.car_state(1.06)
    assert iface.command_signals(_ctl(1.0))["ACCEL_CMD"] == 0.0
    assert iface.accel.zero_reasons == {"brake": 2} and iface.accel.allowed


# ------------------------------------------------------------------------------------------ interface: config
def _cfg(**changes: object):
    from dataclasses import replace
    cfg = load_config("toyota_rav4_tss2")
    ecu = {k: v for k, v in changes.items() if k in ("cmd_rate_hz",)}
    veh = {k: v for k, v in changes.items() if k in ("u_min", "u_max")}
    return replace(cfg, ecu=replace(cfg.ecu, **ecu), vehicle=replace(cfg.vehicle, **veh))


def test_a_command_rate_other_than_the_cars_is_refused() -> None:
    cfg = _cfg(cmd_rate_hz=20.0)
    with pytest.raises(ConfigError) as info:
        ToyotaRav4Tss2Interface(cfg)
    assert (info.value.source, info.value.key, info.value.reason) == \
        (cfg.source, "ecu.cmd_rate_hz", "ACC_CONTROL goes every 30 ms on this car (33.3 Hz), got 20 Hz")
    assert str(info.value) == f"{cfg.source}: ecu.cmd_rate_hz: {info.value.reason}"
    ToyotaRav4Tss2Interface(_cfg(cmd_rate_hz=1 / 0.0315 + 1e-9))   # within 5 % of 30 ms
    with pytest.raises(ConfigError):
        ToyotaRav4Tss2Interface(_cfg(cmd_rate_hz=1 / 0.0316))


def test_accel_bounds_outside_pandas_are_a_config_error() -> None:
    for changes, bounds, key in (({"u_min": -4.0}, "[-4.0, 1.5]", "vehicle.u_min"),
                                 ({"u_max": 2.5}, "[-3.0, 2.5]", "vehicle.u_max"),
                                 ({"u_min": -4.0, "u_max": 2.5}, "[-4.0, 2.5]", "vehicle.u_min"),
                                 ({"u_min": -3.5, "u_max": 2.5}, "[-3.5, 2.5]", "vehicle.u_max")):
        cfg = _cfg(**changes)
        with pytest.raises(ConfigError) as info:
            ToyotaRav4Tss2Interface(cfg)
        assert (info.value.source, info.value.key, info.value.reason) == \
            (cfg.source, key, f"ACCEL_CMD bounds {bounds} must lie within panda's [-3.5, 2.0] m/s^2")
    iface = ToyotaRav4Tss2Interface(_cfg(u_min=-3.5, u_max=2.0))
    assert (iface.accel.limits.u_min, iface.accel.limits.u_max) == (-3.5, 2.0)


def test_the_radar_bus_ids_are_every_track_slot() -> None:
    _car, iface = _rav4()
    assert iface.radar_ids == frozenset(range(0x180, 0x1A0))    # TRACK_A_0..15 and TRACK_B_0..15
