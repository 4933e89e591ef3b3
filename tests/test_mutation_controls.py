"""The core's rules, each pinned so a wrong line fails a test (benchmarks/mutation).

Driven with typed CarStates straight into :class:`Controls` (no bus): the time step, the fault bits
of each input, the guard's states and their bits, the state machine's counts, the inhibit reasons,
the set-speed cap, the target law, the report's latched bits and the shutdown (fs_ecu/ecu/controls.py).
"""

from __future__ import annotations

import math

import pytest

from fs_ecu.ecu.controls import Controls, CoreStats
from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.interface import CarState
from fs_ecu.ecu.states import EcuState, Fault, Inhibit
from fs_ecu.model.controller import FallbackParams, fallback_brake, follower_stopper
from fs_ecu.model.table import SafetyTable, resolve_table
from fs_ecu.model.vehicle import ego_accel

from ecu_helpers import config_with, linear_gap_table

T = 0.05   # the paper profile's command period (20 Hz)


def _cs(gap: float = 30.0, rel: float = 0.0, ego: float = 10.0, *, lead: bool = True, radar_fresh: bool = True,
        ego_fresh: bool = True, radar_valid: bool = True, ego_valid: bool = True, rejected: int = 0,
        set_speed: float | None = None, accel: float | None = None) -> CarState:
    return CarState(ego_speed=ego, lead_valid=lead, lead_gap=gap if lead else math.inf,
                    lead_rel_speed=rel if lead else 0.0, ego_fresh=ego_fresh, ego_valid=ego_valid,
                    radar_fresh=radar_fresh, radar_valid=radar_valid, frames_rejected=rejected,
                    set_speed=set_speed, ego_accel=accel)


def _unguarded(reengage: int = 1, **ecu) -> Controls:
    return Controls(config_with(reengage_cycles=reengage, **ecu), allow_unverified=True)


def _guarded(reengage: int = 1, fallback_offset: float | None = None) -> Controls:
    cfg = config_with(reengage_cycles=reengage)
    fb = None
    if fallback_offset is not None:
        fb = linear_gap_table(cfg.with_controller(cfg.fallback()), offset=fallback_offset)
    return Controls(cfg, linear_gap_table(cfg), fallback_table=fb)


def _engage(ctl: Controls, t: float = 0.0, **cs) -> float:
    for _ in range(ctl.reengage_cycles):
        ctl.step(_cs(**cs), t)
        t += T
    assert ctl.engaged
    return t


# --------------------------------------------------------------------------- set-up
def test_a_fresh_core_is_disengaged_waiting_for_inputs() -> None:
    ctl = _guarded(reengage=3)
    assert (ctl.state, ctl.faults, ctl.inhibit, ctl.region, ctl.target, ctl.ego_speed) == \
        (EcuState.INIT, 0, Inhibit.INPUTS, 0, 0.0, 0.0)
    assert (ctl.r, ctl.cmd_period, ctl.reengage_cycles, ctl.allow_unverified) == (30.0, T, 3, False)
    last = ctl.last
    assert (last.speed_cmd, last.accel_cmd, last.engaged, last.region, last.state, last.faults, last.inhibit) == \
        (0.0, 0.0, False, 0, EcuState.INIT, 0, Inhibit.INPUTS)
    assert last.guard_state == GuardState.UNVERIFIED and math.isnan(last.guard_value)
    assert last.table_id == ctl.guard.table_id != 0
    assert (ctl.limiter.r, ctl.limiter.max_accel, ctl.limiter.max_jerk, ctl.limiter.failsafe_decel) == \
        (30.0, ctl.config.ecu.max_accel, ctl.config.ecu.max_jerk, ctl.config.ecu.failsafe_decel)
    assert ctl.stats == CoreStats() and not ctl.engaged


def test_a_fallback_controller_sets_r() -> None:
    cfg = config_with().with_controller(FallbackParams(r=20.0))
    assert Controls(cfg, allow_unverified=True).r == 20.0


def test_the_core_stats_as_a_dict() -> None:
    ctl = _unguarded()
    ctl.step(_cs(), 0.0)
    ctl.step(_cs(radar_fresh=False), T)
    assert ctl.stats.as_dict() == {"cycles": 2, "engaged_cycles": 1, "transitions": {"INIT->ACTIVE": 1,
                                                                                   "ACTIVE->FAIL_SAFE": 1},
                                   "overrides": 0}


