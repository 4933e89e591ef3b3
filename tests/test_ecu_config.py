"""Profiles load; every invalid config names the file, the key and the reason."""

from __future__ import annotations

import copy
from pathlib import Path

import pytest
import yaml

from fs_ecu.model.config import ConfigError, list_profiles, load_config

PAPER = yaml.safe_load(Path(load_config("paper").source).read_text())


def test_all_shipped_profiles_load_and_hash_differently() -> None:
    names = list_profiles()
    assert {"paper", "original_distance", "original_headway", "paper_literal"} <= set(names)
    cfgs = [load_config(n) for n in names]
    # a closed loop is its hash and its actuator interval (recorded apart: a lagged variant has its base's hash)
    assert len({(c.params_sha256(), tuple(c.vehicle.actuator_interval.to_meta().values())) for c in cfgs}) == len(cfgs)
    lagged = load_config("paper_lag")
    assert lagged.params_sha256() == load_config("paper").params_sha256()
    assert (lagged.vehicle.actuator.tau_lo, lagged.vehicle.actuator.tau_hi, lagged.vehicle.actuator.dead_time_max) \
        == (0.2, 0.6, 0.1)
    assert load_config("paper").vehicle.actuator is None and load_config("toyota_rav4_tss2").vehicle.actuator is None
    paper = load_config(None)
    assert paper.name == "paper" and paper.controller.h == (0.4, 1.2, 1.8)
    assert paper.criterion.kind == "headway" and paper.criterion.h == 0.4
    assert paper.vehicle.tau == 1.0 and (paper.vehicle.u_min, paper.vehicle.u_max) == (-5.3, 3.5)   # velocity loop
    assert load_config("paper_literal").vehicle.tau == 0.1                                         # the study's lag
    assert load_config("original_distance").criterion.h == 0.0
    assert load_config("paper_literal").vehicle.model == "literal"


def test_profile_by_path_equals_by_name(tmp_path) -> None:
    p = tmp_path / "mine.yaml"
    p.write_text(yaml.safe_dump(PAPER))
    assert load_config(p).params_sha256() == load_config("paper").params_sha256()


def _write(tmp_path: Path, mutate) -> Path:
    data = copy.deepcopy(PAPER)
    mutate(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _set(block: str, key: str, value):
    def m(d):
        d[block][key] = value
    return m


def _actuator(**block):
    def m(d):
        d["vehicle"]["actuator"] = {"tau_lo": 0.2, "tau_hi": 0.6, "dead_time_max": 0.1, **block}
    return m


BAD = [
    (_actuator(tau_lo=0.7), "vehicle.actuator.tau_lo", "tau_lo = 0.7 s is above tau_hi = 0.6 s"),
    (_actuator(tau_hi=-0.2), "vehicle.actuator.tau_hi", "got -0.2"),
    (_actuator(dead_time_max=-0.1), "vehicle.actuator.dead_time_max", "got -0.1"),
    (_actuator(dead_time_max=float("nan")), "vehicle.actuator.dead_time_max", "finite number"),
    (_actuator(tau_hi=float("inf")), "vehicle.actuator.tau_hi", "finite number"),
    (_actuator(delay=0.1), "vehicle.actuator.delay", "unknown key"),
    (_set("vehicle", "actuator", 0.3), "vehicle.actuator", "mapping"),
    # (mutation, expected key, reason fragment) -- every block
    (_set("controller", "omega", [6, 5, 4]), "controller.omega", "increasing"),
    (_set("controller", "alpha", [1.5, 1.0, -0.5]), "controller.alpha", "> 0"),
    (_set("controller", "h", [1.8, 1.2, 0.4]), "controller.h", "non-decreasing"),
    (_set("controller", "r", -1), "controller.r", "> 0"),
    (_set("controller", "gain", 2), "controller", "unknown key"),
    (_set("vehicle", "tau", 0), "vehicle.tau", "> 0"),
    (_set("vehicle", "model", "magic"), "vehicle.model", "corrected"),
    (_set("vehicle", "u_min", "x"), "vehicle.u_min", "finite number"),
    (_set("vehicle", "mass", 1500), "vehicle", "unknown key"),
    (_set("disturbance", "d_min", 1.0), "disturbance", "d_min <= 0"),
    (_set("disturbance", "d_max", None), "disturbance.d_max", "finite number"),
    (_set("criterion", "kind", "ttc"), "criterion.kind", "distance"),
    (_set("criterion", "h", -0.4), "criterion.h", ">= 0"),
    (_set("ecu", "cmd_rate_hz", 500), "ecu.cmd_rate_hz", "<= 100"),
    (_set("ecu", "reengage_cycles", 2.5), "ecu.reengage_cycles", "integer"),
    (_set("ecu", "stale_periods", 0.5), "ecu.stale_periods", ">= 1"),
    (_set("ecu", "max_jerk", True), "ecu.max_jerk", "finite number"),
    (_set("ecu", "rate", 5), "ecu", "unknown key"),
    (_set("guard", "hysteresis", -1), "guard.hysteresis", ">= 0"),
    (_set("guard", "fallback_hold_s", -0.1), "guard.fallback_hold_s", ">= 0"),
    (_set("guard", "table", 5), "guard.table", "path"),
    (lambda d: d.__setitem__("controller", [1, 2]), "controller", "mapping"),
    (lambda d: d.__setitem__("extra_block", {}), "extra_block", "unknown top-level key"),
    (lambda d: d.__setitem__("name", 7), "name", "string"),
]


@pytest.mark.parametrize("mutate, key, reason", BAD, ids=[f"{b[1]}:{b[2]}" for b in BAD])
def test_invalid_config_names_file_key_reason(tmp_path, mutate, key, reason) -> None:
    path = _write(tmp_path, mutate)
    with pytest.raises(ConfigError) as exc:
        load_config(path)
    err = exc.value
    assert err.source == str(path)
    assert err.key == key
    assert reason in err.reason
    assert str(path) in str(err) and key in str(err)


def test_unreadable_or_broken_files(tmp_path) -> None:
    with pytest.raises(ConfigError) as exc:
        load_config("no_such_profile")
    assert exc.value.key == "<profile>" and "paper" in exc.value.reason
    with pytest.raises(ConfigError) as exc:
        load_config(tmp_path / "missing.yaml")
    assert exc.value.key == "<file>"
    bad = tmp_path / "broken.yaml"
    bad.write_text("controller: [unclosed\n")
    with pytest.raises(ConfigError) as exc:
        load_config(bad)
    assert exc.value.key == "<yaml>" and exc.value.source == str(bad)
    lst = tmp_path / "list.yaml"
    lst.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="mapping"):
        load_config(lst)


