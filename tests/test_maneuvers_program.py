"""The maneuver program as the core's target law: what it requests, when it acts, every abort."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from fs_ecu.ecu.controls import Controls
from fs_ecu.ecu.guard import GuardState
from fs_ecu.ecu.interface import CarState
from fs_ecu.ecu.maneuvers import (
    MANEUVERS,
    MPH,
    Action,
    Maneuver,
    ManeuverProgram,
    maneuver_set,
)
from fs_ecu.model.config import load_config

TAU = 1.0


def state(v: float = 5.0, **kw: object) -> CarState:
    base = dict(ego_speed=v, lead_valid=False, lead_gap=math.inf, lead_rel_speed=0.0, ego_fresh=True, ego_valid=True,
                radar_fresh=True, radar_valid=True, cruise_enabled=True, gas_pressed=False, brake_pressed=False)
    base.update(kw)
    return CarState(**base)  # type: ignore[arg-type]  # a dict of mixed field values; the fields are checked at run time


def test_the_set_is_openpilots() -> None:
    by = {m.name: m for m in MANEUVERS}
    assert [a.accel for a in by["come_to_stop"].actions] == [-0.5]
    assert [a.accel for a in by["start_from_stop"].actions] == [1.5]
    assert {a.accel for a in by["creep"].actions} == {1.0, -1.0} and by["creep"].initial_speed == 0.0
    for name, a in (("brake_step_1", -1.0), ("brake_step_4", -4.0), ("gas_step_1", 1.0), ("gas_step_4", 4.0)):
        assert by[name].actions[0].accel == a and by[name].initial_speed == pytest.approx(20 * MPH)
    assert all(m.repeat == 3 for m in MANEUVERS)
    with pytest.raises(ValueError, match="unknown maneuver"):
        maneuver_set(["nope"])


def _drive(program: ManeuverProgram, v: float, t0: float, t1: float, dt: float = 0.05,
           guard: GuardState = GuardState.NO_LEAD) -> list[float]:
    out, t = [], t0
    while t < t1:
        out.append(program(state(v), t, guard, True, -99.0))
        t += dt
    return out


def test_waits_for_engagement_then_requests_the_action_through_the_velocity_law() -> None:
    m = Maneuver("step", "step", 5.0, (Action(-1.0, 2.0),), repeat=1)
    p = ManeuverProgram(tau=TAU, maneuvers=(m,), hold_s=1.0)
    assert p(state(5.0), 0.0, GuardState.NO_LEAD, False, 7.0) == 7.0      # not engaged: the FollowerStopper's
    assert not p.started
    held = _drive(p, 5.0, 0.1, 1.0)                                         # at the speed: hold (a ~ 0)
    assert all(x == pytest.approx(5.0) for x in held)
    acts = _drive(p, 5.0, 1.2, 2.9)
    assert acts[-1] == pytest.approx(5.0 + TAU * -1.0)                      # v_cmd = v + tau * a
    assert p.runs and p.runs[0].maneuver == "step"
    _drive(p, 5.0, 3.0, 3.5)
    assert p.done and p.runs[0].t_end is not None
    assert p(state(5.0), 4.0, GuardState.NO_LEAD, True, 7.0) == 7.0        # done: the FollowerStopper's again


@pytest.mark.parametrize("change, why", [
    (dict(gas_pressed=True), "gas pressed"), (dict(brake_pressed=True), "brake pressed"),
    (dict(cruise_enabled=False), "cruise off"), (dict(ego_fresh=False), "stale input (ego)"),
    (dict(radar_fresh=False), "stale input (radar)")])
def test_aborts_on_the_driver_and_stale_inputs(change: dict, why: str) -> None:
    lines: list[str] = []
    p = ManeuverProgram(tau=TAU, say=lines.append)
    _drive(p, 0.0, 0.0, 1.0)
    assert p.started
    assert p(state(0.0, **change), 1.0, GuardState.NO_LEAD, True, 3.0) == 3.0
    assert p.aborted == why and lines[-1].endswith(why) and "\n" not in lines[-1]
    assert p(state(0.0), 1.1, GuardState.NO_LEAD, True, 4.0) == 4.0        # for good


@pytest.mark.parametrize("guard", [GuardState.OVERRIDE, GuardState.OUTSIDE_FS, GuardState.UNVERIFIED])
def test_aborts_on_a_lead_the_guard_does_not_allow(guard: GuardState) -> None:
    p = ManeuverProgram(tau=TAU)
    _drive(p, 0.0, 0.0, 1.0)
    assert p(state(0.0), 1.0, guard, True, 2.5) == 2.5
    assert p.aborted.startswith(f"guard {guard.name}")


def test_an_interrupted_run_is_not_kept() -> None:
    m = Maneuver("step", "step", 0.0, (Action(1.0, 5.0),), repeat=1)
    p = ManeuverProgram(tau=TAU, maneuvers=(m,), hold_s=0.5)
    _drive(p, 0.0, 0.0, 1.5)
    assert len(p.runs) == 1
    p(state(0.0, gas_pressed=True), 1.6, GuardState.NO_LEAD, True, 0.0)
    assert p.runs == []


def test_in_the_core_the_limiter_still_bounds_the_commands_rise() -> None:
    """The target law replaces the target only: a +4 m/s^2 request still rises at the limiter's rate."""
    config = load_config("paper")
    m = Maneuver("gas", "gas", 0.0, (Action(4.0, 5.0),), repeat=1)
    program = ManeuverProgram(tau=config.vehicle.tau, maneuvers=(m,), hold_s=0.2)
    c = Controls(config, None, allow_unverified=True, target=program)
    dt = 1.0 / config.ecu.cmd_rate_hz
    prev, t = None, 0.0
    for _ in range(80):
        cc = c.step(state(0.0), t)
        if prev is not None and cc.engaged:
            assert cc.speed_cmd - prev <= config.ecu.max_accel * dt + 1e-9
        prev, t = cc.speed_cmd, t + dt
    assert program.started and program.runs and prev > 0.0


def test_fs_ecu_maneuvers_runs_fs_ecu_runs_ecu_and_writes_the_log(tmp_path: Path,
                                                                   capsys: pytest.CaptureFixture) -> None:
    """On a bus with no car the ECU never engages: the program never acts, the log is still written."""
    from fs_ecu.cli import main
    log = tmp_path / "m.asc"
    assert main(["maneuvers", "--interface", "virtual", "--channel", f"mnv-{tmp_path.name}", "--duration", "0.5",
                 "--log", str(log)]) == 0
    err = capsys.readouterr().err
    assert "maneuvers: 0 runs complete" in err and log.is_file()
    assert main(["maneuvers", "--interface", "virtual", "--channel", "x"]) == 2
    assert "--log FILE is required" in capsys.readouterr().err