# --------------------------------------------------------------------------- the time step
def test_the_first_cycle_has_one_period_of_rise_and_later_ones_their_own_step() -> None:
    ctl = _unguarded()
    cmd0 = ctl.step(_cs(gap=200.0, ego=10.0), 100.0).speed_cmd
    jerk = ctl.config.ecu.max_jerk
    assert cmd0 == pytest.approx(10.0 + jerk * T * T)          # reset to 10, then one rise of one period
    cmd1 = ctl.step(_cs(gap=200.0, ego=10.0), 100.0 + 2 * T).speed_cmd
    assert cmd1 > cmd0 + jerk * T * T                          # a two-period step rises further


@pytest.mark.parametrize("back", [-0.01, math.nan])
def test_time_going_backwards_or_nan_gives_no_rise(back: float) -> None:
    ctl = _unguarded()
    c0 = ctl.step(_cs(gap=200.0), 1.0).speed_cmd
    c1 = ctl.step(_cs(gap=200.0), 1.0 + back).speed_cmd
    assert c1 == c0


def test_a_zero_step_holds_the_command() -> None:
    ctl = _unguarded()
    c0 = ctl.step(_cs(gap=200.0), 1.0).speed_cmd
    assert ctl.step(_cs(gap=200.0), 1.0).speed_cmd == c0


# --------------------------------------------------------------------------- fault bits
@pytest.mark.parametrize("flag, bit", [("radar_fresh", Fault.RADAR_STALE), ("ego_fresh", Fault.EGO_STALE),
                                       ("radar_valid", Fault.RADAR_INVALID), ("ego_valid", Fault.EGO_INVALID)])
def test_each_input_fault_has_its_bit_and_disengages(flag: str, bit: Fault) -> None:
    ctl = _unguarded()
    t = _engage(ctl)
    cc = ctl.step(_cs(**{flag: False}), t)
    assert cc.faults == int(bit | Fault.NO_TABLE) and ctl.faults == int(bit | Fault.NO_TABLE)
    assert not cc.engaged and cc.state == EcuState.FAIL_SAFE and cc.inhibit == Inhibit.INPUTS
    assert cc.guard_state == GuardState.DISABLED and math.isnan(cc.guard_value)


def test_no_table_is_a_bit_on_every_cycle() -> None:
    ctl = _unguarded()
    assert ctl.step(_cs(), 0.0).faults == int(Fault.NO_TABLE)
    assert _guarded().step(_cs(gap=20.0), 0.0).faults == 0


def test_a_new_rejected_count_latches_frame_rejected_once() -> None:
    ctl = _guarded()
    assert ctl.step(_cs(gap=20.0, rejected=3), 0.0).faults == int(Fault.FRAME_REJECTED)
    assert ctl.step(_cs(gap=20.0, rejected=3), T).faults == int(Fault.FRAME_REJECTED)   # latched
    ctl.clear_latched()
    assert ctl.step(_cs(gap=20.0, rejected=3), 2 * T).faults == 0                       # same count
    ctl.note_rejected(3)
    assert ctl.report().faults == 0
    ctl.note_rejected(4)
    assert ctl.report().faults == int(Fault.FRAME_REJECTED)


@pytest.mark.parametrize("note, bit", [("note_tx_error", Fault.TX_ERROR), ("note_late_cycle", Fault.LATE_CYCLE),
                                       ("note_log_error", Fault.LOG_ERROR)])
def test_events_latch_until_the_status_went_out(note: str, bit: Fault) -> None:
    ctl = _guarded()
    getattr(ctl, note)()
    cc = ctl.step(_cs(gap=20.0), 0.0)
    assert cc.faults == int(bit) and ctl.faults == 0
    assert ctl.report().faults == int(bit)
    ctl.clear_latched()
    assert ctl.report().faults == 0 and ctl.step(_cs(gap=20.0), T).faults == 0


# --------------------------------------------------------------------------- the guard's states
def test_the_followerstopper_drives_inside_the_safe_set() -> None:
    ctl = _guarded()
    cc = ctl.step(_cs(gap=20.0, rel=-1.0, ego=8.0), 0.0)
    u, region = follower_stopper(20.0, -1.0, 8.0, ctl.controller)
    assert cc.guard_state == GuardState.NOMINAL and cc.engaged and cc.faults == 0
    assert (ctl.target, ctl.region, cc.region) == (u, region, region)
    assert cc.guard_value == pytest.approx(10.0) and cc.table_id == ctl.guard.table_id