def test_fallback_and_with_controller() -> None:
    cfg = load_config("paper")
    fb = cfg.fallback()
    # full braking at the vehicle's u_min, period-aware up to the 20 Hz command period
    assert (fb.decel, fb.tau, fb.r, fb.hold_s) == (5.3, 1.0, 30.0, 0.05)   # tau: the velocity loop
    assert cfg.with_controller(fb).params_sha256() != cfg.params_sha256()


CLOSED_LOOP_KEYS = [(b, k) for b in ("controller", "vehicle", "disturbance", "criterion") for k in PAPER[b]]


@pytest.mark.parametrize("block,key", CLOSED_LOOP_KEYS)
def test_a_deleted_closed_loop_key_is_refused_not_defaulted(tmp_path, block, key) -> None:
    path = _write(tmp_path, lambda d: d[block].pop(key))
    with pytest.raises(ConfigError) as exc:
        load_config(path)
    assert exc.value.source == str(path) and exc.value.key == f"{block}.{key}"
    assert "missing" in exc.value.reason


@pytest.mark.parametrize("block", ["controller", "vehicle", "disturbance", "criterion"])
def test_a_missing_closed_loop_block_is_refused(tmp_path, block) -> None:
    path = _write(tmp_path, lambda d: d.pop(block))
    with pytest.raises(ConfigError) as exc:
        load_config(path)
    assert exc.value.key == block and "missing block" in exc.value.reason


def test_runtime_blocks_may_be_partial_and_take_documented_defaults(tmp_path) -> None:
    def drop(d):
        d["ecu"].pop("reengage_cycles")
        d.pop("guard")
    cfg = load_config(_write(tmp_path, drop))
    assert cfg.ecu.reengage_cycles == 10 and cfg.guard.table == "default"


@pytest.mark.parametrize("block,key,value", [
    ("vehicle", "tau", 1e9), ("vehicle", "u_max", 1e9), ("vehicle", "u_min", -1e9),
    ("disturbance", "d_max", 1e9), ("disturbance", "d_min", -1e9), ("criterion", "h", 1e9),
])
def test_absurd_magnitudes_are_refused(tmp_path, block, key, value) -> None:
    path = _write(tmp_path, _set(block, key, value))
    with pytest.raises(ConfigError) as exc:
        load_config(path)
    assert exc.value.key == f"{block}.{key}" or exc.value.key == block


def test_removed_fallback_decel_is_refused_with_the_reason(tmp_path: Path) -> None:
    text = (Path(load_config("paper").source).read_text(encoding="utf-8")
            + "\n").replace("  margin: 0.0", "  fallback_decel: 3.0\n  margin: 0.0")
    p = tmp_path / "old.yaml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as exc:
        load_config(p)
    assert exc.value.key == "guard.fallback_decel" and "u_min" in exc.value.reason


def test_command_period_longer_than_the_fallback_hold_is_refused(tmp_path: Path) -> None:
    text = Path(load_config("paper").source).read_text(encoding="utf-8").replace(
        "  cmd_rate_hz: 20 ", "  cmd_rate_hz: 10 ")
    p = tmp_path / "slow.yaml"
    p.write_text(text, encoding="utf-8")
    with pytest.raises(ConfigError) as exc:
        load_config(p)
    assert exc.value.key == "ecu.cmd_rate_hz" and "fallback_hold_s" in exc.value.reason
