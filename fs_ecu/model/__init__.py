"""The shared model: the one controller, vehicle model, configuration and safety-table format.

Pure (numpy, PyYAML); imported by the ECU runtime, the offline solver and the HIL alike, so
the function that runs on the bus is the very one that is analysed and driven.
"""

from fs_ecu.model.config import ConfigError, Criterion, EcuConfig, load_config, list_profiles
from fs_ecu.model.controller import (FallbackParams, FollowerStopperParams, ParameterError, controller_command,
                                     fallback_brake, follower_stopper)
from fs_ecu.model.table import SafetyTable, TableError
from fs_ecu.model.vehicle import DisturbanceParams, VehicleParams, ego_accel, lead_accel, lead_speed

__all__ = [
    "ConfigError", "Criterion", "EcuConfig", "load_config", "list_profiles",
    "FallbackParams", "FollowerStopperParams", "ParameterError", "controller_command", "fallback_brake",
    "follower_stopper", "SafetyTable", "TableError", "DisturbanceParams", "VehicleParams", "ego_accel",
    "lead_accel", "lead_speed",
]
