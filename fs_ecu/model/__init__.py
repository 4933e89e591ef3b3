"""The shared model: the one controller, vehicle model, configuration and safety-table format.

Pure (numpy, PyYAML); imported by the ECU runtime, the offline solver and the HIL alike, so
the function that runs on the bus is the very one that is analysed and driven. The names below
load on first use (PEP 562): importing a light submodule (``fs_ecu.model.errors``, which every
CLI's error handling needs) must not pull numpy into ``fs-ecu decode --help``.
"""

from __future__ import annotations

import importlib
from typing import Any

_LAZY = {
    "ConfigError": "config", "Criterion": "config", "EcuConfig": "config", "load_config": "config",
    "list_profiles": "config",
    "FallbackParams": "controller", "FollowerStopperParams": "controller", "ParameterError": "controller",
    "controller_command": "controller", "fallback_brake": "controller", "follower_stopper": "controller",
    "fs_law": "controller", "fallback_law": "controller", "FsLaw": "controller", "rise_limited": "limiter",
    "SafetyTable": "table", "TableError": "table",
    "DisturbanceParams": "vehicle", "VehicleParams": "vehicle", "ego_accel": "vehicle", "lead_accel": "vehicle",
    "lead_speed": "vehicle",
    "FsEcuError": "errors",
    "ActuatorParams": "actuator", "ActuatorState": "actuator", "DelayLine": "actuator", "step_actuator": "actuator",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'fs_ecu.model' has no attribute {name!r}")
    return getattr(importlib.import_module(f"fs_ecu.model.{module}"), name)