def test_a_fallback_profile_drives_the_fallback_law() -> None:
    cfg = config_with(reengage_cycles=1).with_controller(FallbackParams())
    ctl = Controls(cfg, allow_unverified=True)
    ctl.step(_cs(gap=20.0, ego=10.0), 0.0)
    assert ctl.target == fallback_brake(20.0, 0.0, 10.0, FallbackParams())[0] and ctl.region == 0


def test_an_override_brakes_with_the_fallback_and_counts_its_entries() -> None:
    ctl = _guarded()
    t = _engage(ctl, gap=20.0)
    ctl.step(_cs(gap=14.0, rel=-3.0, ego=10.0), t)                 # region 1 or 2: not the fallback's 0
    assert ctl.region != 0
    cc = ctl.step(_cs(gap=8.0, rel=-3.0, ego=10.0), t + T)
    assert cc.guard_state == GuardState.OVERRIDE and cc.engaged and cc.faults == int(Fault.GUARD_OVERRIDE)
    assert ctl.target == fallback_brake(8.0, -3.0, 10.0, ctl.fallback)[0] and ctl.region == 0 and cc.region == 0
    ctl.step(_cs(gap=7.0, rel=-3.0, ego=10.0), t + 2 * T)
    assert ctl.stats.overrides == 1                                # still the same override
    ctl.step(_cs(gap=30.0, ego=10.0), t + 3 * T)
    ctl.step(_cs(gap=8.0, ego=10.0), t + 4 * T)
    assert ctl.stats.overrides == 2


def test_outside_the_safe_set_the_followerstopper_may_keep_driving() -> None:
    ctl = _guarded(fallback_offset=20.0)             # V_fb = gap - 20 < V_fs = gap - 10 everywhere
    t = _engage(ctl, gap=20.0)
    cc = ctl.step(_cs(gap=8.0, rel=-1.0, ego=10.0), t)
    u, region = follower_stopper(8.0, -1.0, 10.0, ctl.controller)
    assert cc.guard_state == GuardState.OUTSIDE_FS and cc.engaged and cc.faults == int(Fault.GUARD_OVERRIDE)
    assert (ctl.target, ctl.region) == (u, region) and ctl.stats.overrides == 0
    assert cc.inhibit == Inhibit.NONE


def test_off_the_grid_is_unverified_with_its_bit_and_no_engagement() -> None:
    ctl = _guarded()
    cc = ctl.step(_cs(gap=20.0, ego=99.0), 0.0)
    assert cc.guard_state == GuardState.UNVERIFIED and cc.faults == int(Fault.GUARD_UNVERIFIED)
    assert not cc.engaged and cc.inhibit == Inhibit.UNVERIFIED
    t = _engage(ctl, t=T, gap=20.0)
    cc = ctl.step(_cs(gap=20.0, ego=99.0), t)
    assert not cc.engaged and cc.state == EcuState.FAIL_SAFE and cc.faults == int(Fault.GUARD_UNVERIFIED)


def test_without_a_table_unverified_has_no_unverified_bit() -> None:
    ctl = Controls(config_with(reengage_cycles=1))
    cc = ctl.step(_cs(), 0.0)
    assert cc.guard_state == GuardState.UNVERIFIED and cc.faults == int(Fault.NO_TABLE)
    assert cc.inhibit == Inhibit.NO_TABLE and not cc.engaged


def test_no_lead_engages_with_a_table_and_with_allow_unverified_only() -> None:
    assert _guarded().step(_cs(lead=False), 0.0).engaged
    assert _unguarded().step(_cs(lead=False), 0.0).engaged
    cc = Controls(config_with(reengage_cycles=1)).step(_cs(lead=False), 0.0)
    assert not cc.engaged and cc.guard_state == GuardState.NO_LEAD and cc.inhibit == Inhibit.OUTSIDE_SAFE_SET


def test_a_measured_acceleration_reaches_the_guard() -> None:
    ctl = _guarded()
    ctl.step(_cs(gap=20.0, accel=-1.5), 0.0)
    assert ctl.guard.ego_accel == -1.5
    ctl.step(_cs(gap=20.0), T)
    assert math.isnan(ctl.guard.ego_accel)


