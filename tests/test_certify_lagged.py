"""The certificate behind the actuator on a small 4-D table: sound in the loop, one definition, stored, used.

The closed-loop check runs the ECU's own rule against a lagged, delayed car (lag plays at the
interval's ends and switching, the dead time at its bound, bang-bang leads, ages and noise at their
bounds): 0 criterion violations and 0 periods flagged outside. The same check with the car slower
than the interval (tau_a = 1.5 s) finds violations: it has the power to see an actuator the
certificate was not computed for.
"""

from __future__ import annotations

import math
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fs_ecu.model.actuator import ActuatorParams
from fs_ecu.model.config import load_config
from fs_ecu.model.lag_certificate import LagCertificate
from fs_ecu.model.lag_fallback_bound import lag_lookup, lag_point_bound
from fs_ecu.model.table import SafetyTable
from offline_reach.certify.lag_sim import check_lagged
from offline_reach.certify.lagged import attach_lag_certificate, certify_lagged, read_lag_certificate
from offline_reach.certify.shared import lag_point_bound_jit

@pytest.fixture(scope="module")
def table_path(small_4d_table_path: Path) -> Path:
    return small_4d_table_path


@pytest.fixture(scope="module")
def certified(table_path: Path):
    table = SafetyTable.load(table_path)
    return table, certify_lagged(table)


def test_the_guarded_lagged_loop_keeps_l_and_never_flags(certified) -> None:
    _, res = certified
    for accel_known in (True, False):
        out = check_lagged(res, n=3000, horizon_s=30.0, seed=5, accel_known=accel_known)
        assert out["criterion_violations"] == 0 and out["collisions"] == 0, out
        assert out["flagged_periods"] == 0, out
        assert 0.3 < out["fs_share"] < 1.0, out       # the guard both follows and brakes


def test_a_car_slower_than_the_interval_is_caught(certified) -> None:
    _, res = certified
    out = check_lagged(res, n=3000, horizon_s=30.0, seed=5, lag=(1.5, 1.5))
    assert out["criterion_violations"] > 0


def test_no_lead_makes_the_guarded_lagged_loop_collide_where_fs_alone_does_not(certified) -> None:
    """The adversarial comparison behind the actuator (a screen, then the worst leads refined), from
    states in W and in F beyond it: 0 leads where the guarded loop collides and FS alone does not,
    l >= 0 on every guarded run; and the search has the power to find FS alone's collisions."""
    from offline_reach.certify.claims import compare_lagged_with_fs_alone, lag_states_in_f

    _, res = certified
    out = compare_lagged_with_fs_alone(res, screen=400, refine=3, rounds=2, children=16, horizon_s=20.0, seed=2)
    assert out["leads"] == out["screen"] + out["refined"] * 2 * 16 and out["screen"] == 400
    assert out["guarded_collides_fs_alone_not"] == 0 and out["guarded_collisions"] == 0, out
    assert out["criterion_violations"] == 0, out
    assert out["dead_time_steps"] == 20 and out["lag_played"] == [0.2, 0.6]
    # the power: with a car slower than the interval the same search finds the guarded loop below l = 0
    slow = compare_lagged_with_fs_alone(res, screen=400, refine=3, rounds=2, children=16, horizon_s=20.0, seed=2,
                                        lag=(1.5, 1.5))
    assert slow["criterion_violations"] > 0, slow
    z = lag_states_in_f(res, 50, np.random.default_rng(0))
    assert z.shape == (50, 4)
    assert all(lag_lookup(g, r + e, e, a, res.lattice, False) >= 0.0 for g, r, e, a in z)


def test_the_lattice_brackets_the_exact_bound(certified) -> None:
    _, res = certified
    rng = np.random.default_rng(3)
    lat, fm = res.lattice, res.fm
    checked = 0
    for _ in range(300):
        L, e, a = rng.uniform(0, 45), rng.uniform(0, 34), rng.uniform(fm.u_min, fm.u_max)
        exact = lag_point_bound(0.0, L, e, a, fm)
        lo, hi = lag_lookup(0.0, L, e, a, lat, False), lag_lookup(0.0, L, e, a, lat, True)
        assert lo <= exact + 1e-9 and (exact <= hi + 1e-9 or math.isinf(hi))
        assert lag_point_bound_jit(0.0, L, e, a, fm) == exact      # the compiled bound is the ECU's
        checked += math.isfinite(exact)
    assert checked > 250


def test_b_is_monotone_where_the_proof_says(certified) -> None:
    _, res = certified
    fm = res.fm
    b = lambda L, e, a: lag_point_bound(0.0, L, e, a, fm)   # noqa: E731
    assert b(20.0, 20.0, 0.0) <= b(21.0, 20.0, 0.0)          # a faster lead helps
    assert b(20.0, 20.0, 0.0) >= b(20.0, 21.0, 0.0)          # a faster ego does not
    assert b(20.0, 20.0, 0.0) >= b(20.0, 20.0, 1.0)          # nor an ego already accelerating
    assert b(0.0, 0.0, 0.0) <= 0.0 and b(0.0, 20.0, 0.0) < -20.0   # a stopped lead: the whole stop


