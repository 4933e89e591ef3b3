"""Closed-loop simulation (offline_reach.sim.simulate) and `verify` on small tables."""

from __future__ import annotations

import numpy as np
import pytest

from fs_ecu.model.config import load_config
from offline_reach.sim.simulate import (ClosedLoop, ConstantAdversary, ScheduleAdversary, default_adversaries,
                                    simulate_min_target)
from offline_reach.tables.verify import VerifySettings, boundary_cells, sample_states, verify_table
from reach_b2_helpers import target_table


def test_cruising_ego_against_braking_lead_matches_closed_form():
    # ego at r = 30 m/s far behind (gap stays above x_3): v_cmd = r, a = 0. Lead brakes at d_min
    # from 30 m/s: gap(T) = g0 - |d_min| T^2 / 2 exactly (trapezoid rule, piecewise-constant accel).
    cfg = load_config("paper")
    loop = ClosedLoop.from_config(cfg)
    res = simulate_min_target(loop, [200.0], [0.0], [30.0], [ConstantAdversary(-3.5)], horizon_s=2.0, dt=0.01)
    expected = 200.0 - 3.5 * 2.0**2 / 2 - 0.4 * 30.0
    assert res.worst[0] == pytest.approx(expected, abs=1e-9)


def test_stopped_lead_does_not_reverse_and_ego_stops():
    # lead stopped (v_lead = 0) 30 m ahead, ego 10 m/s: the FollowerStopper must brake; the gap
    # shrinks but the lead never backs up (corrected model), so min gap is > 0 and < 30.
    loop = ClosedLoop.from_config(load_config("original_distance"))
    res = simulate_min_target(loop, [30.0], [-10.0], [10.0], [ConstantAdversary(-3.5)], horizon_s=10.0)
    assert 0.0 < res.worst[0] < 30.0


def test_schedule_adversary_switches_at_the_given_times():
    adv = ScheduleAdversary((1.0, 3.0), (3.5, -3.5, 0.0))
    t = np.array([0.0, 0.99, 1.0, 2.5, 3.0, 9.0])
    assert list(adv.schedule(t)) == [3.5, 3.5, -3.5, -3.5, 0.0, 0.0]
    with pytest.raises(ValueError):
        ScheduleAdversary((2.0, 1.0), (0.0, 1.0, 2.0))


def test_lure_then_brake_beats_constant_braking_somewhere():
    # The adversary set matters: accelerating first makes the controller speed up, then braking hurts more.
    cfg = load_config("paper")
    loop = ClosedLoop.from_config(cfg)
    rng = np.random.default_rng(0)
    g, r, e = rng.uniform(5, 60, 400), rng.uniform(-10, 10, 400), rng.uniform(0, 30, 400)
    advs = default_adversaries(cfg.disturbance, 8.0)
    res = simulate_min_target(loop, g, r, e, advs, 8.0, dt=0.02)
    const = res.min_target[0]
    assert res.adversaries[0] == "const_dmin"
    assert np.all(res.worst <= const)
    assert (const - res.worst).max() > 0.5


def test_fallback_worst_case_is_constant_braking():
    # Under the fallback the ego ignores the lead, so braking throughout is the worst lead behaviour.
    cfg = load_config("paper")
    loop = ClosedLoop.from_config(cfg).__class__(cfg.fallback(), cfg.vehicle, cfg.disturbance, cfg.criterion)
    rng = np.random.default_rng(1)
    g, r, e = rng.uniform(0, 60, 300), rng.uniform(-10, 10, 300), rng.uniform(0, 30, 300)
    res = simulate_min_target(loop, g, r, e, default_adversaries(cfg.disturbance, 6.0), 6.0, dt=0.02)
    assert np.all(res.min_target[0] <= res.min_target.min(axis=0) + 1e-9)


def test_sampling_covers_box_and_boundary_cells():
    table = target_table()
    g, r, e, near = sample_states(table, 2000, np.random.default_rng(5))
    assert near.sum() == 1000
    for x, a in zip((g, r, e), (table.gap, table.rel_speed, table.ego_speed)):
        assert x.min() >= a[0] and x.max() <= a[-1]
    cells = boundary_cells(table.value)
    assert len(cells) > 0
    v = table.value
    for i, j, k in cells[:50]:
        block = v[i:i + 2, j:j + 2, k:k + 2]
        assert (block > 0).any() and (block <= 0).any()
    # boundary samples straddle V = 0 closely: |V| is small there compared with uniform samples
    vv = table.interpolate(g, r, e)
    assert np.median(np.abs(vv[near])) < np.median(np.abs(vv[~near]))


def test_verify_catches_an_overstated_table():
    table = target_table(offset=2.0)   # V = l + 2: states with 0 < V < 2 and l < 0 are false-safe
    rep = verify_table(table, VerifySettings(n_samples=1500, seed=3, dt=0.02))
    assert not rep.passed
    assert rep.n_false_safe > 0
    assert rep.excess_max >= 2.0 - 1e-6
    assert rep.false_safe_examples and rep.false_safe_examples[0]["V"] > 0 >= rep.false_safe_examples[0]["min_l"]


def test_verify_passes_a_table_below_every_adversary():
    # V = l - 50 lies below min_t l of any trajectory over 2 s (speeds here change gap by < 50 m)
    table = target_table(offset=-50.0)
    rep = verify_table(table, VerifySettings(n_samples=1000, seed=4, dt=0.02))
    assert rep.passed and rep.n_false_safe == 0 and rep.excess_max < 0
    assert rep.conservatism > 0.5   # most of those "unsafe" states are not really unsafe
    assert set(rep.worst_adversary_counts) == set(rep.adversaries)