# --------------------------------------------------------------------------- the state machine
def test_engaging_takes_exactly_reengage_good_cycles_in_a_row() -> None:
    ctl = _guarded(reengage=3)
    states = [ctl.step(_cs(gap=20.0), k * T).state for k in range(4)]
    assert states == [EcuState.INIT, EcuState.INIT, EcuState.ACTIVE, EcuState.ACTIVE]
    assert ctl.stats.transitions == {("INIT", "ACTIVE"): 1} and ctl.stats.engaged_cycles == 2


def test_a_bad_cycle_restarts_the_count() -> None:
    ctl = _guarded(reengage=3)
    ctl.step(_cs(gap=20.0), 0.0)
    ctl.step(_cs(gap=20.0), T)
    assert ctl.step(_cs(gap=5.0), 2 * T).inhibit == Inhibit.OUTSIDE_SAFE_SET     # V < 0: not a good cycle
    assert ctl.step(_cs(gap=20.0), 3 * T).state == EcuState.INIT
    assert ctl.step(_cs(gap=20.0), 4 * T).state == EcuState.INIT
    assert ctl.step(_cs(gap=20.0), 5 * T).state == EcuState.ACTIVE


def test_fail_safe_re_engages_after_the_same_count_from_the_ego_speed() -> None:
    ctl = _guarded(reengage=2)
    t = _engage(ctl, gap=40.0, ego=10.0)
    ctl.step(_cs(radar_fresh=False), t)
    assert ctl.state == EcuState.FAIL_SAFE
    assert ctl.step(_cs(gap=40.0, ego=7.0), t + T).state == EcuState.FAIL_SAFE
    cc = ctl.step(_cs(gap=40.0, ego=7.0), t + 2 * T)
    assert cc.state == EcuState.ACTIVE and cc.engaged
    assert 7.0 <= cc.speed_cmd <= 7.0 + ctl.config.ecu.max_accel * T    # from the ego's speed, not the old command
    assert ctl.stats.transitions == {("INIT", "ACTIVE"): 1, ("ACTIVE", "FAIL_SAFE"): 1, ("FAIL_SAFE", "ACTIVE"): 1}


def test_engaged_stays_while_ok_even_below_the_hysteresis() -> None:
    ctl = _guarded()
    t = _engage(ctl, gap=20.0)
    cc = ctl.step(_cs(gap=10.3), t)                  # V = 0.3: inside, below margin + hysteresis
    assert cc.engaged and cc.guard_state == GuardState.NOMINAL and cc.inhibit == Inhibit.NONE


def test_settling_while_counting() -> None:
    ctl = _guarded(reengage=2)
    cc = ctl.step(_cs(gap=20.0), 0.0)
    assert cc.inhibit == Inhibit.SETTLING and not cc.engaged and cc.state == EcuState.INIT


# --------------------------------------------------------------------------- the command
def test_the_command_and_its_acceleration_are_the_limiters_and_the_vehicles() -> None:
    ctl = _guarded()
    cc = ctl.step(_cs(gap=40.0, ego=10.0), 0.0)
    assert cc.speed_cmd == ctl.limiter.value > 10.0
    assert cc.accel_cmd == ego_accel(cc.speed_cmd, 10.0, ctl.vehicle)
    assert ctl.ego_speed == 10.0


def test_the_drivers_set_speed_caps_the_engaged_command() -> None:
    ctl = _guarded()
    t = _engage(ctl, gap=60.0, ego=10.0)
    cc = ctl.step(_cs(gap=60.0, ego=10.0, set_speed=9.0), t)
    assert cc.speed_cmd == 9.0


def test_disengaged_the_command_ramps_down_and_the_certified_knowledge_is_dropped() -> None:
    ctl = _guarded()
    t = _engage(ctl, gap=60.0, ego=10.0)
    c = ctl.last.speed_cmd
    ctl.guard.known = True
    cc = ctl.step(_cs(radar_valid=False, ego=10.0), t)
    assert cc.speed_cmd == pytest.approx(c - ctl.config.ecu.failsafe_decel * T)
    assert not ctl.guard.known and ctl.stats.engaged_cycles == 1


