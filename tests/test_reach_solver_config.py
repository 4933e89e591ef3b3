"""Reach configs: the shipped ones load, bad ones are refused naming file, key and reason."""

from __future__ import annotations

from pathlib import Path

import pytest

from fs_ecu.model.config import ConfigError
from fs_ecu.model.controller import FallbackParams, FollowerStopperParams
from offline_reach.tables.config import GridSpec, ReachConfig, list_reach_configs, load_reach_config

SHIPPED = ("paper", "original_distance", "original_headway", "fallback_headway", "fallback_distance", "both_brake")


def test_shipped_configs_load_and_cover_the_guard_envelope() -> None:
    assert set(SHIPPED) <= set(list_reach_configs())
    for name in SHIPPED:
        cfg = load_reach_config(name)
        assert cfg.name == name
        assert cfg.scheme == "weno5_rk3" and cfg.cfl <= 0.8
        if cfg.system == "closed_loop":
            lo, hi = cfg.grid.lo, cfg.grid.hi
            assert lo[0] <= 0.0 and hi[0] >= 150.0      # gap: the guard disengages off the grid
            assert lo[1] <= -20.0 and hi[1] >= 15.0     # rel speed
            assert lo[2] <= 0.0 and hi[2] >= 35.0       # ego speed (data up to 31 m/s, r = 30)


def test_profiles_and_controllers_are_the_intended_ones() -> None:
    paper = load_reach_config("paper")
    assert isinstance(paper.closed_loop_controller, FollowerStopperParams)
    assert paper.closed_loop_controller.h == (0.4, 1.2, 1.8) and paper.ecu.criterion.kind == "headway"
    dist = load_reach_config("original_distance")
    assert dist.closed_loop_controller.h == (0.0, 0.0, 0.0) and dist.ecu.criterion.kind == "distance"
    head = load_reach_config("original_headway")
    assert head.closed_loop_controller.h == (0.0, 0.0, 0.0) and head.ecu.criterion.kind == "headway"
    fb = load_reach_config("fallback_headway")
    assert isinstance(fb.closed_loop_controller, FallbackParams)
    assert fb.closed_loop_controller.decel == -fb.ecu.vehicle.u_min     # full braking
    assert fb.closed_loop_controller.hold_s == fb.ecu.guard.fallback_hold_s
    fd = load_reach_config("fallback_distance")
    assert fd.ecu.criterion.kind == "distance" and isinstance(fd.closed_loop_controller, FallbackParams)
    assert load_reach_config("both_brake").system == "both_brake"


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "bad.yaml"
    p.write_text(text, encoding="utf-8")
    return p


GOOD = """profile: paper
grid: {gap: [0, 100, 21], rel_speed: [-10, 10, 21], ego_speed: [0, 30, 21]}
horizon_s: 2.0
"""


def test_minimal_yaml_gets_defaults(tmp_path: Path) -> None:
    cfg = load_reach_config(_write(tmp_path, GOOD))
    assert cfg.grid == GridSpec((0, -10, 0), (100, 10, 30), (21, 21, 21))
    assert (cfg.scheme, cfg.dissipation, cfg.system, cfg.controller) == ("weno5_rk3", "local", "closed_loop", "fs")
    assert cfg.conv_tol is None and cfg.name == "bad"


@pytest.mark.parametrize("text, key, words", [
    (GOOD.replace("horizon_s: 2.0", "horizon_s: -1"), "horizon_s", "> 0"),
    (GOOD.replace("horizon_s: 2.0\n", ""), "horizon_s", "missing"),
    (GOOD + "cfl: 0.9\n", "cfl", "0.8"),
    (GOOD + "scheme: weno3\n", "scheme", "weno5_rk3"),
    (GOOD + "dissipation: none\n", "dissipation", "global"),
    (GOOD + "system: open_loop\n", "system", "both_brake"),
    (GOOD + "controller: pid\n", "controller", "fallback"),
    (GOOD + "conv_tol: 0\n", "conv_tol", "> 0"),
    (GOOD + "frobnicate: 1\n", "frobnicate", "unknown key"),
    (GOOD.replace("gap: [0, 100, 21]", "gap: [0, 100, 5]"), "grid.gap", "n must be an integer >= 7"),
    (GOOD.replace("gap: [0, 100, 21]", "gap: [100, 0, 21]"), "grid.gap", "lo < hi"),
    (GOOD.replace("gap: [0, 100, 21]", "gap: [0, 100]"), "grid.gap", "[lo, hi, n]"),
    (GOOD.replace("gap: [0, 100, 21], ", ""), "grid.gap", "missing"),
    (GOOD.replace("gap:", "gapp:"), "grid.gapp", "unknown axis"),
    (GOOD.replace("ego_speed: [0, 30, 21]", "ego_speed: [0, 30, 21], gap_grading: 0"), "grid.gap_grading", "(0, 1]"),
    (GOOD.replace("profile: paper", "profile: nosuch"), "profile", "nosuch"),
    ("grid: [1, 2\n", "<yaml>", "not valid YAML"),
    ("- 1\n- 2\n", "<root>", "mapping"),
])
def test_bad_configs_name_file_key_reason(tmp_path: Path, text: str, key: str, words: str) -> None:
    path = _write(tmp_path, text)
    with pytest.raises(ConfigError) as info:
        load_reach_config(path)
    err = info.value
    assert err.source == str(path)
    assert err.key == key
    assert words in err.reason
    assert str(path) in str(err)


def test_gap_grading_parses_and_enters_the_meta_only_when_used(tmp_path: Path) -> None:
    graded = load_reach_config(_write(tmp_path, GOOD.replace("ego_speed: [0, 30, 21]", "ego_speed: [0, 30, 21], gap_grading: 0.5")))
    assert graded.grid.gap_grading == 0.5 and graded.grid.to_meta()["gap_grading"] == 0.5
    assert "gap_grading" not in load_reach_config(_write(tmp_path, GOOD)).grid.to_meta()


def test_unknown_shipped_name_lists_the_shipped_ones() -> None:
    with pytest.raises(ConfigError, match="fallback_headway"):
        load_reach_config("no_such_reach_config")


def test_direct_construction_validates() -> None:
    ecu = load_reach_config("paper").ecu
    with pytest.raises(ConfigError, match="cfl"):
        ReachConfig(ecu=ecu, cfl=1.0)
    with pytest.raises(ValueError, match="grid.rel_speed"):
        GridSpec((0, 1, 0), (10, 0, 10), (11, 11, 11))
