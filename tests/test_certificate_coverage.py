"""Which running loop a certificate covers: the comparison, the guard setting it aside, the bit on the bus."""

from __future__ import annotations

from dataclasses import replace

import pytest

from fs_ecu.ecu.controls import Controls
from fs_ecu.ecu.guard import Guard, load_guard_table
from fs_ecu.ecu.interface import CarState
from fs_ecu.ecu.states import Fault
from fs_ecu.model.certificate import assumption_mismatches, set_aside_note
from fs_ecu.model.config import EcuConfig, load_config

from ecu_helpers import SignalBench

OC = int(Fault.OUTSIDE_CERTIFIED)


def _setup(profile: str) -> tuple[EcuConfig, object]:
    config = load_config(profile)
    table = load_guard_table(config, "default")
    assert table is not None and table.certificate() is not None, profile
    return config, table


def _with(config: EcuConfig, guard: dict | None = None, **ecu: float) -> EcuConfig:
    return replace(config, ecu=replace(config.ecu, **ecu), guard=replace(config.guard, **(guard or {})))


@pytest.fixture(scope="module")
def paper():
    return _setup("paper")


@pytest.mark.parametrize("profile", ["paper", "original_distance", "original_headway", "toyota_rav4_tss2"])
def test_every_shipped_certificate_covers_its_own_profile(profile: str) -> None:
    config, table = _setup(profile)
    assert assumption_mismatches(table.certificate(), config) == []
    guard = Guard(config, table)
    assert guard.certificate is not None and guard.certificate_mismatches == () and guard.certificate_use == "used"


# (ecu / guard change, mismatch key, the running value's text, the certified value's text)
CASES = [
    (dict(cmd_rate_hz=50.0), "T", "running 0.02 s (ecu.cmd_rate_hz 50 Hz)", "T = 0.05 s"),
    (dict(cmd_rate_hz=40.0), "T", "running 0.025 s", "T = 0.05 s"),       # shorter is not proven either
    (dict(radar_period_s=0.06), "latency_radar_s", "running freshness limit 0.18 s", "latency_radar_s = 0.15 s"),
    (dict(ego_period_s=0.025), "latency_ego_s", "running freshness limit 0.075 s", "latency_ego_s = 0.06 s"),
    (dict(gap_resolution_m=0.04), "e_gap", "running 0.04 m (ecu.gap_resolution_m)", "e_gap = 0.01 m"),
    (dict(rel_speed_resolution_mps=0.025), "e_rel", "running 0.025 m/s", "e_rel = 0.01 m/s"),
    (dict(ego_speed_resolution_mps=0.02), "e_ego", "running 0.02 m/s", "e_ego = 0.01 m/s"),
    (dict(guard=dict(fallback_hold_s=0.02), cmd_rate_hz=50.0), "fallback_offset",
     "running 5.406 m/s (guard.fallback_hold_s 0.02 s)", "certified 5.565 m/s (hold_s 0.05 s)"),
]


@pytest.mark.parametrize("change,key,running,certified", CASES, ids=[c[1] + "-" + str(i) for i, c in enumerate(CASES)])
def test_each_mismatch_is_named_with_both_values(paper, change, key, running, certified) -> None:
    config, table = paper
    change = dict(change)
    cfg = _with(config, change.pop("guard", None), **change)
    found = {m.key: m for m in assumption_mismatches(table.certificate(), cfg)}
    assert key in found, found
    text = str(found[key])
    assert running in text and certified in text, text
    assert running in set_aside_note(list(found.values()))


def test_stale_periods_moves_both_ages() -> None:
    config, table = _setup("toyota_rav4_tss2")
    found = {m.key: m for m in assumption_mismatches(table.certificate(), _with(config, stale_periods=4))}
    assert set(found) == {"latency_radar_s", "latency_ego_s"}
    assert "4 x ecu.radar_period_s 0.05 s" in str(found["latency_radar_s"]) and found["latency_ego_s"].running == 0.08


def test_a_loop_no_worse_than_certified_keeps_it(paper) -> None:
    """Younger inputs, finer sensors and a lower fallback command are covered (the proof takes every command
    in [0, v_fb] and every age and error up to its bounds); only the period must be equal."""
    config, table = paper
    cfg = _with(config, dict(fallback_hold_s=0.08), stale_periods=2, gap_resolution_m=0.005,
                rel_speed_resolution_mps=0.001, ego_speed_resolution_mps=0.005)
    assert assumption_mismatches(table.certificate(), cfg) == []
    assert Guard(cfg, table).certificate is not None


