"""A 4-D table (ego_accel axis) through tighten and verify on the loop with the car's actuator.

The build's verification passes on the table's own interval; the same check with a lag above the
interval (tau_a = 1.0 s and 1.5 s, the dead time at its bound) finds false-safe states: the check
has the power to see an actuator the table was not built for.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from fs_ecu.model.actuator import ActuatorParams
from fs_ecu.model.table import SafetyTable
from offline_reach.tables.verify import VerifySettings, verify_table

@pytest.fixture(scope="module")
def table(small_4d_table_path: Path) -> SafetyTable:
    return SafetyTable.load(small_4d_table_path)


def test_the_tightened_4d_table_passes_on_its_own_interval(table: SafetyTable) -> None:
    ver = table.meta["verification"]
    assert ver["n_false_safe"] == 0 and ver["excess_max"] <= 0.05 and ver["n_beyond_edges"] > 0
    assert ver["actuator"] == "tau_a in [0.2, 0.6] s, dead time <= 0.1 s"
    rep = verify_table(table, VerifySettings(n_samples=2000, seed=11))       # another seed, the table's own interval
    assert rep.passed and rep.n_false_safe == 0


@pytest.mark.parametrize("tau", [1.0, 1.5])
def test_a_lag_above_the_interval_is_caught(table: SafetyTable, tau: float) -> None:
    rep = verify_table(table, VerifySettings(n_samples=2000, seed=11, actuator=ActuatorParams(tau, tau, 0.1)))
    assert not rep.passed and rep.n_false_safe > 10 and rep.excess_max > 1.0


def test_only_a_4d_table_is_checked_against_an_actuator() -> None:
    from fs_ecu.model.table import default_table_path
    flat = SafetyTable.load(default_table_path("paper"))
    with pytest.raises(ValueError, match="only a 4-D table"):
        verify_table(flat, VerifySettings(n_samples=10, actuator=ActuatorParams(0.2, 0.6, 0.1)))


def test_the_4d_node_screen_is_the_verifications_own_step(table: SafetyTable) -> None:
    # with the actuator a coarser screen step moves min l by metres, so the nodes are simulated at dt
    # itself: no step bound, and every node is at or below its own dt simulation
    import numpy as np
    from offline_reach.sim.simulate import ClosedLoop, simulate_min_target
    from offline_reach.tables.tighten import tightening_adversaries
    rec = table.meta["soundness"]
    assert rec["settings"]["screen_dt"] == rec["settings"]["dt"] == 0.01
    assert rec["screen_bound_used_m"] == 0.0 and rec["nodes_simulated_at_dt_share"] == 1.0
    assert rec["hj_safe_nodes_made_unsafe"] < 0.05 * table.value.size
    rng = np.random.default_rng(4)
    pick = rng.choice(table.value.size, 300, replace=False)
    nodes = [x.ravel()[pick] for x in np.meshgrid(*table.axes, indexing="ij")]
    loop = ClosedLoop.from_meta(table.meta)
    open_loop = [a for a in tightening_adversaries(loop, 4.0, table) if a.open_loop]   # a subset: min l only higher
    sim = simulate_min_target(loop, nodes[0], nodes[1], nodes[2], open_loop, 4.0, dt=0.01, accel0=nodes[3])
    assert np.all(table.value.ravel()[pick] <= sim.worst)
