"""Runtime guard: table loading/matching and NOMINAL/OVERRIDE/hysteresis/UNVERIFIED on the bus."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fs_ecu.model.config import load_config
from fs_ecu.model.controller import fallback_brake
from fs_ecu.ecu.states import EcuState, Fault
from fs_ecu.can.dbc import load_dbc
from fs_ecu.ecu.guard import Guard, GuardState, fast_lookup, load_guard_table
from fs_ecu.vehicles.fs_ecu.interface import FsEcuInterface
from fs_ecu.model.table import SafetyTable, TableError

from ecu_helpers import Harness, config_guard, config_with, linear_gap_table

# ECU_STATUS.GUARD_VALUE's range, from the DBC (the interface saturates the guard's V to it)
_SIG = load_dbc().get_message_by_name("ECU_STATUS").get_signal_by_name("GUARD_VALUE")
GUARD_VALUE_MIN, GUARD_VALUE_MAX = float(_SIG.minimum), float(_SIG.maximum)
_IFACE = FsEcuInterface(load_config("paper"))


def _published(g: Guard) -> float:
    return _IFACE.saturate_guard_value(g.value)


def test_load_guard_table_specs(tmp_path) -> None:
    cfg = load_config("paper")
    assert load_guard_table(cfg, None) is None
    assert load_guard_table(cfg, "none") is None
    # 'default' without a shipped table for this profile name -> no table
    assert load_guard_table(replace(cfg, name="no_such_profile_xyz"), "default") is None
    table = linear_gap_table(cfg)
    path = table.save(tmp_path / "t.npz")
    loaded = load_guard_table(cfg, str(path))
    assert loaded is not None and loaded.table_id == table.table_id
    # relative to the config file's folder
    assert load_guard_table(cfg, "t.npz", relative_to=tmp_path).table_id == table.table_id
    with pytest.raises(TableError, match="no such table file"):
        load_guard_table(cfg, str(tmp_path / "missing.npz"))


def test_table_for_another_closed_loop_is_refused(tmp_path) -> None:
    cfg = load_config("paper")
    other = linear_gap_table(load_config("original_distance"))
    path = other.save(tmp_path / "other.npz")
    with pytest.raises(TableError, match=r"does not match.*differing blocks: \['controller', 'criterion'\]"):
        load_guard_table(cfg, path)
    with pytest.raises(TableError, match="does not match"):
        Guard(cfg, other)
    # a different vehicle block is a mismatch too
    veh = linear_gap_table(replace(cfg, vehicle=replace(cfg.vehicle, tau=0.2)))
    with pytest.raises(TableError, match=r"\['vehicle'\]"):
        Guard(cfg, veh)


def test_guard_transitions_unit() -> None:
    cfg = config_guard(load_config("paper"), margin=0.0, hysteresis=0.5)
    g = Guard(cfg, linear_gap_table(cfg))  # V = gap - 10
    assert g.evaluate(30.0, 0.0, 10.0, True) == GuardState.NOMINAL and g.value == pytest.approx(20.0)
    assert g.evaluate(10.0, 0.0, 10.0, True) == GuardState.OVERRIDE          # V = 0 is not > margin
    assert g.evaluate(10.4, 0.0, 10.0, True) == GuardState.OVERRIDE          # inside the hysteresis band
    assert g.evaluate(10.6, 0.0, 10.0, True) == GuardState.NOMINAL
    assert g.evaluate(10.4, 0.0, 10.0, True) == GuardState.NOMINAL           # band only on the way out
    assert g.evaluate(150.0, 0.0, 10.0, True) == GuardState.UNVERIFIED       # gap off the grid
    assert g.evaluate(10.4, 0.0, 10.0, True) == GuardState.OVERRIDE          # back from UNVERIFIED: latched
    assert g.evaluate(30.0, 25.0, 10.0, True) == GuardState.UNVERIFIED       # rel_speed off the grid
    assert g.evaluate(5.0, 0.0, 10.0, False) == GuardState.NO_LEAD
    assert _published(g) == GUARD_VALUE_MAX
    assert g.unusable() == GuardState.UNVERIFIED and _published(g) == GUARD_VALUE_MIN
    nt = Guard(cfg, None, allow_unverified=True)
    assert nt.evaluate(30.0, 0.0, 10.0, True) == GuardState.DISABLED and nt.table_id == 0
    assert Guard(cfg, None).evaluate(30.0, 0.0, 10.0, True) == GuardState.UNVERIFIED


def test_guard_value_saturates_to_signal_range() -> None:
    assert _IFACE.guard_value_range == (GUARD_VALUE_MIN, GUARD_VALUE_MAX) == (-327.68, 327.67)
    cfg = load_config("paper")
    g = Guard(cfg, linear_gap_table(cfg, offset=0.0, slope=100.0))
    g.evaluate(50.0, 0.0, 10.0, True)
    assert g.value == pytest.approx(5000.0) and _published(g) == GUARD_VALUE_MAX
    g = Guard(cfg, linear_gap_table(cfg, offset=100.0, slope=100.0))
    g.evaluate(50.0, 0.0, 10.0, True)
    assert _published(g) == GUARD_VALUE_MIN


def test_guard_on_the_bus_nominal_override_hysteresis_unverified() -> None:
    cfg = config_guard(config_with(), margin=0.0, hysteresis=0.5)
    table = linear_gap_table(cfg)  # V = gap - 10
    fb = cfg.fallback()
    with Harness(cfg, table=table, allow_unverified=False) as h:
        h.drive(1.0, gap=30.0, rel=0.0, ego=10.0)
        c, s = h.last_cmd(), h.last_status()
        assert c["ENGAGED"] == 1 and c["GUARD_STATE"] == GuardState.NOMINAL
        assert s["GUARD_VALUE"] == pytest.approx(20.0, abs=0.006) and s["TABLE_ID"] == table.table_id
        assert not s["FAULT"] & (Fault.NO_TABLE | Fault.GUARD_OVERRIDE)
        # V = -0.5: OVERRIDE, the fallback braking command goes out (still engaged)
        h.drive(1.5, gap=9.5, rel=0.0, ego=10.0)
        c = h.last_cmd()
        assert c["ENGAGED"] == 1 and c["GUARD_STATE"] == GuardState.OVERRIDE
        assert c["SPEED_CMD"] == pytest.approx(fallback_brake(9.5, 0.0, 10.0, fb)[0], abs=0.006)
        assert h.last_status()["FAULT"] & Fault.GUARD_OVERRIDE
        # V = 0.3 > margin but inside the hysteresis band: stays OVERRIDE
        h.drive(2.0, gap=10.3, rel=0.0, ego=10.0)
        assert h.last_cmd()["GUARD_STATE"] == GuardState.OVERRIDE
        # V = 0.7 > margin + hysteresis: NOMINAL again
        h.drive(2.5, gap=10.7, rel=0.0, ego=10.0)
        assert h.last_cmd()["GUARD_STATE"] == GuardState.NOMINAL and h.last_cmd()["ENGAGED"] == 1
        assert h.node.stats.overrides == 1
        # off the grid: UNVERIFIED, no actuation, fault flag, FAIL_SAFE
        h.drive(3.0, gap=150.0, rel=0.0, ego=10.0)
        c, s = h.last_cmd(), h.last_status()
        assert c["ENGAGED"] == 0 and c["GUARD_STATE"] == GuardState.UNVERIFIED
        assert s["STATE"] == EcuState.FAIL_SAFE and s["FAULT"] & Fault.GUARD_UNVERIFIED
        assert s["GUARD_VALUE"] == pytest.approx(GUARD_VALUE_MIN)
        # back on the grid: re-engages after reengage_cycles
        h.drive(4.0, gap=30.0, rel=0.0, ego=10.0)
        assert h.last_cmd()["ENGAGED"] == 1 and h.last_cmd()["GUARD_STATE"] == GuardState.NOMINAL


def test_guard_every_engaged_command_is_checked() -> None:
    """Sweep the gap down and up: OVERRIDE exactly where V <= margin (+ hysteresis on the way out)."""
    cfg = config_guard(config_with(), margin=1.0, hysteresis=1.0)
    table = linear_gap_table(cfg)
    with Harness(cfg, table=table) as h:
        h.drive(1.0, gap=40.0, ego=8.0)
        sweep = list(np.round(np.concatenate([np.linspace(40, 6, 35), np.linspace(6, 40, 35)]), 2))
        latched = False
        for i, gap in enumerate(sweep):
            h.drive(1.0 + 0.05 * (i + 1), gap=float(gap), ego=8.0)
            v = gap - 10.0
            latched = v <= (2.0 if latched else 1.0)
            want = GuardState.OVERRIDE if latched else GuardState.NOMINAL
            assert h.last_cmd()["GUARD_STATE"] == want, (gap, v)


def test_table_off_grid_interpolate_agrees(tmp_path) -> None:
    cfg = load_config("paper")
    t = linear_gap_table(cfg)
    loaded = SafetyTable.load(t.save(tmp_path / "x.npz"))
    pts = np.array([[5.3, -3.2, 11.1], [99.9, 19.0, 39.0], [100.1, 0.0, 10.0], [-0.1, 0.0, 10.0]])
    vec = loaded.interpolate(pts[:, 0], pts[:, 1], pts[:, 2])
    for (g, r, e), v in zip(pts, vec):
        s = loaded.value_at(float(g), float(r), float(e))
        assert (np.isnan(v) and np.isnan(s)) or s == pytest.approx(v, abs=1e-9)


def _grid_table(uniform: bool) -> SafetyTable:
    cfg = load_config("paper")
    rng = np.random.default_rng(1)
    if uniform:
        gap, rel, ego = np.linspace(0, 300, 61), np.linspace(-50, 50, 41), np.linspace(0, 70, 36)
    else:
        gap = np.cumsum(rng.uniform(0.5, 5.0, 40))
        rel, ego = np.sort(rng.uniform(-50, 50, 15)), np.sort(rng.uniform(0, 70, 12))
    value = rng.normal(0, 20, (gap.size, rel.size, ego.size)).astype(np.float32)
    return SafetyTable.from_config(cfg, gap, rel, ego, value, horizon_s=1.0, scheme="t", solver_version="t",
                                   created="t")


UNIFORM, NONUNIFORM = _grid_table(True), _grid_table(False)


@settings(max_examples=400, deadline=None)
@given(st.floats(-5, 310), st.floats(-55, 55), st.floats(-1, 75), st.booleans(), st.booleans())
def test_fast_lookup_equals_value_at_bit_for_bit(g, r, e, uniform, on_grid) -> None:
    t = UNIFORM if uniform else NONUNIFORM
    if on_grid:  # exactly on grid points, where index rounding matters
        g = float(t.gap[int(abs(g)) % t.gap.size])
        r = float(t.rel_speed[int(abs(r)) % t.rel_speed.size])
    a, b = fast_lookup(t)(g, r, e), t.value_at(g, r, e)
    assert (np.isnan(a) and np.isnan(b)) or a == b


@pytest.mark.parametrize("profile", ["paper", "original_distance", "original_headway"])
def test_shipped_default_table_loads_and_guards(profile) -> None:
    """Once offline_reach ships fs_ecu/tables/<profile>.npz: 'default' loads it and the ECU engages."""
    from fs_ecu.model.table import default_table_path
    cfg = config_with(profile)
    if not default_table_path(cfg.name).is_file():
        pytest.skip(f"no shipped table for {profile!r} yet (written by the offline_reach part)")
    # a shipped table out of step with its profile is refused by load_guard_table (a failure here)
    table = load_guard_table(cfg, "default")
    assert table is not None and table.table_id == int(cfg.params_sha256()[:4], 16)
    with Harness(cfg, table=table, allow_unverified=False) as h:
        h.drive(1.5, gap=40.0, rel=0.0, ego=10.0)   # a comfortable state, inside any sensible grid
        assert h.last_status()["TABLE_ID"] == table.table_id
        # engaged exactly when the state is inside the safe set with the hysteresis (the original
        # FollowerStopper at 10 m/s, 40 m, is not safe under the 0.4 s headway criterion)
        inside = table.value_at(40.0, 0.0, 10.0) > cfg.guard.margin + cfg.guard.hysteresis
        assert h.last_cmd()["ENGAGED"] == int(inside) and (inside or profile == "original_headway")
        expected = {GuardState.NOMINAL} if inside else {GuardState.OVERRIDE, GuardState.OUTSIDE_FS}
        if not inside and table.certificate() is not None:
            # the certified set may let the FollowerStopper drive where the HJ table alone would not;
            # engaging still needs the HJ margin too (asserted above)
            expected.add(GuardState.NOMINAL)
        assert h.last_cmd()["GUARD_STATE"] in expected


# ---------------------------------------------------------------- supervisor: two tables, far edges
def _const_table(cfg, value, controller=None, edges=None):
    gap = np.linspace(0.0, 100.0, 11)
    rel = np.linspace(-20.0, 15.0, 8)
    ego = np.linspace(0.0, 40.0, 5)
    val = np.broadcast_to(np.float32(value), (gap.size, rel.size, ego.size)).astype(np.float32)
    extra = {"edges": edges} if edges else None
    return SafetyTable.from_config(cfg, gap, rel, ego, val, horizon_s=1.0, scheme="t", solver_version="t",
                                   created="t", controller=controller, extra=extra)


@pytest.mark.parametrize("v_fs, v_fb, expected", [
    (-1.0, 2.0, GuardState.OVERRIDE),       # the fallback's worst case is better
    (-1.0, -1.0, GuardState.OVERRIDE),      # a tie goes to the fallback (never worse along any lead)
    (-1.0, -3.0, GuardState.OUTSIDE_FS),    # the FollowerStopper's worst case is better: keep it
    (1.0, -3.0, GuardState.NOMINAL),        # inside the safe set (first time: V > margin + hysteresis)
])
def test_outside_the_safe_set_the_policy_with_the_better_worst_case_wins(v_fs, v_fb, expected) -> None:
    cfg = config_with()
    g = Guard(cfg, _const_table(cfg, v_fs), fallback_table=_const_table(cfg, v_fb, controller=cfg.fallback()))
    assert g.evaluate(50.0, 0.0, 10.0, True) == expected
    assert g.may_engage() == (expected == GuardState.NOMINAL)


def test_without_the_fallback_table_outside_means_the_fallback() -> None:
    cfg = config_with()
    g = Guard(cfg, _const_table(cfg, -1.0), fallback_table=None)
    assert g.evaluate(50.0, 0.0, 10.0, True) == GuardState.OVERRIDE and math.isnan(g.fallback_value)


def test_a_fallback_table_of_another_loop_is_refused() -> None:
    cfg = config_with()
    with pytest.raises(TableError, match="does not match"):
        Guard(cfg, _const_table(cfg, 1.0), fallback_table=_const_table(cfg, 1.0))   # an FS table, not the fallback's


def test_shipped_fallback_tables_are_found_by_their_loop() -> None:
    from fs_ecu.ecu.guard import load_fallback_table
    for profile, name in (("paper", "fallback_headway"), ("original_headway", "fallback_headway"),
                          ("original_distance", "fallback_distance")):
        t = load_fallback_table(config_with(profile), "default")
        if t is None:
            pytest.skip("fallback tables not shipped")
        assert t.source.endswith(f"{name}.npz")
    assert load_fallback_table(config_with("paper_literal"), "default") is None   # no table of that loop shipped


@pytest.mark.parametrize("clamp", [True, False])
def test_far_edges_are_read_at_the_edge_only_where_the_build_allowed_it(clamp) -> None:
    cfg = config_with()
    edges = {"gap": {"clamp": clamp}, "rel_speed": {"clamp": clamp}}
    t = _const_table(cfg, 3.0, edges=edges)
    g = Guard(cfg, t, fallback_table=None)
    for state in ((150.0, 0.0, 10.0), (50.0, 22.0, 10.0), (150.0, 22.0, 10.0)):
        s = g.evaluate(*state, True)
        assert s == (GuardState.NOMINAL if clamp else GuardState.UNVERIFIED)
        assert (g.value == 3.0) if clamp else math.isnan(g.value)
        assert math.isnan(t.value_at(*state)) and (t.interpolate(*state, clamp_edges=True) == 3.0) == clamp
    # the near edges are never clamped
    assert g.evaluate(50.0, -25.0, 10.0, True) == GuardState.UNVERIFIED
    assert g.evaluate(50.0, 0.0, 45.0, True) == GuardState.UNVERIFIED
