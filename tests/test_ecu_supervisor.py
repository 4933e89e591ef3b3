"""The supervisor never does worse than the FollowerStopper alone (an engaged guard must never turn a near miss into a crash).

Property, over a family of states outside the shipped paper table's safe set: a core engaged on
a free road meets a lead that cuts in at that state (so the ECU is engaged outside the safe set),
and the lead then drives each schedule of the adversary set. The guarded ECU (FS table + the
fallback's own table) is compared with the FollowerStopper alone (no table, allow-unverified),
both through the real Controls, limiter and 20 Hz zero-order hold included.
"""

from __future__ import annotations

import numpy as np
import pytest

from fs_ecu.model.config import load_config
from fs_ecu.ecu.guard import GuardState, load_fallback_table, load_guard_table

from supervisor_helpers import lead_schedules, run_cut_in

CFG = load_config("paper")
TABLE = load_guard_table(CFG, "default")
FALLBACK = load_fallback_table(CFG, "default")
pytestmark = pytest.mark.skipif(TABLE is None or FALLBACK is None, reason="shipped paper tables not present")


def _outside_states(n: int, seed: int = 11) -> list[tuple[float, float, float]]:
    """n states outside the safe set (V <= margin), spread over the envelope where the ECU drives."""
    rng = np.random.default_rng(seed)
    out = []
    while len(out) < n:
        g, r, e = rng.uniform(0.5, 60.0), rng.uniform(-12.0, 6.0), rng.uniform(2.0, 30.0)
        if TABLE.value_at(g, r, e) <= CFG.guard.margin:
            out.append((g, r, e))
    return out


STATES = _outside_states(60)
LEADS = lead_schedules(CFG.disturbance.d_min, CFG.disturbance.d_max)


@pytest.mark.parametrize("chunk", range(4))
def test_guarded_worst_case_is_never_below_fs_alone(chunk) -> None:
    worse = []
    for gap, rel, ego in STATES[chunk::4]:
        guarded = {name: run_cut_in(CFG, TABLE, gap, rel, ego, lead) for name, lead in LEADS.items()}
        alone = {name: run_cut_in(CFG, None, gap, rel, ego, lead) for name, lead in LEADS.items()}
        for name in LEADS:
            g, a = guarded[name], alone[name]
            assert g.engaged_throughout, (gap, rel, ego, name)         # outside the safe set it stays engaged
            if g.min_gap <= 0.0:                                         # collides only where FS alone does
                assert a.min_gap <= 0.0, (gap, rel, ego, name, g.min_gap, a.min_gap)
        g_gap = min(o.min_gap for o in guarded.values())
        a_gap = min(o.min_gap for o in alone.values())
        g_l = min(o.min_target for o in guarded.values())
        a_l = min(o.min_target for o in alone.values())
        if g_gap < a_gap - 0.1 or g_l < a_l - 0.1:
            worse.append(((gap, rel, ego), g_gap, a_gap, g_l, a_l))
    assert not worse, worse


def test_outside_the_safe_set_the_fallback_or_the_better_fs_is_chosen() -> None:
    states = set()
    for gap, rel, ego in STATES[:10]:
        states |= run_cut_in(CFG, TABLE, gap, rel, ego, LEADS["const_dmin"]).guard_states
    assert GuardState.OVERRIDE in states and GuardState.UNVERIFIED not in states
