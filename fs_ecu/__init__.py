"""fs-ecu: the modified FollowerStopper car-following ECU with an HJ-reachability runtime guard."""

from fs_ecu.model.controller import FallbackParams, FollowerStopperParams, ParameterError, controller_command, fallback_brake, follower_stopper
from fs_ecu.model.vehicle import DisturbanceParams, VehicleParams, ego_accel, lead_accel, lead_speed

__version__ = "0.1.0"

__all__ = [
    "FollowerStopperParams", "FallbackParams", "ParameterError", "follower_stopper", "fallback_brake",
    "controller_command", "VehicleParams", "DisturbanceParams", "ego_accel", "lead_accel", "lead_speed",
    "__version__",
]
