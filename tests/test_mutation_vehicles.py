"""The fs_ecu vehicle's rules, each pinned so a wrong line fails a test (benchmarks/mutation).

Our DBC's side of the boundary: the accepted values and their freshness in the CarState, the two
outputs' signals with GUARD_VALUE saturated to its range, the DBC ranges it reads, and what
``fs-ecu identify`` takes from a log (fs_ecu/vehicles/fs_ecu/).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.interface import CarControl
from fs_ecu.ecu.states import EcuState, Fault, Inhibit
from fs_ecu.model.config import ConfigError
from fs_ecu.model.controller import FallbackParams
from fs_ecu.model.vehicle import VehicleParams, ego_accel
from fs_ecu.vehicles.fs_ecu import maneuvers
from fs_ecu.vehicles.fs_ecu.interface import FsEcuInterface
from fs_ecu.vehicles.fs_ecu.values import CMD, EGO, RADAR, STATUS, signal_range

from ecu_helpers import config_with

CFG = config_with()


def _cc(guard_value: float = 3.5, **kw) -> CarControl:
    base = CarControl(12.5, -0.5, True, 2, GuardState.NOMINAL, EcuState.ACTIVE, int(Fault.TX_ERROR), Inhibit.NONE,
                      guard_value, 0x1234)
    return replace(base, **kw)


# --------------------------------------------------------------------------- transmit
def test_the_command_signals() -> None:
    iface = FsEcuInterface(CFG)
    assert iface.command_signals(_cc()) == {"SPEED_CMD": 12.5, "ENGAGED": 1, "REGION": 2,
                                            "GUARD_STATE": GuardState.NOMINAL}
    assert iface.command_signals(_cc(engaged=False))["ENGAGED"] == 0


def test_the_status_signals_saturate_the_guard_value() -> None:
    iface = FsEcuInterface(CFG)
    lo, hi = iface.guard_value_range
    assert (lo, hi) == signal_range(iface.codec, STATUS, "GUARD_VALUE") and lo < 0.0 < hi
    assert iface.status_signals(_cc()) == {"STATE": EcuState.ACTIVE, "FAULT": int(Fault.TX_ERROR),
                                           "GUARD_VALUE": 3.5, "TABLE_ID": 0x1234, "INHIBIT": Inhibit.NONE}
    for v, want in ((math.nan, lo), (math.inf, hi), (-math.inf, lo), (hi, hi), (lo, lo), (hi + 1.0, hi),
                    (lo - 1.0, lo), (hi - 0.5, hi - 0.5), (lo + 0.5, lo + 0.5)):
        assert iface.status_signals(_cc(v))["GUARD_VALUE"] == want, v
        assert iface.saturate_guard_value(v) == want, v


def test_signal_ranges_are_the_dbcs() -> None:
    iface = FsEcuInterface(CFG)
    lo, hi = signal_range(iface.codec, CMD, "SPEED_CMD")
    sig = iface.codec.db.get_message_by_name(CMD).get_signal_by_name("SPEED_CMD")
    assert (lo, hi) == (float(sig.minimum), float(sig.maximum)) and type(lo) is float and type(hi) is float
    sig.maximum = None
    try:
        with pytest.raises(ValueError, match=r"^CRUISE_CMD\.SPEED_CMD has no \[min\|max\] in the DBC$"):
            signal_range(iface.codec, CMD, "SPEED_CMD")
    finally:
        sig.maximum = hi


def test_a_set_speed_beyond_the_dbc_range_is_refused() -> None:
    speed_max = signal_range(FsEcuInterface(CFG).codec, CMD, "SPEED_CMD")[1]
    FsEcuInterface(CFG.with_controller(replace(CFG.controller, r=speed_max)))
    with pytest.raises(ConfigError, match=rf"controller\.r = {speed_max + 1.0} m/s exceeds the CRUISE_CMD\.SPEED_CMD "
                                          rf"range \(<= {speed_max:g}\)") as info:
        FsEcuInterface(CFG.with_controller(replace(CFG.controller, r=speed_max + 1.0)))
    assert info.value.key == "controller.r"
    with pytest.raises(ConfigError):
        FsEcuInterface(CFG.with_controller(FallbackParams(r=speed_max + 1.0)))


def test_the_outputs_and_their_schedule() -> None:
    iface = FsEcuInterface(CFG)
    assert [(o.channel.name, o.every) for o in iface.outputs] == [(CMD, "command"), (STATUS, "status")]
    assert iface.outputs[0].signals(_cc()) == iface.command_signals(_cc())
    assert iface.outputs[1].signals(_cc()) == iface.status_signals(_cc())


def test_the_receive_timeouts_are_the_profiles() -> None:
    iface = FsEcuInterface(CFG)
    ecu = CFG.ecu
    assert iface.radar_state.timeout_s == ecu.stale_periods * ecu.radar_period_s
    assert iface.ego_state.timeout_s == ecu.stale_periods * ecu.ego_period_s
    assert iface.ego_state.max_delta_counter == iface.radar_state.max_delta_counter == ecu.max_delta_counter


# --------------------------------------------------------------------------- receive
def test_the_car_state_before_any_frame() -> None:
    cs = FsEcuInterface(CFG).car_state(1.0)
    assert (cs.ego_speed, cs.lead_valid, cs.lead_gap, cs.lead_rel_speed) == (0.0, False, math.inf, 0.0)
    assert (cs.ego_fresh, cs.ego_valid, cs.radar_fresh, cs.radar_valid, cs.frames_rejected, cs.ego_accel) == \
        (False, True, False, True, 0, None)


def test_accepted_values_and_their_freshness() -> None:
    iface = FsEcuInterface(CFG)
    iface.feed(RADAR, {"LEAD_GAP": 22, "LEAD_REL_SPEED": -1.5, "LEAD_VALID": 1}, 1.0)
    iface.feed(EGO, {"SPEED": 9}, 1.0)
    cs = iface.car_state(1.0)
    assert (cs.ego_speed, cs.lead_valid, cs.lead_gap, cs.lead_rel_speed) == (9.0, True, 22.0, -1.5)
    assert type(cs.ego_speed) is float and type(cs.lead_gap) is float and type(cs.lead_rel_speed) is float
    ego_to, radar_to = iface.ego_state.timeout_s, iface.radar_state.timeout_s
    assert iface.car_state(1.0 + ego_to).ego_fresh and not iface.car_state(1.0 + ego_to + 1e-6).ego_fresh
    assert iface.car_state(1.0 + radar_to).radar_fresh
    assert not iface.car_state(1.0 + radar_to + 1e-6).radar_fresh
    assert iface.is_fresh(EGO, 1.0) and iface.is_fresh(RADAR, 1.0) and not iface.is_fresh("OTHER", 1.0)
    iface.feed(RADAR, {"LEAD_GAP": 50, "LEAD_REL_SPEED": 2.0, "LEAD_VALID": 0}, 1.01)
    cs = iface.car_state(1.01)
    assert (cs.lead_valid, cs.lead_gap, cs.lead_rel_speed) == (False, math.inf, 0.0)
    iface.feed(RADAR, {"LEAD_GAP": 50, "LEAD_REL_SPEED": 2.0, "LEAD_VALID": 0.5}, 1.02)
    assert iface.car_state(1.02).lead_valid


def test_rejections_mark_their_input_and_add_up() -> None:
    iface = FsEcuInterface(CFG)
    iface.feed(EGO, {"SPEED": 9.0}, 1.0)
    iface.feed(RADAR, {"LEAD_GAP": 22, "LEAD_REL_SPEED": 0.0, "LEAD_VALID": 1}, 1.0)
    iface.reject(RADAR)
    iface.reject(EGO)
    iface.reject(EGO)
    iface.reject("OTHER")
    cs = iface.car_state(1.0)
    assert (cs.ego_valid, cs.radar_valid, cs.frames_rejected) == (False, False, 3)
    assert cs.ego_speed == 9.0 and cs.lead_gap == 22.0
    iface.feed("OTHER", {"SPEED": 1.0}, 1.05)
    iface.feed(EGO, {"SPEED": 8.0}, 1.05)
    cs = iface.car_state(1.05)
    assert cs.ego_valid and not cs.radar_valid and cs.ego_speed == 8.0


def test_the_measured_acceleration_is_the_ego_speeds_slope() -> None:
    iface = FsEcuInterface(CFG)
    t, v, accels = 0.0, 10.0, []
    for _ in range(40):
        iface.feed(EGO, {"SPEED": v}, t)
        accels.append(iface.car_state(t).ego_accel)
        t, v = t + 0.02, v - 0.02 * 1.5
    assert accels[0] is None and accels[-1] == pytest.approx(-1.5, abs=0.02)


# --------------------------------------------------------------------------- identify
def test_identify_reads_the_speed_and_the_request_held_between_frames() -> None:
    assert maneuvers.MESSAGES == ("CRUISE_CMD", "EGO_SPEED")
    assert maneuvers.database().get_message_by_name("CRUISE_CMD") is not None
    t = np.array([0.0, 0.1, 0.2])
    v = np.array([10.0, 10.5, 11.0])
    assert maneuvers.response({}) is None
    assert maneuvers.response({"EGO_SPEED": {"t": t[:1], "SPEED": v[:1]}}) is None
    got_t, got_v = maneuvers.response({"EGO_SPEED": {"t": t, "SPEED": v}})
    assert got_t is t and got_v is v
    veh = VehicleParams(tau=0.5)
    assert maneuvers.request_on_grid({}, t, v, veh) is None
    assert maneuvers.request_on_grid({"CRUISE_CMD": {"t": t[:0], "SPEED_CMD": v[:0], "ENGAGED": v[:0]}}, t, v,
                                     veh) is None
    cmd = {"t": np.array([0.05, 0.15]), "SPEED_CMD": np.array([11.0, 10.0]), "ENGAGED": np.array([1.0, 0.0])}
    grid = np.array([0.0, 0.05, 0.1, 0.15, 0.2])
    vg = np.array([10.0, 10.0, 10.5, 10.5, 11.0])
    a, engaged = maneuvers.request_on_grid({"CRUISE_CMD": cmd}, grid, vg, veh)
    want = [0.0, ego_accel(11.0, 10.0, veh), ego_accel(11.0, 10.5, veh), ego_accel(10.0, 10.5, veh),
            ego_accel(10.0, 11.0, veh)]
    assert a.tolist() == pytest.approx(want) and a.dtype == np.float64
    assert engaged.tolist() == [False, True, True, False, False]


def test_freshness_includes_its_boundary() -> None:
    iface = FsEcuInterface(CFG)
    iface.feed(EGO, {"SPEED": 9.0}, 0.0)
    iface.feed(RADAR, {"LEAD_GAP": 22, "LEAD_REL_SPEED": 0.0, "LEAD_VALID": 1}, 0.0)
    assert iface.car_state(iface.ego_state.timeout_s + 1e-9).ego_fresh          # now - t == timeout + slack
    assert iface.car_state(iface.radar_state.timeout_s + 1e-9).radar_fresh


def test_the_counter_rule_is_the_profiles() -> None:
    iface = FsEcuInterface(config_with(max_delta_counter=1))
    assert iface.ego_state.max_delta_counter == iface.radar_state.max_delta_counter == 1


def test_a_set_speed_refusal_names_the_profile_file() -> None:
    speed_max = signal_range(FsEcuInterface(CFG).codec, CMD, "SPEED_CMD")[1]
    with pytest.raises(ConfigError) as info:
        FsEcuInterface(CFG.with_controller(replace(CFG.controller, r=speed_max + 1.0)))
    assert info.value.source == CFG.source and CFG.source


def test_two_speed_samples_are_a_response() -> None:
    t, v = np.array([0.0, 0.1]), np.array([10.0, 10.5])
    got = maneuvers.response({"EGO_SPEED": {"t": t, "SPEED": v}})
    assert got is not None and got[0] is t and got[1] is v
