"""The guard with a certified table: the run-time decision, the guard states, the FAULT bit, engagement."""

from __future__ import annotations

import json

import numpy as np
import pytest

from fs_ecu.ecu.controls import Controls
from fs_ecu.ecu.guard import Guard, GuardState
from fs_ecu.ecu.interface import CarState
from fs_ecu.ecu.states import Fault
from fs_ecu.model.certificate import DECIDE_FB, DECIDE_FS, DECIDE_OUTSIDE
from fs_ecu.model.table import SafetyTable, TableError, resolve_table
from offline_reach.certify.core import BIT_FS, BIT_W, attach_certificate, certify, config_of_table


@pytest.fixture(scope="module")
def certified():
    table = SafetyTable.load(resolve_table("paper"))
    cfg = config_of_table(table)           # ValueError (a failure) if the table is not its profile's
    res = certify(table)
    return attach_certificate(table, res), res, cfg


def _cell_centre(res, mask_test, rng):
    cells = np.argwhere(mask_test(res.mask))
    i, j, k = cells[rng.integers(0, len(cells))]
    return (0.5 * (res.gap[i] + res.gap[i + 1]), 0.5 * (res.rel_speed[j] + res.rel_speed[j + 1]),
            0.5 * (res.ego_speed[k] + res.ego_speed[k + 1]))


def test_runtime_decision_is_the_offline_one(certified) -> None:
    """One definition (fs_ecu.model.certified_rule): the ECU's plain Python and the compiled rule agree
    on every state, known or not, far edges included."""
    table, res, _ = certified
    cert = table.certificate()
    rng = np.random.default_rng(3)
    n = 20_000
    pts = np.column_stack([rng.uniform(-5, 170, n), rng.uniform(-22, 17, n), rng.uniform(0, 36, n)])
    for g, r, e in pts:
        for known in (False, True):
            assert cert.decide(g, r, e, known) == res.decide(g, r, e, known), (g, r, e, known)
    assert {cert.decide(*p, False) for p in pts[:2000]} == {0, 1, 2}
    # a lead beyond the far gap edge is followed (one period of any command keeps it in F), not braked for
    assert cert.decide(170.0, 0.0, 10.0, True) == DECIDE_FS
    # a "known" state whose box can hold no state of I (a cut-in far below W): the knowledge is dropped
    assert cert.decide(0.5, -5.0, 20.0, True) == DECIDE_OUTSIDE


def test_guard_states_follow_the_certificate(certified) -> None:
    table, res, cfg = certified
    rng = np.random.default_rng(0)
    g = Guard(cfg, table)
    assert g.certificate is not None
    fs_state = _cell_centre(res, lambda m: (m & BIT_FS) > 0, rng)
    # a state deep in an FS cell: certified NOMINAL, engaging allowed where V clears the hysteresis
    while res.decide(*fs_state, False) != DECIDE_FS:
        fs_state = _cell_centre(res, lambda m: (m & BIT_FS) > 0, rng)
    assert g.evaluate(*fs_state, True) is GuardState.NOMINAL and g.known and not g.outside_certified
    assert g.may_engage() == (g.value > g.release)
    # far below every W cell (gap 0.5 m at 20 m/s): outside, the HJ rule, flagged
    assert res.decide(0.5, -5.0, 20.0, False) == DECIDE_OUTSIDE
    s = g.evaluate(0.5, -5.0, 20.0, True)
    assert s in (GuardState.OVERRIDE, GuardState.OUTSIDE_FS) and g.outside_certified and not g.known
    assert not g.may_engage()


def test_fallback_only_cells_override_while_known(certified) -> None:
    table, res, cfg = certified
    only_fb = np.argwhere(((res.mask & BIT_W) > 0) & ((res.mask & BIT_FS) == 0))
    assert len(only_fb)
    g = Guard(cfg, table)
    hits = 0
    for i, j, k in only_fb[:: max(1, len(only_fb) // 300)]:
        z = (0.5 * (res.gap[i] + res.gap[i + 1]), 0.5 * (res.rel_speed[j] + res.rel_speed[j + 1]),
             0.5 * (res.ego_speed[k] + res.ego_speed[k + 1]))
        if res.decide(*z, True) != DECIDE_FB:
            continue
        g.known = True
        assert g.evaluate(*z, True) is GuardState.OVERRIDE and g.known
        assert not g.may_engage()              # never engage into an override
        hits += 1
    assert hits > 10


def test_without_certificate_the_hj_rule_stays(certified) -> None:
    table, _, cfg = certified
    plain, cert = Guard(cfg, table, use_certificate=False), Guard(cfg, table)
    assert plain.certificate is None
    for z in [(30.0, 0.0, 10.0), (5.0, -3.0, 15.0), (60.0, 2.0, 25.0)]:
        s = plain.evaluate(*z, True)
        assert s in (GuardState.NOMINAL, GuardState.OVERRIDE, GuardState.OUTSIDE_FS) and not plain.outside_certified
        cert.evaluate(*z, True)
        assert cert.value == plain.value       # GUARD_VALUE is the HJ value either way


def test_certificate_of_another_loop_is_refused(certified) -> None:
    table, _, _ = certified
    meta = json.loads(json.dumps(table.meta))
    meta["certificate"]["meta"]["params_sha256"] = "0" * 64
    bad = SafetyTable(table.gap, table.rel_speed, table.ego_speed, table.value, meta)
    with pytest.raises(TableError, match="certificate"):
        bad.certificate()


def _cs(gap: float, rel: float, ego: float) -> CarState:
    return CarState(ego_speed=ego, lead_gap=gap, lead_rel_speed=rel, lead_valid=True, radar_fresh=True,
                    ego_fresh=True, radar_valid=True, ego_valid=True, frames_rejected=0)


def test_core_flags_outside_certified_and_forgets_w_when_disengaged(certified) -> None:
    table, res, cfg = certified
    ctl = Controls(cfg, table)
    z = (80.0, 0.0, 10.0)
    assert res.decide(*z, False) == DECIDE_FS
    t = 0.0
    for _ in range(cfg.ecu.reengage_cycles + 2):
        cc = ctl.step(_cs(*z), t)
        t += 0.05
    assert ctl.engaged and not cc.faults & Fault.OUTSIDE_CERTIFIED and ctl.guard.known
    cc = ctl.step(_cs(0.5, -5.0, 20.0), t)          # a cut-in far below W
    assert cc.faults & Fault.OUTSIDE_CERTIFIED and not ctl.guard.known
    stale = CarState(ego_speed=10.0, lead_gap=80.0, lead_rel_speed=0.0, lead_valid=True, radar_fresh=False,
                     ego_fresh=True, radar_valid=True, ego_valid=True, frames_rejected=0)
    ctl.step(stale, t + 0.05)
    assert not ctl.engaged and not ctl.guard.known