def test_the_target_law_sees_the_guards_view_and_replaces_the_target() -> None:
    seen = []

    def law(cs: CarState, now: float, gstate: GuardState, engaged: bool, target: float) -> float:
        seen.append((cs.lead_gap, now, gstate, engaged, target))
        return 3.0

    cfg = config_with(reengage_cycles=1)
    ctl = Controls(cfg, linear_gap_table(cfg), fallback_table=None, target=law)
    cc = ctl.step(_cs(gap=8.0, ego=10.0), 0.5)
    u_fb = fallback_brake(8.0, 0.0, 10.0, ctl.fallback)[0]
    assert seen == [(8.0, 0.5, GuardState.OVERRIDE, False, u_fb)] and ctl.target == 3.0
    cc = ctl.step(_cs(gap=40.0, ego=2.0), 0.55)
    assert seen[-1][2:4] == (GuardState.NOMINAL, True) and cc.speed_cmd <= 3.0


# --------------------------------------------------------------------------- report and shutdown
def test_the_report_is_the_last_cycle_with_the_latched_faults() -> None:
    ctl = _guarded()
    cc = ctl.step(_cs(gap=20.0), 0.0)
    assert ctl.report() is cc
    ctl.note_tx_error()
    rep = ctl.report()
    assert rep is not cc and rep.faults == int(Fault.TX_ERROR)
    assert (rep.speed_cmd, rep.accel_cmd, rep.engaged, rep.region, rep.guard_state, rep.state, rep.inhibit,
            rep.guard_value, rep.table_id) == (cc.speed_cmd, cc.accel_cmd, cc.engaged, cc.region, cc.guard_state,
                                               cc.state, cc.inhibit, cc.guard_value, cc.table_id)


def test_shutdown_ramps_one_step_and_is_terminal() -> None:
    ctl = _guarded()
    t = _engage(ctl, gap=60.0, ego=10.0)
    c = ctl.last.speed_cmd
    ctl.note_late_cycle()
    fin = ctl.shutdown(t - T + 0.02)               # 0.02 s after the last step
    decel = ctl.config.ecu.failsafe_decel
    assert fin.speed_cmd == pytest.approx(c - decel * 0.02) and not fin.engaged
    assert fin.state == EcuState.SHUTDOWN and fin.inhibit == Inhibit.SHUTDOWN
    assert fin.faults == int(Fault.LATE_CYCLE) and fin.accel_cmd == ego_accel(fin.speed_cmd, 10.0, ctl.vehicle)
    assert fin.region == ctl.region and fin.guard_state == GuardState.NOMINAL
    assert fin.guard_value == ctl.guard.value and fin.table_id == ctl.guard.table_id
    assert ctl.stats.transitions[("ACTIVE", "SHUTDOWN")] == 1 and not ctl.engaged
    again = ctl.shutdown(t + 1.0)
    assert again.speed_cmd == fin.speed_cmd and ctl.stats.transitions[("ACTIVE", "SHUTDOWN")] == 1
    cycles = ctl.stats.cycles
    after = ctl.step(_cs(gap=60.0), t + 2.0)
    assert after is ctl.last and after.state == EcuState.SHUTDOWN and ctl.stats.cycles == cycles + 1


def test_shutdown_without_a_time_or_before_the_last_step_ramps_one_period() -> None:
    decel = config_with().ecu.failsafe_decel
    for when in (None, "before"):
        ctl = _guarded()
        t = _engage(ctl, t=1.0, gap=60.0, ego=10.0)
        c = ctl.last.speed_cmd
        fin = ctl.shutdown(None if when is None else t - 0.5)
        assert fin.speed_cmd == pytest.approx(c - decel * T)
    ctl = _guarded()
    fin = ctl.shutdown(2.0)                         # no step yet: one period
    assert fin.speed_cmd == 0.0 and ctl._last_step == 2.0


def test_shutdown_remembers_its_time() -> None:
    ctl = _guarded()
    t = _engage(ctl, gap=60.0)
    ctl.shutdown(t + 0.01)
    assert ctl._last_step == t + 0.01
    ctl2 = _guarded()
    t2 = _engage(ctl2, gap=60.0)
    ctl2.shutdown()
    assert ctl2._last_step == t2 - T


# --------------------------------------------------------------------------- a certificate
@pytest.fixture(scope="module")
def paper() -> SafetyTable:
    return SafetyTable.load(resolve_table("paper"))


def test_a_certificate_set_aside_marks_every_cycle(paper: SafetyTable) -> None:
    cfg = config_with(cmd_rate_hz=50.0)             # the certificate holds for 20 Hz only
    ctl = Controls(cfg, paper)
    assert ctl.guard.certificate is None and ctl.guard.certificate_mismatches
    assert ctl.step(_cs(gap=80.0), 0.0).faults == int(Fault.OUTSIDE_CERTIFIED)
    assert ctl.step(_cs(radar_fresh=False), 0.02).faults == int(Fault.OUTSIDE_CERTIFIED | Fault.RADAR_STALE)