def test_uncovered_guard_runs_the_hj_rule(paper) -> None:
    config, table = paper
    cfg = _with(config, cmd_rate_hz=50.0)
    guard, plain = Guard(cfg, table), Guard(cfg, table, use_certificate=False)
    assert guard.certificate is None and [m.key for m in guard.certificate_mismatches] == ["T"]
    assert guard.certificate_use == "set aside" and plain.certificate_use == "none"
    for z in [(30.0, 0.0, 10.0), (5.0, -3.0, 15.0), (60.0, 2.0, 25.0), (0.5, -5.0, 20.0), (12.0, -1.0, 8.0)]:
        assert guard.evaluate(*z, True) is plain.evaluate(*z, True) and guard.value == plain.value
        assert not guard.known and not guard.outside_certified
    # engaging follows the HJ rule alone (no certified NOMINAL needed, as for an uncertified table)
    assert guard.may_engage() == plain.may_engage()


def _cs(fresh: bool = True) -> CarState:
    return CarState(ego_speed=10.0, lead_gap=80.0, lead_rel_speed=0.0, lead_valid=True, radar_fresh=fresh,
                    ego_fresh=True, radar_valid=True, ego_valid=True, frames_rejected=0)


def test_outside_certified_on_every_cycle_while_set_aside(paper) -> None:
    config, table = paper
    cfg = _with(config, cmd_rate_hz=50.0)
    ctl, t = Controls(cfg, table), 0.0
    faults = []
    for k in range(cfg.ecu.reengage_cycles + 5):
        faults.append(ctl.step(_cs(fresh=k != 2), t).faults)     # one stale cycle among them
        t += 0.02
    assert all(f & OC for f in faults) and ctl.engaged            # engaged on the HJ rule, and flagged
    # the covered loop in the same situation: inside W, no flag
    ctl, t = Controls(config, table), 0.0
    for _ in range(config.ecu.reengage_cycles + 5):
        cc = ctl.step(_cs(), t)
        t += 0.05
    assert ctl.engaged and not cc.faults & OC


def test_the_status_frame_carries_it(paper) -> None:
    config, table = paper
    core = SignalBench.make(_with(config, cmd_rate_hz=50.0), table)
    t = 0.0
    for _ in range(3):
        core.feed("EGO_SPEED", {"SPEED": 10.0}, t)
        core.feed("RADAR_LEAD", {"LEAD_GAP": 80.0, "LEAD_REL_SPEED": 0.0, "LEAD_VALID": 1}, t)
        out = core.step(t)
        t += 0.02
    assert int(out.status["FAULT"]) & OC


def test_the_declared_car_is_one_more_actuator_mismatch() -> None:
    """The car's actuator, where the ECU is told it apart from the profile (the HIL's car), must lie
    inside the certified interval; a certificate without an actuator record covers the instant car."""
    from fs_ecu.model.actuator import ActuatorParams

    lagged, lag_table = _setup("paper_lag")
    paper, flat_table = _setup("paper")
    lag_cert, flat_cert = lag_table.certificate(), flat_table.certificate()
    (m,) = assumption_mismatches(lag_cert, lagged, ActuatorParams(0.8, 0.8, 0.05))
    assert (m.key, m.running, m.certified) == ("actuator", 0.8, 0.6)
    assert m.text == ("actuator: the car in the loop (tau_a in [0.8, 0.8] s, dead time <= 0.05 s) is not inside "
                      "the certified tau_a in [0.2, 0.6] s, dead time <= 0.1 s")
    assert assumption_mismatches(lag_cert, lagged, ActuatorParams(0.2, 0.2, 0.1)) == []   # at the interval's ends
    assert assumption_mismatches(lag_cert, lagged, ActuatorParams(0.6, 0.6, 0.0)) == []
    (m,) = assumption_mismatches(lag_cert, lagged, ActuatorParams(0.1, 0.1, 0.0))        # quicker than certified
    assert (m.key, m.running, m.certified) == ("actuator", 0.1, 0.6)
    assert assumption_mismatches(lag_cert, lagged, None) == []
    # a certificate without an actuator record certifies the instant car only
    assert assumption_mismatches(flat_cert, paper, ActuatorParams()) == []
    (m,) = assumption_mismatches(flat_cert, paper, ActuatorParams(0.3, 0.3, 0.0))
    assert (m.key, m.running, m.certified) == ("actuator", 0.3, 0.0)
    assert m.text == ("actuator: the car in the loop (tau_a in [0.3, 0.3] s, dead time <= 0 s) is not inside the "
                      "certified tau_a in [0, 0] s, dead time <= 0 s")
    # a profile outside the certificate already says it: one actuator mismatch, the profile's
    wide = replace(lagged, vehicle=replace(lagged.vehicle, actuator=ActuatorParams(0.2, 0.9, 0.1)))
    (m,) = assumption_mismatches(lag_cert, wide, ActuatorParams(1.0, 1.0, 0.0))
    assert m.text.startswith("actuator: running tau_a in [0.2, 0.9] s") and m.running == 0.9
    # and the guard keeps why, the car's values in its note
    guard = Guard(lagged, lag_table, car_actuator=ActuatorParams(1.0, 1.0, 0.1))
    assert guard.certificate is None and guard.certificate_use == "set aside"
    assert "the car in the loop (tau_a in [1, 1] s" in set_aside_note(list(guard.certificate_mismatches))
