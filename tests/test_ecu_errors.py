"""One exception tree: every error the model, the CAN layer and the ECU raise on purpose is an
FsEcuError carrying source, key and reason as data; nothing parses message text for the key."""

from __future__ import annotations

import pytest
import yaml

from fs_ecu.can.codec import EncodeError, FrameRejected, FsCodec, Reject
from fs_ecu.model.config import ConfigError, config_from_mapping, load_config
from fs_ecu.model.controller import FallbackParams, ParameterError
from fs_ecu.model.errors import FsEcuError
from fs_ecu.model.table import TableError, SafetyTable


@pytest.mark.parametrize("cls", [ConfigError, ParameterError, TableError, EncodeError, FrameRejected])
def test_every_error_is_in_the_tree(cls) -> None:
    assert issubclass(cls, FsEcuError)


def _paper() -> dict:
    return yaml.safe_load(open(load_config("paper").source, encoding="utf-8"))


@pytest.mark.parametrize("block, key, value, want", [
    ("vehicle", "tau", -1.0, "vehicle.tau"),
    ("controller", "r", "fast", "controller.r"),
    ("controller", "omega", [3, 2, 1], "controller.omega"),
    ("ecu", "max_delta_counter", 0, "ecu.max_delta_counter"),
    ("disturbance", "d_min", 1.0, "disturbance"),
])
def test_config_error_key_comes_from_the_parameter_error(block, key, value, want) -> None:
    data = _paper()
    data[block][key] = value
    with pytest.raises(ConfigError) as exc:
        config_from_mapping(data, "x.yaml")
    err = exc.value
    assert (err.source, err.key) == ("x.yaml", want) and err.reason and str(err) == f"x.yaml: {want}: {err.reason}"


def test_the_key_is_data_not_text() -> None:
    """A ParameterError whose text does not start with its key still gives the right ConfigError key."""
    from fs_ecu.model.config import _build_block

    def builder(block):
        raise ParameterError("the lag is too long for this vehicle", key="tau")
    with pytest.raises(ConfigError) as exc:
        _build_block("x.yaml", "vehicle", builder, {})
    assert exc.value.key == "vehicle.tau" and exc.value.reason == "the lag is too long for this vehicle"
    with pytest.raises(ParameterError) as pexc:
        FallbackParams(decel=-1.0)
    assert pexc.value.key == "decel"
    data = _paper()
    data["controller"] = {"name": "fallback_brake", "decel": -1.0, "tau": 0.1, "r": 30.0, "hold_s": 0.05}
    with pytest.raises(ConfigError) as cexc:
        config_from_mapping(data, "x.yaml")
    assert cexc.value.key == "controller.decel"


def test_can_errors_carry_message_and_signal() -> None:
    codec = FsCodec()
    with pytest.raises(EncodeError) as exc:
        codec.encode_data("CRUISE_CMD", {"SPEED_CMD": float("nan"), "ENGAGED": 0, "REGION": 0, "GUARD_STATE": 0}, 0)
    assert (exc.value.source, exc.value.key) == ("CRUISE_CMD", "SPEED_CMD")
    with pytest.raises(FrameRejected) as rexc:
        codec.check(0x0C0, bytes(3))
    assert rexc.value.reason is Reject.DLC and isinstance(rexc.value, FsEcuError)
    with pytest.raises(TableError) as texc:
        SafetyTable.load("no/such/table.npz")
    assert texc.value.source.endswith("table.npz") and texc.value.key == ""