def test_outside_the_certified_set_is_a_bit(paper: SafetyTable) -> None:
    ctl = Controls(config_with(), paper)
    assert ctl.guard.certificate is not None
    t = _engage(ctl, gap=80.0)
    assert ctl.last.faults == 0
    cc = ctl.step(_cs(gap=0.5, rel=-5.0, ego=20.0), t)
    assert cc.faults & int(Fault.OUTSIDE_CERTIFIED) and not ctl.guard.known


def test_without_the_certificate_the_hj_rule_alone_decides(paper: SafetyTable) -> None:
    ctl = Controls(config_with(), paper, use_certificate=False)
    assert ctl.guard.certificate is None and not ctl.guard.certificate_mismatches
    t = _engage(ctl, gap=80.0)
    cc = ctl.step(_cs(gap=0.5, rel=-5.0, ego=20.0), t)
    assert cc.guard_state == GuardState.OVERRIDE and cc.faults == int(Fault.GUARD_OVERRIDE)


def test_outside_the_certified_set_the_override_carries_both_bits(paper: SafetyTable) -> None:
    ctl = Controls(config_with(), paper)
    t = _engage(ctl, gap=80.0)
    cc = ctl.step(_cs(gap=0.5, rel=-5.0, ego=20.0), t)
    assert cc.guard_state == GuardState.OVERRIDE
    assert cc.faults == int(Fault.GUARD_OVERRIDE | Fault.OUTSIDE_CERTIFIED)


@pytest.mark.parametrize("state, gstate, bit", [
    ((1.65, 1.3, 16.14), GuardState.OVERRIDE, Fault.GUARD_OVERRIDE),
    ((11.48, -8.78, 25.66), GuardState.OUTSIDE_FS, Fault.GUARD_OVERRIDE),
    ((30.0, 0.0, 99.0), GuardState.UNVERIFIED, Fault.GUARD_UNVERIFIED),
])
def test_a_set_aside_certificate_keeps_its_bit_beside_the_guards(paper: SafetyTable, state: tuple,
                                                                gstate: GuardState, bit: Fault) -> None:
    ctl = Controls(config_with(cmd_rate_hz=50.0), paper)       # certified for 20 Hz: set aside
    gap, rel, ego = state
    cc = ctl.step(_cs(gap=gap, rel=rel, ego=ego), 0.0)
    assert cc.guard_state == gstate and cc.faults == int(bit | Fault.OUTSIDE_CERTIFIED)


def test_every_input_fault_is_reported_together() -> None:
    ctl = _guarded()
    cc = ctl.step(_cs(radar_fresh=False, ego_fresh=False, radar_valid=False, ego_valid=False), 0.0)
    assert cc.faults == int(Fault.RADAR_STALE | Fault.EGO_STALE | Fault.RADAR_INVALID | Fault.EGO_INVALID)
    cc = ctl.step(_cs(radar_fresh=False, ego_valid=False), T)
    assert cc.faults == int(Fault.RADAR_STALE | Fault.EGO_INVALID)


def test_stale_inputs_never_count_towards_engaging() -> None:
    ctl = _guarded(reengage=1)
    for k in range(5):
        cc = ctl.step(_cs(gap=40.0, radar_fresh=False), k * T)
        assert not cc.engaged and cc.state == EcuState.INIT and cc.inhibit == Inhibit.INPUTS
    assert ctl.step(_cs(gap=40.0), 5 * T).engaged


def test_latched_events_add_up() -> None:
    ctl = _guarded()
    ctl.note_tx_error()
    ctl.note_late_cycle()
    ctl.note_log_error()
    ctl.note_rejected(2)
    want = int(Fault.TX_ERROR | Fault.LATE_CYCLE | Fault.LOG_ERROR | Fault.FRAME_REJECTED)
    assert ctl.step(_cs(gap=20.0, rejected=2), 0.0).faults == want
    ctl.note_rejected(3)
    ctl.note_tx_error()
    assert ctl.report().faults == want


def test_transitions_are_counted_each_time() -> None:
    ctl = _guarded()
    t = 0.0
    for _ in range(3):
        t = _engage(ctl, t=t, gap=40.0)
        ctl.step(_cs(radar_fresh=False), t)
        t += T
    assert ctl.stats.transitions == {("INIT", "ACTIVE"): 1, ("ACTIVE", "FAIL_SAFE"): 3, ("FAIL_SAFE", "ACTIVE"): 2}


