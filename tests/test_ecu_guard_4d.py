"""The guard with a 4-D table: its O(1) lookup at the measured acceleration, and that measurement.

* fast_lookup on a 4-D table is value_at, to the bit, on random states, on nodes and at the edges;
  an unknown (NaN) or off-axis acceleration reads NaN (UNVERIFIED);
* the guard decides at the measured acceleration: the same (gap, rel, ego) is NOMINAL while the car
  brakes and OVERRIDE while it pulls, as the table says; without a measurement it is UNVERIFIED;
* a 4-D table for a profile without an actuator, and a 3-D table for a lagged one, are refused
  with both intervals;
* SpeedSlope: the slope of quantised speeds is within its documented bound on a jerk-limited ramp.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from fs_ecu.ecu.accel_estimate import SpeedSlope, error_bound
from fs_ecu.ecu.guard import Guard, GuardState, fast_lookup
from fs_ecu.model.config import load_config
from fs_ecu.model.table import SafetyTable, TableError, default_table_path

LAGGED = load_config("paper_lag")
ACT = {"tau_lo": 0.2, "tau_hi": 0.6, "dead_time_max": 0.1}


def _table4(config=LAGGED) -> SafetyTable:
    """A 4-D table whose V falls with the actual acceleration (a car already accelerating is less safe)."""
    axes = [np.linspace(0.0, 160.0, 17), np.linspace(-20.0, 15.0, 15), np.linspace(0.0, 35.0, 15),
            np.linspace(-5.3, 3.5, 9)]
    G, R, E, A = np.meshgrid(*axes, indexing="ij")
    value = config.criterion.target(G, E) + 1.5 * R - 2.0 * A + 0.3 * np.sin(G + R * E)
    return SafetyTable.from_config(config, *axes[:3], value, horizon_s=10.0, scheme="test/4d", solver_version="test",
                                   created="2026-01-01T00:00:00Z", ego_accel=axes[3], actuator=ACT)


def test_fast_4d_lookup_is_value_at_bit_for_bit() -> None:
    table = _table4()
    look = fast_lookup(table)
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(-5, 165, 4000), rng.uniform(-22, 17, 4000), rng.uniform(-1, 36, 4000),
                           rng.uniform(-5.6, 3.8, 4000)])
    nodes = np.column_stack([rng.choice(a, 500) for a in table.axes])
    edges = np.array([[160.0, 15.0, 35.0, 3.5], [0.0, -20.0, 0.0, -5.3], [80.0, 0.0, 17.5, 3.5]])
    for p in np.vstack([pts, nodes, edges]).tolist():
        want, got = table.value_at(*p), look(*p)
        assert (math.isnan(want) and math.isnan(got)) or want == got, p
    assert math.isnan(look(50.0, 0.0, 10.0)) and math.isnan(look(50.0, 0.0, 10.0, math.nan))
    assert math.isnan(look(50.0, 0.0, 10.0, 3.6))
    flat = fast_lookup(SafetyTable.load(default_table_path("paper")))
    assert flat(50.0, 0.0, 10.0, 2.0) == flat(50.0, 0.0, 10.0)   # a 3-D table ignores the acceleration


def test_the_guard_reads_a_4d_table_at_the_measured_acceleration() -> None:
    table = _table4()
    guard = Guard(LAGGED, table, fallback_table=None, use_certificate=False)
    state = (14.0, -2.0, 15.0)
    v_brake, v_pull = table.value_at(*state, -5.0), table.value_at(*state, 3.0)
    assert v_brake > 3.0 and v_pull < 0.0
    assert guard.evaluate(*state, True, -5.0) is GuardState.NOMINAL and guard.value == v_brake
    assert guard.evaluate(*state, True, 3.0) is GuardState.OVERRIDE and guard.value == v_pull
    assert guard.evaluate(*state, True) is GuardState.UNVERIFIED        # no measurement yet
    assert guard.evaluate(*state, True, 9.0) is GuardState.UNVERIFIED   # beyond the accel axis


def test_a_4d_table_and_a_3d_profile_refuse_each_other() -> None:
    with pytest.raises(TableError, match=r"tau_a in \[0.2, 0.6\] s.*tau_a in \[0, 0\] s"):
        _table4(LAGGED).check_matches(load_config("paper"))
    with pytest.raises(TableError, match=r"tau_a in \[0, 0\] s.*tau_a in \[0.2, 0.6\] s"):
        SafetyTable.load(default_table_path("paper")).check_matches(LAGGED)


def test_speed_slope_is_within_its_bound_on_a_jerk_limited_ramp() -> None:
    jerk, q, period = 44.0, 0.005, 0.02          # the paper vehicle's actuator bound, EGO_SPEED, 50 Hz
    est = SpeedSlope()
    t = np.arange(0.0, 4.0, period)
    accel = np.clip(jerk * (t - 1.0), 0.0, 3.0) - np.clip(jerk * (t - 2.5), 0.0, 6.0)   # up, hold, brake
    speed = 10.0 + np.concatenate([[0.0], np.cumsum(0.5 * (accel[1:] + accel[:-1]) * period)])
    errs, seen = [], []
    for ti, vi, ai in zip(t, np.round(speed / 0.01) * 0.01, accel):
        a = est.update(float(ti), float(vi))
        seen.append(a is not None)
        if a is not None:
            errs.append(abs(a - ai))
    assert not seen[0] and not seen[1] and all(seen[2:])    # the first slope needs 0.04 s of samples
    span = 0.04
    assert max(errs) <= error_bound(q, span, jerk) and max(errs) > 0.3   # the bound holds and is not slack
    assert est.update(10.0, 12.0) is None                   # after a gap: no slope across it
    with pytest.raises(ValueError):
        SpeedSlope(window_s=0.0)
