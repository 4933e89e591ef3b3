"""A table records its actuator interval; the guard refuses one that does not cover the running profile's."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from cli_failure_helpers import assert_one_line
from fs_ecu.cli import main as ecu_main
from fs_ecu.ecu.guard import load_fallback_table, load_guard_table
from fs_ecu.model.actuator import INSTANT, ActuatorParams
from fs_ecu.model.config import load_config
from fs_ecu.model.table import SafetyTable, TableError, default_table_path, find_shipped_table
from offline_reach.tables.build import BuildInputError, build_table

PAPER = load_config("paper")
LAGGED = load_config("paper_lag")


def _with_actuator(tmp_path: Path, block: dict | None, name: str = "t.npz") -> Path:
    """paper's shipped table with an actuator record; a lagging one on an ego_accel axis, the 3-D values
    repeated along it (the format a solver with the actuator state writes; the values do not matter here)."""
    t = SafetyTable.load(default_table_path("paper"))
    meta = dict(t.meta)
    axes = {"gap": t.gap, "rel_speed": t.rel_speed, "ego_speed": t.ego_speed}
    value = t.value
    if block is not None:
        meta["actuator"] = block
        if block["tau_hi"] > 0 or block["dead_time_max"] > 0:
            accel = np.array([PAPER.vehicle.u_min, PAPER.vehicle.u_max])
            axes["ego_accel"] = accel
            value = np.repeat(value[..., None], accel.size, axis=3)
    path = tmp_path / name
    np.savez(path, **axes, value=value, meta=np.array(json.dumps(meta, sort_keys=True)))
    return path


def test_a_3d_table_is_for_no_actuator_and_refused_for_a_lagged_profile() -> None:
    table = load_guard_table(PAPER, "default")
    assert table is not None and table.actuator == INSTANT
    with pytest.raises(TableError) as exc:
        load_guard_table(LAGGED, str(default_table_path("paper")))
    msg = str(exc.value)
    assert "tau_a in [0, 0] s, dead time <= 0 s" in msg and "tau_a in [0.2, 0.6] s, dead time <= 0.1 s" in msg
    assert "vehicle.actuator" in msg and "paper_lag" in msg
    # the lagged variant's 'default' is its own 4-D table (tests/test_shipped_4d_tables.py), not paper's
    lagged = load_guard_table(LAGGED, "default")
    assert lagged is not None and lagged.ndim == 4 and lagged.actuator == LAGGED.vehicle.actuator_interval


def test_a_table_serves_every_profile_its_interval_covers(tmp_path: Path) -> None:
    wide = _with_actuator(tmp_path, {"tau_lo": 0.1, "tau_hi": 0.8, "dead_time_max": 0.2}, "wide.npz")
    assert load_guard_table(LAGGED, str(wide)).actuator == ActuatorParams(0.1, 0.8, 0.2)
    with pytest.raises(TableError, match="does not cover"):
        load_guard_table(PAPER, str(wide))          # [0.1, 0.8] leaves out the car without a lag
    narrow = _with_actuator(tmp_path, {"tau_lo": 0.3, "tau_hi": 0.5, "dead_time_max": 0.1}, "narrow.npz")
    with pytest.raises(TableError, match=r"tau_a in \[0.3, 0.5\] s"):
        load_guard_table(LAGGED, str(narrow))
    bad = _with_actuator(tmp_path, {"tau_lo": 0.5, "tau_hi": 0.3, "dead_time_max": 0.1}, "bad.npz")
    with pytest.raises(TableError, match="meta.actuator: tau_lo = 0.5 s is above tau_hi = 0.3 s"):
        SafetyTable.load(bad)


def test_the_fallback_table_is_found_by_hash_and_interval() -> None:
    fallback_cfg = PAPER.with_controller(PAPER.fallback())
    sha = fallback_cfg.params_sha256()
    # one loop, two shipped fallback tables: the instant car's 3-D one, the lag interval's 4-D one
    instant, lagged = find_shipped_table(sha), find_shipped_table(sha, LAGGED.vehicle.actuator_interval)
    assert instant is not None and SafetyTable.load(instant).ndim == 3
    assert lagged is not None and SafetyTable.load(lagged).ndim == 4
    assert SafetyTable.load(lagged).actuator == LAGGED.vehicle.actuator_interval
    # an interval wider than every shipped one: none covers it
    assert find_shipped_table(sha, ActuatorParams(0.2, 1.0, 0.1)) is None
    for cfg, path in ((PAPER, instant), (LAGGED, lagged)):
        found = load_fallback_table(cfg, "default")
        assert found is not None and found.source == str(path)


def test_the_cli_refuses_an_uncovering_table_in_one_line(tmp_path: Path, capsys) -> None:
    rc = ecu_main(["demo", "--config", "paper_lag", "--table", str(default_table_path("paper")), "--seconds", "1"])
    err = capsys.readouterr().err
    assert rc == 2
    assert_one_line(err, "fs-ecu demo: error: ", "does not cover vehicle.actuator")
    assert "[0, 0]" in err and "[0.2, 0.6]" in err


def test_the_cli_refuses_a_bad_actuator_block_in_one_line(tmp_path: Path, capsys) -> None:
    data = yaml.safe_load(Path(LAGGED.source).read_text())
    data["vehicle"]["actuator"]["tau_lo"] = 0.9
    path = tmp_path / "bad_lag.yaml"
    path.write_text(yaml.safe_dump(data))
    rc = ecu_main(["demo", "--config", str(path), "--seconds", "1"])
    err = capsys.readouterr().err
    assert rc == 2
    assert_one_line(err, "fs-ecu demo: error: ", "vehicle.actuator.tau_lo")
    assert "tau_lo = 0.9 s is above tau_hi = 0.6 s" in err and str(path) in err


def test_the_3d_solver_refuses_a_profile_with_an_actuator(tmp_path: Path) -> None:
    reach = yaml.safe_load((Path(__file__).resolve().parent.parent / "offline_reach" / "tables" / "configs" / "paper.yaml")
                           .read_text())
    reach.update(name="lag_reach", profile="paper_lag")
    spec = tmp_path / "lag_reach.yaml"
    spec.write_text(yaml.safe_dump(reach))
    with pytest.raises(BuildInputError, match=r"actuator \(tau_a in \[0.2, 0.6\] s.*(is a state|models no actuator)"):
        build_table(spec, out=tmp_path / "x.npz")