def test_the_shutdown_command_is_the_last_and_carries_every_fault() -> None:
    ctl = _guarded()
    t = _engage(ctl, t=1.0, gap=60.0, ego=10.0)
    ctl.note_tx_error()
    ctl.step(_cs(gap=60.0, ego=10.0, radar_valid=False), t)
    fin = ctl.shutdown(t + 0.01)
    last = ctl.last
    assert last.engaged is False and last.state == EcuState.SHUTDOWN and last.inhibit is Inhibit.SHUTDOWN
    assert last.faults == int(Fault.TX_ERROR | Fault.RADAR_INVALID) == fin.faults
    assert fin is last


def test_a_shutdown_at_the_time_of_the_last_step_holds_the_command() -> None:
    ctl = _guarded()
    t = _engage(ctl, t=1.0, gap=60.0, ego=10.0)
    c = ctl.last.speed_cmd
    assert ctl.shutdown(t - T).speed_cmd == c                  # no time has passed: no ramp


def test_a_shutdown_ramps_by_the_time_since_the_last_step() -> None:
    ctl = _guarded()
    t = _engage(ctl, t=5.0, gap=60.0, ego=10.0)
    c = ctl.last.speed_cmd
    fin = ctl.shutdown(t - T + 0.01)
    assert fin.speed_cmd == pytest.approx(c - ctl.config.ecu.failsafe_decel * 0.01)


def test_the_core_hands_its_accelerator_to_the_guard() -> None:
    """Controls(accelerator=...) is the guard's: behind the actuator its decision then runs compiled."""
    pytest.importorskip("numba")
    from fs_ecu.compiled import NumbaAccelerator
    from fs_ecu.model.config import load_config
    cfg = load_config("paper_lag")
    table = SafetyTable.load(resolve_table("paper_lag"))
    assert Controls(cfg, table, accelerator=NumbaAccelerator()).guard.decision == "compiled"
    assert Controls(cfg, table).guard.decision == "python"


def test_the_core_hands_the_cars_actuator_to_the_guard() -> None:
    """A car slower than the certificate's interval, told to the core: the certificate is set aside."""
    from fs_ecu.model.actuator import ActuatorParams
    from fs_ecu.model.config import load_config
    cfg = load_config("paper_lag")
    table = SafetyTable.load(resolve_table("paper_lag"))
    assert Controls(cfg, table).guard.certificate_use == "used"
    assert Controls(cfg, table, car_actuator=ActuatorParams(1.0, 1.0, 0.0)).guard.certificate_use == "set aside"


def test_behind_the_actuator_the_guard_bounds_the_request_by_fs_s_own_command_unless_a_target_law_drives() -> None:
    """The certificate behind the actuator bounds the car's request by the command FS sends; a target law
    (a maneuver) may send any, so then it bounds none. A state where that difference decides."""
    import numpy as np

    from fs_ecu.model.certified_rule import DECIDE_FS
    from fs_ecu.model.config import load_config
    from fs_ecu.model.lag_certified_rule import lag_decide
    cfg = load_config("paper_lag")
    table = SafetyTable.load(resolve_table("paper_lag"))
    probe = Controls(cfg, table)
    data, err = probe.guard.certificate.data, probe.guard.accel_error
    rng = np.random.default_rng(3)
    state = None
    for _ in range(20_000):
        g, r, e = float(rng.uniform(3.0, 90.0)), float(rng.uniform(-8.0, 5.0)), float(rng.uniform(1.0, 30.0))
        u = follower_stopper(g, r, e, cfg.controller)[0]
        if lag_decide(g, r, e, err, u, False, data) == DECIDE_FS != lag_decide(g, r, e, err, math.nan, False, data):
            state = (g, r, e)
            break
    assert state is not None
    g, r, e = state
    cs = CarState(e, True, g, r, True, True, True, True, ego_accel=0.0)
    plain = Controls(cfg, table)
    plain.step(cs, 0.0)
    assert plain.guard.state is GuardState.NOMINAL and not plain.guard.outside_certified   # certified FS
    driven = Controls(cfg, table, target=lambda cs, now, gstate, engaged, target: target)
    driven.step(cs, 0.0)
    assert driven.guard.state is not GuardState.NOMINAL or driven.guard.outside_certified
