"""The compiled simulator (offline_reach.sim.kernels) against the numpy one, the source of truth.

Both engines must give the same min_t l (<= 1e-9 m) on random states for every
adversary of the verify set (the grad-V feedback included), with and without
the command hold, under the FollowerStopper, the fallback and the literal model;
and the kernels' controller must be the model's, bit for bit, on random
inputs that straddle its region switches.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from fs_ecu.model.config import load_config
from fs_ecu.model.controller import FollowerStopperParams, controller_command, follower_stopper
from law_helpers import straddling_states
from offline_reach.sim.kernels import _command, command_of
from offline_reach.sim.simulate import ClosedLoop, default_adversaries, simulate_min_target
from fs_ecu.model.table import SafetyTable

TOL = 1e-9


def _wavy_table(profile: str) -> SafetyTable:
    """A coarse table whose dV/d(rel_speed) changes sign: the grad-V adversary plays both d_min and d_max."""
    cfg = load_config(profile)
    axes = [np.linspace(0.0, 60.0, 17), np.linspace(-10.0, 10.0, 13), np.linspace(0.0, 30.0, 13)]
    G, R, E = np.meshgrid(*axes, indexing="ij")
    value = cfg.criterion.target(G, E) + 3.0 * np.sin(0.7 * R + 0.1 * G)
    return SafetyTable.from_config(cfg, *axes, value, horizon_s=7.0, scheme="test/wavy", solver_version="test",
                                   created="2026-01-01T00:00:00Z")


def _states(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return rng.uniform(0.0, 80.0, n), rng.uniform(-15.0, 10.0, n), rng.uniform(0.0, 32.0, n)


def _both(loop: ClosedLoop, advs: list, horizon: float, hold: float, seed: int, dt: float = 0.02) -> tuple:
    g, r, e = _states(400, seed)
    ref = simulate_min_target(loop, g, r, e, advs, horizon, dt=dt, hold_s=hold, engine="numpy")
    fast = simulate_min_target(loop, g, r, e, advs, horizon, dt=dt, hold_s=hold, engine="numba")
    return ref, fast


@pytest.mark.parametrize("profile", ["paper", "original_distance", "paper_literal"])
@pytest.mark.parametrize("hold", [0.0, 0.1])
def test_every_adversary_matches_numpy(profile: str, hold: float) -> None:
    cfg = load_config(profile)
    loop = ClosedLoop.from_config(cfg)
    table = _wavy_table(profile)             # a table for the grad-V adversary to read
    advs = default_adversaries(cfg.disturbance, 7.0, table)
    assert any(not a.open_loop for a in advs)
    ref, fast = _both(loop, advs, 7.0, hold, seed=3)
    assert fast.adversaries == ref.adversaries
    assert np.abs(fast.min_target - ref.min_target).max() <= TOL
    # the states reach every controller region, so the switches are exercised
    assert np.ptp(ref.min_target) > 10.0


def test_fallback_controller_matches_numpy() -> None:
    cfg = load_config("paper")
    loop = dataclasses.replace(ClosedLoop.from_config(cfg), controller=cfg.fallback())
    ref, fast = _both(loop, default_adversaries(cfg.disturbance, 5.0), 5.0, 0.05, seed=4)
    assert np.abs(fast.min_target - ref.min_target).max() <= TOL


def test_kernel_command_is_the_models_law_across_region_switches() -> None:
    rng = np.random.default_rng(5)
    for p in (FollowerStopperParams(), FollowerStopperParams.original(), load_config("paper").fallback(),
              FollowerStopperParams(h=(0.2, 0.9, 2.4), omega=(3.0, 6.0, 9.0))):
        fs = p if isinstance(p, FollowerStopperParams) else FollowerStopperParams()
        gap, rel, ego = straddling_states(rng, 1500, fs)
        law, cmd = command_of(p)
        got = np.array([_command(g, r, e, law, cmd) for g, r, e in zip(gap, rel, ego)])
        ref = np.array([controller_command(float(g), float(r), float(e), p)[0] for g, r, e in zip(gap, rel, ego)])
        assert np.array_equal(got, ref)
        if p is fs:
            assert set(np.unique(follower_stopper(gap, rel, ego, p)[1])) == {0, 1, 2, 3}


def test_engine_choice_is_checked() -> None:
    loop = ClosedLoop.from_config(load_config("paper"))
    with pytest.raises(ValueError, match="engine"):
        simulate_min_target(loop, [10.0], [0.0], [5.0], default_adversaries(loop.disturbance, 2.0), 2.0,
                            engine="gpu")


def test_states_on_grid_nodes_match_numpy() -> None:
    # the tightening starts on the nodes: the grad-V lookup's cell search must break ties like searchsorted
    cfg = load_config("paper")
    table = _wavy_table("paper")
    G, R, E = np.meshgrid(table.gap, table.rel_speed, table.ego_speed, indexing="ij")
    loop, advs = ClosedLoop.from_config(cfg), default_adversaries(cfg.disturbance, 3.0, table)
    ref = simulate_min_target(loop, G, R, E, advs, 3.0, dt=0.025, engine="numpy").min_target
    fast = simulate_min_target(loop, G, R, E, advs, 3.0, dt=0.025, engine="numba").min_target
    assert np.abs(fast - ref).max() <= TOL
