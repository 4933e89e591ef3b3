"""fs-ecu: the modified FollowerStopper car-following ECU with an HJ-reachability runtime guard.

The names below are imported on first use (PEP 562): `import fs_ecu` alone stays cheap, so a
command such as `fs-ecu decode --help` does not pay for numpy and the model.
"""

from __future__ import annotations

import importlib
from typing import Any

__version__ = "0.1.0"

_LAZY = {
    "FollowerStopperParams": "fs_ecu.model.controller", "FallbackParams": "fs_ecu.model.controller",
    "ParameterError": "fs_ecu.model.controller", "controller_command": "fs_ecu.model.controller",
    "fallback_brake": "fs_ecu.model.controller", "follower_stopper": "fs_ecu.model.controller",
    "DisturbanceParams": "fs_ecu.model.vehicle", "VehicleParams": "fs_ecu.model.vehicle",
    "ego_accel": "fs_ecu.model.vehicle", "lead_accel": "fs_ecu.model.vehicle", "lead_speed": "fs_ecu.model.vehicle",
}

__all__ = [
    "FollowerStopperParams", "FallbackParams", "ParameterError", "follower_stopper", "fallback_brake",
    "controller_command", "VehicleParams", "DisturbanceParams", "ego_accel", "lead_accel", "lead_speed",
    "__version__",
]


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'fs_ecu' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))