def test_the_ecu_decides_as_the_compiled_rule(certified, tmp_path: Path) -> None:
    table, res = certified
    out = tmp_path / "cert.npz"
    stored = attach_lag_certificate(table, res)
    SafetyTable(stored.gap, stored.rel_speed, stored.ego_speed, stored.value, stored.meta, source=str(out),
                ego_accel=stored.ego_accel).save(out)
    loaded = SafetyTable.load(out)
    cert = loaded.certificate()
    assert isinstance(cert, LagCertificate) and cert.actuator == ActuatorParams(0.2, 0.6, 0.1)
    again = read_lag_certificate(loaded)
    assert np.array_equal(again.mask, res.mask)
    rng = np.random.default_rng(7)
    seen = set()
    for _ in range(3000):
        g, r, e, a = rng.uniform(-5, 170), rng.uniform(-22, 16), rng.uniform(0, 36), rng.uniform(-6, 4)
        known = bool(rng.random() < 0.5)
        v = rng.uniform(0, 40) if rng.random() < 0.8 else math.nan
        d = cert.decide(g, r, e, known, a, v)
        assert d == res.decide(g, r, e, a, known, v)
        seen.add(d)
    assert seen == {0, 1, 2}


def test_the_guard_uses_it_and_sets_it_aside_for_a_slower_car(certified, tmp_path: Path) -> None:
    from fs_ecu.ecu.guard import Guard
    table, res = certified
    stored = attach_lag_certificate(table, res)
    cfg = load_config("paper_lag")
    guard = Guard(cfg, stored, fallback_table=None)
    assert guard.certificate_use == "used" and 0.5 < guard.accel_error < 2.0
    guard.evaluate(120.0, 0.0, 20.0, True, 0.0, 20.0)
    assert guard.known and not guard.outside_certified
    # close behind a lead: F holds by braking only if the car is not already pulling hard
    states = {guard.evaluate(gap, -2.0, 20.0, True, a, 22.0) for gap in (14.0, 18.0, 24.0, 30.0, 40.0)
              for a in (-2.0, 0.0, 2.0)}
    assert len(states) >= 2
    slower = replace(cfg, vehicle=replace(cfg.vehicle, actuator=ActuatorParams(0.2, 1.0, 0.1)))
    with pytest.raises(Exception, match="actuator"):
        Guard(slower, stored, fallback_table=None)          # the table's own interval already refuses it
    assert any(m.key == "actuator" for m in _mismatches(stored, slower))


def _mismatches(table: SafetyTable, cfg):
    from fs_ecu.model.certificate import assumption_mismatches
    cert = table.certificate()
    assert cert is not None
    return assumption_mismatches(cert, cfg)


def test_a_fallback_that_does_not_provably_brake_is_refused(certified) -> None:
    table, _ = certified
    cfg = load_config("paper")
    cfg = replace(cfg, guard=replace(cfg.guard, fallback_hold_s=0.0))
    with pytest.raises(ValueError, match="does not provably brake"):
        certify_lagged(table, config=cfg, latency_ego_s=1.2)   # older than the offset covers


def test_fs_reach_certify_on_a_4d_table(table_path: Path, tmp_path: Path) -> None:
    out = tmp_path / "c.npz"
    run = subprocess.run([sys.executable, "-m", "offline_reach.cli", "certify", str(table_path), "-o", str(out),
                          "--soundness-states", "300", "--data"], capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr
    assert "behind the actuator (tau_a in [0.2, 0.6] s, dead time <= 0.1 s)" in run.stdout
    assert "0 violations, 0 periods flagged outside" in run.stdout
    assert isinstance(SafetyTable.load(out).certificate(), LagCertificate)


def test_show_draws_the_cells_at_the_views_acceleration(certified, tmp_path: Path) -> None:
    from offline_reach.show.cli import lag_certificate_layer
    table, res = certified
    stored = attach_lag_certificate(table, res)
    aa = stored.ego_accel
    assert aa is not None
    for q in (0, aa.size - 2):
        layer = lag_certificate_layer(stored, 0.5 * (aa[q] + aa[q + 1]))
        assert layer is not None and np.array_equal(layer.mask, res.mask[..., q])
    assert lag_certificate_layer(table, 0.0) is None          # no certificate: no W panels


def test_the_fallbacks_own_4d_table_is_refused_and_runs_under_its_profiles_settings(capsys) -> None:
    """certify analyses the FollowerStopper's loop (the fallback is its second action): the shipped 4-D
    fallback table is refused in one line; its profile is still found (its run-time settings)."""
    from offline_reach.certify.core import profile_of_table
    from offline_reach.cli import main as reach_main
    from fs_ecu.model.table import default_table_path
    table = SafetyTable.load(default_table_path("toyota_rav4_tss2_lag_fallback"))
    with pytest.raises(ValueError, match="needs a FollowerStopper closed loop"):
        certify_lagged(table)
    prof = profile_of_table(table)
    assert prof is not None and prof.name == "toyota_rav4_tss2_lag" and prof.ecu.cmd_rate_hz == pytest.approx(100 / 3)
    assert reach_main(["certify", "toyota_rav4_tss2_lag_fallback"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "needs a FollowerStopper closed loop" in err
