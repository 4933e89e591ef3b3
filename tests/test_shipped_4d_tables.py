"""The shipped 4-D tables (fs_ecu/tables/paper_lag.npz, toyota_rav4_tss2_lag.npz): their lagged profiles find
them by 'default', they hold for the profile's actuator interval, passed their verification on the loop with
the actuator, were tightened from node simulations at the verification's own step, carry their certificate
behind the actuator, and the profiles without the actuator refuse them."""

from __future__ import annotations

import pytest

from fs_ecu.ecu.guard import fast_lookup, load_guard_table
from fs_ecu.model.actuator import ActuatorParams
from fs_ecu.model.config import load_config
from fs_ecu.model.table import SafetyTable, TableError, default_table_path, resolve_table

LAGGED = {"paper_lag": "paper", "toyota_rav4_tss2_lag": "toyota_rav4_tss2"}   # lagged profile -> its base


@pytest.mark.parametrize("profile", sorted(LAGGED))
def test_a_lagged_profile_finds_its_shipped_4d_table(profile: str) -> None:
    cfg = load_config(profile)
    table = load_guard_table(cfg, "default")
    assert table is not None and table.ndim == 4
    assert resolve_table(profile) == default_table_path(profile)
    assert table.actuator == cfg.vehicle.actuator_interval == ActuatorParams(0.2, 0.6, 0.1)
    assert table.ego_accel is not None
    assert (table.ego_accel[0], table.ego_accel[-1]) == (cfg.vehicle.u_min, cfg.vehicle.u_max)
    assert table.value.shape == (61, 41, 41, 11)
    # it carries its certificate behind the actuator, for its own interval, with the closed-loop check recorded
    from fs_ecu.model.lag_certificate import LagCertificate
    cert = table.certificate()
    assert isinstance(cert, LagCertificate) and cert.actuator == cfg.vehicle.actuator_interval
    loop = table.meta["certificate"]["meta"]["soundness_tests"]["closed_loop"]
    assert loop["criterion_violations"] == 0 and loop["flagged_periods"] == 0 and loop["states"] >= 2000
    assert table.meta["certificate"]["meta"]["coverage"]["in_W"] >= 0.9


@pytest.mark.parametrize("profile", sorted(LAGGED))
def test_the_shipped_4d_table_passed_verification_on_the_loop_with_its_actuator(profile: str) -> None:
    table = SafetyTable.load(default_table_path(profile))
    ver = table.meta["verification"]
    assert ver["passed"] and ver["n_false_safe"] == 0 and ver["edge_false_safe"] == 0
    assert ver["excess_max"] <= 0.0 and ver["n_samples"] >= 100_000
    assert ver["actuator"] == "tau_a in [0.2, 0.6] s, dead time <= 0.1 s"
    assert len(ver["adversaries"]) == 16 * 4                       # every lead with every lag play
    snd = table.meta["soundness"]
    assert snd["settings"]["screen_dt"] == snd["settings"]["dt"] == 0.01   # nodes simulated at dt: no step bound
    assert snd["screen_bound_used_m"] == 0.0 and snd["nodes_simulated_at_dt_share"] == 1.0
    # the tightening keeps most of the HJ safe set (a coarse screen's bound lowered every node by metres)
    assert snd["safe_share_tightened"] > 0.8 * snd["safe_share_hj"]


@pytest.mark.parametrize("profile", sorted(LAGGED))
def test_the_guard_reads_the_actual_acceleration_from_it(profile: str) -> None:
    table = SafetyTable.load(default_table_path(profile))
    assert table.ego_accel is not None
    look = fast_lookup(table)
    assert look(100.0, 0.0, 20.0, 0.0) > 0.0                       # far behind a lead at the same speed
    assert look(6.0, -8.0, 25.0, 0.0) < 0.0                        # close and closing fast
    # braking already in flight is worth margin: V does not fall as the actual acceleration falls
    assert look(40.0, -5.0, 20.0, table.ego_accel[0]) >= look(40.0, -5.0, 20.0, table.ego_accel[-1])
    assert look(100.0, 0.0, 20.0, 0.0) == pytest.approx(table.value_at(100.0, 0.0, 20.0, 0.0), abs=1e-12)


@pytest.mark.parametrize("profile", sorted(LAGGED))
def test_the_profile_without_the_actuator_refuses_it(profile: str) -> None:
    with pytest.raises(TableError, match="does not cover"):
        load_guard_table(load_config(LAGGED[profile]), str(default_table_path(profile)))


@pytest.mark.parametrize("profile", sorted(LAGGED))
def test_the_lagged_profile_finds_its_4d_fallback_table_verified_behind_the_same_actuator(profile: str) -> None:
    from fs_ecu.ecu.guard import load_fallback_table
    cfg = load_config(profile)
    fallback = load_fallback_table(cfg, "default")
    assert fallback is not None and fallback.ndim == 4
    assert fallback.source == str(default_table_path(f"{profile}_fallback"))
    assert fallback.params_sha256 == cfg.with_controller(cfg.fallback()).params_sha256()
    assert fallback.actuator == cfg.vehicle.actuator_interval
    ver = fallback.meta["verification"]
    assert ver["passed"] and ver["n_false_safe"] == 0 and ver["edge_false_safe"] == 0 and ver["n_samples"] >= 100_000
    assert "certificate" not in fallback.meta            # certify refuses the fallback's own loop


@pytest.mark.parametrize("profile", sorted(LAGGED))
def test_w_lies_inside_the_hj_set_of_the_guarded_loop_and_covers_90_percent_of_it(profile: str) -> None:
    """W is built from F, the fallback's states: it lies in HJ_fs u HJ_fb (no cell outside) and holds at
    least 90 % of that set's cells at ego >= 1 m/s, as of HJ_fs's."""
    from offline_reach.certify.lagged import read_lag_certificate
    from offline_reach.certify.report import shipped_fallback_of
    table = SafetyTable.load(default_table_path(profile))
    res = read_lag_certificate(table, load_config(profile))
    fallback = shipped_fallback_of(table, res)
    assert fallback is not None and fallback.source == str(default_table_path(f"{profile}_fallback"))
    cov = res.coverage(table, fallback=fallback)
    assert cov["W_outside_union_cells"] == 0 and cov["W_outside_union"] == 0.0
    assert cov["in_W_union"] >= 0.9 and cov["in_W"] >= 0.9
    assert cov["hj_union_cells"] >= cov["hj_cells"]
    # the FS table alone does not hold W (the fallback's braking keeps states FS alone would lose)
    assert cov["W_outside_hj"] > 0.0
