"""Damaged tables, invalid configs, `fs-ecu run --table BAD`, and a log that survives SIGKILL."""

from __future__ import annotations

from pathlib import Path

import reliability_helpers  # noqa: F401  (puts benchmarks/ on sys.path)
import pytest
import yaml

from benchmarks.reliability.files import cli_table_case, config_cases, sigkill_case, table_cases
from fs_ecu.model.config import ConfigError, config_from_mapping, load_config


def test_damaged_tables_are_refused_or_identical() -> None:
    row = table_cases(n_flips=150, seed=3)
    assert row.violations == 0, row.examples
    assert row.inputs > 180


def test_cli_refuses_bad_tables_without_traceback() -> None:
    row = cli_table_case(subprocess_check=True)
    assert row.violations == 0, row.examples


def test_invalid_configs_name_file_and_key() -> None:
    row = config_cases(n_text=100, seed=3)
    assert row.violations == 0, row.examples


@pytest.mark.parametrize("value", [True, "30"])
def test_controller_r_of_the_wrong_type_is_refused(value: object) -> None:
    """Regression: float() used to accept True and "30" for controller.r."""
    with pytest.raises(ConfigError, match="controller.r"):
        data = yaml.safe_load(Path(load_config("paper").source).read_text())
        data["controller"]["r"] = value
        config_from_mapping(data, "x.yaml")


def test_log_readable_after_sigkill() -> None:
    row = sigkill_case((".log",), run_s=1.0)
    assert row.violations == 0, row.examples
    d = row.details[".log"]
    assert d["frames"] >= 20 and d["rejected_on_readback"] == 0
