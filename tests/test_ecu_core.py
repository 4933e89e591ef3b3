"""The core (Controls, the pure step) behind the fs_ecu interface, and CommandLimiter, without a bus."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fs_ecu.model.controller import follower_stopper
from fs_ecu.ecu.states import EcuState, Fault, Inhibit
from fs_ecu.vehicles.fs_ecu.values import EGO, RADAR
from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.limiter import CommandLimiter

from ecu_helpers import SignalBench, config_with, linear_gap_table


def _feed(core: SignalBench, t: float, gap: float = 30.0, rel: float = 0.0, ego: float = 10.0, valid: int = 1) -> None:
    core.feed(RADAR, {"LEAD_GAP": gap, "LEAD_REL_SPEED": rel, "LEAD_VALID": valid}, t)
    core.feed(EGO, {"SPEED": ego}, t)


def test_init_to_active_after_exactly_reengage_cycles() -> None:
    cfg = config_with(reengage_cycles=4)
    core = SignalBench.make(cfg, allow_unverified=True)
    states = []
    for k in range(6):
        t = 0.05 * k
        _feed(core, t)
        out = core.step(t)
        states.append((out.status["STATE"], out.command["ENGAGED"]))
    assert states[:3] == [(EcuState.INIT, 0)] * 3
    assert states[3:] == [(EcuState.ACTIVE, 1)] * 3


def test_freshness_boundary_and_fault_bits() -> None:
    cfg = config_with()
    core = SignalBench.make(cfg, allow_unverified=True)
    assert core.step(0.0).status["FAULT"] & (Fault.RADAR_STALE | Fault.EGO_STALE) == Fault.RADAR_STALE | Fault.EGO_STALE
    _feed(core, 1.0)
    assert core.iface.is_fresh(RADAR, 1.0 + 3 * 0.05) and not core.iface.is_fresh(RADAR, 1.0 + 3 * 0.05 + 1e-6)
    assert core.iface.is_fresh(EGO, 1.0 + 3 * 0.02) and not core.iface.is_fresh(EGO, 1.0 + 3 * 0.02 + 1e-6)
    st_ = core.step(1.1).status
    assert st_["FAULT"] & 0xF == Fault.EGO_STALE
    core.reject(RADAR)
    st_ = core.step(1.12).status
    assert st_["FAULT"] & Fault.RADAR_INVALID and st_["FAULT"] & Fault.FRAME_REJECTED
    core.controls.clear_latched()
    _feed(core, 1.13)
    st_ = core.step(1.13).status
    assert st_["FAULT"] == Fault.NO_TABLE  # radar valid again, latched bits cleared


def test_core_matches_controller_and_shutdown_is_terminal() -> None:
    cfg = config_with(reengage_cycles=1)
    core = SignalBench.make(cfg, allow_unverified=True)
    _feed(core, 0.0, gap=12.0, rel=-2.0, ego=9.0)
    out = core.step(0.0)
    u, region = follower_stopper(12.0, -2.0, 9.0, cfg.controller)
    assert out.command == {"SPEED_CMD": u, "ENGAGED": 1, "REGION": region, "GUARD_STATE": GuardState.DISABLED}
    fin = core.shutdown(0.05)
    assert fin.command["ENGAGED"] == 0 and fin.status["STATE"] == EcuState.SHUTDOWN
    assert fin.command["SPEED_CMD"] == pytest.approx(max(u - cfg.ecu.failsafe_decel * 0.05, 0.0))
    _feed(core, 0.1)
    assert core.step(0.1).command["ENGAGED"] == 0 and core.controls.state == EcuState.SHUTDOWN


def test_engaging_starts_from_ego_speed_not_from_zero() -> None:
    cfg = config_with(reengage_cycles=1)
    core = SignalBench.make(cfg, allow_unverified=True)
    _feed(core, 0.0, gap=200.0, ego=20.0)  # controller wants r = 30
    c = core.step(0.0).command["SPEED_CMD"]
    assert 20.0 <= c <= 20.0 + cfg.ecu.max_accel * 0.05 + 1e-12


def test_fallback_profile_controller_is_supported() -> None:
    from fs_ecu.model.controller import FallbackParams
    cfg = config_with(reengage_cycles=1).with_controller(FallbackParams())
    core = SignalBench.make(cfg, allow_unverified=True)
    _feed(core, 0.0, ego=10.0)
    assert core.step(0.0).command["SPEED_CMD"] == pytest.approx(10.0 - 5.3 * (0.1 + 0.05))


def test_table_override_uses_fallback_in_core() -> None:
    cfg = config_with(reengage_cycles=1)
    core = SignalBench.make(cfg, linear_gap_table(cfg), fallback_table=None)
    _feed(core, 0.0, gap=20.0, ego=10.0)           # V = 10: inside, engages
    assert core.step(0.0).command["ENGAGED"] == 1
    _feed(core, 0.05, gap=8.0, ego=10.0)           # V = -2: outside while engaged
    out = core.step(0.05)
    assert out.command["GUARD_STATE"] == GuardState.OVERRIDE and out.command["ENGAGED"] == 1
    # full braking (u_min = -5.3), period-aware: v_ego - 5.3 * (tau + hold_s)
    assert out.command["SPEED_CMD"] == pytest.approx(10.0 - 5.3 * (cfg.vehicle.tau + 0.05))
    assert out.status["GUARD_VALUE"] == pytest.approx(-2.0) and out.status["FAULT"] & Fault.GUARD_OVERRIDE
    assert core.controls.stats.overrides == 1 and out.status["INHIBIT"] == Inhibit.NONE


@pytest.mark.parametrize("gap", [8.0, 10.0, 10.5])   # V = -2, 0 (= margin), 0.5 (= margin + hysteresis)
def test_never_engages_outside_the_safe_set_with_hysteresis(gap) -> None:
    cfg = config_with(reengage_cycles=1)
    core = SignalBench.make(cfg, linear_gap_table(cfg), fallback_table=None)
    for k in range(40):
        _feed(core, k * 0.05, gap=gap, ego=10.0)
        out = core.step(k * 0.05)
        assert out.command["ENGAGED"] == 0 and out.status["STATE"] == EcuState.INIT
        assert out.status["INHIBIT"] == Inhibit.OUTSIDE_SAFE_SET and out.status["FAULT"] & Fault.GUARD_OVERRIDE
    _feed(core, 2.0, gap=10.6, ego=10.0)           # V = 0.6 > margin + hysteresis
    out = core.step(2.0)
    assert out.command["ENGAGED"] == 1 and out.command["GUARD_STATE"] == GuardState.NOMINAL


def test_inhibit_reasons_follow_the_cause() -> None:
    cfg = config_with(reengage_cycles=3)
    core = SignalBench.make(cfg, linear_gap_table(cfg), fallback_table=None)
    assert core.step(0.0).status["INHIBIT"] == Inhibit.INPUTS          # nothing received yet
    _feed(core, 0.05, gap=20.0, ego=10.0)
    assert core.step(0.05).status["INHIBIT"] == Inhibit.SETTLING       # counting the re-engage cycles
    _feed(core, 0.10, gap=20.0, ego=99.0)                              # off the table's ego axis
    assert core.step(0.10).status["INHIBIT"] == Inhibit.UNVERIFIED
    assert core.shutdown(0.15).status["INHIBIT"] == Inhibit.SHUTDOWN
    bare = SignalBench.make(cfg)                                                # no table, not allowed
    _feed(bare, 0.0, gap=20.0, ego=10.0)
    assert bare.step(0.0).status["INHIBIT"] == Inhibit.NO_TABLE


# ------------------------------------------------------------------ limiter
def test_limiter_rise_bounded_by_accel_and_jerk_fall_unlimited() -> None:
    lim = CommandLimiter(r=30.0, max_accel=2.0, max_jerk=5.0, failsafe_decel=2.0)
    dt = 0.05
    vals = [lim.engaged(30.0, dt) for _ in range(40)]
    inc = [b - a for a, b in zip([0.0] + vals, vals)]
    assert inc[0] == pytest.approx(5.0 * dt * dt)                  # jerk-limited start
    assert max(inc) == pytest.approx(2.0 * dt)                     # accel bound reached
    assert all(b - a <= 5.0 * dt * dt + 1e-12 for a, b in zip(inc, inc[1:]))
    assert lim.engaged(1.0, dt) == 1.0                             # fall: instantly
    assert lim.engaged(1.2, dt) == pytest.approx(1.0 + 5.0 * dt * dt)  # rise restarts from zero rate
    lim.reset(10.0)
    assert [round(lim.disengaged(dt), 9) for _ in range(3)] == [9.9, 9.8, 9.7]
    lim.reset(0.05)
    assert lim.disengaged(dt) == 0.0


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1.0, 1.0),
                          st.booleans()), min_size=1, max_size=50))
def test_limiter_output_always_finite_in_range(seq) -> None:
    lim = CommandLimiter(r=30.0, max_accel=2.0, max_jerk=5.0, failsafe_decel=2.0)
    prev = 0.0
    for target, dt, engaged in seq:
        out = lim.engaged(target, dt) if engaged else lim.disengaged(dt)
        assert math.isfinite(out) and 0.0 <= out <= 30.0
        assert out - prev <= 2.0 * max(dt, 0.0) + 1e-9
        prev = out


def test_limiter_rejects_bad_parameters() -> None:
    with pytest.raises(ValueError, match="max_jerk"):
        CommandLimiter(30.0, 2.0, 0.0, 2.0)
    with pytest.raises(ValueError, match="r must"):
        CommandLimiter(math.nan, 2.0, 1.0, 2.0)
